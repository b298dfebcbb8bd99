// SPDX-License-Identifier: MIT
// Hand-made cases for the dense dual active-set QP solver, plus the
// allocation-free proof (this target defines EIGEN_RUNTIME_NO_MALLOC and
// compiles the solver sources itself).
#include "empc/online/active_set_qp.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "online/qp_test_util.h"
#include "support/malloc_counter.h"

namespace empc::online {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
constexpr double kBig = 1e30;

VectorXd Vec(std::initializer_list<double> v) {
  VectorXd x(static_cast<int>(v.size()));
  int i = 0;
  for (double a : v) x(i++) = a;
  return x;
}

void ExpectKkt(const ActiveSetQp& qp, const MatrixXd& H, const VectorXd& f, const MatrixXd& A,
               const VectorXd& lb, const VectorXd& ub, double tol = 1e-10) {
  const auto r = test::ComputeKkt(H, f, A, lb, ub, qp.solution(), qp.multipliers());
  EXPECT_LE(r.Max(), tol) << "stat " << r.stationarity << " primal " << r.primal << " dual "
                          << r.dual_sign << " compl " << r.complementarity;
}

TEST(online_ActiveSetQp, StatusNames) {
  EXPECT_STREQ(ToString(QpStatus::kOptimal), "optimal");
  EXPECT_STREQ(ToString(QpStatus::kOptimalSoft), "optimal_soft");
  EXPECT_STREQ(ToString(QpStatus::kInfeasible), "infeasible");
  EXPECT_STREQ(ToString(QpStatus::kMaxIterations), "max_iterations");
  EXPECT_STREQ(ToString(QpStatus::kBadInput), "bad_input");
  EXPECT_STREQ(ToString(QpStatus::kNotSetUp), "not_set_up");
  EXPECT_STREQ(ToString(QpStatus::kInaccurate), "inaccurate");
}

TEST(online_ActiveSetQp, OptionsValidate) {
  QpOptions o;
  EXPECT_EQ(o.Validate(), "");
  o.max_iterations = 0;
  EXPECT_NE(o.Validate().find("max_iterations"), std::string::npos);
  o = QpOptions{};
  o.soft_penalty = -1;
  EXPECT_NE(o.Validate().find("soft_penalty"), std::string::npos);
}

TEST(online_ActiveSetQp, SetupRejectsBadData) {
  ActiveSetQp qp;
  std::string err;
  EXPECT_FALSE(qp.Setup(MatrixXd::Identity(2, 2), MatrixXd::Ones(1, 3), {}, {}, &err));
  EXPECT_FALSE(err.empty());
  MatrixXd notspd(2, 2);
  notspd << 1, 2, 2, 1;
  EXPECT_FALSE(qp.Setup(notspd, MatrixXd::Ones(1, 2), {}, {}, &err));
  MatrixXd nan = MatrixXd::Identity(2, 2);
  nan(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(qp.Setup(nan, MatrixXd::Ones(1, 2), {}, {}, &err));
  EXPECT_FALSE(qp.Setup(MatrixXd::Identity(2, 2), MatrixXd::Ones(1, 2), {1, 0}, {}, &err));
  QpOptions bad;
  bad.primal_tolerance = 0;
  EXPECT_FALSE(qp.Setup(MatrixXd::Identity(2, 2), MatrixXd::Ones(1, 2), {}, bad, &err));
  EXPECT_NE(err.find("primal_tolerance"), std::string::npos);
}

TEST(online_ActiveSetQp, NotSetUpAndBadInput) {
  ActiveSetQp qp;
  EXPECT_EQ(qp.Solve(Vec({1, 2}), Vec({0}), Vec({1})), QpStatus::kNotSetUp);
  ASSERT_TRUE(qp.Setup(MatrixXd::Identity(2, 2), MatrixXd::Ones(1, 2), {}));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(qp.Solve(Vec({nan, 0}), Vec({0}), Vec({1})), QpStatus::kBadInput);
  EXPECT_EQ(qp.Solve(Vec({inf, 0}), Vec({0}), Vec({1})), QpStatus::kBadInput);
  EXPECT_EQ(qp.Solve(Vec({0, 0}), Vec({nan}), Vec({1})), QpStatus::kBadInput);
  EXPECT_EQ(qp.Solve(Vec({0, 0}), Vec({2}), Vec({1})), QpStatus::kBadInput);
  EXPECT_EQ(qp.Solve(Vec({0, 0, 0}), Vec({0}), Vec({1})), QpStatus::kBadInput);
  // Infinite bounds are absent sides, not bad input.
  EXPECT_EQ(qp.Solve(Vec({1, 1}), Vec({-inf}), Vec({inf})), QpStatus::kOptimal);
  EXPECT_TRUE(qp.solution().isApprox(Vec({-1, -1})));
}

TEST(online_ActiveSetQp, Unconstrained) {
  MatrixXd H(2, 2);
  H << 4, 1, 1, 3;
  const VectorXd f = Vec({1, -2});
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(H, MatrixXd(0, 2), {}));
  ASSERT_EQ(qp.Solve(f, VectorXd(0), VectorXd(0)), QpStatus::kOptimal);
  const VectorXd z = -H.ldlt().solve(f);
  EXPECT_LE((qp.solution() - z).norm(), 1e-14);
  EXPECT_EQ(qp.iterations(), 0);
  EXPECT_EQ(qp.working_set_size(), 0);
}

TEST(online_ActiveSetQp, OneActiveBound) {
  // min 1/2|z|^2 - z1 - z2  s.t. z1 <= 0.5 (z2 free, both sides of row 1 absent)
  MatrixXd A(2, 2);
  A << 1, 0, 0, 1;
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(MatrixXd::Identity(2, 2), A, {}));
  const VectorXd f = Vec({-1, -1}), lb = Vec({-kBig, -kBig}), ub = Vec({0.5, kBig});
  ASSERT_EQ(qp.Solve(f, lb, ub), QpStatus::kOptimal);
  EXPECT_NEAR(qp.solution()(0), 0.5, 1e-15);
  EXPECT_NEAR(qp.solution()(1), 1.0, 1e-15);
  EXPECT_NEAR(qp.multipliers()(0), 0.5, 1e-15);
  EXPECT_EQ(qp.multipliers()(1), 0.0);
  ASSERT_EQ(qp.working_set_size(), 1);
  EXPECT_EQ(qp.working_set_row(0), 0);
  EXPECT_EQ(qp.working_set_side(0), 1);
  ExpectKkt(qp, MatrixXd::Identity(2, 2), f, A, lb, ub);
  // Lower side.
  const VectorXd f2 = Vec({3, 0}), lb2 = Vec({-1, -kBig});
  ASSERT_EQ(qp.Solve(f2, lb2, ub), QpStatus::kOptimal);
  EXPECT_NEAR(qp.solution()(0), -1.0, 1e-15);
  EXPECT_NEAR(qp.multipliers()(0), -2.0, 1e-14);
  ExpectKkt(qp, MatrixXd::Identity(2, 2), f2, A, lb2, ub);
}

