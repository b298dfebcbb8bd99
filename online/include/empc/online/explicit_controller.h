// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Explicit MPC on the controller PC: locate theta in the table's regions
/// and apply the region's affine law; outside the stored regions fall back
/// to the exact online QP warm-started from the nearest region's active set.
///
///   theta = [x - x_e; sigma; r - y_e]
///   hit:  du_0 = G_l theta + g_l          (l = law of the region found)
///   miss: du_0 = first move of the online QP at theta
///   u = clamp(u_e + du_0, u_min, u_max),  sigma <- sigma + Ts (r - y)
///
/// The table is borrowed (must outlive the controller). Point location
/// (point_location.h), Step and Warm are noexcept and allocation-free after
/// Setup.

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "empc/online/mpc_controller.h"
#include "empc/online/point_location.h"
#include "empc/regions/table.h"

namespace empc::online {

class ExplicitController {
 public:
  /// Requires an MPC table (table.is_mpc). Sets up the fallback QP.
  bool Setup(const regions::Table& table, const QpOptions& qp_options = {},
             std::string* error = nullptr);

  /// One sample (see file comment). status: kRegion on a table hit,
  /// kOptimal / kSoftConstraints from the fallback QP, kBadInput on NaN/Inf
  /// (last input held, integrator untouched), kSolverFailure.
  ControlOutput Step(const Eigen::Ref<const Eigen::VectorXd>& x,
                     const Eigen::Ref<const Eigen::VectorXd>& r) noexcept;

  /// The input the controller would apply at (x, sigma, r) — same point
  /// location and fallback as Step, u = u_e + du_0 NOT clamped — without
  /// touching the integrator, the held input or the counters (only the
  /// point-location / QP warm start moves; for bumpless
  /// transfer). Inputs must be finite; u is NaN with kSolverFailure when the
  /// fallback QP fails.
  ControlOutput Evaluate(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Vector2d& sigma,
                         const Eigen::Ref<const Eigen::VectorXd>& r) noexcept;
  /// Reads into the caches what the next sample most likely needs: the
  /// previous sample's Evaluate once more (with the state put back),
  /// its region's rows, the tree's path and leaf as after a region change,
  /// and the leaf's first candidates (RegionLocator::Warm). No output,
  /// counter or warm start changes. Where other work evicts the caches
  /// between samples, a call while the measurement is awaited takes the
  /// first touches of memory and code off the sample's latency
  /// (docs/explicit.md, "Session 13"). Allocation-free.
  void Warm() noexcept;
  /// Replaces the integrator state, keeping the warm start and counters.
  void SetSigma(const Eigen::Vector2d& sigma) noexcept { sigma_ = sigma; }
  /// Sets the held input (applied on bad input) without other changes.
  void SetHeldInput(const Eigen::Vector2d& u) noexcept { last_u_ = u; }

  void Reset(const Eigen::Vector2d& sigma) noexcept;
  const Eigen::Vector2d& sigma() const { return sigma_; }
  const Eigen::VectorXd& theta() const { return theta_; }
  const LocateResult& last_locate() const { return last_; }
  /// Samples served from the table / all samples since Setup or Reset.
  long hits() const { return hits_; }
  long steps() const { return steps_; }

 private:
  void LookUp() noexcept;  // theta_ -> last_ (and ball_), see the .cc
  const regions::Table* table_ = nullptr;
  OnlineMpcController fallback_;
  Eigen::VectorXd x_e_, theta_, law_out_;
  // The last Evaluate's inputs: Warm repeats that sample through Evaluate
  // itself. (Rerunning only its lookup and law on theta_ was measured: the
  // warmed cold-cache median rose from 0.33-0.41 to 0.90-1.14 us.)
  Eigen::Matrix<double, 6, 1> last_x_ = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Vector2d last_sigma_ = Eigen::Vector2d::Zero(), last_r_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d u_e_, y_e_, u_min_, u_max_, sigma_, last_u_;
  double Ts_ = 0;
  LocateResult last_;
  RegionLocator locator_;  // packed copy of the regions (the hot path)
  RegionLocator::InteriorBall ball_;  // around a point of last_.region (or none)
  std::vector<int> ws_rows_;
  std::vector<signed char> ws_sides_;
  long hits_ = 0, steps_ = 0;
};

}  // namespace empc::online
