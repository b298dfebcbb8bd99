// SPDX-License-Identifier: MIT
// The mp-QP solver's dense LP (offline/src/mpqp_lp.h, private): its answers
// checked by LP duality, outside the LP's own bookkeeping.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <string>

#include "mpqp_kernels.h"
#include "mpqp_lp.h"
#include "support/sanitized.h"

namespace empc::offline::internal {
namespace {

// A Chebyshev LP on which the LP once stopped "optimal" off its vertex:
// the rows of a paper-case3 N = 5 region (empc certify, RegionsFromTable:
// normalised free coordinates, unit rows), started at the box centre. Its
// direction had lost orthogonality to the working rows (|p| ~ 1e-10 |c|,
// steps ~1e10) and the radius came out -2.0e-7; the region's true radius
// is about +5.4e-7. File: m d, then per row "enabled h g_1 .. g_d".
TEST(MpqpLp, ChebyshevLpEndsAtAVertexItsMultipliersCertify) {
  std::ifstream in(std::string(EMPC_TEST_DATA_DIR) + "/chebyshev_lp_drift.txt");
  ASSERT_TRUE(in.good());
  int m = 0, d = 0;
  in >> m >> d;
  ASSERT_GT(m, 0);
  Eigen::MatrixXd G(m, d);
  Eigen::VectorXd h(m);
  std::vector<char> enabled(m);
  for (int i = 0; i < m; ++i) {
    int e = 0;
    in >> e >> h(i);
    enabled[i] = static_cast<char>(e);
    for (int c = 0; c < d; ++c) in >> G(i, c);
  }
  ASSERT_TRUE(in.good());
  ActiveSetLp lp;
  Eigen::MatrixXd Gext;
  Eigen::VectorXd hext, centre;
  std::vector<char> en_ext;
  ActiveSetLpStatus status;
  const double r = ChebyshevBall(lp, G, h, enabled, Eigen::VectorXd::Zero(d), 1.0, &centre, &Gext,
                                 &hext, &en_ext, nullptr, &status);
  ASSERT_EQ(status, ActiveSetLpStatus::kOptimal);
  EXPECT_GT(r, 5e-7);
  // Duality: the working rows of the extended LP (g_i, 1)'(x, r) <= h_i
  // are tight at (centre, r), and e_r = sum mu_i (g_i, 1) with mu >= 0, so
  // no feasible point has a larger r.
  const std::vector<int>& work = lp.working_rows();
  ASSERT_EQ(static_cast<int>(work.size()), d + 1);
  Eigen::VectorXd x(d + 1);
  x << centre, r;
  Eigen::MatrixXd W(d + 1, d + 1);
  for (int k = 0; k <= d; ++k) {
    W.row(k) = Gext.row(work[k]);
    EXPECT_LE(std::abs(hext(work[k]) - Gext.row(work[k]).dot(x)), 1e-12) << "working row " << work[k];
  }
  Eigen::VectorXd e = Eigen::VectorXd::Zero(d + 1);
  e(d) = 1;
  const Eigen::VectorXd mu = W.transpose().fullPivLu().solve(e);
  EXPECT_LE((W.transpose() * mu - e).norm(), 1e-12);
  EXPECT_GE(mu.minCoeff(), -1e-12);
  // And every enabled row holds at the centre with room r.
  for (int i = 0; i < m; ++i) {
    if (enabled[i]) {
      EXPECT_GE(h(i) - G.row(i).dot(centre), r - 1e-15) << "row " << i;
    }
  }
}

// A warm start from a kept vertex (Maximize's `start`: the vertex's rows
// and factor) and its fallback: on the cube |x_i| <= 1,
// max (1, 1, -1)'x is 3 at (1, 1, -1), whether the LP starts at the
// vertex (1, 1, 1) of an earlier LP, with that vertex's working rows, or
// at a point where those rows are not tight (then it starts with none).
TEST(MpqpLp, StartFromAKeptVertexAndItsFallback) {
  const int d = 3;
  Eigen::MatrixXd G(2 * d, d);
  G << Eigen::MatrixXd::Identity(d, d), -Eigen::MatrixXd::Identity(d, d);
  const Eigen::VectorXd h = Eigen::VectorXd::Ones(2 * d);
  const std::vector<char> enabled(2 * d, 1);
  const double inf = std::numeric_limits<double>::infinity();
  ActiveSetLp lp;
  VertexCache cache;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(d);
  ASSERT_EQ(lp.Maximize(G, h, enabled, Eigen::Vector3d(1, 1, 1), x, inf), ActiveSetLpStatus::kOptimal);
  ASSERT_LE((x - Eigen::Vector3d(1, 1, 1)).norm(), 1e-14);
  cache.Add(lp, x);
  const Eigen::Vector3d c(1, 1, -1);
  double value;
  const VertexCache::Vertex* v = cache.Best(c, &value);
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(cache.Find(c), nullptr);  // (1, 1, 1) is not optimal for c
  // From the vertex: one multiplier to drop, one row to add.
  x = v->x;
  ASSERT_EQ(lp.Maximize(G, h, enabled, c, x, inf, 0, v), ActiveSetLpStatus::kOptimal);
  EXPECT_LE((x - Eigen::Vector3d(1, 1, -1)).norm(), 1e-14);
  const int warm_iterations = lp.iterations();
  // The same factor at the origin, where none of its rows is tight.
  x.setZero();
  ASSERT_EQ(lp.Maximize(G, h, enabled, c, x, inf, 0, v), ActiveSetLpStatus::kOptimal);
  EXPECT_LE((x - Eigen::Vector3d(1, 1, -1)).norm(), 1e-14);
  EXPECT_LT(warm_iterations, lp.iterations());
}

// The LP pivots on B = Aw^-1 at vertices (a rank-one update per pivot,
// formed afresh when an LP starts at or reaches a vertex). Chains of LPs
// warm-started from kept vertices, as the redundancy tests run them, on
// degenerate rows: the cube |x_i| <= 1 plus random rows through its
// vertices (d + 1 and more tight rows there) and duplicated rows, for
// random objectives and for rows' normals (optima on faces). Every optimum
// is certified by duality outside the LP's bookkeeping: feasible, its
// working rows tight and c = W'mu with mu >= 0; so is every vertex the
// cache answers with, without an LP.
TEST(MpqpLp, WarmStartedChainsOnDegenerateRowsEndCertified) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n01;
  std::uniform_int_distribution<int> coin(0, 1);
  const double inf = std::numeric_limits<double>::infinity();
  ActiveSetLp lp;
  int warm_starts = 0, cache_answers = 0;
  for (int d : {2, 3, 5, 9, 10, 13, 20}) {
    const int extra = 3 * d, dup = d;
    const int m = 2 * d + extra + dup;
    Eigen::MatrixXd G(m, d);
    Eigen::VectorXd h(m);
    G.topRows(d) = Eigen::MatrixXd::Identity(d, d);
    G.middleRows(d, d) = -Eigen::MatrixXd::Identity(d, d);
    h.head(2 * d).setOnes();
    for (int i = 2 * d; i < 2 * d + extra; ++i) {
      Eigen::VectorXd v(d), a(d);
      for (int j = 0; j < d; ++j) v(j) = coin(rng) ? 1.0 : -1.0;
      for (int j = 0; j < d; ++j) a(j) = n01(rng) + 0.5 * v(j);
      a.normalize();
      if (a.dot(v) < 0) a = -a;
      G.row(i) = a.transpose();
      h(i) = a.dot(v);  // through the cube's vertex v
    }
    for (int i = 2 * d + extra; i < m; ++i) {  // duplicates of earlier rows
      const int src = std::uniform_int_distribution<int>(0, 2 * d + extra - 1)(rng);
      G.row(i) = G.row(src);
      h(i) = h(src);
    }
    const std::vector<char> enabled(m, 1);
    VertexCache cache;
    const auto certify = [&](const Eigen::VectorXd& c, const Eigen::VectorXd& x,
                             const std::vector<int>& work, const char* what) {
      EXPECT_LE((G * x - h).maxCoeff(), 1e-11) << what << ", d = " << d;
      // (an optimum on a face, c in the span of fewer rows, has fewer)
      const int nw = static_cast<int>(work.size());
      ASSERT_LE(nw, d) << what << ", d = " << d;
      Eigen::MatrixXd W(nw, d);
      for (int k = 0; k < nw; ++k) {
        W.row(k) = G.row(work[k]);
        EXPECT_LE(std::abs(h(work[k]) - G.row(work[k]).dot(x)), 1e-11) << what << ", d = " << d;
      }
      const Eigen::VectorXd mu = W.transpose().fullPivLu().solve(c);
      EXPECT_LE((W.transpose() * mu - c).norm(), 1e-9 * (1 + c.norm())) << what << ", d = " << d;
      EXPECT_GE(mu.minCoeff(), -1e-10 * (1 + c.norm())) << what << ", d = " << d;
    };
    for (int trial = 0; trial < 60; ++trial) {
      Eigen::VectorXd c(d);
      for (int j = 0; j < d; ++j) c(j) = n01(rng);
      if (trial % 3 == 0) c = G.row(std::uniform_int_distribution<int>(0, m - 1)(rng)).transpose();
      if (const Eigen::VectorXd* v = cache.Find(c)) {
        ++cache_answers;
        // (Find moved it to the front: Best over c finds it or one as good.)
        double value;
        const VertexCache::Vertex* b = cache.Best(c, &value);
        ASSERT_NE(b, nullptr);
        EXPECT_LE(std::abs(value - c.dot(*v)), 1e-9 * (1 + c.norm()));
        certify(c, b->x, b->rows, "cached vertex");
        // Its B (formed when its LP started, then updated at every pivot)
        // is still Aw^-1.
        Eigen::MatrixXd W(d, d);
        for (int k = 0; k < d; ++k) W.row(k) = G.row(b->rows[k]);
        EXPECT_LE((W * b->B - Eigen::MatrixXd::Identity(d, d)).cwiseAbs().maxCoeff(), 1e-9)
            << "d = " << d;
        continue;
      }
      double value;
      const VertexCache::Vertex* best = cache.Best(c, &value);
      Eigen::VectorXd x = best ? best->x : Eigen::VectorXd::Zero(d);
      warm_starts += best != nullptr;
      ASSERT_EQ(lp.Maximize(G, h, enabled, c, x, inf, 0, best), ActiveSetLpStatus::kOptimal)
          << "d = " << d << ", trial " << trial;
      certify(c, x, lp.working_rows(), "LP optimum");
      cache.Add(lp, x);
    }
  }
  EXPECT_GT(warm_starts, 100);  // the chains did run from kept vertices
  EXPECT_GT(cache_answers, 0);
}

// The kernels (mpqp_kernels.h; the CPU's clone) against plain references.
TEST(MpqpKernels, MatVecIsTheProductWithAnyLeadingDimension) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n01;
  for (int m : {1, 3, 4, 5, 17, 85}) {
    for (int d : {1, 2, 10, 11}) {
      Eigen::MatrixXd big(m + 5, d);
      for (int i = 0; i < big.size(); ++i) big.data()[i] = n01(rng);
      Eigen::VectorXd x(d);
      for (int i = 0; i < d; ++i) x(i) = n01(rng);
      Eigen::VectorXd y(m);
      MatVec(big.data() + 2, big.rows(), m, d, x.data(), y.data());  // rows 2 .. m + 1
      const Eigen::VectorXd ref = big.middleRows(2, m) * x;
      EXPECT_LE((y - ref).lpNorm<Eigen::Infinity>(), 1e-13 * (1 + ref.lpNorm<Eigen::Infinity>()))
          << m << " x " << d;
    }
  }
}

