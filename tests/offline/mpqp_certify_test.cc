// SPDX-License-Identifier: MIT
// Exact (CGAL::Gmpq) certification of mp-QP partitions.
#include <gtest/gtest.h>

#include <cmath>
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
  // Every KKT system in rationals: the same verdicts, and the enclosure's
  // law error bound is at least the exact error (and close to it).
  co.complete = false;
  co.exact_only = true;
  const CertifyReport exact = CertifyRegions(pr, sol.regions, co);
  EXPECT_TRUE(exact.ok());
  EXPECT_EQ(exact.points_checked, rep.points_checked);
  EXPECT_EQ(exact.facets_checked, rep.facets_checked);
  EXPECT_EQ(exact.facets_uncovered, rep.facets_uncovered);
  EXPECT_GE(exact.points_exact, exact.points_checked);
  EXPECT_LT(rep.points_exact, rep.points_checked / 10);
  EXPECT_GE(rep.max_law_error, exact.max_law_error * (1 - 1e-6));
  EXPECT_LE(rep.max_law_error, exact.max_law_error + 1e-10);
  // The same report on 1 and 2 threads (each region's samples are seeded
  // by the region).
  co.exact_only = false;
  co.threads = 1;
  const CertifyReport one = CertifyRegions(pr, sol.regions, co);
  co.threads = 2;
  const CertifyReport two = CertifyRegions(pr, sol.regions, co);
  EXPECT_EQ(one.points_checked, two.points_checked);
  EXPECT_EQ(one.facets_checked, two.facets_checked);
  EXPECT_EQ(one.facets_uncovered, two.facets_uncovered);
  EXPECT_EQ(one.points_exact, two.points_exact);
  EXPECT_EQ(one.max_law_error, two.max_law_error);
  // A candidate list that names no region: every feasible point beyond a
  // facet becomes a gap (uncovered here), never a pass.
  co.candidates = [](const Eigen::VectorXd&, std::vector<int>* c) { c->clear(); };
  const CertifyReport none = CertifyRegions(pr, sol.regions, co);
  EXPECT_TRUE(none.ok());
  EXPECT_GT(none.facets_uncovered, rep.facets_uncovered);
  // All regions as candidates: the same as the plain scan.
  const int nreg = static_cast<int>(sol.regions.size());
  co.candidates = [nreg](const Eigen::VectorXd&, std::vector<int>* c) {
    c->resize(nreg);
    for (int i = 0; i < nreg; ++i) (*c)[i] = i;
  };
  const CertifyReport all = CertifyRegions(pr, sol.regions, co);
  EXPECT_EQ(all.facets_uncovered, rep.facets_uncovered);
  EXPECT_EQ(all.facets_checked, rep.facets_checked);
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
  // A failing KKT check is always redone in rationals, and both routes
  // report the same failures.
  EXPECT_GT(rep.points_exact, 0);
  CertifyOptions exact_only;
  exact_only.exact_only = true;
  const CertifyReport exact = CertifyRegions(pr, sol.regions, exact_only);
  ASSERT_EQ(exact.failures.size(), rep.failures.size());
  for (std::size_t i = 0; i < rep.failures.size(); ++i) {
    EXPECT_EQ(exact.failures[i].region, rep.failures[i].region);
    EXPECT_EQ(exact.failures[i].what.substr(0, 20), rep.failures[i].what.substr(0, 20));
  }
}