TEST(online_ActiveSetQp, EqualityRows) {
  // min 1/2|z|^2  s.t. z1 + z2 + z3 = 3, z1 - z3 = 1 (multipliers of any sign).
  MatrixXd A(2, 3);
  A << 1, 1, 1, 1, 0, -1;
  const MatrixXd H = MatrixXd::Identity(3, 3);
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(H, A, {}));
  const VectorXd f = Vec({0, 0, 5}), b = Vec({3, 1});
  ASSERT_EQ(qp.Solve(f, b, b), QpStatus::kOptimal);
  // Exact: z = -f - A'y, A z = b.
  const MatrixXd AAt = A * A.transpose();
  const VectorXd y = AAt.ldlt().solve(-b - A * f);
  const VectorXd z = -f - A.transpose() * y;
  EXPECT_LE((qp.solution() - z).norm(), 1e-13);
  EXPECT_LE((qp.multipliers() - y).norm(), 1e-12);
  EXPECT_TRUE(y(0) < 0 || y(1) < 0 || y(0) > 0);
  ExpectKkt(qp, H, f, A, b, b);
}

TEST(online_ActiveSetQp, InfeasibleHardRows) {
  // z1 >= 1 and z1 + 0*z2 <= 0 (two rows).
  MatrixXd A(2, 2);
  A << 1, 0, 2, 0;
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(MatrixXd::Identity(2, 2), A, {}));
  EXPECT_EQ(qp.Solve(Vec({0, 0}), Vec({1, -kBig}), Vec({kBig, 0})), QpStatus::kInfeasible);
  EXPECT_TRUE(qp.solution().allFinite());
  // Inconsistent equalities.
  ASSERT_TRUE(qp.Setup(MatrixXd::Identity(2, 2), A, {}));
  EXPECT_EQ(qp.Solve(Vec({0, 0}), Vec({1, 1}), Vec({1, 1})), QpStatus::kInfeasible);
  // With soft rows present but the hard rows alone infeasible.
  MatrixXd A3(3, 2);
  A3 << 1, 0, 1, 0, 0, 1;
  ASSERT_TRUE(qp.Setup(MatrixXd::Identity(2, 2), A3, {0, 0, 1}));
  EXPECT_EQ(qp.Solve(Vec({0, 0}), Vec({1, -kBig, 0}), Vec({kBig, 0, 0})), QpStatus::kInfeasible);
}