// Bit for bit the column-by-column loop y_i = 0 + g_i0 x_0 + g_i1 x_1 + ...
// (fused multiply-adds in the x86-64-v3 clone, which the CPU runs when it
// has them; separate roundings in the baseline one): the mp-QP's
// partitions do not change with the kernel's blocking. A property of the
// Release build: the sanitized pass compiles at -O1, where GCC fuses
// fewer of the multiply-adds (there this test failed on a 1 x 11 product).
TEST(MpqpKernels, MatVecRoundsAsTheColumnLoop) {
  if (empc::testing::kSanitized) GTEST_SKIP() << "-O1: other fused multiply-adds";
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__)
  const bool fused = __builtin_cpu_supports("x86-64-v3");
#else
  const bool fused = false;
#endif
  std::mt19937 rng(9);
  std::normal_distribution<double> n01;
  long compared = 0;
  for (int m = 1; m <= 40; ++m) {
    for (int d : {1, 3, 10, 11}) {
      Eigen::MatrixXd big(m + 3, d);
      for (int i = 0; i < big.size(); ++i) big.data()[i] = n01(rng);
      Eigen::VectorXd x(d), y(m), ref = Eigen::VectorXd::Zero(m);
      for (int i = 0; i < d; ++i) x(i) = n01(rng);
      MatVec(big.data() + 1, big.rows(), m, d, x.data(), y.data());  // rows 1 .. m
      for (int j = 0; j < d; ++j)
        for (int i = 0; i < m; ++i) {
          const double a = big(i + 1, j);
          ref(i) = fused ? std::fma(a, x(j), ref(i)) : ref(i) + a * x(j);
        }
      for (int i = 0; i < m; ++i, ++compared)
        ASSERT_EQ(y(i), ref(i)) << m << " x " << d << ", row " << i;
    }
  }
  EXPECT_EQ(compared, 4 * 820);
}

