// SPDX-License-Identifier: MIT
#pragma once
// Shared helpers of the mp-QP tests: textbook problems and the sampling
// oracle (explicit law vs the online QP at seeded random points).

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <vector>

#include <Eigen/Dense>

#include "empc/offline/mpqp.h"
#include "empc/online/active_set_qp.h"

namespace empc::offline::testing {

// Bemporad, Morari, Dua & Pistikopoulos (2002), "The explicit linear
// quadratic regulator for constrained systems", Automatica 38(1), Example
// (Sec. 7): the 2-state system with horizon 2 and |u| <= 2, as the mp-QP
// data reproduced in pdaqp's examples/basic.py (H, F, A = [I; -I], b = 2,
// theta in [-1.5, 1.5]^2).
inline MpqpProblem Bemporad2002() {
  MpqpProblem p;
  p.H.resize(2, 2);
  p.H << 1.5064, 0.4838, 0.4838, 1.5258;
  p.f = Eigen::VectorXd::Zero(2);
  p.F.resize(2, 2);
  p.F << 9.6652, 5.2115, 7.0732, -7.0879;
  p.A.resize(4, 2);
  p.A << 1, 0, -1, 0, 0, 1, 0, -1;
  p.b = Eigen::VectorXd::Constant(4, 2.0);
  p.B = Eigen::MatrixXd::Zero(4, 2);
  p.theta_lb = Eigen::VectorXd::Constant(2, -1.5);
  p.theta_ub = Eigen::VectorXd::Constant(2, 1.5);
  p.T.resize(0, 2);
  p.t.resize(0);
  return p;
}

// Double-integrator MPC (condensed here, independently of CondensedMpc):
// x+ = [1 1; 0 1] x + [0.5; 1] u, Q = I, R = 0.1, P = DARE solution,
// |u_i| <= 1 (i < N), |x_i|_inf <= 5 (i = 1..N), theta = x0 in [-5, 5]^2.
inline MpqpProblem DoubleIntegrator(int N) {
  Eigen::Matrix2d A;
  A << 1, 1, 0, 1;
  Eigen::Vector2d B(0.5, 1.0);
  const Eigen::Matrix2d Q = Eigen::Matrix2d::Identity();
  const double R = 0.1;
  Eigen::Matrix2d P = Q;
  for (int it = 0; it < 5000; ++it) {
    const double s = R + B.dot(P * B);
    const Eigen::Matrix2d Pn =
        Q + A.transpose() * P * A - (A.transpose() * P * B) * (B.transpose() * P * A) / s;
    if ((Pn - P).norm() < 1e-14) { P = Pn; break; }
    P = Pn;
  }
  // x_i = A^i x0 + sum_{j<i} A^{i-1-j} B u_j.
  Eigen::MatrixXd Phi(2 * (N + 1), 2), Gam = Eigen::MatrixXd::Zero(2 * (N + 1), N);
  Eigen::Matrix2d Ai = Eigen::Matrix2d::Identity();
  for (int i = 0; i <= N; ++i) {
    Phi.block(2 * i, 0, 2, 2) = Ai;
    Ai = A * Ai;
    for (int j = 0; j < i; ++j) {
      Eigen::Matrix2d Ap = Eigen::Matrix2d::Identity();
      for (int t = 0; t < i - 1 - j; ++t) Ap = A * Ap;
      Gam.block(2 * i, j, 2, 1) = Ap * B;
    }
  }
  Eigen::MatrixXd Qb = Eigen::MatrixXd::Zero(2 * (N + 1), 2 * (N + 1));
  for (int i = 0; i < N; ++i) Qb.block(2 * i, 2 * i, 2, 2) = Q;
  Qb.block(2 * N, 2 * N, 2, 2) = P;
  MpqpProblem p;
  p.H = 2 * (Gam.transpose() * Qb * Gam + R * Eigen::MatrixXd::Identity(N, N));
  p.H = 0.5 * (p.H + p.H.transpose()).eval();
  p.F = 2 * Gam.transpose() * Qb * Phi;
  p.f = Eigen::VectorXd::Zero(N);
  const int m = 2 * N + 4 * N;
  p.A = Eigen::MatrixXd::Zero(m, N);
  p.B = Eigen::MatrixXd::Zero(m, 2);
  p.b.resize(m);
  int r = 0;
  for (int i = 0; i < N; ++i) {
    p.A(r, i) = 1; p.b(r++) = 1;
    p.A(r, i) = -1; p.b(r++) = 1;
  }
  for (int i = 1; i <= N; ++i) {
    for (int j = 0; j < 2; ++j) {
      p.A.row(r) = Gam.row(2 * i + j); p.B.row(r) = -Phi.row(2 * i + j); p.b(r++) = 5;
      p.A.row(r) = -Gam.row(2 * i + j); p.B.row(r) = Phi.row(2 * i + j); p.b(r++) = 5;
    }
  }
  p.theta_lb = Eigen::VectorXd::Constant(2, -5);
  p.theta_ub = Eigen::VectorXd::Constant(2, 5);
  p.T.resize(0, 2);
  p.t.resize(0);
  return p;
}

// Random strictly convex mp-QP with p parameters; theta = 0 is feasible.
inline MpqpProblem RandomProblem(std::uint64_t seed, int n, int m, int p) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  auto randm = [&](int r, int c) {
    Eigen::MatrixXd M(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) M(i, j) = nd(rng);
    return M;
  };
  MpqpProblem q;
  const Eigen::MatrixXd M = randm(n, n);
  q.H = M * M.transpose() + Eigen::MatrixXd::Identity(n, n);
  q.f = randm(n, 1).col(0);
  q.F = randm(n, p);
  q.A = randm(m, n);
  std::uniform_real_distribution<double> ud(0.5, 1.5);
  q.b.resize(m);
  for (int i = 0; i < m; ++i) q.b(i) = ud(rng);
  q.B = randm(m, p);
  q.theta_lb = Eigen::VectorXd::Constant(p, -1);
  q.theta_ub = Eigen::VectorXd::Constant(p, 1);
  q.T.resize(0, p);
  q.t.resize(0);
  return q;
}

