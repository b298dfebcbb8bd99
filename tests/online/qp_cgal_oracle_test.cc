// SPDX-License-Identifier: MIT
// Oracle test: the online dual active-set solver against CGAL's exact QP
// solver (exact arithmetic, CGAL::Gmpzf: every double converts exactly, so
// CGAL returns the exact optimum of the very same data).
//
// CGAL solves min x'Dx + c'x s.t. A x (<=,=,>=) b, l <= x <= u, and
// Quadratic_program::set_d(i, j, v) sets the entries of 2D. Our
// 1/2 z'Hz + f'z therefore maps to set_d(i, j, H(i,j)) (j <= i), c = f.
//
// Families: generic random, MPC-like (unit input-bound rows + dense output
// rows with norms ~1e-5), exactly degenerate integer problems (duplicated and
// dependent rows, vertices with more than n active rows, weakly active rows),
// infeasible hard problems and infeasible problems with soft rows (compared
// with CGAL on the explicit slack problem). The measured maxima are printed
// and recorded as test properties.
//
// The oracle checks itself: CGAL's auto-validation verifies the optimality
// certificate of every answer exactly. CGAL 5.5 has been seen to return an
// "optimal" point whose certificate is invalid (the first QP of paper-case3
// at N = 100: n = 200, m = 300; its point is feasible but its objective is
// 20.7 above ours, and H is well conditioned, lambda_min = 16, so it is not
// the optimum). Such an answer is not used as the reference; the test then
// requires our KKT residual <= 1e-9 and J(ours) <= J(CGAL's feasible point),
// and counts the case.
//
// EMPC_QP_ORACLE_SEED=<k> shifts all seeds (stress runs).
// Optional: EMPC_QP_BATCH=<file> (SPEC §6 "QP batch" format) adds a test
// that solves the samples of that batch with both solvers
// (EMPC_QP_BATCH_STRIDE=k: every k-th sample; EMPC_QP_BATCH_SOFT_FROM=i:
// rows >= i are soft).
#include <CGAL/Gmpzf.h>
#include <CGAL/QP_functions.h>
#include <CGAL/QP_models.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "empc/online/active_set_qp.h"
#include "online/qp_test_util.h"
#include "support/sanitized.h"