TEST(online_ActiveSetQp, InfeasibleSoftRowsRelaxed) {
  // Hard: -1 <= z_i <= 1. Soft: z1 + z2 >= 3 (infeasible with the box).
  MatrixXd A(3, 2);
  A << 1, 0, 0, 1, 1e-5, 1e-5;  // badly scaled soft row
  const MatrixXd H = MatrixXd::Identity(2, 2);
  ActiveSetQp qp;
  QpOptions opt;
  ASSERT_TRUE(qp.Setup(H, A, {0, 0, 1}, opt));
  const VectorXd f = Vec({0, 0}), lb = Vec({-1, -1, 3e-5}), ub = Vec({1, 1, kBig});
  ASSERT_EQ(qp.Solve(f, lb, ub), QpStatus::kOptimalSoft);
  EXPECT_NEAR(qp.solution()(0), 1.0, 1e-12);
  EXPECT_NEAR(qp.solution()(1), 1.0, 1e-12);
  // Scaled row value (z1+z2)/sqrt2 = sqrt2, bound 3/sqrt2: slack = 1/sqrt2.
  EXPECT_NEAR(qp.slack(), 1.0 / std::sqrt(2.0), 1e-12);
  // Hard rows hold exactly.
  EXPECT_LE(qp.solution().cwiseAbs().maxCoeff(), 1.0);
  // Stationarity of the original z-part: Hz + f + A'y = 0.
  const VectorXd g = H * qp.solution() + f + A.transpose() * qp.multipliers();
  EXPECT_LE(g.norm(), 1e-9);
  // Feasible again -> hard optimum with zero slack, warm-started.
  ASSERT_EQ(qp.Solve(f, Vec({-1, -1, 1e-5}), ub), QpStatus::kOptimal);
  EXPECT_EQ(qp.slack(), 0.0);
  ExpectKkt(qp, H, f, A, Vec({-1, -1, 1e-5}), ub);
}

TEST(online_ActiveSetQp, WarmStartFromWrongWorkingSet) {
  std::mt19937 rng(7);
  const int n = 12, m = 30;
  const MatrixXd H = test::RandomSpd(n, 0.1, 10, rng);
  std::normal_distribution<double> nd;
  MatrixXd A(m, n);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = nd(rng);
  VectorXd f(n), lb(m), ub(m);
  for (int j = 0; j < n; ++j) f(j) = 5 * nd(rng);
  for (int i = 0; i < m; ++i) {
    lb(i) = -0.5 - std::abs(nd(rng));
    ub(i) = 0.5 + std::abs(nd(rng));
  }
  ActiveSetQp cold;
  ASSERT_TRUE(cold.Setup(H, A, {}));
  ASSERT_EQ(cold.Solve(f, lb, ub, false), QpStatus::kOptimal);
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(H, A, {}));
  // A wrong guess: many rows, both sides, duplicates, invalid entries.
  std::vector<int> rows;
  std::vector<signed char> sides;
  for (int i = 0; i < m; i += 2) {
    rows.push_back(i);
    sides.push_back(i % 4 == 0 ? 1 : -1);
  }
  rows.push_back(0);
  sides.push_back(-1);
  rows.push_back(m + 5);
  sides.push_back(1);
  qp.SetWorkingSet(rows.data(), sides.data(), static_cast<int>(rows.size()));
  ASSERT_EQ(qp.Solve(f, lb, ub, true), QpStatus::kOptimal);
  EXPECT_LE((qp.solution() - cold.solution()).lpNorm<Eigen::Infinity>(), 1e-10);
  ExpectKkt(qp, H, f, A, lb, ub);
  // Re-solve warm with the optimal set: no active-set changes needed.
  ASSERT_EQ(qp.Solve(f, lb, ub, true), QpStatus::kOptimal);
  EXPECT_EQ(qp.iterations(), 0);
  // A perturbed problem from the previous working set.
  const VectorXd f2 = f + 0.1 * VectorXd::Ones(n);
  ASSERT_EQ(qp.Solve(f2, lb, ub, true), QpStatus::kOptimal);
  ASSERT_EQ(cold.Solve(f2, lb, ub, false), QpStatus::kOptimal);
  EXPECT_LE((qp.solution() - cold.solution()).lpNorm<Eigen::Infinity>(), 1e-10);
}