// The ratio test's reference: the division-free scan over the rows that
// can block, in index order.
int RatioTestReference(const Eigen::VectorXd& g, const Eigen::VectorXd& s,
                       const std::vector<char>& en, const std::vector<char>& work, double thr) {
  double best_s = 1.0, best_g = 0.0;
  int best = -1;
  for (int i = 0; i < g.size(); ++i) {
    if (g(i) <= thr || !en[i] || work[i]) continue;
    if (s(i) * best_g < best_s * g(i)) {
      best_s = s(i);
      best_g = g(i);
      best = i;
    }
  }
  return best;
}

// RatioTest picks the reference scan's row, also among ratios that agree to
// a few ulps or lie just beyond its cut (the full scan's path), exact zeros,
// rows at the threshold, a ratio that overflows and NaN.
TEST(MpqpKernels, RatioTestIsTheSequentialScan) {
  std::mt19937 rng(13);
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u01(0, 1);
  int found = 0, near = 0, none = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const int m = 1 + trial % 45;
    Eigen::VectorXd g(m), s(m);
    std::vector<char> en(m), work(m);
    const double base = u01(rng);
    for (int i = 0; i < m; ++i) {
      g(i) = trial % 9 == 0 ? -std::abs(n01(rng)) : n01(rng);
      switch (trial % 4) {
        case 0: s(i) = u01(rng); break;
        case 1: s(i) = std::floor(3 * u01(rng)); break;  // exact zeros and ties
        case 2: s(i) = base * g(i) * (1 + 1e-15 * std::floor(8 * u01(rng))); break;  // ulps apart
        default: s(i) = base * g(i) * (1 + 2e-9 * u01(rng) * (u01(rng) < 0.3)); break;  // near the cut
      }
      s(i) = std::abs(s(i));
      if (trial % 97 == 0 && i == m / 2) s(i) = std::numeric_limits<double>::quiet_NaN();
      if (trial % 89 == 0 && i == m - 1) s(i) = 1e-310;  // a subnormal slack
      en[i] = u01(rng) < 0.85;
      work[i] = u01(rng) < 0.1;
    }
    const double thr = trial % 3 == 0 ? 0.0 : 1e-3;
    if (trial % 11 == 0) {  // a row exactly at the threshold (never blocks) with the least slack
      g(0) = thr;
      s(0) = 0.0;
      en[0] = 1;
      work[0] = 0;
    }
    if (trial % 83 == 0) {  // a ratio beyond the doubles, the only row that can block
      for (int i = 0; i < m; ++i) en[i] = 0;
      g(m - 1) = std::max(thr, 1e-300) * 2;
      s(m - 1) = 1e300;
      en[m - 1] = 1;
      work[m - 1] = 0;
    }
    std::vector<double> scratch(m);
    const int want = RatioTestReference(g, s, en, work, thr);
    const int got = RatioTest(g.data(), s.data(), en.data(), work.data(), m, thr, scratch.data());
    ASSERT_EQ(got, want) << "trial " << trial;
    ++(want < 0 ? none : trial % 4 == 3 ? near : found);
  }
  EXPECT_GT(found, 10000);  // every kind of row set met
  EXPECT_GT(near, 3000);  // (row sets with ratios up to 2e-9 apart)
  EXPECT_GT(none, 500);
}

