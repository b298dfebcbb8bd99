// SPDX-License-Identifier: MIT
// empc tune SCENARIO: Bryson start, then NLopt (derivative-free, bounded) on
// the nonlinear closed loop; result written as a scenario file.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/offline/tuning.h"

namespace empc::cli {
namespace {

using nlohmann::json;

const char* kTuneHelp =
    "usage: empc tune SCENARIO [--out FILE] [--max-evals K] [--algorithm A] [--duration S]\n"
    "                 [--horizon N] [--bryson A,W,I,U] [--name NAME] [--quiet] [--json]\n\n"
    "Tunes the diagonal of Q, R and sigma0 of a scenario's MPC on the nonlinear\n"
    "closed loop (online MPC). Start: Bryson's rule (Q_ii = 1/max_i^2, R = 1/du_max^2,\n"
    "scaled to the scenario's R) with maxima 0.1 rad (angles), 0.2 rad/s (rates),\n"
    "0.1 rad s (integrators), 2.5 V (inputs); then a bounded derivative-free NLopt search in log space\n"
    "(+-2 decades, |sigma0| <= 1.5). Objective (docs/tuning.md):\n"
    "  J = IAE_pitch + IAE_yaw + 5 overshoot + 0.1 s_saturated\n"
    "      + 10 max(0, 0.02 - clearance) [+ 100 + 1e4 v if violation v > 1e-3]\n"
    "Progress and the best point so far go to stderr. Exits 1 (after writing the\n"
    "file) when no evaluated point meets the 1e-3 output-constraint requirement.\n"
    "  --out FILE        tuned scenario (same schema as scenarios/*.json; default tuned.json)\n"
    "  --max-evals K     closed-loop simulations (default 80)\n"
    "  --bryson A,W,I,U  Bryson maxima: angle [rad], rate [rad/s], integrator [rad s], input [V]\n"
    "  --algorithm A     bobyqa (default) | cobyla | neldermead | sbplx\n"
    "  --duration S      simulated time per evaluation (default: the scenario's)\n"
    "  --horizon N       prediction horizon during tuning (the file keeps the scenario's)\n"
    "  --name NAME       name of the tuned scenario (default SCENARIO-tuned)\n"
    "  --quiet           no progress lines\n"
    "  --json            summary (start, best, given weights and their terms) to stdout\n";

json TermsJson(const offline::TuneTerms& t) {
  return {{"objective", t.objective},
          {"iae", t.iae},
          {"overshoot", t.overshoot},
          {"saturated_seconds", t.saturated_seconds},
          {"min_clearance", std::isfinite(t.min_clearance) ? json(t.min_clearance) : json(nullptr)},
          {"worst_violation", t.worst_violation},
          {"feasible", t.feasible}};
}

json WeightsJson(const offline::Scenario& s) {
  return {{"Q", std::vector<double>(s.mpc.Q_diag.data(), s.mpc.Q_diag.data() + 8)},
          {"R", {s.mpc.R_diag(0), s.mpc.R_diag(1)}},
          {"sigma0", {s.mpc.sigma0(0), s.mpc.sigma0(1)}}};
}

offline::OptimizeAlgorithm Algorithm(const std::string& a) {
  if (a == "bobyqa") return offline::OptimizeAlgorithm::kLnBobyqa;
  if (a == "cobyla") return offline::OptimizeAlgorithm::kLnCobyla;
  if (a == "neldermead") return offline::OptimizeAlgorithm::kLnNelderMead;
  if (a == "sbplx") return offline::OptimizeAlgorithm::kLnSbplx;
  throw UsageError("--algorithm must be bobyqa, cobyla, neldermead or sbplx");
}

}  // namespace

int RunTune(const Argv& argv) {
  Args a(argv, {"out", "max-evals", "algorithm", "duration", "horizon", "name", "bryson"},
         {"quiet", "json"});
  if (a.Has("help")) return std::fputs(kTuneHelp, stdout), 0;
  if (a.positional().size() != 1) throw UsageError("expected exactly one SCENARIO");
  const std::string source = a.positional()[0];
  offline::Scenario s = offline::LoadScenario(source);
  const std::string text = offline::ScenarioSourceText(source);
  const std::string out = a.String("out", "tuned.json");
  offline::TuneOptions o;
  o.max_evaluations = static_cast<int>(a.Integer("max-evals", 80, 1, 100000));
  o.algorithm = Algorithm(a.String("algorithm", "bobyqa"));
  o.duration = a.Double("duration", s.duration);
  if (!(o.duration > 0) || o.duration > 1e5) throw UsageError("--duration must be in (0, 1e5] s");
  const int file_horizon = s.mpc.horizon;
  s.mpc.horizon = static_cast<int>(a.Integer("horizon", s.mpc.horizon, 1, 500));
  const std::string name = a.String("name", s.name + "-tuned");
  if (a.Has("bryson")) {
    std::vector<double> v;
    std::string tok;
    for (char c : a.String("bryson") + ",") {
      if (c != ',') { tok += c; continue; }
      v.push_back(ParseFiniteDouble(tok, "--bryson"));
      tok.clear();
    }
    if (v.size() != 4 || *std::min_element(v.begin(), v.end()) <= 0)
      throw UsageError("--bryson takes four positive maxima ANGLE,RATE,INTEGRATOR,INPUT");
    o.maxima = {v[0], v[1], v[2], v[3]};
  }
  if (!a.Flag("quiet"))
    o.progress = [](const offline::TuneProgress& p) {
      std::fprintf(stderr,
                   "eval %3d: J = %9.4f (IAE %.3f, overshoot %.3f, saturated %.2f s, violation %.1e%s)"
                   "  best %.4f | Q = [%.4g %.4g %.4g %.4g %.4g %.4g] R = [%.4g %.4g] sigma0 = [%.3f %.3f]\n",
                   p.evaluation, p.terms.objective, p.terms.iae, p.terms.overshoot,
                   p.terms.saturated_seconds, p.terms.worst_violation,
                   p.terms.feasible ? "" : ", INFEASIBLE", p.best.objective, p.Q(0), p.Q(1), p.Q(2),
                   p.Q(3), p.Q(6), p.Q(7), p.R(0), p.R(1), p.sigma0(0), p.sigma0(1));
    };
  const offline::TuneResult r = offline::Tune(s, o);
  const offline::TuneTerms given = offline::EvaluateTuning(s, o.duration);

  char desc[512];
  std::snprintf(desc, sizeof desc,
                "%s tuned by empc tune (%d evaluations, %s, tuning horizon %d, %.4g s per run): "
                "J = %.4f (Bryson start %.4f, scenario's own weights %.4f)",
                s.name.c_str(), r.evaluations, a.String("algorithm", "bobyqa").c_str(),
                s.mpc.horizon, o.duration, r.best_terms.objective, r.start_terms.objective,
                given.objective);
  offline::Scenario best = r.best;
  best.mpc.horizon = file_horizon;
  const std::string tuned = offline::TunedScenarioJson(text, best, name, desc);
  // The file must load back; a failure here is a bug, reported as an error.
  offline::ParseScenario(tuned, out);
  {
    std::ofstream f(out);
    f << tuned;
    if (!f) throw std::runtime_error("cannot write " + out);
  }
  json j = {{"scenario", s.name},
            {"out", out},
            {"evaluations", r.evaluations},
            {"status", r.status},
            {"horizon", s.mpc.horizon},
            {"duration", o.duration},
            {"start", {{"weights", WeightsJson(r.start)}, {"terms", TermsJson(r.start_terms)}}},
            {"best", {{"weights", WeightsJson(r.best)}, {"terms", TermsJson(r.best_terms)}}},
            {"given", {{"weights", WeightsJson(s)}, {"terms", TermsJson(given)}}}};
  if (!r.best_terms.feasible) {
    // The hard requirement failed everywhere the search went: say so with
    // a non-zero exit (the best point is still written for inspection).
    if (a.Flag("json")) std::cout << j.dump(2) << "\n";
    throw std::runtime_error("no evaluated point keeps the output-constraint violation <= 1e-3 (best " +
                             std::to_string(r.best_terms.worst_violation) + "); best point written to " + out);
  }
  if (a.Flag("json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s: J = %.4f after %d evaluations (%s); Bryson start %.4f, scenario's weights %.4f -> %s\n",
                s.name.c_str(), r.best_terms.objective, r.evaluations, r.status.c_str(),
                r.start_terms.objective, given.objective, out.c_str());
  }
  return 0;
}

}  // namespace empc::cli
