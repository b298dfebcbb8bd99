// SPDX-License-Identifier: MIT
// The mp-QP solver's dense LP (offline/src/mpqp_lp.h, private): its answers
// checked by LP duality, outside the LP's own bookkeeping.
#include <gtest/gtest.h>

#include <fstream>
#include <limits>
#include <string>

#include "mpqp_lp.h"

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
  const VertexCache::Vertex* v = cache.Best(c);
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

}  // namespace
}  // namespace empc::offline::internal
