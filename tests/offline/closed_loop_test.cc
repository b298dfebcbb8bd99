// SPDX-License-Identifier: MIT
// The paper's three experiments in closed loop on the nonlinear plant
// (SPEC §5 "what must come out"), plus long holds for zero steady-state error.
#include <gtest/gtest.h>

#include <cmath>

#include "empc/offline/metrics.h"
#include "empc/offline/simulation.h"

namespace empc::offline {
namespace {

struct Extremes {
  double min_y[2] = {1e9, 1e9};
  bool inputs_ok = true;
};

Extremes Scan(const Scenario& s, const SimResult& r) {
  Extremes e;
  for (const SimSample& smp : r.samples) {
    for (int i = 0; i < 2; ++i) {
      e.min_y[i] = std::min(e.min_y[i], smp.x(i));
      if (!(smp.u(i) >= s.mpc.u_min(i) && smp.u(i) <= s.mpc.u_max(i))) e.inputs_ok = false;
    }
  }
  return e;
}

TEST(ClosedLoop, Case1TracksWithinInputBounds) {
  const Scenario s = LoadScenario("paper-case1");
  const SimResult r = SimulateOnline(s);
  ASSERT_EQ(r.samples.size(), 3000u);
  EXPECT_TRUE(Scan(s, r).inputs_ok);
  const ClosedLoopMetrics m = ComputeMetrics(s, r);
  // Each half period ends within 1e-3 rad of its reference.
  for (const auto& ax : m.axes)
    for (const auto& g : ax.segments) EXPECT_LT(std::abs(g.final_error), 1e-3) << ax.name;
  for (const auto& smp : r.samples)
    EXPECT_NE(smp.control.status, online::ControlStatus::kSolverFailure);
}

TEST(ClosedLoop, Case2YawStaysAboveConstraintAndObstacle) {
  const Scenario s = LoadScenario("paper-case2");
  const Extremes with = Scan(s, SimulateOnline(s));
  EXPECT_TRUE(with.inputs_ok);
  EXPECT_GE(with.min_y[1], 0.20 - 1e-3);
  EXPECT_GT(with.min_y[1], 0.17);
  // Without the constraint the yaw dips to the obstacle (~0.17).
  const Scenario free = s.WithoutOutputConstraints();
  const Extremes without = Scan(free, SimulateOnline(free));
  EXPECT_LT(without.min_y[1], 0.18);
  EXPECT_LT(without.min_y[1], 0.20 - 1e-3);
}

TEST(ClosedLoop, Case3PitchStaysAboveConstraintAndObstacle) {
  const Scenario s = LoadScenario("paper-case3");
  const Extremes with = Scan(s, SimulateOnline(s));
  EXPECT_TRUE(with.inputs_ok);
  EXPECT_GE(with.min_y[0], -0.6369 - 1e-3);
  EXPECT_GT(with.min_y[0], -0.69);
  const Scenario free = s.WithoutOutputConstraints();
  const Extremes without = Scan(free, SimulateOnline(free));
  EXPECT_LT(without.min_y[0], -0.69);  // the obstacle would be hit
}

Scenario LongHold(bool coulomb, double perturbation) {
  Scenario s = LoadScenario("paper-case1");
  s.name = "long-hold";
  s.duration = 120;
  for (ReferenceSignal& r : s.reference) r = ReferenceSignal{};  // constant
  s.reference[0].value = 0.2;
  s.reference[1].value = 0.5;
  s.plant.coulomb = coulomb;
  s.plant.perturbation = perturbation;
  s.plant.perturbation_seed = 7;
  return s;
}

double FinalError(const SimResult& r) {
  double worst = 0;
  for (std::size_t k = r.samples.size() - 250; k < r.samples.size(); ++k)
    for (int i = 0; i < 2; ++i)
      worst = std::max(worst, std::abs(r.samples[k].r(i) - r.samples[k].x(i)));
  return worst;
}

// Integral action: below 1e-4 rad with Coulomb stick-slip, exactly zero
// without it; also with the plant's inertias and aerodynamics perturbed by
// up to +-20 % (the paper's robustness claim).
TEST(ClosedLoop, LongHoldSteadyStateErrorVanishes) {
  EXPECT_LT(FinalError(SimulateOnline(LongHold(true, 0))), 1e-4);
  EXPECT_LE(FinalError(SimulateOnline(LongHold(false, 0))), 1e-9);
  EXPECT_LT(FinalError(SimulateOnline(LongHold(true, 0.2))), 1e-4);
  EXPECT_LE(FinalError(SimulateOnline(LongHold(false, 0.2))), 1e-9);
}

TEST(ClosedLoop, PerturbationChangesThePlantDeterministically) {
  Scenario s = LongHold(true, 0.2);
  const TrmsParameters a = PlantParameters(s), b = PlantParameters(s);
  EXPECT_EQ(a.I_psi, b.I_psi);
  EXPECT_NE(a.I_psi, TrmsParameters{}.I_psi);
  EXPECT_LE(std::abs(a.I_psi / TrmsParameters{}.I_psi - 1), 0.2);
}

}  // namespace
}  // namespace empc::offline