// The unique smallest slack_i / g_i over the admitted rows with g_i > 1e-12,
// or -1 on a tie within 1e-7 relative + 1e-12 or no such row.
int FirstHitReference(const Eigen::VectorXd& g, const Eigen::VectorXd& s, const std::vector<char>* en,
                      int also, double* t1) {
  const double inf = std::numeric_limits<double>::infinity();
  double a = inf, b = inf;
  int best = -1;
  for (int i = 0; i < g.size(); ++i) {
    if (!(g(i) > 1e-12) || (en && !(*en)[i] && i != also)) continue;
    const double t = s(i) / g(i);
    if (t < a) {
      b = a;
      a = t;
      best = i;
    } else if (t < b) {
      b = t;
    }
  }
  *t1 = a;
  return b > a * (1 + 1e-7) + 1e-12 ? best : -1;
}

TEST(MpqpKernels, FirstHitIsTheUniqueSmallestRatio) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u01(0, 1);
  int hits = 0, ties = 0, none = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int r = 1 + trial % 40;
    Eigen::VectorXd g(r), s(r);
    std::vector<char> en(r);
    for (int i = 0; i < r; ++i) {
      g(i) = trial % 7 == 0 ? -std::abs(n01(rng)) : n01(rng);  // some rays hit nothing
      s(i) = trial % 5 == 0 ? std::floor(4 * u01(rng)) : u01(rng);  // some exact ties
      en[i] = u01(rng) < 0.7;
    }
    const int also = trial % 3 == 0 ? -1 : static_cast<int>(u01(rng) * r);
    const std::vector<char>* mask = trial % 2 ? &en : nullptr;
    double t_ref, t;
    const int want = FirstHitReference(g, s, mask, also, &t_ref);
    std::vector<double> scratch(r + 3);
    const int got = FirstHit(g.data(), s.data(), r, mask ? en.data() : nullptr, also, scratch.data(), &t);
    ASSERT_EQ(got, want) << "trial " << trial;
    if (want >= 0) {
      EXPECT_EQ(t, t_ref) << "trial " << trial;
      ++hits;
    } else {
      ++(std::isinf(t_ref) ? none : ties);
    }
  }
  EXPECT_GT(hits, 1000);  // every outcome met
  EXPECT_GT(ties, 50);
  EXPECT_GT(none, 50);
}

