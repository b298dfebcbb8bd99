// SPDX-License-Identifier: MIT
// The mp-QP solver's dense LP (offline/src/mpqp_lp.h, private): its answers
// checked by LP duality, outside the LP's own bookkeeping.
#include <gtest/gtest.h>

#include <fstream>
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

}  // namespace
}  // namespace empc::offline::internal