namespace empc::online {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
constexpr double kAbsent = 1e20;
constexpr double kBig = 1e30;

struct Problem {
  MatrixXd H, A;
  VectorXd f, lb, ub;
  std::vector<std::uint8_t> soft;
};

struct Exact {
  bool feasible = false;
  bool valid = true;  ///< CGAL's optimality certificate checked out (auto-validation)
  VectorXd z;
};

Exact SolveCgal(const MatrixXd& H, const VectorXd& f, const MatrixXd& A, const VectorXd& lb,
                const VectorXd& ub) {
  using Program = CGAL::Quadratic_program<double>;
  Program qp(CGAL::SMALLER, false, 0, false, 0);  // free variables
  const int n = static_cast<int>(H.rows());
  for (int i = 0; i < n; ++i) {
    qp.set_c(i, f(i));
    for (int j = 0; j <= i; ++j)
      if (H(i, j) != 0) qp.set_d(i, j, H(i, j));
  }
  int row = 0;
  for (int i = 0; i < A.rows(); ++i) {
    const bool has_lo = std::abs(lb(i)) < kAbsent, has_up = std::abs(ub(i)) < kAbsent;
    auto add = [&](double b, CGAL::Comparison_result rel) {
      for (int j = 0; j < n; ++j)
        if (A(i, j) != 0) qp.set_a(j, row, A(i, j));
      qp.set_b(row, b);
      qp.set_r(row, rel);
      ++row;
    };
    if (has_lo && has_up && lb(i) == ub(i)) {
      add(ub(i), CGAL::EQUAL);
    } else {
      if (has_up) add(ub(i), CGAL::SMALLER);
      if (has_lo) add(lb(i), CGAL::LARGER);
    }
  }
  // Make sure CGAL sees all n variables even if they appear nowhere else.
  for (int j = 0; j < n; ++j) qp.set_l(j, false, 0);
  CGAL::Quadratic_program_options options;
  options.set_auto_validation(true);
  const auto sol = CGAL::solve_quadratic_program(qp, CGAL::Gmpzf(), options);
  Exact e;
  e.feasible = !sol.is_infeasible();
  e.valid = sol.is_valid();
  EXPECT_FALSE(sol.is_unbounded());
  if (sol.is_optimal()) {
    e.z.resize(n);
    int j = 0;
    for (auto it = sol.variable_values_begin(); it != sol.variable_values_end(); ++it, ++j)
      e.z(j) = CGAL::to_double(*it);
  }
  return e;
}

// Maxima over all oracle comparisons of this process.
struct Stats {
  double max_z_err = 0, max_kkt = 0;
  // Conditioning diagnostics of the hard-feasible problems: the H-norm
  // distance |z - z*|_H = sqrt((z - z*)' H (z - z*)), the objective gap and
  // lambda_min(H) (|z - z*|_2 <= |z - z*|_H / sqrt(lambda_min(H))).
  double max_h_dist = 0, max_obj_gap = 0, min_eig_h = std::numeric_limits<double>::infinity();
  int optimal = 0, soft = 0, infeasible = 0;
  int cgal_invalid = 0;  ///< CGAL answers whose certificate failed validation
  int solves = 0, max_iterations = 0;
};
Stats& stats() {
  static Stats s;
  return s;
}

constexpr double kZTol = 1e-8;
constexpr double kKktTol = 1e-9;

// The explicit slack problem the solver solves when the hard QP is infeasible.
Problem SlackProblem(const Problem& p, const QpOptions& opt) {
  const int n = static_cast<int>(p.H.rows()), m = static_cast<int>(p.A.rows());
  std::vector<int> soft;
  for (int i = 0; i < m; ++i)
    if (!p.soft.empty() && p.soft[i]) soft.push_back(i);
  const int ns = static_cast<int>(soft.size());
  Problem s;
  s.H = MatrixXd::Zero(n + 1, n + 1);
  s.H.topLeftCorner(n, n) = p.H;
  s.H(n, n) = opt.soft_quadratic * opt.soft_penalty;
  s.f.resize(n + 1);
  s.f.head(n) = p.f;
  s.f(n) = opt.soft_penalty;
  s.A = MatrixXd::Zero(m + ns + 1, n + 1);
  s.A.topLeftCorner(m, n) = p.A;
  s.lb.resize(m + ns + 1);
  s.ub.resize(m + ns + 1);
  s.lb.head(m) = p.lb;
  s.ub.head(m) = p.ub;
  for (int k = 0; k < ns; ++k) {
    const int i = soft[k];
    const double nrm = p.A.row(i).norm();
    s.A.row(i).head(n) = p.A.row(i) / nrm;
    s.A(i, n) = -1;
    s.A.row(m + k).head(n) = p.A.row(i) / nrm;
    s.A(m + k, n) = 1;
    s.lb(i) = -kBig;
    s.ub(i) = std::abs(p.ub(i)) < kAbsent ? p.ub(i) / nrm : kBig;
    s.lb(m + k) = std::abs(p.lb(i)) < kAbsent ? p.lb(i) / nrm : -kBig;
    s.ub(m + k) = kBig;
  }
  s.A(m + ns, n) = 1;
  s.lb(m + ns) = 0;
  s.ub(m + ns) = kBig;
  return s;
}

// Solves p with our solver (cold, then warm from a perturbed working set)
// and with CGAL; checks status, z and the KKT residual.
void CheckAgainstCgal(const Problem& p, const std::string& label) {
  SCOPED_TRACE(label);
  QpOptions opt;
  ActiveSetQp qp;
  std::string err;
  ASSERT_TRUE(qp.Setup(p.H, p.A, p.soft, opt, &err)) << err;
  const Exact hard = SolveCgal(p.H, p.f, p.A, p.lb, p.ub);
  if (!hard.valid) {
    // The oracle failed: ours must still be a KKT point at least as good as
    // CGAL's point (which is feasible whenever CGAL reports optimal).
    ++stats().cgal_invalid;
    ASSERT_TRUE(hard.feasible && hard.z.size() == p.H.rows()) << "CGAL invalid and no point";
    ASSERT_EQ(qp.Solve(p.f, p.lb, p.ub, false), QpStatus::kOptimal);
    const auto kkt = test::ComputeKkt(p.H, p.f, p.A, p.lb, p.ub, qp.solution(), qp.multipliers());
    const auto J = [&](const VectorXd& z) { return 0.5 * z.dot(p.H * z) + p.f.dot(z); };
    EXPECT_LE(kkt.Max(), kKktTol);
    EXPECT_LE(J(qp.solution()), J(hard.z) + 1e-12 * std::abs(J(hard.z)));
    stats().max_kkt = std::max(stats().max_kkt, kkt.Max());
    std::printf("[oracle] %s: CGAL's certificate is invalid; ours: KKT %.2e, J(ours) - J(CGAL) = "
                "%.3e\n", label.c_str(), kkt.Max(), J(qp.solution()) - J(hard.z));
    return;
  }
  bool has_soft = false;
  for (auto s : p.soft) has_soft |= s != 0;

  for (int pass = 0; pass < 2; ++pass) {
    const QpStatus st = qp.Solve(p.f, p.lb, p.ub, pass == 1);
    ++stats().solves;
    stats().max_iterations = std::max(stats().max_iterations, qp.iterations());
    ASSERT_TRUE(qp.solution().allFinite());
    if (hard.feasible) {
      ASSERT_EQ(st, QpStatus::kOptimal) << ToString(st);
      const double zerr = (qp.solution() - hard.z).lpNorm<Eigen::Infinity>();
      const auto kkt = test::ComputeKkt(p.H, p.f, p.A, p.lb, p.ub, qp.solution(), qp.multipliers());
      stats().max_z_err = std::max(stats().max_z_err, zerr);
      stats().max_kkt = std::max(stats().max_kkt, kkt.Max());
      {
        const Eigen::VectorXd d = qp.solution() - hard.z;
        const auto J = [&](const Eigen::VectorXd& z) { return 0.5 * z.dot(p.H * z) + p.f.dot(z); };
        stats().max_h_dist = std::max(stats().max_h_dist, std::sqrt(std::max(0.0, d.dot(p.H * d))));
        stats().max_obj_gap = std::max(stats().max_obj_gap, std::abs(J(qp.solution()) - J(hard.z)));
        if (pass == 0)
          stats().min_eig_h = std::min(
              stats().min_eig_h, Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(p.H).eigenvalues()(0));
      }
      EXPECT_LE(zerr, kZTol);
      EXPECT_LE(kkt.Max(), kKktTol) << "stat " << kkt.stationarity << " primal " << kkt.primal
                                    << " dual " << kkt.dual_sign << " compl "
                                    << kkt.complementarity;
      if (pass == 0) ++stats().optimal;
    } else if (!has_soft) {
      EXPECT_EQ(st, QpStatus::kInfeasible) << ToString(st);
      if (pass == 0) ++stats().infeasible;
    } else {
      const Problem s = SlackProblem(p, opt);
      const Exact ex = SolveCgal(s.H, s.f, s.A, s.lb, s.ub);
      ASSERT_TRUE(ex.valid) << "CGAL certificate invalid on the slack problem";
      if (!ex.feasible) {
        EXPECT_EQ(st, QpStatus::kInfeasible) << ToString(st);
        if (pass == 0) ++stats().infeasible;
        continue;
      }
      ASSERT_EQ(st, QpStatus::kOptimalSoft) << ToString(st);
      const int n = static_cast<int>(p.H.rows());
      double zerr = (qp.solution() - ex.z.head(n)).lpNorm<Eigen::Infinity>();
      zerr = std::max(zerr, std::abs(qp.slack() - ex.z(n)));
      // KKT of the explicit slack problem, solved by a hard-only instance.
      ActiveSetQp sq;
      ASSERT_TRUE(sq.Setup(s.H, s.A, {}, opt));
      ASSERT_EQ(sq.Solve(s.f, s.lb, s.ub, false), QpStatus::kOptimal);
      const auto kkt = test::ComputeKkt(s.H, s.f, s.A, s.lb, s.ub, sq.solution(), sq.multipliers());
      zerr = std::max(zerr, (sq.solution() - ex.z).lpNorm<Eigen::Infinity>());
      // Hard rows hold.
      double hard_viol = 0;
      for (int i = 0; i < p.A.rows(); ++i) {
        if (p.soft[i]) continue;
        const double nrm = p.A.row(i).norm(), az = p.A.row(i).dot(qp.solution());
        if (std::abs(p.ub(i)) < kAbsent) hard_viol = std::max(hard_viol, (az - p.ub(i)) / nrm);
        if (std::abs(p.lb(i)) < kAbsent) hard_viol = std::max(hard_viol, (p.lb(i) - az) / nrm);
      }
      EXPECT_LE(hard_viol, 1e-12);
      stats().max_z_err = std::max(stats().max_z_err, zerr);
      stats().max_kkt = std::max(stats().max_kkt, kkt.Max());
      EXPECT_LE(zerr, kZTol);
      EXPECT_LE(kkt.Max(), kKktTol);
      if (pass == 0) ++stats().soft;
    }
    // Second pass: warm start from a scrambled working set.
    if (pass == 0) {
      std::vector<int> rows;
      std::vector<signed char> sides;
      for (int i = 0; i < p.A.rows(); i += 3) {
        rows.push_back(i);
        sides.push_back((i / 3) % 2 ? 1 : -1);
      }
      qp.SetWorkingSet(rows.data(), sides.data(), static_cast<int>(rows.size()));
    }
  }
}

// EMPC_QP_ORACLE_SEED=<k> shifts every seed by k (for longer stress runs).
unsigned Seed(unsigned base) {
  const char* e = std::getenv("EMPC_QP_ORACLE_SEED");
  return base + (e ? static_cast<unsigned>(std::strtoul(e, nullptr, 10)) : 0u);
}

// ---- generators ------------------------------------------------------------

MatrixXd Gaussian(int r, int c, std::mt19937& rng) {
  std::normal_distribution<double> nd;
  MatrixXd M(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) M(i, j) = nd(rng);
  return M;
}

Problem RandomGeneric(std::mt19937& rng) {
  std::uniform_int_distribution<int> nd_n(2, 20);
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(0, 1);
  const int n = nd_n(rng);
  const int m = std::uniform_int_distribution<int>(1, 3 * n)(rng);
  Problem p;
  p.H = test::RandomSpd(n, 1e-2, 1e2, rng);
  p.A = Gaussian(m, n, rng);
  p.f = 10 * Gaussian(n, 1, rng);
  p.lb.resize(m);
  p.ub.resize(m);
  for (int i = 0; i < m; ++i) {
    const double c = 0.5 * nd(rng), w = std::abs(nd(rng));
    const double r = ud(rng);
    p.lb(i) = r < 0.15 ? -kBig : c - w;
    p.ub(i) = r > 0.85 ? kBig : c + w;
    if (ud(rng) < 0.05) p.lb(i) = p.ub(i) = c;  // equality (may make it infeasible)
  }
  return p;
}

Problem RandomMpcLike(int n, std::mt19937& rng, bool soft_outputs, double infeasible_fraction) {
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(0, 1);
  const int no = n;  // output rows
  const int m = n + no;
  Problem p;
  // Condensed-MPC-like Hessian: banded, well-conditioned-ish.
  MatrixXd G = MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j <= i; ++j) G(i, j) = std::pow(0.8, i - j) * (1 + 0.2 * nd(rng));
  p.H = G * G.transpose() + 0.05 * MatrixXd::Identity(n, n);
  p.A = MatrixXd::Zero(m, n);
  p.A.topRows(n).setIdentity();
  for (int i = 0; i < no; ++i) {
    const double scale = std::pow(10.0, -5.0 + 2.0 * ud(rng));  // 1e-5 .. 1e-3
    for (int j = 0; j < n; ++j) p.A(n + i, j) = scale * std::exp(-0.1 * std::abs(i - j)) * nd(rng);
  }
  p.f = 20 * Gaussian(n, 1, rng);  // far outside the box: many active bounds
  p.lb.resize(m);
  p.ub.resize(m);
  for (int i = 0; i < n; ++i) {
    p.lb(i) = -1;
    p.ub(i) = 1;
  }
  for (int i = 0; i < no; ++i) {
    const double nrm = p.A.row(n + i).norm();
    p.lb(n + i) = -nrm * (0.2 + ud(rng));
    p.ub(n + i) = nrm * (0.2 + ud(rng));
    if (ud(rng) < infeasible_fraction) {  // outside what the box allows
      p.lb(n + i) = p.A.row(n + i).cwiseAbs().sum() * (1.0 + ud(rng));
      p.ub(n + i) = kBig;
    }
  }
  p.soft.assign(m, 0);
  if (soft_outputs)
    for (int i = n; i < m; ++i) p.soft[i] = 1;
  return p;
}

