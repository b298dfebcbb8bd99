// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Online MPC with integral action (paper Fig. 5): each sample
///   theta = [x - x_e; sigma; r - y_e]
///   z*    = argmin 1/2 z'Hz + (f + F theta)'z  s.t.  lb + L theta <= A z <= ub + U theta
///   u     = clamp(u_e + z*[0..m-1], u_min, u_max)
///   sigma <- sigma + Ts (r - y)          (y = x[0..p-1])
/// solved by ActiveSetQp warm-started from the previous sample. Set-up
/// allocates; Step() is noexcept and allocation-free.

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "empc/online/active_set_qp.h"
#include "empc/online/parametric_qp_solver.h"
#include "empc/regions/controller_data.h"

namespace empc::online {

/// Outcome of one control step (an outcome, not an API error).
enum class ControlStatus : int {
  kOptimal = 0,          ///< QP solved, all constraints as designed
  kSoftConstraints = 1,  ///< output constraints infeasible: relaxed with exact penalty
  kBadInput = 2,         ///< NaN/Inf in measurement or reference: safe input held
  kSolverFailure = 3,    ///< QP failed (iteration cap, hard rows infeasible): safe input held
  kRegion = 4,           ///< served from an explicit table region (explicit controller)
  kNotReady = 5          ///< Step() before a successful Setup()
};
const char* ToString(ControlStatus s) noexcept;

struct ControlOutput {
  Eigen::Vector2d u = Eigen::Vector2d::Zero();  ///< applied input [V]
  ControlStatus status = ControlStatus::kNotReady;
  QpStatus qp_status = QpStatus::kNotSetUp;
  int iterations = 0;       ///< active-set iterations of the QP
  double solve_us = 0;      ///< wall time of the QP solve [us]
  std::int32_t region = -1; ///< explicit table region (-1: none)
};

class OnlineMpcController {
 public:
  /// Copies what it needs from the plain data, factorises H, allocates all
  /// workspace. Only 6-state / 2-input / 2-output data is accepted.
  bool Setup(const regions::ControllerData& data, const QpOptions& qp_options = {},
             std::string* error = nullptr);

  /// One sample: x (6) measured state, r (2) reference. Uses and then
  /// advances the internal integrator state.
  ControlOutput Step(const Eigen::Ref<const Eigen::VectorXd>& x,
                     const Eigen::Ref<const Eigen::VectorXd>& r) noexcept;

  /// Solves the QP at (x, sigma, r) without touching the integrator or the
  /// held input: u = u_e + z*[0..1] (not clamped), or NaN with status
  /// kSolverFailure. Inputs must be finite. Warm-starts from the current
  /// working set of qp().
  ControlOutput Solve(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Vector2d& sigma,
                      const Eigen::Ref<const Eigen::VectorXd>& r) noexcept;

  /// Sets the integrator state (e.g. to sigma0) and forgets the warm start.
  void Reset(const Eigen::Vector2d& sigma) noexcept;
  const Eigen::Vector2d& sigma() const { return sigma_; }

  /// theta, the QP's linear term and bounds of the last Step (for dumps).
  const Eigen::VectorXd& theta() const { return theta_; }
  const Eigen::VectorXd& qp_f() const { return qp_.f(); }
  const Eigen::VectorXd& qp_lb() const { return qp_.lb(); }
  const Eigen::VectorXd& qp_ub() const { return qp_.ub(); }
  const Eigen::MatrixXd& qp_H() const { return qp_.H(); }
  const Eigen::MatrixXd& qp_A() const { return qp_.A(); }
  const ActiveSetQp& qp() const { return qp_.qp(); }
  ActiveSetQp& mutable_qp() { return qp_.mutable_qp(); }

  /// Forms theta, f, lb, ub for a given state, integrator and reference
  /// (no solve). Exposed for the explicit controller and tests.
  void FormQp(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Vector2d& sigma,
              const Eigen::Ref<const Eigen::VectorXd>& r) noexcept;

  const Eigen::Vector2d& u_e() const { return u_e_; }
  const Eigen::Vector2d& u_min() const { return u_min_; }
  const Eigen::Vector2d& u_max() const { return u_max_; }
  double sampling_time() const { return Ts_; }

 private:
  bool ready_ = false;
  double Ts_ = 0;
  Eigen::VectorXd x_e_;
  Eigen::Vector2d u_e_, y_e_, u_min_, u_max_, sigma_, last_u_;
  Eigen::VectorXd theta_;
  ParametricQpSolver qp_;  ///< the condensed QP at theta_
};

}  // namespace empc::online