// Every region of the default paper-case2 N = 20 table (6 000 regions from
// the closed-loop trajectory), its law checked exactly at its centre. The
// first full certification of that table (session 20) found 3 regions
// whose law differed from the exact optimiser by 1.7e-7 relative: nearly
// dependent active sets, whose law from the Schur complement A H^-1 A'
// alone carries an error of about cond eps. The solver now refines such
// laws once against the problem's data (mpqp.cc, RefineLaw).
TEST(MpqpCertify, PaperCase2HorizonTwentyLawsAreAccurate) {
  Scenario sc = LoadScenario("paper-case2");
  const ScenarioBox box = ScenarioDefaultBox(sc);
  const MpqpProblem pr = MpqpFromMpc(BuildMpc(TrmsParameters{}, sc.mpc), box.theta_lb, box.theta_ub);
  MpqpOptions o;
  o.max_regions = 6000;
  o.seeds = box.trajectory;
  const MpqpSolution sol = SolveMpqp(pr, o);
  ASSERT_EQ(sol.regions.size(), 6000u);
  CertifyOptions co;
  co.points_per_region = 0;
  co.facets_per_region = 0;
  co.complete = false;
  const CertifyReport rep = CertifyRegions(pr, sol.regions, co);
  std::cout << "paper-case2 N=20: " << rep.regions_checked << " centres, max law error "
            << rep.max_law_error << ", " << rep.points_exact << " in rationals\n";
  EXPECT_TRUE(rep.ok()) << rep.failures.size() << " failures, first: region "
                        << rep.failures[0].region << ": " << rep.failures[0].what;
  EXPECT_EQ(rep.points_checked, 6000);
  EXPECT_LT(rep.max_law_error, 1e-9);
}

// A tie the enclosure cannot decide: min 1/2 3 z^2 - 0.1 theta z s.t.
// z <= 0.1 (the doubles), with W = {z <= 0.1}: the multiplier is
// 0.1 (theta - 3), exactly 0 at theta = 3, where the interval products
// 0.1 * 3 and 3 * 0.1 (0.1 is not a dyadic tenth) leave an enclosure
// around 0; the rational solve decides that the point passes. At
// theta = 3 -+ 2^-40 the multiplier is -+9e-14: below, the point fails
// (the enclosure cannot prove >= 0, and the rationals say < 0); above,
// the enclosure decides alone.
TEST(MpqpCertify, TiesGoToRationals) {
  MpqpProblem pr;
  pr.H = Eigen::MatrixXd::Constant(1, 1, 3.0);
  pr.F = Eigen::MatrixXd::Constant(1, 1, -0.1);
  pr.f = Eigen::VectorXd::Zero(1);
  pr.A = Eigen::MatrixXd::Identity(1, 1);
  pr.b = Eigen::VectorXd::Constant(1, 0.1);
  pr.B = Eigen::MatrixXd::Zero(1, 1);
  pr.T.resize(0, 1);
  pr.t.resize(0);
  pr.theta_lb = Eigen::VectorXd::Constant(1, -5.0);
  pr.theta_ub = Eigen::VectorXd::Constant(1, 5.0);
  const auto region = [](double centre) {
    CriticalRegion r;
    r.active = {0};
    r.Ath.resize(2, 1);
    r.Ath << 1, -1;
    r.bth.resize(2);
    r.bth << centre + 0.125, -(centre - 0.125);
    r.facet_kind = {kDomainFacet, kDomainFacet};
    r.K = Eigen::MatrixXd::Zero(1, 1);
    r.k = Eigen::VectorXd::Constant(1, 0.1);
    r.chebyshev_center = Eigen::VectorXd::Constant(1, centre);
    r.chebyshev_radius = 0.0625;
    return r;
  };
  CertifyOptions o;
  o.points_per_region = 0;
  o.facets_per_region = 0;
  const double d = std::ldexp(1.0, -40);
  const CertifyReport tie = CertifyRegions(pr, {region(3.0)}, o);
  EXPECT_TRUE(tie.ok()) << tie.failures[0].what;
  EXPECT_EQ(tie.points_exact, 1);
  const CertifyReport below = CertifyRegions(pr, {region(3.0 - d)}, o);
  ASSERT_EQ(below.failures.size(), 1u);
  EXPECT_NE(below.failures[0].what.find("multiplier of row 0 is negative"), std::string::npos);
  EXPECT_EQ(below.points_exact, 1);
  const CertifyReport above = CertifyRegions(pr, {region(3.0 + d)}, o);
  EXPECT_TRUE(above.ok());
  EXPECT_EQ(above.points_exact, 0);
}

}  // namespace
}  // namespace empc::offline