TEST(online_ActiveSetQp, DegenerateDuplicatedRows) {
  // Row 0 duplicated (rows 1 and 2 are 1x and 3x copies), all active.
  MatrixXd A(4, 2);
  A << 1, 1, 1, 1, 3, 3, 1, -1;
  const MatrixXd H = MatrixXd::Identity(2, 2);
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(H, A, {}));
  const VectorXd f = Vec({-2, -2}), lb = Vec({-kBig, -kBig, -kBig, -kBig}),
                 ub = Vec({1, 1, 3, kBig});
  ASSERT_EQ(qp.Solve(f, lb, ub), QpStatus::kOptimal);
  EXPECT_NEAR(qp.solution()(0), 0.5, 1e-14);
  EXPECT_NEAR(qp.solution()(1), 0.5, 1e-14);
  ExpectKkt(qp, H, f, A, lb, ub);
  EXPECT_EQ(qp.working_set_size(), 1);
}

TEST(online_ActiveSetQp, MoreActiveRowsThanVariables) {
  // Vertex (1,1) of the box [-1,1]^2, plus rows z1+z2 <= 2, z1-z2 <= 0 and
  // 2z1 + z2 <= 3 all through that vertex: 5 active rows, 2 variables.
  MatrixXd A(5, 2);
  A << 1, 0, 0, 1, 1, 1, 1, -1, 2, 1;
  const MatrixXd H = MatrixXd::Identity(2, 2);
  const VectorXd lb = Vec({-1, -1, -kBig, -kBig, -kBig}), ub = Vec({1, 1, 2, 0, 3});
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(H, A, {}));
  for (const VectorXd& f : {Vec({-5, -5}), Vec({-5, -3}), Vec({-3, -5}), Vec({-2, -2.5})}) {
    ASSERT_EQ(qp.Solve(f, lb, ub), QpStatus::kOptimal);
    EXPECT_NEAR(qp.solution()(0), 1.0, 1e-14);
    EXPECT_NEAR(qp.solution()(1), 1.0, 1e-14);
    ExpectKkt(qp, H, f, A, lb, ub);
    EXPECT_LE(qp.working_set_size(), 2);
  }
}

TEST(online_ActiveSetQp, IterationCapReported) {
  std::mt19937 rng(3);
  const int n = 10;
  const MatrixXd H = test::RandomSpd(n, 0.5, 2, rng);
  const MatrixXd A = MatrixXd::Identity(n, n);
  const VectorXd f = 10 * VectorXd::Ones(n), lb = -VectorXd::Ones(n), ub = VectorXd::Ones(n);
  QpOptions opt;
  opt.max_iterations = 3;
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(H, A, {}, opt));
  EXPECT_EQ(qp.Solve(f, lb, ub, false), QpStatus::kMaxIterations);
  EXPECT_EQ(qp.iterations(), 3);
  EXPECT_TRUE(qp.solution().allFinite());
  // The default cap solves it; all ten bounds are active at the optimum.
  ASSERT_TRUE(qp.Setup(H, A, {}));
  ASSERT_EQ(qp.Solve(f, lb, ub, false), QpStatus::kOptimal);
  EXPECT_EQ(qp.working_set_size(), n);
  ExpectKkt(qp, H, f, A, lb, ub);
}

