// SPDX-License-Identifier: MIT
// mp-QP solver on the paper's MPC (N = 5) over the scenarios' default boxes,
// plus the API properties: thread-count independence, budgets (exact,
// non-overlapping partial tables that grow from the seeds), validation.
#include <gtest/gtest.h>

#include <iostream>

#include "empc/offline/scenario.h"
#include "offline/mpqp_test_util.h"
#include "support/sanitized.h"

namespace empc::offline {
namespace {

struct PaperCase {
  MpqpProblem problem;
  ScenarioBox box;
};

PaperCase MakeCase(const std::string& name, int horizon) {
  Scenario sc = LoadScenario(name);
  sc.mpc.horizon = horizon;
  PaperCase pc;
  pc.box = ScenarioDefaultBox(sc);
  const CondensedMpc mpc = BuildMpc(TrmsParameters{}, sc.mpc);
  pc.problem = MpqpFromMpc(mpc, pc.box.theta_lb, pc.box.theta_ub);
  return pc;
}

double Coverage(const std::vector<CriticalRegion>& regions, const std::vector<Eigen::VectorXd>& pts) {
  long in = 0;
  for (const auto& th : pts)
    for (const auto& r : regions)
      if (r.Contains(th, 1e-9)) {
        ++in;
        break;
      }
  return pts.empty() ? 1.0 : static_cast<double>(in) / pts.size();
}

TEST(MpqpPaper, DefaultBoxIsTheWidenedTrajectoryEnvelope) {
  const Scenario sc = LoadScenario("paper-case2");
  const ScenarioBox box = ScenarioDefaultBox(sc);
  ASSERT_EQ(box.theta_lb.size(), 10);
  ASSERT_GT(box.trajectory.size(), 100u);
  Eigen::VectorXd lo = box.trajectory[0], hi = lo;
  for (const auto& t : box.trajectory) {
    lo = lo.cwiseMin(t);
    hi = hi.cwiseMax(t);
  }
  for (int i = 0; i < 10; ++i) {
    const double w = hi(i) - lo(i);
    EXPECT_NEAR(box.theta_lb(i), lo(i) - 0.1 * w, 1e-12 * (1 + std::abs(lo(i))));
    EXPECT_NEAR(box.theta_ub(i), hi(i) + 0.1 * w, 1e-12 * (1 + std::abs(hi(i))));
  }
  // Case 2 holds the yaw reference constant: that component is fixed.
  EXPECT_EQ(box.theta_lb(9), box.theta_ub(9));
}

class MpqpPaperN5 : public ::testing::TestWithParam<const char*> {};

// Full partition with N = 5 over the default box, checked by the oracle.
TEST_P(MpqpPaperN5, FullPartitionMatchesTheOnlineQp) {
  const PaperCase pc = MakeCase(GetParam(), 5);
  const MpqpSolution sol = SolveMpqp(pc.problem);
  const auto& s = sol.summary;
  std::cout << GetParam() << ": regions " << s.regions << " seconds " << s.seconds
            << " unresolved " << s.unresolved_steps << " lowdim " << s.lower_dimensional
            << " inconsistent " << s.inconsistent_regions << "\n";
  EXPECT_TRUE(s.exhausted);
  // Unresolved steps end in slivers thinner than min_radius; few of them.
  EXPECT_LE(s.unresolved_steps, s.facets / 1000 + 1);
  const auto st = testing::RunOracle(pc.problem, sol.regions, 100000, 11, 2000);
  std::cout << "  oracle: feasible " << st.feasible << " infeasible " << st.infeasible << " holes "
            << st.holes << " overlaps " << st.overlaps << " max err " << st.max_error << "\n";
  // No sampled feasible point outside every region (before the natural
  // neighbour sets of degenerate facets were built, case 3 had one: a small
  // region reachable only across facets shared with other regions).
  EXPECT_EQ(st.holes, 0);
  EXPECT_EQ(st.overlaps, 0);
  EXPECT_EQ(st.wrong_law, 0) << st.max_error;
  EXPECT_EQ(st.infeasible_in_region, 0);
  EXPECT_EQ(st.active_set_mismatch, 0);
}

INSTANTIATE_TEST_SUITE_P(Cases, MpqpPaperN5,
                         ::testing::Values("paper-case1", "paper-case2", "paper-case3"));

TEST(MpqpProperties, SameRegionsWhateverTheThreadCount) {
  const PaperCase pc = MakeCase("paper-case2", 5);
  MpqpOptions o;
  o.max_regions = 1500;  // budgeted: order of discovery matters
  o.seeds = pc.box.trajectory;
  o.threads = 1;
  const MpqpSolution a = SolveMpqp(pc.problem, o);
  o.threads = 2;
  const MpqpSolution b = SolveMpqp(pc.problem, o);
  ASSERT_EQ(a.regions.size(), b.regions.size());
  for (std::size_t i = 0; i < a.regions.size(); ++i) {
    EXPECT_EQ(a.regions[i].active, b.regions[i].active);
    EXPECT_EQ(a.regions[i].Ath, b.regions[i].Ath);
    EXPECT_EQ(a.regions[i].K, b.regions[i].K);
  }
  EXPECT_EQ(b.summary.threads_used, 2);
}

TEST(MpqpProperties, BudgetGivesExactPartialTableGrownFromTheSeeds) {
  const PaperCase pc = MakeCase("paper-case1", 10);
  MpqpOptions o;
  o.max_regions = 400;
  o.seeds = pc.box.trajectory;
  const MpqpSolution sol = SolveMpqp(pc.problem, o);
  EXPECT_FALSE(sol.summary.complete);
  EXPECT_EQ(sol.summary.stop_reason, "max_regions");
  EXPECT_EQ(sol.summary.regions, 400);
  EXPECT_GT(sol.summary.frontier_left, 0);
  // The seeds' regions come first: the trajectory is (almost) covered.
  const double cov = Coverage(sol.regions, pc.box.trajectory);
  std::cout << "coverage of the trajectory with 400 regions: " << cov << "\n";
  EXPECT_GE(cov, 0.99);
  // Exact where defined, no overlaps (holes are expected: partial table).
  // (20 000 oracle points; 5 000 in the sanitized pass of scripts/test.sh)
  const int points = empc::testing::kSanitized ? 5000 : 20000;
  const auto st = testing::RunOracle(pc.problem, sol.regions, points, 5);
  EXPECT_EQ(st.overlaps, 0);
  EXPECT_EQ(st.wrong_law, 0) << st.max_error;
  EXPECT_EQ(st.infeasible_in_region, 0);
}

TEST(MpqpProperties, ValidationNamesTheField) {
  MpqpProblem p = testing::Bemporad2002();
  p.H(0, 1) = 5;
  EXPECT_NE(p.Validate().find("mpqp.H"), std::string::npos);
  p = testing::Bemporad2002();
  p.theta_lb(0) = 2;
  EXPECT_NE(p.Validate().find("mpqp.theta_lb"), std::string::npos);
  EXPECT_THROW(SolveMpqp(p), std::invalid_argument);
  MpqpOptions o;
  o.max_regions = 0;
  EXPECT_NE(o.Validate().find("max_regions"), std::string::npos);
  EXPECT_THROW(SolveMpqp(testing::Bemporad2002(), o), std::invalid_argument);
}

TEST(MpqpProperties, FixedComponentsAndPolytopeDomain) {
  // Bemporad's problem over a triangle T theta <= t, and with theta_2 fixed.
  MpqpProblem p = testing::Bemporad2002();
  p.T.resize(1, 2);
  p.T << 1, 1;
  p.t.resize(1);
  p.t << 0.5;
  const MpqpSolution sol = SolveMpqp(p);
  EXPECT_TRUE(sol.summary.complete);
  const auto st = testing::RunOracle(p, sol.regions, 20000, 3);
  EXPECT_EQ(st.overlaps, 0);
  EXPECT_EQ(st.wrong_law, 0);
  for (const auto& r : sol.regions) EXPECT_LE(r.chebyshev_center.sum(), 0.5 + 1e-9);
  MpqpProblem q = testing::Bemporad2002();
  q.theta_lb(1) = q.theta_ub(1) = 0.3;
  const MpqpSolution s1 = SolveMpqp(q);
  EXPECT_TRUE(s1.summary.complete);
  const auto st1 = testing::RunOracle(q, s1.regions, 20000, 4);
  EXPECT_EQ(st1.holes, 0);
  EXPECT_EQ(st1.overlaps, 0);
  EXPECT_EQ(st1.wrong_law, 0);
}

}  // namespace
}  // namespace empc::offline