// Exactly degenerate problem with integer data: a known optimum z* (integer),
// rows through z* (duplicates, scaled copies, sums of others, more than n of
// them), multipliers with zeros (weakly active), plus inactive rows.
Problem RandomDegenerate(std::mt19937& rng) {
  std::uniform_int_distribution<int> nd_n(2, 12), small(-3, 3), coin(0, 3);
  const int n = nd_n(rng);
  MatrixXd B(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) B(i, j) = small(rng);
  Problem p;
  p.H = B.transpose() * B + MatrixXd::Identity(n, n);
  VectorXd zs(n);
  for (int j = 0; j < n; ++j) zs(j) = small(rng);
  std::vector<VectorXd> act;
  const int na = std::uniform_int_distribution<int>(1, n + 4)(rng);
  for (int k = 0; k < na; ++k) {
    VectorXd a(n);
    const int kind = act.empty() ? 0 : coin(rng);
    if (kind == 0 || kind == 3) {
      for (int j = 0; j < n; ++j) a(j) = small(rng);
      if (a.cwiseAbs().sum() == 0) a(0) = 1;
    } else if (kind == 1) {
      a = act[rng() % act.size()] * (coin(rng) % 2 ? 1.0 : 2.0);  // duplicate / scaled copy
    } else {
      a = act[rng() % act.size()] + act[rng() % act.size()];  // dependent
      if (a.cwiseAbs().sum() == 0) a(0) = 1;
    }
    act.push_back(a);
  }
  const int ni = std::uniform_int_distribution<int>(0, n)(rng);
  const int m = na + ni;
  p.A.resize(m, n);
  p.lb.resize(m);
  p.ub.resize(m);
  VectorXd y = VectorXd::Zero(m);
  for (int k = 0; k < na; ++k) {
    p.A.row(k) = act[k].transpose();
    const double v = act[k].dot(zs);  // exact (small integers)
    const int side = coin(rng) % 3;
    const double mult = coin(rng) == 0 ? 0.0 : 1.0 + coin(rng);  // some weakly active
    if (side == 0) {
      p.lb(k) = -kBig;
      p.ub(k) = v;
      y(k) = mult;
    } else if (side == 1) {
      p.lb(k) = v;
      p.ub(k) = v + 1 + coin(rng);
      y(k) = -mult;
    } else {
      p.lb(k) = p.ub(k) = v;  // equality
      y(k) = (coin(rng) % 2 ? 1 : -1) * mult;
    }
  }
  for (int k = na; k < m; ++k) {
    VectorXd a(n);
    for (int j = 0; j < n; ++j) a(j) = small(rng);
    if (a.cwiseAbs().sum() == 0) a(0) = 1;
    p.A.row(k) = a.transpose();
    const double v = a.dot(zs);
    p.lb(k) = v - 1 - coin(rng);
    p.ub(k) = v + 1 + coin(rng);
  }
  // Stationarity at z*: f = -H z* - A'y (exact integers).
  p.f = -p.H * zs - p.A.transpose() * y;
  return p;
}

