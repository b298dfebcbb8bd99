// SPDX-License-Identifier: MIT
// Exact (CGAL::Gmpq) certification of mp-QP partitions.
#include <gtest/gtest.h>

#include <iostream>

#include "empc/offline/certify.h"
#include "empc/offline/scenario.h"
#include "empc/online/active_set_qp.h"
#include "offline/mpqp_test_util.h"

namespace empc::offline {
namespace {

void ExpectCertified(const MpqpProblem& pr, const MpqpSolution& sol, const CertifyOptions& o = {}) {
  const CertifyReport rep = CertifyRegions(pr, sol.regions, o);
  std::cout << "certified " << rep.regions_checked << " regions, " << rep.points_checked
            << " points, " << rep.facets_checked << " facets (" << rep.facets_skipped
            << " skipped), max law error " << rep.max_law_error << "\n";
  EXPECT_TRUE(rep.ok()) << rep.failures.size() << " failures, first: region "
                        << rep.failures[0].region << ": " << rep.failures[0].what;
  EXPECT_GT(rep.points_checked, rep.regions_checked);
  EXPECT_GT(rep.facets_checked, 0);
}

TEST(MpqpCertify, TextbookPartitionsAreExact) {
  for (const MpqpProblem& pr :
       {testing::Bemporad2002(), testing::DoubleIntegrator(5), testing::RandomProblem(302, 6, 12, 3)}) {
    ExpectCertified(pr, SolveMpqp(pr));
  }
}

// paper-case2 with N = 5 over its default box, budgeted at 2 000 regions
// grown from the closed-loop trajectory.
struct Budgeted {
  MpqpProblem problem;
  MpqpSolution solution;
};
Budgeted PaperCase2N5Budgeted() {
  Scenario sc = LoadScenario("paper-case2");
  sc.mpc.horizon = 5;
  const ScenarioBox box = ScenarioDefaultBox(sc);
  Budgeted b;
  b.problem = MpqpFromMpc(BuildMpc(TrmsParameters{}, sc.mpc), box.theta_lb, box.theta_ub);
  MpqpOptions o;
  o.max_regions = 2000;
  o.seeds = box.trajectory;
  b.solution = SolveMpqp(b.problem, o);
  return b;
}

TEST(MpqpCertify, PaperCase2HorizonFiveSample) {
  const Budgeted b = PaperCase2N5Budgeted();
  const MpqpProblem& pr = b.problem;
  const MpqpSolution& sol = b.solution;
  ASSERT_FALSE(sol.summary.complete);
  CertifyOptions co;
  co.max_regions = 60;
  co.seed = 3;
  co.complete = false;  // a budgeted table
  const CertifyReport rep = CertifyRegions(pr, sol.regions, co);
  // Gaps at its frontier are the edge of the stored part, not failures;
  // every other check must pass.
  std::cout << "paper-case2 N=5: " << rep.regions_checked << " regions, " << rep.points_checked
            << " points, max law error " << rep.max_law_error << ", frontier facets "
            << rep.facets_uncovered << " of " << rep.facets_checked << "\n";
  EXPECT_TRUE(rep.ok()) << rep.failures[0].what;
  EXPECT_EQ(rep.regions_checked, 60);
  EXPECT_GT(rep.facets_uncovered, 0);
  EXPECT_LT(rep.facets_uncovered, rep.facets_checked);
  // Claimed complete, the same sample fails exactly at those facets.
  co.complete = true;
  const CertifyReport strict = CertifyRegions(pr, sol.regions, co);
  long gaps = 0;
  for (const auto& f : strict.failures) gaps += f.what.rfind("gap beyond facet", 0) == 0;
  EXPECT_EQ(gaps, rep.facets_uncovered);
  EXPECT_EQ(static_cast<long>(strict.failures.size()), gaps);
  EXPECT_EQ(strict.facets_uncovered, 0);
}

// The budgeted paper-case2 N = 5 table once held 4 regions (of 2 000) of
// nearly dependent active sets (multipliers ~1e7, radius ~1e-7) whose
// stored law broke a constraint by up to 27 at the region's own centre and
// differed there from the QP's optimiser by up to 437; the 60-region
// sample above missed them. Every region's centre is now checked against
// the online QP, and the solver must have dropped such sets.
TEST(MpqpCertify, PaperCase2LawOfEveryRegionIsTheQpsAtItsCentre) {
  const Budgeted b = PaperCase2N5Budgeted();
  const MpqpProblem& pr = b.problem;
  const MpqpSolution& sol = b.solution;
  ASSERT_EQ(sol.regions.size(), 2000u);
  EXPECT_GT(sol.summary.inconsistent_regions, 0) << "the nearly dependent sets were not met";
  online::ActiveSetQp qp;
  std::string err;
  ASSERT_TRUE(qp.Setup(pr.H, pr.A, {}, {}, &err)) << err;
  const Eigen::VectorXd lb = Eigen::VectorXd::Constant(pr.num_constraints(), -1e20);
  double worst = 0;
  int worst_region = -1;
  for (std::size_t r = 0; r < sol.regions.size(); ++r) {
    const CriticalRegion& R = sol.regions[r];
    const Eigen::VectorXd& c = R.chebyshev_center;
    ASSERT_EQ(qp.Solve(pr.f + pr.F * c, lb, pr.b + pr.B * c, false), online::QpStatus::kOptimal)
        << "region " << r;
    const double e = testing::LawError(R, c, qp.solution());
    if (e > worst) {
      worst = e;
      worst_region = static_cast<int>(r);
    }
  }
  std::cout << "law vs QP at the 2000 centres: max error " << worst << " (region " << worst_region
            << "), " << sol.summary.inconsistent_regions << " inconsistent sets dropped\n";
  EXPECT_LE(worst, 1e-7) << "region " << worst_region;
}

TEST(MpqpCertify, ReportsCorruptedRegions) {
  const MpqpProblem pr = testing::Bemporad2002();
  MpqpSolution sol = SolveMpqp(pr);
  ASSERT_GE(sol.regions.size(), 3u);
  sol.regions[0].k(0) += 1e-3;  // wrong law
  // Wrong active set: take another region's.
  sol.regions[1].active = sol.regions[2].active;
  const CertifyReport rep = CertifyRegions(pr, sol.regions);
  bool law = false, kkt = false;
  for (const auto& f : rep.failures) {
    if (f.region == 0 && f.what.find("stored law") != std::string::npos) law = true;
    if (f.region == 1 && f.what.find("stored law") == std::string::npos) kkt = true;
  }
  EXPECT_TRUE(law);
  EXPECT_TRUE(kkt);
}

}  // namespace
}  // namespace empc::offline
