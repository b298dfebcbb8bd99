// SPDX-License-Identifier: MIT
// The explicit law IS the MPC wherever the table covers theta: oracle tests
// of table lookup against the exact online QP, the explicit controller
// against the online controller, and closed loops explicit vs online.
#include <gtest/gtest.h>

#include <iomanip>
#include <limits>
#include <random>
#include <tuple>

#include "empc/offline/explicit_builder.h"
#include "empc/offline/simulation.h"
#include "empc/online/explicit_controller.h"
#include "empc/online/parametric_qp_solver.h"
#include "empc/online/point_location.h"
#include "support/sanitized.h"

namespace empc {
namespace {

using offline::LoadScenario;

struct Built {
  regions::Table table;
  offline::TableBuildReport report;
};

Built Build(const std::string& scenario, int N, int max_regions) {
  offline::ScenarioTableOptions o;
  o.horizon = N;
  o.mpqp.max_regions = max_regions;
  o.mpqp.threads = 2;
  o.table.random_weight_points = 2000;
  testing::SanitizedTreeOptions(o.table);
  Built b;
  b.table = offline::BuildScenarioTable(LoadScenario(scenario), o, &b.report);
  return b;
}

// Hard QP of the table at theta (every row hard, cold start).
struct HardQp {
  online::ParametricQpSolver solver;
  explicit HardQp(const regions::Table& t) {
    std::string err;
    EXPECT_TRUE(solver.Setup(t.controller.qp, /*soft=*/false, {}, &err)) << err;
  }
  online::QpStatus Solve(const Eigen::VectorXd& th) { return solver.Solve(th, false); }
  const Eigen::VectorXd& solution() const { return solver.qp().solution(); }
};

// Reference largest violation of region r at theta and its first argmax.
double ReferenceMaxViolation(const regions::Table& t, int r, const Eigen::VectorXd& th,
                             std::int32_t* arg) {
  double best = -std::numeric_limits<double>::infinity();
  for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j) {
    const std::int32_t s = t.region_halfspace[j], h = s >= 0 ? s : ~s;
    double v = 0;
    for (int i = 0; i < t.parameter_dim; ++i) v += t.halfspace_normal[h * t.parameter_dim + i] * th(i);
    const double slack = s >= 0 ? v - t.halfspace_offset[h] : t.halfspace_offset[h] - v;
    if (slack > best) best = slack, *arg = s;
  }
  return best;
}

// The packed locator (what the controller uses) against the reference
// lookup on the table as stored: the same region and leaf on random points
// and on points put at the membership tolerance of a facet (where a
// differently rounded row sum would flip the answer), the same largest
// violation and argmax.
// The table's lead rows only change the work: a locator on the table
// without them finds the same region and leaf (tests counted for both).
void ExpectPackedLocatorMatches(const regions::Table& t, int points, unsigned seed) {
  ASSERT_FALSE(t.lead_begin.empty()) << "the builder stores lead rows";
  online::RegionLocator loc, plain, exact;
  loc.Setup(t);
  ASSERT_TRUE(loc.filtered()) << "the default tables' magnitudes suit the float filter";
  exact.Setup(t, false);  // double blocks only
  ASSERT_FALSE(exact.filtered());
  regions::Table no_leads = t;
  no_leads.lead_begin.clear();
  no_leads.lead_halfspace.clear();
  no_leads.lead_lower.clear();
  plain.Setup(no_leads);
  // The lead rows without their lower ends (format version 2): the same
  // answers, more rows tested.
  ASSERT_EQ(t.lead_lower.size(), t.lead_halfspace.size()) << "the builder stores lower ends";
  regions::Table no_ends = t;
  no_ends.lead_lower.clear();
  online::RegionLocator one_sided;
  one_sided.Setup(no_ends);
  long one_sided_tests = 0;
  std::mt19937_64 rng(seed);
  Eigen::VectorXd th(t.parameter_dim);
  long boundary = 0, boundary_inside = 0, misses = 0, tests = 0, plain_tests = 0, rechecks = 0;
  for (int k = 0; k < points; ++k) {
    for (int i = 0; i < t.parameter_dim; ++i)
      th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    online::LocateResult a = online::Locate(t, th.data());
    online::LocateResult b = loc.Locate(th.data());
    const online::LocateResult c = plain.Locate(th.data());
    ASSERT_EQ(a.region, b.region);
    ASSERT_EQ(a.leaf, b.leaf);
    ASSERT_EQ(a.region, c.region);
    ASSERT_EQ(a.leaf, c.leaf);
    ASSERT_EQ(a.region, exact.Locate(th.data()).region);
    // The controller's lookup after a region change (the first group
    // screened by all its lead rows): the same answer.
    const online::LocateResult d = loc.Locate(th.data(), /*region_change=*/true);
    ASSERT_EQ(a.region, d.region);
    ASSERT_EQ(a.leaf, d.leaf);
    ASSERT_EQ(a.region, exact.Locate(th.data(), true).region);
    ASSERT_EQ(a.region, plain.Locate(th.data(), true).region);
    const online::LocateResult e = one_sided.Locate(th.data());
    ASSERT_EQ(a.region, e.region);
    ASSERT_EQ(a.region, one_sided.Locate(th.data(), true).region);
    one_sided_tests += e.halfspace_tests;
    tests += b.halfspace_tests;
    plain_tests += c.halfspace_tests;
    if (a.region < 0) {
      // A miss: the fallback's warm start, packed vs stored.
      if (a.leaf >= 0) {
        ASSERT_EQ(online::NearestCandidate(t, a.leaf, th.data(), nullptr),
                  loc.Nearest(a.leaf, th.data(), nullptr))
            << "point " << k;
        ASSERT_EQ(online::NearestCandidate(t, a.leaf, th.data(), nullptr),
                  exact.Nearest(a.leaf, th.data(), nullptr))
            << "point " << k;
        // Outside the domain box the float screens bound nothing: every
        // candidate is evaluated, with the same answer.
        Eigen::VectorXd out = th;
        for (int i = 0; i < t.parameter_dim; ++i)
          if (t.domain_ub[i] > t.domain_lb[i]) out(i) = t.domain_ub[i] + (t.domain_ub[i] - t.domain_lb[i]);
        ASSERT_EQ(online::NearestCandidate(t, a.leaf, out.data(), nullptr),
                  loc.Nearest(a.leaf, out.data(), nullptr))
            << "point " << k << " moved outside the domain";
        ++misses;
      }
      continue;
    }
    // Move theta onto a facet of its region at distance ~tol outside it.
    const std::int32_t r = a.region;
    const std::int32_t j = t.region_begin[r] + static_cast<std::int32_t>(
        rng() % static_cast<std::uint64_t>(t.region_begin[r + 1] - t.region_begin[r]));
    const std::int32_t s = t.region_halfspace[j], h = s >= 0 ? s : ~s;
    const Eigen::Map<const Eigen::VectorXd> n(&t.halfspace_normal[h * t.parameter_dim], t.parameter_dim);
    const double sign = s >= 0 ? 1.0 : -1.0;
    const double slack = sign * (n.dot(th) - t.halfspace_offset[h]);
    const double jitter = std::uniform_real_distribution<double>(-4e-16, 4e-16)(rng);
    th += sign * (t.membership_tolerance * (1 + jitter) - slack) * n;
    a = online::Locate(t, th.data());
    b = loc.Locate(th.data());
    ASSERT_EQ(a.region, b.region) << "facet point " << k;
    ASSERT_EQ(a.leaf, b.leaf);
    ASSERT_EQ(a.region, plain.Locate(th.data()).region) << "facet point " << k;
    ASSERT_EQ(a.region, exact.Locate(th.data()).region) << "facet point " << k;
    ASSERT_EQ(a.region, loc.Locate(th.data(), true).region) << "facet point " << k;
    ASSERT_EQ(a.region, one_sided.Locate(th.data()).region) << "facet point " << k;
    ASSERT_EQ(a.region, exact.Locate(th.data(), true).region) << "facet point " << k;
    // The facet point is far within the float filter's error bound of the
    // row: the filter must have left it to the double test.
    rechecks += b.exact_rechecks;
    ++boundary;
    boundary_inside += a.region == r;
    std::int32_t ra = 0, rb = 0;
    const double va = ReferenceMaxViolation(t, r, th, &ra), vb = loc.MaxViolation(r, th.data(), &rb);
    ASSERT_EQ(va, vb);
    ASSERT_EQ(ra, rb);
    ASSERT_EQ(online::InRegion(t, r, th.data()), loc.Contains(r, th.data()));
    ASSERT_EQ(online::InRegion(t, r, th.data()), exact.Contains(r, th.data()));
  }
  if (boundary > 0) {
    EXPECT_GT(rechecks, 0) << "facet points never reached the double re-test";
  }
  std::printf("packed locator: %d random points (%ld misses, nearest region compared), %ld facet "
              "points (%ld still inside their region): identical to the reference, with lead "
              "rows and their lower ends, with one-sided lead rows and without lead rows (%.1f / "
              "%.1f / %.1f rows tested per random point) and without the float filter (%ld rows "
              "left to its double re-test)\n",
              points, misses, boundary, boundary_inside, static_cast<double>(tests) / points,
              static_cast<double>(one_sided_tests) / points, static_cast<double>(plain_tests) / points,
              rechecks);
  // Where random points miss, the lower ends must cut the work.
  if (misses > points / 4) EXPECT_LT(tests, one_sided_tests);
  EXPECT_GT(boundary, points / 10);
  // Both sides of the tolerance were exercised.
  EXPECT_GT(boundary_inside, 0);
  EXPECT_LT(boundary_inside, boundary);
}

// The tree never hides a stored region: wherever a scan of every region
// finds one holding theta, the lookup finds one too (not necessarily the
// same one where regions share a facet). Random points of the domain; a
// fixed component (lb = ub) puts every point on its stored rows.
void ExpectTreeFindsEveryCoveredPoint(const regions::Table& t, int points, unsigned seed) {
  std::mt19937_64 rng(seed);
  Eigen::VectorXd th(t.parameter_dim);
  long misses = 0, hidden = 0;
  for (int k = 0; k < points; ++k) {
    for (int i = 0; i < t.parameter_dim; ++i)
      th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    if (online::Locate(t, th.data()).region >= 0) continue;
    ++misses;
    for (std::int32_t r = 0; r < t.num_regions(); ++r)
      if (online::InRegion(t, r, th.data())) {
        ++hidden;
        std::int32_t arg = 0;
        ADD_FAILURE() << "point " << k << " lies in region " << r << " (largest violation "
                      << ReferenceMaxViolation(t, r, th, &arg) << ") but the lookup missed it; theta "
                      << std::setprecision(17) << th.transpose();
        break;
      }
  }
  std::printf("tree: %d points, %ld misses, each checked against all %d regions: %ld hidden\n",
              points, misses, t.num_regions(), hidden);
  EXPECT_EQ(hidden, 0);
}

// The interior balls (RegionLocator::ContainsWithBall / InBall, metric
// |W^-1 d|, W = diag(domain half-widths) on the free components), from the
// double rows (filter off) and from the float filter: the same answer as
// Contains for the region found and for another candidate of the leaf;
// every point of a ball passes Contains, also at 1 - 1e-9 of the
// radius towards the region's tightest row and towards each box face; and
// the double ball's radius is tight: not below (1 - 1e-5) times the scaled
// distance to the nearest row (relaxed by tol) or box face, computed here
// in long double (less the rounding margin); the float ball is within it
// and 0.9 of it on average.
void ExpectInteriorBallsHold(const regions::Table& t, int points, unsigned seed) {
  online::RegionLocator loc, exact;  // with the float filter (its rows' float bound) and without
  loc.Setup(t);
  exact.Setup(t, false);
  ASSERT_TRUE(loc.filtered());
  const int p = t.parameter_dim;
  const double tol = t.membership_tolerance;
  Eigen::VectorXd w = Eigen::VectorXd::Zero(p);  // half-widths (0: fixed)
  for (int i = 0; i < p; ++i) w(i) = (t.domain_ub[i] - t.domain_lb[i]) / 2;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss;
  Eigen::VectorXd th(p), q(p), e(p);
  long balls = 0, inside_checks = 0;
  double worst_ratio = 1, float_ratio_sum = 0, float_ratio_min = 1;
  for (int k = 0; k < points; ++k) {
    for (int i = 0; i < p; ++i)
      th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    const online::LocateResult a = online::Locate(t, th.data());
    if (a.leaf < 0) continue;
    const std::int32_t other = t.leaf_region[t.leaf_begin[a.leaf] + static_cast<std::int32_t>(
        rng() % static_cast<std::uint64_t>(t.leaf_begin[a.leaf + 1] - t.leaf_begin[a.leaf]))];
    online::RegionLocator::InteriorBall ball, fball;
    ASSERT_EQ(loc.ContainsWithBall(other, th.data(), &fball), loc.Contains(other, th.data()));
    ASSERT_EQ(exact.ContainsWithBall(other, th.data(), &ball), loc.Contains(other, th.data()));
    if (a.region < 0) continue;
    ASSERT_TRUE(loc.ContainsWithBall(a.region, th.data(), &fball));
    ASSERT_TRUE(exact.ContainsWithBall(a.region, th.data(), &ball));
    ASSERT_EQ(ball.region, a.region);
    ASSERT_EQ(fball.region, a.region);
    ASSERT_TRUE(!exact.InBall(ball, th.data()) || ball.radius2 > 0);
    if (!(ball.radius2 > 0)) continue;
    ++balls;
    const double rho = std::sqrt(ball.radius2);
    // The float ball: never larger than the exact one (up to the rounding
    // factor), rarely much smaller.
    const double frho = fball.radius2 > 0 ? std::sqrt(fball.radius2) : 0.0;
    ASSERT_LE(frho, rho * (1 + 1e-6));
    float_ratio_sum += frho / rho;
    float_ratio_min = std::min(float_ratio_min, frho / rho);
    // Independent radius in the scaled space (theta = theta0 + W z): the
    // nearest row at value tol, |W a_h| over the free components, and the
    // box faces; long double. Directions e are unit vectors in z.
    long double nearest = std::numeric_limits<long double>::infinity();
    Eigen::VectorXd tight = Eigen::VectorXd::Zero(p);
    for (std::int32_t j = t.region_begin[a.region]; j < t.region_begin[a.region + 1]; ++j) {
      const std::int32_t s = t.region_halfspace[j], h = s >= 0 ? s : ~s;
      long double v = 0, n2 = 0;
      for (int i = 0; i < p; ++i) {
        const long double ai = t.halfspace_normal[h * p + i];
        v += ai * th(i);
        n2 += ai * w(i) * ai * w(i);
      }
      if (n2 == 0) continue;  // on fixed components only: its value cannot change
      const long double sgn = s >= 0 ? 1 : -1;
      const long double dist = (tol - sgn * (v - t.halfspace_offset[h])) / std::sqrt(n2);
      if (dist < nearest) {
        nearest = dist;
        for (int i = 0; i < p; ++i)
          tight(i) = static_cast<double>(sgn * t.halfspace_normal[h * p + i] * w(i) / std::sqrt(n2));
      }
    }
    std::vector<Eigen::VectorXd> directions{tight};
    for (int i = 0; i < p; ++i) {
      if (!(w(i) > 0)) continue;  // fixed: held equal
      nearest = std::min<long double>(nearest, (th(i) - (t.domain_lb[i] - tol)) / w(i));
      nearest = std::min<long double>(nearest, ((t.domain_ub[i] + tol) - th(i)) / w(i));
      for (const double sg : {-1.0, 1.0}) {
        directions.push_back(Eigen::VectorXd::Zero(p));
        directions.back()(i) = sg;
      }
    }
    for (int d = 0; d < 4; ++d) {  // and random directions (free components)
      for (int i = 0; i < p; ++i) e(i) = w(i) > 0 ? gauss(rng) : 0.0;
      if (e.norm() > 0) directions.push_back(e.normalized());
    }
    for (const Eigen::VectorXd& u : directions) {
      for (const auto& [lo, bl, radius] : {std::tuple{&exact, &ball, rho}, std::tuple{&loc, &fball, frho}}) {
        if (!(radius > 0)) continue;
        for (const double f : {0.5, 1 - 1e-9}) {
          q = th + f * radius * w.cwiseProduct(u);
          if (!lo->InBall(*bl, q.data())) continue;
          ++inside_checks;
          ASSERT_TRUE(online::InRegion(t, a.region, q.data()))
              << "point " << k << " at " << f << " of the radius " << radius;
        }
        q = th + 1.001 * radius * w.cwiseProduct(u);
        ASSERT_FALSE(lo->InBall(*bl, q.data()));
      }
    }
    // (the rounding margin 2 delta: far below 1e-11 on these tables)
    worst_ratio = std::min(worst_ratio, static_cast<double>((rho + 1e-11) / nearest));
  }
  std::printf("interior balls: %ld balls, %ld points inside them all in their region, smallest "
              "radius / distance to the nearest facet %.9f; float-filter balls / exact: mean "
              "%.4f, smallest %.4f\n",
              balls, inside_checks, worst_ratio, balls ? float_ratio_sum / balls : 0.0,
              float_ratio_min);
  EXPECT_GT(balls, points / 20);
  EXPECT_GT(float_ratio_sum, 0.9 * balls);
  EXPECT_GT(inside_checks, balls);
  EXPECT_GE(worst_ratio, 1 - 1e-5);
}

void OracleCheck(const regions::Table& t, int points, unsigned seed, bool expect_complete) {
  ExpectPackedLocatorMatches(t, points / 4, seed + 100);
  ExpectInteriorBallsHold(t, points / 20, seed + 300);
  ExpectTreeFindsEveryCoveredPoint(t, points / 10, seed + 200);
  HardQp hard(t);
  std::mt19937_64 rng(seed);
  Eigen::VectorXd th(t.parameter_dim), law(t.law_dim);
  long hits = 0, feasible_misses = 0, infeasible = 0, infeasible_hits = 0;
  double worst = 0;
  for (int k = 0; k < points; ++k) {
    for (int i = 0; i < t.parameter_dim; ++i)
      th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    const online::LocateResult loc = online::Locate(t, th.data());
    const online::QpStatus st = hard.Solve(th);
    if (st == online::QpStatus::kInfeasible) {
      ++infeasible;
      infeasible_hits += loc.region >= 0;
      continue;
    }
    ASSERT_EQ(st, online::QpStatus::kOptimal);
    if (loc.region < 0) {
      ++feasible_misses;
      continue;
    }
    ++hits;
    online::EvaluateLaw(t, loc.law, th.data(), law.data());
    worst = std::max(worst, (law.head(2) - hard.solution().head(2)).cwiseAbs().maxCoeff());
  }
  std::printf("%s N=%d: %d points, %ld hits, %ld feasible misses, %ld infeasible (%ld inside a region), "
              "max |du0 - QP| = %.2e\n",
              t.scenario.c_str(), t.controller.horizon, points, hits, feasible_misses, infeasible,
              infeasible_hits, worst);
  EXPECT_LE(worst, 1e-7);
  EXPECT_EQ(infeasible_hits, 0);  // no region claims an infeasible theta
  if (expect_complete) {
    // Every feasible point lies in a stored region (boundary round-off aside).
    EXPECT_LE(feasible_misses, points / 10000);
  }
}

// The lead rows' lower ends hold (regions::Table::lead_lower): from points
// of a region r in a leaf f, walk against each lead row c of entry (f, r)
// to the last point that r still accepts and the tree still sends to f
// (bisection), where c' theta is as low as that ray gets within r's
// accepted set; it must not be below the row's lower end. Most lead rows
// have an end, and over the walks the ends come within 1 % of the domain's
// scale of the lowest value reached (a builder that gives loose ends, or
// none, fails).
void ExpectLowerEndsHold(const regions::Table& t, int points, unsigned seed) {
  ASSERT_EQ(t.lead_lower.size(), t.lead_halfspace.size());
  const int p = t.parameter_dim;
  long finite = 0;
  for (const double v : t.lead_lower) finite += v > regions::kNoLowerEnd;
  EXPECT_GT(finite, static_cast<long>(t.lead_lower.size()) / 2) << "lead rows with a lower end";
  double scale = 0;
  for (int i = 0; i < p; ++i) scale = std::max(scale, t.domain_ub[i] - t.domain_lb[i]);
  std::mt19937_64 rng(seed);
  Eigen::VectorXd th(p), c(p);
  long walks = 0, tight = 0;
  for (int k = 0; k < points; ++k) {
    for (int i = 0; i < p; ++i) th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    const online::LocateResult a = online::Locate(t, th.data());
    if (a.region < 0) continue;
    std::int32_t entry = -1;
    for (std::int32_t e = t.leaf_begin[a.leaf]; e < t.leaf_begin[a.leaf + 1]; ++e)
      if (t.leaf_region[e] == a.region) entry = e;
    ASSERT_GE(entry, 0);
    for (std::int32_t q = t.lead_begin[entry]; q < t.lead_begin[entry + 1]; ++q) {
      const std::int32_t s = t.lead_halfspace[q], h = s >= 0 ? s : ~s;
      for (int i = 0; i < p; ++i) c(i) = (s >= 0 ? 1 : -1) * t.halfspace_normal[h * p + i];
      for (int i = 0; i < p; ++i) if (!(t.domain_ub[i] > t.domain_lb[i])) c(i) = 0;  // (stay in the domain)
      const auto accepted = [&](double step) {
        const Eigen::VectorXd x = th - step * c;
        return online::InRegion(t, a.region, x.data()) && online::LocateLeaf(t, x.data()) == a.leaf;
      };
      double lo = 0, hi = 2 * scale;
      if (accepted(hi)) continue;  // (c nearly all on fixed components: the walk cannot leave)
      for (int it = 0; it < 80; ++it) (accepted(0.5 * (lo + hi)) ? lo : hi) = 0.5 * (lo + hi);
      const Eigen::VectorXd x = th - lo * c;
      double v = 0;
      for (int i = 0; i < p; ++i) v += (s >= 0 ? 1 : -1) * t.halfspace_normal[h * p + i] * x(i);
      ASSERT_GE(v, t.lead_lower[q]) << "point " << k << ", lead row " << s << " of region " << a.region;
      ++walks;
      tight += v - t.lead_lower[q] <= 0.01 * scale;
    }
  }
  std::printf("lower ends: %ld of %zu lead rows have one; %ld walks to a region's far side, none "
              "below its lead row's end, %ld within 1 %% of the domain's scale of it\n",
              finite, t.lead_lower.size(), walks, tight);
  EXPECT_GT(walks, points / 20);
  EXPECT_GT(tight, walks / 4);
}

// Under AddressSanitizer the two complete-table oracles use 25 000 points
// each (the Release pass: 1e5; scripts/test.sh).
constexpr int kOraclePoints = testing::kSanitized ? 25000 : 100000;

TEST(ExplicitEquivalence, Case1CompleteTableMatchesQpOn1e5Points) {
  const Built b = Build("paper-case1", 3, 1000000);
  ASSERT_TRUE(b.report.mpqp.complete) << b.report.mpqp.stop_reason;
  OracleCheck(b.table, kOraclePoints, 1, true);
}

TEST(ExplicitEquivalence, Case2OutputConstrainedTableMatchesQpOn1e5Points) {
  const Built b = Build("paper-case2", 3, 1000000);
  ASSERT_TRUE(b.report.mpqp.complete) << b.report.mpqp.stop_reason;
  OracleCheck(b.table, kOraclePoints, 2, true);
}

// A budgeted table: the controller serves hits from the table and uses the
// fallback exactly where the table has no region; inputs equal the online MPC.
TEST(ExplicitEquivalence, BudgetedTableFallsBackExactlyWhereNotCovered) {
  const Built b = Build("paper-case3", 5, 40);
  ASSERT_FALSE(b.table.complete);
  online::ExplicitController ex;
  online::OnlineMpcController on;
  std::string err;
  ASSERT_TRUE(ex.Setup(b.table, {}, &err)) << err;
  ASSERT_TRUE(on.Setup(b.table.controller, {}, &err)) << err;
  std::mt19937_64 rng(3);
  const regions::Table& t = b.table;
  long hits = 0, fallbacks = 0;
  double worst = 0;
  for (int k = 0; k < 20000; ++k) {
    Eigen::VectorXd th(10);
    for (int i = 0; i < 10; ++i)
      th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    const Eigen::VectorXd x = th.head(6) + Eigen::Map<const Eigen::VectorXd>(t.controller.x_e.data(), 6);
    const Eigen::Vector2d sigma = th.segment(6, 2);
    const Eigen::Vector2d r = th.tail(2) + Eigen::Map<const Eigen::Vector2d>(t.controller.y_e.data());
    ex.Reset(sigma);
    on.Reset(sigma);
    const online::ControlOutput a = ex.Step(x, r), o = on.Step(x, r);
    const bool covered = online::Locate(t, th.data()).region >= 0;
    EXPECT_EQ(a.status == online::ControlStatus::kRegion, covered);
    hits += covered;
    fallbacks += !covered;
    if (o.status == online::ControlStatus::kOptimal) worst = std::max(worst, (a.u - o.u).cwiseAbs().maxCoeff());
    EXPECT_LE((a.u - o.u).cwiseAbs().maxCoeff(), 1e-7) << "status " << online::ToString(o.status);
    EXPECT_TRUE((a.u.array() >= -2.5).all() && (a.u.array() <= 2.5).all());
  }
  EXPECT_GT(hits, 0);
  EXPECT_GT(fallbacks, 0);
  std::printf("budgeted table: %ld hits, %ld fallbacks, max |u_explicit - u_online| = %.2e\n", hits,
              fallbacks, worst);
  // Mostly misses here: the packed lookup and nearest region vs the stored ones.
  ExpectPackedLocatorMatches(t, 20000, 11);
  ExpectTreeFindsEveryCoveredPoint(t, 20000, 12);
}

// A larger budgeted table of the same MPC: thousands of regions, slivers
// that cross most cutting planes, a deep tree whose cells are cut by many
// planes, and a domain with a fixed component (the pitch reference of
// paper-case3 is constant, so lb = ub there and the cells are flat in it).
TEST(ExplicitEquivalence, DeepTreeOfABudgetedTableHidesNoRegion) {
  const Built b = Build("paper-case3", 5, 2000);
  const regions::Table& t = b.table;
  ASSERT_EQ(t.num_regions(), 2000);
  int fixed = 0;
  for (int i = 0; i < t.parameter_dim; ++i) fixed += !(t.domain_ub[i] > t.domain_lb[i]);
  EXPECT_GE(fixed, 1);
  EXPECT_GE(t.tree_depth, 10);
  ExpectTreeFindsEveryCoveredPoint(t, 20000, 13);
  ExpectPackedLocatorMatches(t, 5000, 14);
  ExpectInteriorBallsHold(t, 5000, 15);
  ExpectLowerEndsHold(t, 2000, 16);
}

// Closed loop: explicit and online control give the same trajectory.
TEST(ExplicitEquivalence, ClosedLoopExplicitEqualsOnline) {
  offline::Scenario s = LoadScenario("paper-case2");
  s.mpc.horizon = 3;
  s.duration = 30;
  const Built b = Build("paper-case2", 3, 1000000);
  const offline::SimResult on = offline::SimulateOnline(s);
  const offline::SimResult ex = offline::SimulateExplicit(s, b.table);
  ASSERT_EQ(on.samples.size(), ex.samples.size());
  double worst = 0;
  long hits = 0;
  for (std::size_t k = 0; k < on.samples.size(); ++k) {
    worst = std::max(worst, (on.samples[k].x - ex.samples[k].x).cwiseAbs().maxCoeff());
    worst = std::max(worst, (on.samples[k].u - ex.samples[k].u).cwiseAbs().maxCoeff());
    hits += ex.samples[k].control.status == online::ControlStatus::kRegion;
  }
  std::printf("closed loop N=3: max trajectory difference %.2e, hit rate %.4f\n", worst,
              double(hits) / ex.samples.size());
  EXPECT_LE(worst, 1e-7);
  EXPECT_GT(hits, 0);
  // Sample after sample (Evaluate), a region answer is a region holding
  // theta with the law the tree lookup gives there; most samples stay in
  // the previous region's interior ball (no row read).
  online::ExplicitController ctl;
  ASSERT_TRUE(ctl.Setup(b.table));
  ctl.Reset(on.samples.front().sigma);
  long in_ball = 0, in_region = 0;
  Eigen::VectorXd law(b.table.law_dim), law_tree(b.table.law_dim);
  for (const offline::SimSample& smp : on.samples) {
    const online::ControlOutput o = ctl.Evaluate(smp.x, smp.sigma, smp.r);
    if (o.status != online::ControlStatus::kRegion) continue;
    ++in_region;
    in_ball += ctl.last_locate().halfspace_tests == 0;
    const Eigen::VectorXd& th = ctl.theta();
    ASSERT_TRUE(online::InRegion(b.table, o.region, th.data()));
    const online::LocateResult tree = online::Locate(b.table, th.data());
    ASSERT_GE(tree.region, 0);
    online::EvaluateLaw(b.table, b.table.region_law[o.region], th.data(), law.data());
    online::EvaluateLaw(b.table, tree.law, th.data(), law_tree.data());
    EXPECT_LE((law - law_tree).head(2).cwiseAbs().maxCoeff(), 1e-9);
  }
  std::printf("controller sample after sample: %ld region answers, %ld from the interior ball\n",
              in_region, in_ball);
  EXPECT_GT(in_ball, in_region / 2);
}

TEST(ExplicitEquivalence, NanMeasurementGivesSafeInputAndKeepsIntegrator) {
  const Built b = Build("paper-case1", 2, 1000000);
  online::ExplicitController ex;
  ASSERT_TRUE(ex.Setup(b.table));
  const Eigen::Vector2d sigma0 = ex.sigma();
  Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(b.table.controller.x_e.data(), 6);
  x(3) = std::numeric_limits<double>::quiet_NaN();
  const online::ControlOutput o = ex.Step(x, Eigen::Vector2d(0.4, 1.0));
  EXPECT_EQ(o.status, online::ControlStatus::kBadInput);
  EXPECT_TRUE(o.u.allFinite());
  EXPECT_TRUE((o.u.array().abs() <= 2.5).all());
  EXPECT_EQ(ex.sigma(), sigma0);
  const online::ControlOutput inf = ex.Step(Eigen::VectorXd::Zero(6), Eigen::Vector2d(INFINITY, 0));
  EXPECT_EQ(inf.status, online::ControlStatus::kBadInput);
  EXPECT_EQ(ex.sigma(), sigma0);
}

}  // namespace
}  // namespace empc
