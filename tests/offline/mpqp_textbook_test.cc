// SPDX-License-Identifier: MIT
// mp-QP solver on textbook problems: the oracle (1e5 seeded points per
// problem: no holes, no overlaps, law == online QP within 1e-7, infeasible
// points in no region) and region counts against independent ones.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "offline/mpqp_test_util.h"
#include "support/sanitized.h"

namespace empc::offline {
namespace {

using testing::RunOracle;

void ExpectExact(const MpqpProblem& pr, const MpqpSolution& sol, long points, std::uint64_t seed,
                 bool expect_count_equal) {
  const auto st = RunOracle(pr, sol.regions, points, seed);
  std::cout << "regions " << sol.summary.regions << " sampled sets " << st.sampled_sets.size()
            << " (all " << st.all_sampled_sets.size() << ") feasible " << st.feasible
            << " infeasible " << st.infeasible << " holes " << st.holes << " overlaps "
            << st.overlaps << " max err " << st.max_error << " seconds " << sol.summary.seconds
            << " unresolved " << sol.summary.unresolved_steps << " lowdim "
            << sol.summary.lower_dimensional << "\n";
  EXPECT_TRUE(sol.summary.complete) << sol.summary.stop_reason;
  EXPECT_EQ(st.holes, 0);
  EXPECT_EQ(st.overlaps, 0);
  EXPECT_EQ(st.wrong_law, 0) << "max error " << st.max_error;
  EXPECT_EQ(st.infeasible_in_region, 0);
  EXPECT_EQ(st.active_set_mismatch, 0);
  // Every sampled optimal active set is a region of the partition.
  std::set<std::vector<int>> part;
  for (const auto& r : sol.regions) part.insert(r.active);
  EXPECT_EQ(part.size(), sol.regions.size()) << "duplicate active sets";
  long missing = 0;
  for (const auto& W : st.sampled_sets) missing += part.count(W) == 0;
  EXPECT_EQ(missing, 0);
  // Independent check of each region: the exact QP at its Chebyshev centre
  // has the region's active set and optimiser. Regions the sampling missed
  // must be small (the count difference is sampling resolution).
  online::ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(pr.H, pr.A, {}));
  const Eigen::VectorXd lb = Eigen::VectorXd::Constant(pr.num_constraints(), -1e20);
  long bad_centre = 0, unsampled_large = 0;
  for (const auto& r : sol.regions) {
    const Eigen::VectorXd& th = r.chebyshev_center;
    EXPECT_TRUE(r.Contains(th, 0.0));
    ASSERT_EQ(qp.Solve(pr.f + pr.F * th, lb, pr.b + pr.B * th, false), online::QpStatus::kOptimal);
    std::vector<int> W;
    for (int k = 0; k < qp.working_set_size(); ++k) W.push_back(qp.working_set_row(k));
    std::sort(W.begin(), W.end());
    const double e = (r.K * th + r.k - qp.solution()).cwiseAbs().maxCoeff();
    if (W != r.active || e > 1e-7 * (1 + qp.solution().cwiseAbs().maxCoeff())) ++bad_centre;
    // Expected sample hits in the region's inscribed ball (normalised box
    // [-1, 1]^p): a region the sampler should have found e^-20-surely.
    const int p = static_cast<int>(r.chebyshev_center.size());
    const double ball = std::pow(M_PI, 0.5 * p) / std::tgamma(0.5 * p + 1) *
                        std::pow(r.chebyshev_radius, p) / std::pow(2.0, p);
    if (!st.sampled_sets.count(r.active) && ball * static_cast<double>(points) > 20) ++unsampled_large;
  }
  EXPECT_EQ(bad_centre, 0);
  EXPECT_EQ(unsampled_large, 0);
  if (expect_count_equal) {
    EXPECT_EQ(st.sampled_sets.size(), sol.regions.size());
  }
}

// Section 7.1 of Bemporad et al. (2002) (data as in ParametricDAQP's README /
// pdaqp's examples/basic.py). The paper's region count could not be checked
// here; the count asserted is the independent one: dense exact sampling
// (1e5 points) finds 9 distinct optimal active sets over [-1.5, 1.5]^2.
TEST(MpqpTextbook, Bemporad2002) {
  const MpqpProblem pr = testing::Bemporad2002();
  const MpqpSolution sol = SolveMpqp(pr);
  EXPECT_EQ(sol.summary.regions, 9);
  ExpectExact(pr, sol, 100000, 1, true);
}

// Under AddressSanitizer the ten random problems use 25 000 oracle points
// each (the Release pass: 1e5; scripts/test.sh).
constexpr int kRandomOraclePoints = empc::testing::kSanitized ? 25000 : 100000;

TEST(MpqpTextbook, RandomProblemsTwoToFiveParameters) {
  for (int p = 2; p <= 5; ++p) {
    for (std::uint64_t seed = 1; seed <= (p <= 3 ? 3u : 2u); ++seed) {
      const MpqpProblem pr = testing::RandomProblem(100 * p + seed, 3 + p, p <= 3 ? 6 + 2 * p : 12, p);
      const MpqpSolution sol = SolveMpqp(pr);
      SCOPED_TRACE("p=" + std::to_string(p) + " seed=" + std::to_string(seed));
      ExpectExact(pr, sol, kRandomOraclePoints, seed, false);
    }
  }
}

TEST(MpqpTextbook, DoubleIntegratorHorizon5) {
  const MpqpProblem pr = testing::DoubleIntegrator(5);
  const MpqpSolution sol = SolveMpqp(pr);
  ExpectExact(pr, sol, 100000, 7, false);
}

TEST(MpqpTextbook, DoubleIntegratorHorizon10) {
  const MpqpProblem pr = testing::DoubleIntegrator(10);
  const MpqpSolution sol = SolveMpqp(pr);
  ExpectExact(pr, sol, 100000, 8, false);
}

}  // namespace
}  // namespace empc::offline