// Harder numerics: H with condition number up to 1e6, rows scaled by
// 1e-6..1e6, near-duplicate rows (relative perturbation 1e-7..1e-5) and
// rows through a common point, so that nearly dependent sets are active.
Problem RandomNasty(std::mt19937& rng) {
  std::uniform_int_distribution<int> nd_n(3, 16);
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(0, 1);
  const int n = nd_n(rng);
  const int base = std::uniform_int_distribution<int>(1, 2 * n)(rng);
  const int dup = std::uniform_int_distribution<int>(1, n)(rng);
  Problem p;
  p.H = test::RandomSpd(n, 1.0, std::pow(10.0, 2 + 4 * ud(rng)), rng);
  p.A = Gaussian(base + dup, n, rng);
  const VectorXd zc = Gaussian(n, 1, rng);
  p.lb.resize(base + dup);
  p.ub.resize(base + dup);
  for (int i = 0; i < base; ++i) {
    const double v = p.A.row(i).dot(zc);
    p.lb(i) = ud(rng) < 0.3 ? -kBig : v - 0.1 * std::abs(nd(rng));
    p.ub(i) = v + 0.1 * std::abs(nd(rng));
  }
  for (int k = 0; k < dup; ++k) {
    const int src = static_cast<int>(rng() % base);
    const double eps = std::pow(10.0, -7 + 2 * ud(rng));
    p.A.row(base + k) = p.A.row(src) + eps * Gaussian(1, n, rng);
    const double v = p.A.row(base + k).dot(zc);
    p.lb(base + k) = -kBig;
    p.ub(base + k) = v + (ud(rng) < 0.5 ? 0.0 : 1e-6 * nd(rng));
  }
  for (int i = 0; i < base + dup; ++i) {
    const double sc = std::pow(10.0, -6 + 12 * ud(rng));
    p.A.row(i) *= sc;
    if (std::abs(p.lb(i)) < kAbsent) p.lb(i) *= sc;
    p.ub(i) *= sc;
  }
  p.f = 10 * Gaussian(n, 1, rng) - p.H * zc;
  return p;
}