// LPs in every dimension 1 .. 20, so every path of the projection (v in
// 1 .. 4 vector registers, or memory beyond 16) and the zero column that
// pads U: max c'x over a box and random cuts through its inside, from the
// origin, checked by duality as above.
TEST(MpqpKernels, LpOptimaInEveryDimensionAreCertifiedByTheirMultipliers) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n01;
  ActiveSetLp lp;  // one LP object across dimensions, as a workspace's
  for (int d = 1; d <= 20; ++d) {
    const int m = 2 * d + 3 * d;
    Eigen::MatrixXd G(m, d);
    Eigen::VectorXd h(m);
    G.topRows(d) = Eigen::MatrixXd::Identity(d, d);
    G.middleRows(d, d) = -Eigen::MatrixXd::Identity(d, d);
    h.head(2 * d).setOnes();
    for (int i = 2 * d; i < m; ++i) {
      for (int j = 0; j < d; ++j) G(i, j) = n01(rng);
      G.row(i).normalize();
      h(i) = 0.2 + 0.5 * std::abs(n01(rng));  // the origin stays inside
    }
    Eigen::VectorXd c(d);
    for (int j = 0; j < d; ++j) c(j) = n01(rng);
    const std::vector<char> enabled(m, 1);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(d);
    ASSERT_EQ(lp.Maximize(G, h, enabled, c, x, std::numeric_limits<double>::infinity()),
              ActiveSetLpStatus::kOptimal)
        << "d = " << d;
    const std::vector<int>& work = lp.working_rows();
    ASSERT_EQ(static_cast<int>(work.size()), d) << "d = " << d;
    Eigen::MatrixXd W(d, d);
    for (int k = 0; k < d; ++k) {
      W.row(k) = G.row(work[k]);
      EXPECT_LE(std::abs(h(work[k]) - G.row(work[k]).dot(x)), 1e-12) << "d = " << d;
    }
    const Eigen::VectorXd mu = W.transpose().fullPivLu().solve(c);
    EXPECT_LE((W.transpose() * mu - c).norm(), 1e-10 * (1 + c.norm())) << "d = " << d;
    EXPECT_GE(mu.minCoeff(), -1e-12) << "d = " << d;
    EXPECT_LE((G * x - h).maxCoeff(), 1e-12) << "d = " << d;  // feasible
  }
}

}  // namespace
}  // namespace empc::offline::internal
