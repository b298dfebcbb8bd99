// SPDX-License-Identifier: MIT
// empc tune's library: Bryson start, a tiny tuning run on a short closed loop,
// the tuned scenario file round-trips through the loader.
#include "empc/offline/tuning.h"

#include <gtest/gtest.h>

namespace empc::offline {
namespace {

TEST(Tuning, BrysonRuleScaledToTheGivenR) {
  Eigen::VectorXd Q;
  Eigen::Vector2d R;
  BrysonMaxima m;  // 0.1 rad, 0.2 rad/s, 0.1 rad s, 2.5 V
  BrysonWeights(m, 8.0, &Q, &R);
  // 1/du^2 = 0.16 scaled to 8: factor 50.
  EXPECT_DOUBLE_EQ(R(0), 8.0);
  EXPECT_DOUBLE_EQ(R(1), 8.0);
  EXPECT_NEAR(Q(0), 50 / 0.01, 1e-9);
  EXPECT_NEAR(Q(2), 50 / 0.04, 1e-9);
  EXPECT_NEAR(Q(6), 50 / 0.01, 1e-9);
  EXPECT_EQ(Q(4), 0.0);
  EXPECT_EQ(Q(5), 0.0);
}

// Objective terms are consistent with their definition on a short run.
TEST(Tuning, ObjectiveTermsOfAShortRun) {
  Scenario s = LoadScenario("paper-case2");
  s.mpc.horizon = 5;
  constexpr double kRunLength = 6.0;  // model time of the closed loop, not wall time
  const TuneTerms t = EvaluateTuning(s, kRunLength);
  EXPECT_TRUE(t.feasible);
  EXPECT_GT(t.iae, 0);
  EXPECT_GE(t.overshoot, 0);
  // The samples at an input bound are a share of the run's samples.
  const double saturated_share = t.saturated_seconds / kRunLength;
  EXPECT_GE(saturated_share, 0.0);
  EXPECT_LE(saturated_share, 1.0);
  EXPECT_TRUE(std::isfinite(t.min_clearance));  // case 2 has an obstacle
  const double J = t.iae + 5 * t.overshoot + 0.1 * t.saturated_seconds +
                   10 * std::max(0.0, 0.02 - t.min_clearance);
  EXPECT_NEAR(t.objective, J, 1e-12 * J);
}

TEST(Tuning, TinyRunKeepsOrImprovesAndRoundTrips) {
  Scenario s = LoadScenario("paper-case2");
  s.mpc.horizon = 5;
  TuneOptions o;
  o.max_evaluations = 8;
  o.duration = 6.0;
  int calls = 0;
  double last_best = 1e300;
  o.progress = [&](const TuneProgress& p) {
    ++calls;
    EXPECT_EQ(p.evaluation, calls);
    EXPECT_LE(p.best.objective, last_best);  // best-so-far never gets worse
    last_best = p.best.objective;
  };
  const TuneResult r = Tune(s, o);
  EXPECT_EQ(r.evaluations, calls);
  EXPECT_GE(r.evaluations, 2);
  EXPECT_LE(r.evaluations, 8);
  EXPECT_LE(r.best_terms.objective, r.start_terms.objective);
  EXPECT_TRUE(r.best_terms.feasible);

  const std::string text =
      TunedScenarioJson(ScenarioSourceText("paper-case2"), r.best, "case2-tuned", "test");
  Scenario back = ParseScenario(text, "tuned");
  EXPECT_EQ(back.name, "case2-tuned");
  for (int i = 0; i < 8; ++i) EXPECT_EQ(back.mpc.Q_diag(i), r.best.mpc.Q_diag(i));
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(back.mpc.R_diag(i), r.best.mpc.R_diag(i));
    EXPECT_EQ(back.mpc.sigma0(i), r.best.mpc.sigma0(i));
  }
  // Everything else comes from the source file.
  EXPECT_EQ(back.mpc.horizon, 20);
  EXPECT_EQ(back.mpc.y_min(1), s.mpc.y_min(1));
  // The loaded file reproduces the reported objective (deterministic loop).
  back.mpc.horizon = 5;
  EXPECT_DOUBLE_EQ(EvaluateTuning(back, 6.0).objective, r.best_terms.objective);
}

}  // namespace
}  // namespace empc::offline