Problem RandomInfeasible(std::mt19937& rng, bool soft) {
  std::uniform_int_distribution<int> nd_n(2, 15);
  std::normal_distribution<double> nd;
  const int n = nd_n(rng);
  const int extra = std::uniform_int_distribution<int>(1, n)(rng);
  Problem p;
  p.H = test::RandomSpd(n, 1e-1, 1e1, rng);
  p.A.resize(n + extra, n);
  p.A.topRows(n).setIdentity();
  p.A.bottomRows(extra) = Gaussian(extra, n, rng);
  p.f = 5 * Gaussian(n, 1, rng);
  p.lb.resize(n + extra);
  p.ub.resize(n + extra);
  p.lb.head(n).setConstant(-1);
  p.ub.head(n).setConstant(1);
  for (int i = n; i < n + extra; ++i) {
    const double reach = p.A.row(i).cwiseAbs().sum();
    if (i == n) {
      p.lb(i) = reach + 0.5 + std::abs(nd(rng));  // cannot be met inside the box
      p.ub(i) = kBig;
    } else {
      p.lb(i) = -reach * std::abs(nd(rng));
      p.ub(i) = reach * std::abs(nd(rng));
    }
  }
  p.soft.assign(n + extra, 0);
  if (soft)
    for (int i = n; i < n + extra; ++i) p.soft[i] = 1;
  return p;
}

