// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Gain-scheduled explicit MPC over a bundle's tables (issue 6).
///
/// One online::ExplicitController per table of the bundle (table lookup,
/// exact fallback QP outside the stored regions); the tables of the active
/// constraint set are scheduled on the measured pitch y_1 = x_1:
///
///   switch from table i to the nearest table j only when
///     |y_1 - pitch_j| < |y_1 - pitch_i| - h          (hysteresis h [rad]).
///
/// Bumpless transfer at a switch (sample k): the old controller's input at
/// this sample is  u* = u_e^i + du0^i(theta_i(x_k, sigma, r_k)).  The new
/// table sees the same x_k and r_k; only its integrator state is free, so
/// sigma_j solves
///     g(s) = u_e^j + du0^j(theta_j(x_k, s, r_k)) - u* = 0.
/// du0^j is piecewise affine in s (in a region with no saturated first move
/// the 2x2 block G_l[:, sigma] is invertible), so Newton with a
/// finite-difference Jacobian converges in one step inside a region, a few
/// across region boundaries; steps are halved while |g| does not decrease.
/// The start is the exact solution for the unconstrained law
/// u = u_e - [H^{-1}(f + F theta)]_{0:2} when that is closer. Where the first
/// move saturates, du0 is flat in s and the local Jacobian singular: the
/// step then uses the unconstrained gain d du0/d sigma =
/// -[H^{-1} F]_{0:2, sigma}, which leads back into the unsaturated regions. The residual |g| is the reported input jump. The integrator then continues
/// sigma <- sigma + Ts (r - y) in the new table.
///
/// A change of constraint set (SetConstraintSet, e.g. an obstacle appears)
/// takes effect at the next Step as a switch to the nearest table of the new
/// set, with the same transfer; the jump is then 0 only when the new
/// constraints allow the old input.
///
/// Step() allocates only at a switch (event log, temporaries).

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "empc/bundle/bundle.h"
#include "empc/online/explicit_controller.h"

namespace empc::bundle {

struct ScheduleOptions {
  std::string constraint_set;   ///< "" : the bundle's first constraint set
  double hysteresis = 0.02;     ///< h [rad]
  bool bumpless = true;         ///< false: sigma carried over unchanged
  int max_newton_steps = 20;
  double newton_tolerance = 1e-10;  ///< [V], max norm of g
  double fd_step = 1e-6;            ///< finite-difference step in sigma
};

struct SwitchEvent {
  long sample = 0;
  int from = -1, to = -1;          ///< bundle table indices
  double pitch = 0;                ///< measured pitch at the switch
  Eigen::Vector2d u_before = Eigen::Vector2d::Zero();  ///< old table's input now (clamped)
  Eigen::Vector2d u_naive = Eigen::Vector2d::Zero();   ///< new table, sigma unchanged (clamped)
  Eigen::Vector2d u_after = Eigen::Vector2d::Zero();   ///< new table, sigma re-expressed (applied)
  Eigen::Vector2d sigma_before = Eigen::Vector2d::Zero(), sigma_after = Eigen::Vector2d::Zero();
  double naive_jump = 0;   ///< max |u_naive - u_before| [V]
  double jump = 0;         ///< max |u_after - u_before| [V]
  int newton_steps = 0;
};

class ScheduledController {
 public:
  /// The bundle is borrowed (must outlive the controller).
  bool Setup(const Bundle& bundle, const ScheduleOptions& options = {}, std::string* error = nullptr);

  /// Integrator state and the table nearest to `pitch` (no hysteresis).
  void Reset(const Eigen::Vector2d& sigma, double pitch) noexcept;

  /// Makes `set` the active constraint set from the next Step on (false if
  /// the bundle has no table of it).
  bool SetConstraintSet(const std::string& set);
  const std::string& constraint_set() const { return options_.constraint_set; }

  /// One sample (see file comment): schedule on x[0], then the active
  /// table's explicit step. Bad input (NaN/Inf) never switches.
  online::ControlOutput Step(const Eigen::Ref<const Eigen::VectorXd>& x,
                             const Eigen::Ref<const Eigen::VectorXd>& r);

  /// The active table's ExplicitController::Warm (the real-time loop calls
  /// it while the measurement is awaited); changes no output.
  void Warm() noexcept {
    if (active_ >= 0) controllers_[tables_[active_]]->Warm();
  }
  int active() const { return active_ < 0 ? -1 : tables_[active_]; }  ///< bundle index
  const Eigen::Vector2d& sigma() const { return sigma_; }
  const std::vector<SwitchEvent>& switches() const { return switches_; }
  const std::vector<int>& tables() const { return tables_; }  ///< active set, bundle indices
  /// Hits / samples of the tables' region lookup (all tables).
  long hits() const;
  long steps() const { return samples_; }

  /// Nearest table position (in tables()) to `pitch`, ignoring hysteresis.
  int Nearest(double pitch) const;
  /// Position the hysteresis rule moves to from position `current`.
  int Scheduled(int current, double pitch) const;

 private:
  void UseSet(const std::string& set);
  // Solves u_j(x, s, r) = target for s, j a position in tables_ (see file comment).
  Eigen::Vector2d Transfer(int j, const Eigen::VectorXd& x, const Eigen::Vector2d& sigma,
                           const Eigen::VectorXd& r, const Eigen::Vector2d& target, int* steps);

  const Bundle* bundle_ = nullptr;
  ScheduleOptions options_;
  std::vector<int> tables_;     ///< bundle indices of the active set
  std::vector<double> pitch_;   ///< their linearisation pitch
  std::string pending_set_;
  std::vector<std::unique_ptr<online::ExplicitController>> controllers_;  ///< per bundle table
  /// Unconstrained MPC's input  u = K theta + k  (first move, no constraints).
  struct Unconstrained {
    Eigen::Matrix<double, 2, 10> K;
    Eigen::Vector2d k, y_e;
    Eigen::VectorXd x_e;
  };
  std::vector<Unconstrained> free_;  ///< per bundle table
  int active_ = -1;
  Eigen::Vector2d sigma_ = Eigen::Vector2d::Zero();
  long samples_ = 0;
  std::vector<SwitchEvent> switches_;
};

}  // namespace empc::bundle
