// SPDX-License-Identifier: MIT
#include "empc/online/explicit_controller.h"

#include <chrono>
#include <cmath>
#include <limits>

namespace empc::online {

bool ExplicitController::Setup(const regions::Table& t, const QpOptions& options,
                               std::string* error) {
  table_ = nullptr;
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (!t.is_mpc) return fail("table is not an MPC table (no controller data)");
  if (auto why = t.Validate(); !why.empty()) return fail("table: " + why);
  if (t.parameter_dim != 10 || t.law_dim < 2)
    return fail("table: expected the TRMS parameter (10) and a first-move law");
  if (!fallback_.Setup(t.controller, options, error)) return false;
  const regions::ControllerData& d = t.controller;
  x_e_ = Eigen::Map<const Eigen::VectorXd>(d.x_e.data(), 6);
  u_e_ = Eigen::Map<const Eigen::Vector2d>(d.u_e.data());
  y_e_ = Eigen::Map<const Eigen::Vector2d>(d.y_e.data());
  u_min_ = Eigen::Map<const Eigen::Vector2d>(d.u_min.data());
  u_max_ = Eigen::Map<const Eigen::Vector2d>(d.u_max.data());
  Ts_ = d.sampling_time;
  theta_ = Eigen::VectorXd::Zero(10);
  law_out_ = Eigen::VectorXd::Zero(t.law_dim);
  ws_rows_.assign(t.controller.qp.num_constraints, 0);
  ws_sides_.assign(t.controller.qp.num_constraints, 0);
  locator_.Setup(t);
  table_ = &t;
  Reset(Eigen::Map<const Eigen::Vector2d>(d.sigma0.data()));
  return true;
}

void ExplicitController::Reset(const Eigen::Vector2d& sigma) noexcept {
  sigma_ = sigma;
  last_ = LocateResult{};
  ball_ = RegionLocator::InteriorBall{};
  last_u_ = u_e_;
  hits_ = steps_ = 0;
  fallback_.Reset(sigma);
}

void ExplicitController::Warm() noexcept {
  if (!table_) return;
  // The next sample's likely work, done once on the previous sample's theta
  // with the state put back: Evaluate itself (the lookup from the previous
  // region and its law), then the previous region's rows and a region
  // change's tree path and leaf (RegionLocator::Warm). A miss before (no
  // region) has no Evaluate to repeat: the fallback QP's warm start is not
  // touched.
  double sink = u_min_.sum() + u_max_.sum();  // (Step's clamp; Evaluate reads the rest)
  const std::int32_t r = last_.region;
  if (r >= 0) {
    // Evaluate itself, on the previous sample's inputs: the same theta_,
    // which region r holds (its ball or its rows say so again), so no QP;
    // its own code is part of what the sample would find cold.
    const LocateResult kept_last = last_;
    const RegionLocator::InteriorBall kept_ball = ball_;
    const Eigen::Matrix<double, 6, 1> x = last_x_;
    const Eigen::Vector2d sigma = last_sigma_, ref = last_r_;
    sink += Evaluate(x, sigma, ref).u.sum();
    last_ = kept_last;
    ball_ = kept_ball;
  }
  locator_.Warm(theta_.data(), r);
  __asm__ volatile("" : : "x"(sink));  // (the reads are kept)
}

// The lookup of theta_ from the previous sample's region (sets last_ and
// ball_; a miss also names the nearest candidate).
void ExplicitController::LookUp() noexcept {
  // Closed loop: consecutive samples usually stay in the same region. The
  // previous sample's region comes with an interior ball (RegionLocator::
  // ContainsWithBall: every point within its radius passes the region's
  // test), so while theta stays in the ball no row is read; outside it,
  // the previous region's rows are tested (and a new ball made), then the
  // tree. (A directed walk from the previous region across its most
  // violated facets, used before, was slower than the tree on the paper's
  // default tables: closed-loop p99 1.2-2.0 vs 0.6-1.4 us, max 2.1-4.4 vs
  // 0.9-2.7 us, `empc bench` controller_sequential_us.)
  const std::int32_t previous = last_.region;
  bool stays = false;
  int tests = 0;  // rows read
  if (previous >= 0) {
    // (ball_ is none or previous's: ContainsWithBall remakes it or clears it)
    stays = ball_.region == previous && locator_.InBall(ball_, theta_.data());
    if (!stays) {
      tests = table_->region_begin[previous + 1] - table_->region_begin[previous];
      stays = locator_.ContainsWithBall(previous, theta_.data(), &ball_);
    }
  }
  if (stays) {
    last_ = LocateResult{};
    last_.region = previous;
    last_.law = table_->region_law[previous];
    last_.halfspace_tests = tests;  // 0: inside the ball
  } else {
    // (a region change, unless there was no previous region: Locate's
    // comment)
    last_ = locator_.Locate(theta_.data(), /*region_change=*/previous >= 0);
    // A miss goes to the QP: warm-start it from the nearest leaf candidate.
    if (last_.region < 0)
      last_.nearest = locator_.Nearest(last_.leaf, theta_.data(), &last_.halfspace_tests);
  }
}

ControlOutput ExplicitController::Evaluate(const Eigen::Ref<const Eigen::VectorXd>& x,
                                           const Eigen::Vector2d& sigma,
                                           const Eigen::Ref<const Eigen::VectorXd>& r) noexcept {
  ControlOutput out;
  if (!table_) return out;
  theta_.head(6) = x - x_e_;
  theta_.segment(6, 2) = sigma;
  theta_.tail(2) = r - y_e_;
  last_x_ = x;  // (Warm repeats this sample)
  last_sigma_ = sigma;
  last_r_ = r;
  LookUp();
  if (last_.region >= 0) {
    EvaluateLaw(*table_, last_.law, theta_.data(), law_out_.data());
    out.u = u_e_ + law_out_.head(2);
    out.status = ControlStatus::kRegion;
    out.qp_status = QpStatus::kOptimal;
    out.region = last_.region;
  } else {
    // Warm start from the nearest stored region's active set, if any.
    if (last_.nearest >= 0) {
      int count = 0;
      for (std::int32_t j = table_->active_begin[last_.nearest];
           j < table_->active_begin[last_.nearest + 1]; ++j) {
        ws_rows_[count] = table_->active_row[j] / 2;
        ws_sides_[count] = (table_->active_row[j] & 1) ? -1 : 1;
        ++count;
      }
      fallback_.mutable_qp().SetWorkingSet(ws_rows_.data(), ws_sides_.data(), count);
    }
    const ControlOutput q = fallback_.Solve(x, sigma, r);
    out = q;
  }
  return out;
}

ControlOutput ExplicitController::Step(const Eigen::Ref<const Eigen::VectorXd>& x,
                                       const Eigen::Ref<const Eigen::VectorXd>& r) noexcept {
  ControlOutput out;
  if (!table_) return out;
  ++steps_;
  if (x.size() != 6 || r.size() != 2 || !x.allFinite() || !r.allFinite()) {
    out.u = last_u_.cwiseMax(u_min_).cwiseMin(u_max_);
    out.status = ControlStatus::kBadInput;
    out.qp_status = QpStatus::kBadInput;
    return out;
  }
  const auto t0 = std::chrono::steady_clock::now();
  out = Evaluate(x, sigma_, r);
  if (out.status == ControlStatus::kRegion) ++hits_;
  out.solve_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  if (!out.u.allFinite()) {
    out.u = last_u_;
    out.status = ControlStatus::kSolverFailure;
  }
  out.u = out.u.cwiseMax(u_min_).cwiseMin(u_max_);
  last_u_ = out.u;
  sigma_ += Ts_ * (r - x.head(2));
  return out;
}

}  // namespace empc::online