// Prints and records the maxima of the current test (ctest runs every test
// in its own process, so each test reports its own).
void Report(const char* family) {
  const Stats& s = stats();
  std::printf("[oracle %s] problems=%d (optimal=%d soft=%d infeasible=%d cgal_invalid=%d) "
              "solves=%d max|z-z_exact|=%.3e max KKT=%.3e max iterations=%d\n",
              family, s.optimal + s.soft + s.infeasible + s.cgal_invalid, s.optimal, s.soft,
              s.infeasible, s.cgal_invalid, s.solves, s.max_z_err, s.max_kkt, s.max_iterations);
  if (s.optimal > 0)
    std::printf("[oracle %s] conditioning: max|z-z_exact|_H=%.3e max|J(z)-J(z_exact)|=%.3e "
                "min eig(H)=%.3e\n",
                family, s.max_h_dist, s.max_obj_gap, s.min_eig_h);
  ::testing::Test::RecordProperty("max_z_error", std::to_string(s.max_z_err));
  ::testing::Test::RecordProperty("max_kkt_residual", std::to_string(s.max_kkt));
  ::testing::Test::RecordProperty("problems", std::to_string(s.optimal + s.soft + s.infeasible));
  stats() = Stats{};
}

// ---- tests -----------------------------------------------------------------

// Under AddressSanitizer CGAL's rational arithmetic runs ~50x slower: the
// sanitized pass generates every problem (same seeds, same sequence) but
// checks every third one of each family and none of the n = 40 MPC-like
// problems (one took ~35 s there, in CGAL's exact arithmetic; the solver
// code paths are the same, and the Release pass checks them all: >= 440
// problems).
using empc::testing::kSanitized;
bool Checked(int t) { return !kSanitized || t % 3 == 0; }

TEST(online_QpCgalOracle, CgalConventionSanity) {
  // min 1/2 * 4 z^2 - 4 z -> z = 1 (would be 0.5 if set_d took D, not 2D).
  const Exact e = SolveCgal(MatrixXd::Constant(1, 1, 4.0), VectorXd::Constant(1, -4.0),
                            MatrixXd(0, 1), VectorXd(0), VectorXd(0));
  ASSERT_TRUE(e.feasible);
  EXPECT_DOUBLE_EQ(e.z(0), 1.0);
}

