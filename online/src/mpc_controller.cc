// SPDX-License-Identifier: MIT
#include "empc/online/mpc_controller.h"

#include <chrono>
#include <cmath>
#include <limits>

#include "empc/online/plain_data.h"

namespace empc::online {

const char* ToString(ControlStatus s) noexcept {
  switch (s) {
    case ControlStatus::kOptimal: return "optimal";
    case ControlStatus::kSoftConstraints: return "soft_constraints";
    case ControlStatus::kBadInput: return "bad_input";
    case ControlStatus::kSolverFailure: return "solver_failure";
    case ControlStatus::kRegion: return "region";
    case ControlStatus::kNotReady: return "not_ready";
  }
  return "unknown";
}

bool OnlineMpcController::Setup(const regions::ControllerData& d, const QpOptions& options,
                                std::string* error) {
  ready_ = false;
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (auto why = d.Validate(); !why.empty()) return fail("controller data: " + why);
  if (d.num_states != 6 || d.num_inputs != 2 || d.num_outputs != 2)
    return fail("controller data: only the TRMS dimensions (6 states, 2 inputs, 2 outputs)");
  Ts_ = d.sampling_time;
  x_e_ = VectorFromStd(d.x_e);
  u_e_ = VectorFromStd(d.u_e);
  y_e_ = VectorFromStd(d.y_e);
  u_min_ = VectorFromStd(d.u_min);
  u_max_ = VectorFromStd(d.u_max);
  theta_ = Eigen::VectorXd::Zero(d.qp.num_parameters);
  std::string qp_error;
  if (!qp_.Setup(d.qp, /*soft=*/true, options, &qp_error)) return fail("qp: " + qp_error);
  ready_ = true;
  Reset(VectorFromStd(d.sigma0));
  return true;
}

void OnlineMpcController::Reset(const Eigen::Vector2d& sigma) noexcept {
  sigma_ = sigma;
  last_u_ = u_e_;
  qp_.mutable_qp().ClearWorkingSet();
}

void OnlineMpcController::FormQp(const Eigen::Ref<const Eigen::VectorXd>& x,
                                 const Eigen::Vector2d& sigma,
                                 const Eigen::Ref<const Eigen::VectorXd>& r) noexcept {
  theta_.head(6) = x - x_e_;
  theta_.segment(6, 2) = sigma;
  theta_.tail(2) = r - y_e_;
  qp_.Form(theta_);
}

ControlOutput OnlineMpcController::Solve(const Eigen::Ref<const Eigen::VectorXd>& x,
                                         const Eigen::Vector2d& sigma,
                                         const Eigen::Ref<const Eigen::VectorXd>& r) noexcept {
  ControlOutput out;
  FormQp(x, sigma, r);
  const auto t0 = std::chrono::steady_clock::now();
  out.qp_status = qp_.mutable_qp().Solve(qp_.f(), qp_.lb(), qp_.ub(), true);
  const auto t1 = std::chrono::steady_clock::now();
  out.solve_us = std::chrono::duration<double, std::micro>(t1 - t0).count();
  out.iterations = qp_.qp().iterations();
  if (out.qp_status == QpStatus::kOptimal || out.qp_status == QpStatus::kOptimalSoft) {
    out.u = u_e_ + qp_.qp().solution().head(2);
    out.status = out.qp_status == QpStatus::kOptimal ? ControlStatus::kOptimal
                                                     : ControlStatus::kSoftConstraints;
  } else {
    out.u.setConstant(std::numeric_limits<double>::quiet_NaN());
    out.status = ControlStatus::kSolverFailure;
  }
  return out;
}

ControlOutput OnlineMpcController::Step(const Eigen::Ref<const Eigen::VectorXd>& x,
                                        const Eigen::Ref<const Eigen::VectorXd>& r) noexcept {
  ControlOutput out;
  if (!ready_) return out;
  if (x.size() != 6 || r.size() != 2 || !x.allFinite() || !r.allFinite()) {
    // Hold the last input (clamped); the integrator is not touched.
    out.u = last_u_.cwiseMax(u_min_).cwiseMin(u_max_);
    out.status = ControlStatus::kBadInput;
    out.qp_status = QpStatus::kBadInput;
    return out;
  }
  out = Solve(x, sigma_, r);
  if (out.status == ControlStatus::kSolverFailure) {
    out.u = last_u_;
    qp_.mutable_qp().ClearWorkingSet();
  }
  // Last line of defence: never outside the input bounds, never NaN.
  if (!out.u.allFinite()) out.u = u_e_;
  out.u = out.u.cwiseMax(u_min_).cwiseMin(u_max_);
  last_u_ = out.u;
  sigma_ += Ts_ * (r - x.head(2));
  return out;
}

}  // namespace empc::online
