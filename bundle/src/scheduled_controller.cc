// SPDX-License-Identifier: MIT
#include "empc/bundle/scheduled_controller.h"

#include <cmath>
#include <Eigen/Dense>

namespace empc::bundle {
namespace {

Eigen::Vector2d Clamp(const Eigen::Vector2d& u, const regions::ControllerData& d) {
  return u.cwiseMax(Eigen::Vector2d(d.u_min[0], d.u_min[1]))
      .cwiseMin(Eigen::Vector2d(d.u_max[0], d.u_max[1]));
}

}  // namespace

bool ScheduledController::Setup(const Bundle& bundle, const ScheduleOptions& options,
                                std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  bundle_ = nullptr;
  if (!(options.hysteresis >= 0) || !std::isfinite(options.hysteresis))
    return fail("schedule: hysteresis must be >= 0");
  if (options.max_newton_steps < 0 || !(options.fd_step > 0) || !(options.newton_tolerance > 0))
    return fail("schedule: bad Newton options");
  const std::string set = options.constraint_set.empty() && bundle.size() > 0
                              ? bundle.ConstraintSets().front() : options.constraint_set;
  if (bundle.TablesOf(set).empty())
    return fail("schedule: the bundle has no table of constraint set '" + set + "'");
  options_ = options;
  controllers_.clear();
  free_.clear();
  // Every table of the bundle (any constraint set may become active).
  for (int i = 0; i < bundle.size(); ++i) {
    auto c = std::make_unique<online::ExplicitController>();
    std::string why;
    if (!c->Setup(bundle.table(i), {}, &why)) return fail(bundle.entry(i).file + ": " + why);
    if (bundle.table(i).controller.sampling_time != bundle.table(0).controller.sampling_time)
      return fail("schedule: the tables of a bundle must share Ts (" + bundle.entry(i).file + ")");
    controllers_.push_back(std::move(c));
    // Unconstrained MPC:  z = -H^{-1} (f + F theta).
    const regions::ParametricQp& q = bundle.table(i).controller.qp;
    using RM = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const Eigen::MatrixXd H = Eigen::Map<const RM>(q.H.data(), q.num_variables, q.num_variables);
    const Eigen::MatrixXd F = Eigen::Map<const RM>(q.F.data(), q.num_variables, q.num_parameters);
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(H);
    const Eigen::MatrixXd G = -ldlt.solve(F);
    const Eigen::VectorXd g0 = -ldlt.solve(Eigen::Map<const Eigen::VectorXd>(q.f.data(), q.num_variables));
    const regions::ControllerData& cd = bundle.table(i).controller;
    Unconstrained u;
    u.K = G.topRows(2);
    u.k = g0.head(2) + Eigen::Vector2d(cd.u_e[0], cd.u_e[1]);
    u.x_e = Eigen::Map<const Eigen::VectorXd>(cd.x_e.data(), 6);
    u.y_e = Eigen::Vector2d(cd.y_e[0], cd.y_e[1]);
    free_.push_back(u);
  }
  bundle_ = &bundle;
  UseSet(set);
  pending_set_.clear();
  const regions::ControllerData& d = bundle.table(tables_[Nearest(0.0)]).controller;
  Reset(Eigen::Vector2d(d.sigma0[0], d.sigma0[1]), 0.0);
  return true;
}

void ScheduledController::UseSet(const std::string& set) {
  options_.constraint_set = set;
  tables_ = bundle_->TablesOf(set);
  pitch_.clear();
  for (int i : tables_) pitch_.push_back(bundle_->entry(i).pitch);
}

bool ScheduledController::SetConstraintSet(const std::string& set) {
  if (!bundle_ || bundle_->TablesOf(set).empty()) return false;
  if (set != options_.constraint_set) pending_set_ = set;
  else pending_set_.clear();
  return true;
}

int ScheduledController::Nearest(double pitch) const {
  int best = 0;
  for (int k = 1; k < static_cast<int>(pitch_.size()); ++k)
    if (std::abs(pitch - pitch_[k]) < std::abs(pitch - pitch_[best])) best = k;
  return best;
}

int ScheduledController::Scheduled(int current, double pitch) const {
  const int j = Nearest(pitch);
  if (current < 0) return j;
  if (j != current && std::abs(pitch - pitch_[j]) < std::abs(pitch - pitch_[current]) - options_.hysteresis)
    return j;
  return current;
}

void ScheduledController::Reset(const Eigen::Vector2d& sigma, double pitch) noexcept {
  sigma_ = sigma;
  active_ = Nearest(std::isfinite(pitch) ? pitch : 0.0);
  samples_ = 0;
  switches_.clear();
  for (auto& c : controllers_) c->Reset(sigma);
}

long ScheduledController::hits() const {
  long h = 0;
  for (const auto& c : controllers_) h += c->hits();
  return h;
}

Eigen::Vector2d ScheduledController::Transfer(int j, const Eigen::VectorXd& x,
                                              const Eigen::Vector2d& sigma, const Eigen::VectorXd& r,
                                              const Eigen::Vector2d& target, int* steps) {
  online::ExplicitController& c = *controllers_[tables_[j]];
  auto g = [&](const Eigen::Vector2d& s) -> Eigen::Vector2d { return c.Evaluate(x, s, r).u - target; };
  const Unconstrained& fr = free_[tables_[j]];
  const Eigen::Matrix2d J_free = fr.K.middleCols(6, 2);
  Eigen::Vector2d s = sigma, gs = g(s);
  *steps = 0;
  // Predictor: the sigma at which the unconstrained law gives the target
  // (exact when no constraint is active over the horizon).
  {
    Eigen::VectorXd theta(10);
    theta << x - fr.x_e, sigma, r - fr.y_e;
    const Eigen::Vector2d u_free = fr.K * theta + fr.k;
    const Eigen::Vector2d s0 = sigma + J_free.partialPivLu().solve(target - u_free);
    const Eigen::Vector2d g0 = g(s0);
    if (g0.allFinite() && g0.lpNorm<Eigen::Infinity>() < gs.lpNorm<Eigen::Infinity>()) {
      s = s0;
      gs = g0;
      ++*steps;
    }
  }
  for (int it = 0; it < options_.max_newton_steps && gs.allFinite(); ++it) {
    const double norm = gs.lpNorm<Eigen::Infinity>();
    if (norm <= options_.newton_tolerance) break;
    ++*steps;
    // Jacobian dg/ds by forward differences (exact inside a region).
    Eigen::Matrix2d J;
    const double h = options_.fd_step * (1.0 + s.lpNorm<Eigen::Infinity>());
    for (int col = 0; col < 2; ++col) {
      Eigen::Vector2d sp = s;
      sp(col) += h;
      J.col(col) = (g(sp) - gs) / h;
    }
    // Candidate directions: Newton on the local law when its sigma block is
    // invertible, else (a saturated first move is flat in sigma) Newton on
    // the unconstrained law's gain, which points back into the unsaturated
    // regions; each with step halving while |g| does not decrease.
    Eigen::Vector2d dirs[2];
    int count = 0;
    if (J.allFinite() && std::abs(J.determinant()) > 1e-6 * std::abs(J_free.determinant()))
      dirs[count++] = -J.partialPivLu().solve(gs);
    dirs[count++] = -J_free.partialPivLu().solve(gs);
    bool improved = false;
    for (int k = 0; k < count && !improved; ++k) {
      Eigen::Vector2d d = dirs[k];
      for (int half = 0; half < 12; ++half) {
        const Eigen::Vector2d sn = s + d, gn = g(sn);
        if (gn.allFinite() && gn.lpNorm<Eigen::Infinity>() < norm) {
          s = sn;
          gs = gn;
          improved = true;
          break;
        }
        d *= 0.5;
      }
    }
    if (!improved) break;
  }
  return s;
}

online::ControlOutput ScheduledController::Step(const Eigen::Ref<const Eigen::VectorXd>& x,
                                                const Eigen::Ref<const Eigen::VectorXd>& r) {
  online::ControlOutput out;
  if (!bundle_ || active_ < 0) return out;
  const bool finite = x.size() == 6 && r.size() == 2 && x.allFinite() && r.allFinite();
  if (finite) {
    const int from = tables_[active_];
    int j = active_;
    if (!pending_set_.empty()) {
      // Constraint-set change: the nearest table of the new set, no hysteresis.
      UseSet(pending_set_);
      pending_set_.clear();
      j = Nearest(x(0));
    } else {
      j = Scheduled(active_, x(0));
    }
    if (tables_[j] != from) {
      SwitchEvent ev;
      ev.sample = samples_;
      ev.from = from;
      ev.to = tables_[j];
      ev.pitch = x(0);
      ev.sigma_before = sigma_;
      const Eigen::VectorXd xv = x, rv = r;
      const regions::ControllerData& di = bundle_->table(from).controller;
      const regions::ControllerData& dj = bundle_->table(tables_[j]).controller;
      // Target: the old table's (clamped) input at this sample; the new
      // law's first move respects the same input bounds.
      const Eigen::Vector2d target = Clamp(controllers_[from]->Evaluate(xv, sigma_, rv).u, di);
      ev.u_before = target;
      ev.u_naive = Clamp(controllers_[tables_[j]]->Evaluate(xv, sigma_, rv).u, dj);
      Eigen::Vector2d s = sigma_;
      if (options_.bumpless && target.allFinite()) s = Transfer(j, xv, sigma_, rv, target, &ev.newton_steps);
      ev.sigma_after = s;
      sigma_ = s;
      controllers_[tables_[j]]->SetHeldInput(ev.u_before);
      ev.naive_jump = (ev.u_naive - ev.u_before).lpNorm<Eigen::Infinity>();
      switches_.push_back(ev);
    }
    active_ = j;
  }
  online::ExplicitController& c = *controllers_[tables_[active_]];
  c.SetSigma(sigma_);
  out = c.Step(x, r);
  sigma_ = c.sigma();
  if (finite && !switches_.empty() && switches_.back().sample == samples_) {
    SwitchEvent& ev = switches_.back();
    ev.u_after = out.u;
    ev.jump = (ev.u_after - ev.u_before).lpNorm<Eigen::Infinity>();
  }
  ++samples_;
  return out;
}

}  // namespace empc::bundle
