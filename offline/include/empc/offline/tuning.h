// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Automatic tuning of a scenario's MPC weights (`empc tune`, docs/tuning.md).
///
/// Start: Bryson's rule, Q_ii = 1 / max_i^2, R_jj = 1 / du_max_j^2, with the
/// maxima of BrysonMaxima, the whole cost then scaled so that R matches the
/// scenario's R (a common factor of Q and R leaves the MPC's optimiser
/// unchanged; it only keeps the soft-constraint penalty comparable).
/// Rotor-speed weights stay 0 (as in the paper).
///
/// Variables: log10 of the six non-zero Q entries and of R (8), and sigma0
/// (2, linear), bounded to +-2 decades around the start and |sigma0| <= 1.5.
/// Objective (smaller is better), from one closed loop of the nonlinear plant
/// under online MPC:
///   J = IAE_pitch + IAE_yaw                         [rad s]
///     + 5   * sum of step overshoots (both axes)    [rad]
///     + 0.1 * time with an input at a bound         [s]
///     + 10  * max(0, 0.02 - min obstacle clearance) [rad] (obstacle only)
///     + 100 + 1e4 * v  when the worst output-constraint violation v > 1e-3
/// (hard requirement: such points are ranked infeasible, never chosen over a
/// feasible one). A failed or non-finite simulation gives J = 1e6.

#include <functional>
#include <string>

#include "empc/offline/nlopt_wrapper.h"
#include "empc/offline/scenario.h"

namespace empc::offline {

/// Largest acceptable deviations for Bryson's rule.
struct BrysonMaxima {
  double angle = 0.1;        ///< pitch, yaw [rad]
  double rate = 0.2;         ///< pitch, yaw rates [rad/s]
  double integrator = 0.1;   ///< sigma (integral of r - y) [rad s]
  double input = 2.5;        ///< du [V]
};

/// Q (8) and R (2) of Bryson's rule, scaled so that R(0) = reference_R0.
void BrysonWeights(const BrysonMaxima& m, double reference_R0, Eigen::VectorXd* Q,
                   Eigen::Vector2d* R);

struct TuneTerms {
  double iae = 0;                ///< pitch + yaw [rad s]
  double overshoot = 0;          ///< sum over segments and axes [rad]
  double saturated_seconds = 0;  ///< time with any |u - bound| <= 1e-6 V
  double min_clearance = 0;      ///< +inf without obstacle
  double worst_violation = 0;    ///< output constraints [rad]
  bool feasible = true;          ///< worst_violation <= 1e-3 and the run finished
  double objective = 0;          ///< J above
};

/// Closed loop of `s` (online MPC) over `duration` (scenario's when <= 0).
TuneTerms EvaluateTuning(const Scenario& s, double duration = 0);

struct TuneProgress {
  int evaluation = 0;
  TuneTerms terms, best;
  Eigen::VectorXd Q;
  Eigen::Vector2d R, sigma0;
};

struct TuneOptions {
  int max_evaluations = 80;
  double duration = 0;  ///< simulated time per evaluation; <= 0: scenario's
  OptimizeAlgorithm algorithm = OptimizeAlgorithm::kLnBobyqa;
  BrysonMaxima maxima;
  std::function<void(const TuneProgress&)> progress;  ///< after every evaluation
};

struct TuneResult {
  Scenario start, best;       ///< Bryson start and the best point found
  TuneTerms start_terms, best_terms;
  int evaluations = 0;
  std::string status;         ///< NLopt's stop reason
};

/// Tunes Q, R and sigma0 of `s`; the other fields of `s` are kept.
TuneResult Tune(const Scenario& s, const TuneOptions& options);

/// Scenario file text: the source scenario's JSON with Q, R, sigma0, name
/// and description replaced (so it stays loadable by LoadScenario).
std::string TunedScenarioJson(const std::string& source_json, const Scenario& tuned,
                              const std::string& name, const std::string& description);

/// JSON text of an embedded scenario name or of a scenario file.
std::string ScenarioSourceText(const std::string& name_or_file);

}  // namespace empc::offline