TEST(online_QpCgalOracle, RandomGeneric) {
  std::mt19937 rng(Seed(20261213u));
  for (int t = 0; t < 120; ++t) {
    const auto qp = RandomGeneric(rng);
    if (Checked(t)) CheckAgainstCgal(qp, "generic #" + std::to_string(t));
  }
  Report("generic");
}

TEST(online_QpCgalOracle, MpcLike) {
  std::mt19937 rng(Seed(4242u));
  for (int t = 0; t < (kSanitized ? 50 : 60); ++t) {
    const int n = t < 50 ? 10 + 2 * (t % 6) : 40;
    const auto qp = RandomMpcLike(n, rng, false, 0.0);
    if (Checked(t))
      CheckAgainstCgal(qp, "mpc #" + std::to_string(t));
  }
  Report("mpc-like");
}

TEST(online_QpCgalOracle, Degenerate) {
  std::mt19937 rng(Seed(777u));
  for (int t = 0; t < 120; ++t) {
    const auto qp = RandomDegenerate(rng);
    if (Checked(t)) CheckAgainstCgal(qp, "degenerate #" + std::to_string(t));
  }
  Report("degenerate");
}

TEST(online_QpCgalOracle, NearlyDependentBadlyScaled) {
  std::mt19937 rng(Seed(31337u));
  for (int t = 0; t < 80; ++t) {
    const auto qp = RandomNasty(rng);
    if (Checked(t)) CheckAgainstCgal(qp, "nasty #" + std::to_string(t));
  }
  Report("nasty");
}

TEST(online_QpCgalOracle, InfeasibleHardAndSoft) {
  std::mt19937 rng(Seed(99u));
  for (int t = 0; t < 40; ++t) {
    const auto qp = RandomInfeasible(rng, t % 2 == 1);
    // a third of them, hard (even t) and soft (odd t) alike
    if (!kSanitized || t % 6 < 2) CheckAgainstCgal(qp, "infeasible #" + std::to_string(t));
  }
  for (int t = 0; t < 20; ++t) {
    const int n = t < 16 ? 10 + (t % 4) * 2 : 30;
    const auto qp = RandomMpcLike(n, rng, true, 0.1);
    if (Checked(t)) CheckAgainstCgal(qp, "soft mpc #" + std::to_string(t));
  }
  Report("infeasible/soft");
}

// Reads a QP batch (SPEC §6) named by EMPC_QP_BATCH and compares every sample.
TEST(online_QpCgalOracle, BatchFileFromEnvironment) {
  const char* path = std::getenv("EMPC_QP_BATCH");
  if (!path || !*path) GTEST_SKIP() << "EMPC_QP_BATCH not set";
  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  int n = 0, m = 0, K = 0;
  in >> n >> m >> K;
  ASSERT_TRUE(in && n > 0 && m >= 0 && K >= 0);
  Problem p;
  p.H.resize(n, n);
  p.A.resize(m, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) in >> p.H(i, j);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) in >> p.A(i, j);
  const char* soft_env = std::getenv("EMPC_QP_BATCH_SOFT_FROM");  // rows >= this are soft
  if (soft_env) {
    p.soft.assign(m, 0);
    for (int i = std::atoi(soft_env); i < m; ++i) p.soft[i] = 1;
  }
  p.f.resize(n);
  p.lb.resize(m);
  p.ub.resize(m);
  const char* stride_env = std::getenv("EMPC_QP_BATCH_STRIDE");  // check every k-th sample
  const int stride = stride_env ? std::max(1, std::atoi(stride_env)) : 1;
  for (int k = 0; k < K; ++k) {
    for (int j = 0; j < n; ++j) in >> p.f(j);
    for (int i = 0; i < m; ++i) in >> p.lb(i);
    for (int i = 0; i < m; ++i) in >> p.ub(i);
    ASSERT_TRUE(in) << "truncated batch at sample " << k;
    if (k % stride == 0) CheckAgainstCgal(p, "batch sample #" + std::to_string(k));
  }
  Report("batch");
}

}  // namespace
}  // namespace empc::online