TEST(online_ActiveSetQp, ZeroRowsAreHarmlessOrInfeasible) {
  MatrixXd A = MatrixXd::Zero(2, 2);
  A(1, 0) = 1;
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(MatrixXd::Identity(2, 2), A, {}));
  EXPECT_EQ(qp.Solve(Vec({-3, 0}), Vec({-1, -1}), Vec({1, 1})), QpStatus::kOptimal);
  EXPECT_NEAR(qp.solution()(0), 1.0, 1e-15);
  EXPECT_EQ(qp.Solve(Vec({-3, 0}), Vec({0.5, -1}), Vec({1, 1})), QpStatus::kInfeasible);
}

// MPC-like problem used for the allocation test.
struct MpcLike {
  MatrixXd H, A;
  VectorXd f, lb, ub;
  std::vector<std::uint8_t> soft;
};

MpcLike MakeMpcLike(int n, std::mt19937& rng) {
  MpcLike p;
  std::normal_distribution<double> nd;
  p.H = test::RandomSpd(n, 0.05, 20, rng);
  const int m = 2 * n;
  p.A = MatrixXd::Zero(m, n);
  p.A.topRows(n).setIdentity();
  for (int i = n; i < m; ++i)
    for (int j = 0; j < n; ++j) p.A(i, j) = 1e-5 * nd(rng);
  p.f.resize(n);
  for (int j = 0; j < n; ++j) p.f(j) = 10 * nd(rng);
  p.lb.resize(m);
  p.ub.resize(m);
  for (int i = 0; i < n; ++i) {
    p.lb(i) = -1;
    p.ub(i) = 1;
  }
  for (int i = n; i < m; ++i) {
    p.lb(i) = -1e-5 * (1 + std::abs(nd(rng)));
    p.ub(i) = 1e-5 * (1 + std::abs(nd(rng)));
  }
  p.soft.assign(m, 0);
  for (int i = n; i < m; ++i) p.soft[i] = 1;
  return p;
}

TEST(online_ActiveSetQp, SolveIsAllocationFree) {
  std::mt19937 rng(11);
  MpcLike p = MakeMpcLike(40, rng);
  ActiveSetQp qp;
  ASSERT_TRUE(qp.Setup(p.H, p.A, p.soft));
  VectorXd f = p.f, lb = p.lb, ub = p.ub;
  VectorXd lb_inf = p.lb, ub_inf = p.ub;
  // Infeasible output rows for the soft path: ask a_i z >= 100 (|a_i z| small).
  for (int i = 40; i < 50; ++i) lb_inf(i) = 1e-2, ub_inf(i) = 1e30;
  std::vector<int> rows = {0, 1, 2, 45, 60};
  std::vector<signed char> sides = {1, -1, 1, -1, 1};
  int statuses[4] = {0, 0, 0, 0};
  std::size_t count = 0;
  {
    Eigen::internal::set_is_malloc_allowed(false);
    test::MallocCounterGuard guard;
    for (int rep = 0; rep < 20; ++rep) {
      f(rep % 40) += 0.3;
      QpStatus s1 = qp.Solve(f, lb, ub, true);
      QpStatus s2 = qp.Solve(f, lb, ub, false);
      QpStatus s3 = qp.Solve(f, lb_inf, ub_inf, true);
      qp.SetWorkingSet(rows.data(), sides.data(), static_cast<int>(rows.size()));
      QpStatus s4 = qp.Solve(f, lb, ub, true);
      statuses[0] += s1 == QpStatus::kOptimal;
      statuses[1] += s2 == QpStatus::kOptimal;
      statuses[2] += s3 == QpStatus::kOptimalSoft;
      statuses[3] += s4 == QpStatus::kOptimal;
      qp.ClearWorkingSet();
      (void)qp.solution();
      (void)qp.multipliers();
    }
    count = guard.count();
    Eigen::internal::set_is_malloc_allowed(true);
  }
  EXPECT_EQ(count, 0u);
  EXPECT_EQ(statuses[0], 20);
  EXPECT_EQ(statuses[1], 20);
  EXPECT_EQ(statuses[2], 20);
  EXPECT_EQ(statuses[3], 20);
  // The guard itself counts.
  {
    test::MallocCounterGuard guard;
    std::vector<int>* v = new std::vector<int>(3);
    delete v;
    EXPECT_GE(guard.count(), 2u);
  }
}

}  // namespace
}  // namespace empc::online
