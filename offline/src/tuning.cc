// SPDX-License-Identifier: MIT
#include "empc/offline/tuning.h"

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "empc/offline/metrics.h"
#include "empc/offline/simulation.h"

namespace empc::offline {
namespace {

constexpr double kFailed = 1e6;
constexpr double kViolationLimit = 1e-3;
// Tuned Q entries (rotor speeds 4, 5 stay 0).
constexpr int kQIndex[6] = {0, 1, 2, 3, 6, 7};
constexpr int kDim = 10;  // 6 log Q, 2 log R, 2 sigma0

Eigen::VectorXd Pack(const Scenario& s) {
  Eigen::VectorXd v(kDim);
  for (int i = 0; i < 6; ++i) v(i) = std::log10(s.mpc.Q_diag(kQIndex[i]));
  v(6) = std::log10(s.mpc.R_diag(0));
  v(7) = std::log10(s.mpc.R_diag(1));
  v(8) = s.mpc.sigma0(0);
  v(9) = s.mpc.sigma0(1);
  return v;
}

Scenario Unpack(const Scenario& base, const Eigen::VectorXd& v) {
  Scenario s = base;
  for (int i = 0; i < 6; ++i) s.mpc.Q_diag(kQIndex[i]) = std::pow(10.0, v(i));
  s.mpc.R_diag = {std::pow(10.0, v(6)), std::pow(10.0, v(7))};
  s.mpc.sigma0 = {v(8), v(9)};
  return s;
}

}  // namespace

void BrysonWeights(const BrysonMaxima& m, double reference_R0, Eigen::VectorXd* Q,
                   Eigen::Vector2d* R) {
  const double r = 1 / (m.input * m.input);
  const double scale = reference_R0 / r;
  *Q = Eigen::VectorXd::Zero(8);
  (*Q)(0) = (*Q)(1) = scale / (m.angle * m.angle);
  (*Q)(2) = (*Q)(3) = scale / (m.rate * m.rate);
  (*Q)(6) = (*Q)(7) = scale / (m.integrator * m.integrator);
  *R = Eigen::Vector2d::Constant(scale * r);
}

TuneTerms EvaluateTuning(const Scenario& s, double duration) {
  TuneTerms t;
  try {
    const SimResult r = SimulateOnline(s, duration);
    const ClosedLoopMetrics m = ComputeMetrics(s, r);
    for (const AxisMetrics& ax : m.axes) {
      t.iae += ax.iae;
      for (const SegmentMetrics& g : ax.segments) t.overshoot += g.overshoot;
    }
    long saturated = 0;
    for (const SimSample& smp : r.samples) {
      bool sat = false;
      for (int i = 0; i < 2; ++i)
        sat |= std::abs(smp.u(i) - s.mpc.u_min(i)) <= 1e-6 || std::abs(smp.u(i) - s.mpc.u_max(i)) <= 1e-6;
      saturated += sat;
    }
    t.saturated_seconds = saturated * s.mpc.Ts;
    t.min_clearance = m.min_obstacle_clearance;
    t.worst_violation = m.worst_constraint_violation;
    t.feasible = t.worst_violation <= kViolationLimit;
    double J = t.iae + 5 * t.overshoot + 0.1 * t.saturated_seconds;
    if (std::isfinite(t.min_clearance)) J += 10 * std::max(0.0, 0.02 - t.min_clearance);
    if (!t.feasible) J += 100 + 1e4 * t.worst_violation;
    t.objective = std::isfinite(J) ? J : kFailed;
    if (!std::isfinite(J)) t.feasible = false;
  } catch (const std::exception&) {
    t.feasible = false;
    t.objective = kFailed;
  }
  return t;
}

TuneResult Tune(const Scenario& s, const TuneOptions& o) {
  TuneResult res;
  res.start = s;
  BrysonWeights(o.maxima, s.mpc.R_diag(0), &res.start.mpc.Q_diag, &res.start.mpc.R_diag);
  const Eigen::VectorXd x0 = Pack(res.start);
  OptimizeOptions opt;
  opt.algorithm = o.algorithm;
  opt.lower = x0;
  opt.upper = x0;
  for (int i = 0; i < 8; ++i) {
    opt.lower(i) -= 2;
    opt.upper(i) += 2;
  }
  for (int i = 8; i < 10; ++i) {
    opt.lower(i) = -1.5;
    opt.upper(i) = 1.5;
  }
  opt.initial_step = Eigen::VectorXd::Constant(kDim, 0.3);
  opt.initial_step.tail(2).setConstant(0.15);
  opt.max_evaluations = std::max(1, o.max_evaluations);
  opt.xtol_rel = 1e-4;

  // Best-so-far is tracked here (the objective is the only source of truth).
  // The start is evaluated first; NLopt's own first call at x0 reuses it.
  int evaluations = 0;
  Eigen::VectorXd best_x = x0;
  auto report = [&](const Scenario& trial, const TuneTerms& t) {
    if (!o.progress) return;
    TuneProgress p;
    p.evaluation = evaluations;
    p.terms = t;
    p.best = res.best_terms;
    p.Q = trial.mpc.Q_diag;
    p.R = trial.mpc.R_diag;
    p.sigma0 = trial.mpc.sigma0;
    o.progress(p);
  };
  res.start_terms = EvaluateTuning(res.start, o.duration);
  res.best_terms = res.start_terms;
  evaluations = 1;
  report(res.start, res.start_terms);
  const Objective f = [&](const Eigen::VectorXd& x, Eigen::VectorXd*) {
    if ((x - x0).norm() == 0) return res.start_terms.objective;
    const Scenario trial = Unpack(res.start, x);
    const TuneTerms t = EvaluateTuning(trial, o.duration);
    ++evaluations;
    if (t.objective < res.best_terms.objective) {
      res.best_terms = t;
      best_x = x;
    }
    report(trial, t);
    return t.objective;
  };
  OptimizeResult r;
  if (opt.max_evaluations > 1) r = Minimize(f, x0, opt);
  else r.status_name = "maxeval_reached";
  res.best = Unpack(res.start, best_x);
  res.evaluations = evaluations;
  res.status = r.status_name + (r.message.empty() ? "" : " (" + r.message + ")");
  return res;
}

std::string ScenarioSourceText(const std::string& name_or_file) {
  for (const std::string& n : EmbeddedScenarioNames())
    if (n == name_or_file) return EmbeddedScenarioText(n);
  std::ifstream in(name_or_file);
  if (!in) throw ScenarioError("cannot open scenario '" + name_or_file + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string TunedScenarioJson(const std::string& source_json, const Scenario& tuned,
                              const std::string& name, const std::string& description) {
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(source_json);
  j["name"] = name;
  j["description"] = description;
  j["Q"] = std::vector<double>(tuned.mpc.Q_diag.data(), tuned.mpc.Q_diag.data() + 8);
  j["R"] = {tuned.mpc.R_diag(0), tuned.mpc.R_diag(1)};
  j["sigma0"] = {tuned.mpc.sigma0(0), tuned.mpc.sigma0(1)};
  return j.dump(2) + "\n";
}

}  // namespace empc::offline