// |z - z_qp|_inf / (1 + |z_qp|_inf): how far region r's law at theta is
// from the QP's optimiser z_qp there.
inline double LawError(const CriticalRegion& r, const Eigen::VectorXd& theta,
                       const Eigen::VectorXd& z_qp) {
  const Eigen::VectorXd z = r.K * theta + r.k;
  return (z - z_qp).cwiseAbs().maxCoeff() / (1.0 + z_qp.cwiseAbs().maxCoeff());
}

struct OracleStats {
  long points = 0, feasible = 0, infeasible = 0;
  long holes = 0;               // feasible, in no region (tolerance 1e-9)
  long overlaps = 0;            // strictly interior (margin 1e-7) to >= 2 regions
  long infeasible_in_region = 0;  // infeasible but strictly inside a region
  long wrong_law = 0;           // in a region whose law differs from the QP by > 1e-7
  long active_set_mismatch = 0; // strictly interior, QP working set != region's set
  double max_error = 0;
  std::set<std::vector<int>> sampled_sets;  // QP working sets at strictly interior points
  std::set<std::vector<int>> all_sampled_sets;  // QP working sets at every feasible point
};

// Samples `count` points uniformly in the box (fixed components at their
// value) and compares the partition with the online QP. The first
// `full_scan` points are tested against every region (holes, overlaps,
// infeasible points inside a region); the others through the region of the
// QP's active set, falling back to a full scan when it does not contain the
// point (so holes are always detected); infeasible points beyond the
// first `full_scan` are not scanned.
inline OracleStats RunOracle(const MpqpProblem& pr, const std::vector<CriticalRegion>& regions,
                             long count, std::uint64_t seed, long full_scan = -1,
                             double law_tol = 1e-7) {
  if (full_scan < 0) full_scan = count;
  OracleStats st;
  const int n = pr.num_variables(), m = pr.num_constraints(), p = pr.num_parameters();
  online::ActiveSetQp qp;
  std::string err;
  if (!qp.Setup(pr.H, pr.A, {}, {}, &err)) throw std::runtime_error(err);
  long total = 0;
  for (const auto& r : regions) total += r.Ath.rows();
  Eigen::MatrixXd M(total, p);
  Eigen::VectorXd c(total);
  std::vector<long> start(regions.size() + 1, 0);
  std::map<std::vector<int>, int> by_set;
  for (std::size_t i = 0; i < regions.size(); ++i) {
    M.middleRows(start[i], regions[i].Ath.rows()) = regions[i].Ath;
    c.segment(start[i], regions[i].Ath.rows()) = regions[i].bth;
    start[i + 1] = start[i] + regions[i].Ath.rows();
    by_set[regions[i].active] = static_cast<int>(i);
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  Eigen::VectorXd lb = Eigen::VectorXd::Constant(m, -1e20), ub(m), f(n), th(p), v;
  for (long j = 0; j < count; ++j) {
    ++st.points;
    for (int i = 0; i < p; ++i)
      th(i) = pr.theta_lb(i) + (pr.theta_ub(i) - pr.theta_lb(i)) * ud(rng);
    f = pr.f + pr.F * th;
    ub = pr.b + pr.B * th;
    const auto status = qp.Solve(f, lb, ub, false);
    std::vector<int> W;
    if (status == online::QpStatus::kOptimal)
      for (int k = 0; k < qp.working_set_size(); ++k) W.push_back(qp.working_set_row(k));
    std::sort(W.begin(), W.end());
    // Infeasible points are scanned only among the first full_scan points.
    bool scan = j < full_scan;
    int guess = -1;
    if (!scan && status == online::QpStatus::kOptimal) {
      auto it = by_set.find(W);
      if (it != by_set.end() && regions[it->second].Contains(th, 1e-9)) guess = it->second;
      else scan = true;
    }
    std::vector<int> contain, interior;
    if (scan) {
      v.noalias() = M * th;
      v -= c;
      for (std::size_t r = 0; r < regions.size(); ++r) {
        const double mx = v.segment(start[r], start[r + 1] - start[r]).maxCoeff();
        if (mx <= 1e-9) contain.push_back(static_cast<int>(r));
        if (mx <= -1e-7) interior.push_back(static_cast<int>(r));
      }
    } else if (guess >= 0) {
      contain.push_back(guess);
      if (((regions[guess].Ath * th - regions[guess].bth).array() <= -1e-7).all())
        interior.push_back(guess);
    }
    if (status == online::QpStatus::kInfeasible) {
      ++st.infeasible;
      if (!interior.empty()) ++st.infeasible_in_region;
      continue;
    }
    if (status != online::QpStatus::kOptimal) throw std::runtime_error("oracle QP failed");
    ++st.feasible;
    st.all_sampled_sets.insert(W);
    if (contain.empty()) ++st.holes;
    if (interior.size() >= 2) ++st.overlaps;
    for (int r : contain) {
      const double e = LawError(regions[r], th, qp.solution());
      st.max_error = std::max(st.max_error, e);
      if (e > law_tol) ++st.wrong_law;
    }
    if (interior.size() == 1) {
      st.sampled_sets.insert(W);
      if (W != regions[interior[0]].active) ++st.active_set_mismatch;
    }
  }
  return st;
}

}  // namespace empc::offline::testing
