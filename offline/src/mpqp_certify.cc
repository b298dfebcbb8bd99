// SPDX-License-Identifier: MIT
// Exact certification of critical regions (see certify.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <stdexcept>
#include <thread>

#include <CGAL/Gmpq.h>
#include <CGAL/Interval_nt.h>
#include <Eigen/LU>

#include "empc/offline/certify.h"
#include "empc/online/active_set_qp.h"
#include "parallel_for.h"

namespace empc::offline {
namespace {

using Q = CGAL::Gmpq;
using QVec = std::vector<Q>;
// Interval arithmetic with outward rounding: every operation encloses the
// exact result of its operands. Needs the FPU rounding upward, which a
// CGAL::Protect_FPU_rounding<true> guard sets for its scope.
using IA = CGAL::Interval_nt<false>;

QVec ToQ(const Eigen::VectorXd& v) {
  QVec q(v.size());
  for (Eigen::Index i = 0; i < v.size(); ++i) q[i] = Q(v(i));
  return q;
}

// a' x exactly, a in doubles.
Q Dot(const Eigen::Ref<const Eigen::RowVectorXd>& a, const QVec& x) {
  Q s = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i)
    if (a(i) != 0) s += Q(a(i)) * x[i];
  return s;
}

// Strictly inside {Ath x <= bth}, exactly; the rows that pin a fixed
// component (lb == ub) only need to hold. Each row is first decided by
// an interval enclosure of a'x - b (x in doubles), which settles it unless
// the enclosure contains the value that separates the answers; only those
// rows are evaluated in rationals.
bool StrictlyInside(const CriticalRegion& r, const Eigen::VectorXd& x, const QVec& th,
                    const std::vector<char>& fixed) {
  for (Eigen::Index i = 0; i < r.Ath.rows(); ++i) {
    bool pin = true;
    for (Eigen::Index j = 0; j < r.Ath.cols() && pin; ++j)
      if (r.Ath(i, j) != 0 && !fixed[j]) pin = false;
    int decided;  // 1 holds, 0 fails, -1 the enclosure cannot tell
    {
      CGAL::Protect_FPU_rounding<true> upward;
      IA v = -IA(r.bth(i));
      for (Eigen::Index j = 0; j < r.Ath.cols(); ++j)
        if (r.Ath(i, j) != 0) v += IA(r.Ath(i, j)) * IA(x(j));
      decided = pin ? (v.sup() <= 0 ? 1 : v.inf() > 0 ? 0 : -1)
                    : (v.sup() < 0 ? 1 : v.inf() >= 0 ? 0 : -1);
    }
    if (decided == 0) return false;
    if (decided == 1) continue;
    const Q lhs = Dot(r.Ath.row(i), th), rhs = Q(r.bth(i));
    if (pin ? !(lhs <= rhs) : !(lhs < rhs)) return false;
  }
  return true;
}

// Solves M x = rhs exactly (Gaussian elimination, any non-zero pivot).
bool SolveExact(std::vector<QVec> M, QVec rhs, QVec* x) {
  const int n = static_cast<int>(rhs.size());
  for (int c = 0; c < n; ++c) {
    int piv = -1;
    for (int r = c; r < n; ++r)
      if (M[r][c] != 0) {
        piv = r;
        break;
      }
    if (piv < 0) return false;
    std::swap(M[piv], M[c]);
    std::swap(rhs[piv], rhs[c]);
    for (int r = c + 1; r < n; ++r) {
      if (M[r][c] == 0) continue;
      const Q f = M[r][c] / M[c][c];
      for (int k = c; k < n; ++k) M[r][k] -= f * M[c][k];
      rhs[r] -= f * rhs[c];
    }
  }
  x->assign(n, Q(0));
  for (int r = n - 1; r >= 0; --r) {
    Q s = rhs[r];
    for (int k = r + 1; k < n; ++k) s -= M[r][k] * (*x)[k];
    (*x)[r] = s / M[r][r];
  }
  return true;
}

// The KKT matrix [H A_W'; A_W 0] of active set W, from the problem's
// doubles (so exact); the rational and the verified solve both use it.
Eigen::MatrixXd KktMatrix(const MpqpProblem& p, const std::vector<int>& W) {
  const int n = p.num_variables(), k = static_cast<int>(W.size());
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n + k, n + k);
  K.topLeftCorner(n, n) = p.H;
  for (int a = 0; a < k; ++a) {
    K.block(0, n + a, n, 1) = p.A.row(W[a]).transpose();
    K.block(n + a, 0, 1, n) = p.A.row(W[a]);
  }
  return K;
}

// Exact KKT check of active set W at theta (rational). Returns "" or a reason;
// *z_out gets the exact optimiser in doubles.
std::string ExactKkt(const MpqpProblem& p, const std::vector<int>& W, const QVec& th,
                     Eigen::VectorXd* z_out) {
  const int n = p.num_variables(), k = static_cast<int>(W.size()), m = p.num_constraints();
  const int N = n + k;
  const Eigen::MatrixXd K = KktMatrix(p, W);
  std::vector<QVec> M(N, QVec(N, Q(0)));
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
      if (K(i, j) != 0) M[i][j] = Q(K(i, j));
  QVec rhs(N, Q(0));
  for (int i = 0; i < n; ++i) rhs[i] = -(Q(p.f(i)) + Dot(p.F.row(i), th));
  for (int a = 0; a < k; ++a) rhs[n + a] = Q(p.b(W[a])) + Dot(p.B.row(W[a]), th);
  QVec x;
  if (!SolveExact(std::move(M), std::move(rhs), &x)) return "KKT matrix of the active set is singular";
  for (int a = 0; a < k; ++a)
    if (x[n + a] < 0) return "multiplier of row " + std::to_string(W[a]) + " is negative";
  QVec z(x.begin(), x.begin() + n);
  std::vector<char> inW(m, 0);
  for (int a : W) inW[a] = 1;
  for (int i = 0; i < m; ++i) {
    if (inW[i]) continue;
    if (Dot(p.A.row(i), z) > Q(p.b(i)) + Dot(p.B.row(i), th))
      return "row " + std::to_string(i) + " is violated by the active set's optimiser";
  }
  z_out->resize(n);
  for (int i = 0; i < n; ++i) (*z_out)(i) = CGAL::to_double(z[i]);
  return {};
}

// b_i + B_i theta, enclosed (the rounding mode must be upward).
IA RowRhs(const MpqpProblem& p, int i, const Eigen::VectorXd& th) {
  IA v = IA(p.b(i));
  for (Eigen::Index j = 0; j < th.size(); ++j)
    if (p.B(i, j) != 0) v += IA(p.B(i, j)) * IA(th(j));
  return v;
}

// -(f_i + F_i theta), enclosed (likewise).
IA StationarityRhs(const MpqpProblem& p, int i, const Eigen::VectorXd& th) {
  IA v = -IA(p.f(i));
  for (Eigen::Index j = 0; j < th.size(); ++j)
    if (p.F(i, j) != 0) v -= IA(p.F(i, j)) * IA(th(j));
  return v;
}

// The KKT system of W at theta, K x = rhs with K = [H A_W'; A_W 0] and
// rhs = [-(f + F theta); b_W + B_W theta], enclosed by a verified solve
// (Rump's method): with xt an approximate solution and R an approximate
// inverse of K (both in doubles), the error e = x - xt solves
// e = R r + (I - R K) e, r = rhs - K xt. When the row sums of |I - R K|
// are at most alpha < 1, |e|_inf <= beta = |R r|_inf / (1 - alpha), and
// e_i lies in (R r)_i +- rowsum_i |I - R K| beta. r, R r and I - R K are
// computed in interval arithmetic, so the enclosure is rigorous.
// Returns true only when the enclosure proves what ExactKkt checks: every
// multiplier >= 0 and every other row held. Then *z_out = xt's z and
// *z_radius bounds |z - xt's z|_inf. False (cannot tell, or K too badly
// conditioned for the bound): the caller solves exactly.
bool VerifiedKkt(const MpqpProblem& p, const std::vector<int>& W, const Eigen::VectorXd& th,
                 Eigen::VectorXd* z_out, double* z_radius) {
  const int n = p.num_variables(), k = static_cast<int>(W.size()), m = p.num_constraints();
  const int N = n + k;
  const Eigen::MatrixXd K = KktMatrix(p, W);
  Eigen::VectorXd rm(N);
  rm.head(n) = -(p.f + p.F * th);
  for (int a = 0; a < k; ++a) rm(n + a) = p.b(W[a]) + p.B.row(W[a]).dot(th);
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(K);
  const Eigen::MatrixXd R = lu.inverse();
  Eigen::VectorXd xt = lu.solve(rm);
  xt += lu.solve(rm - K * xt);  // one step of refinement
  if (!R.allFinite() || !xt.allFinite()) return false;
  CGAL::Protect_FPU_rounding<true> upward;
  std::vector<IA> x(N);
  {
    std::vector<IA> r(N);
    for (int i = 0; i < N; ++i) {
      IA v = i < n ? StationarityRhs(p, i, th) : RowRhs(p, W[i - n], th);
      for (int j = 0; j < N; ++j)
        if (K(i, j) != 0) v -= IA(K(i, j)) * IA(xt(j));
      r[i] = v;
    }
    // Rows of C = I - R K: their sums of |C_ij| (upper bounds), and R r.
    std::vector<double> csum(N);
    std::vector<IA> Rr(N), c(N);
    double alpha = 0, rr = 0;
    for (int i = 0; i < N; ++i) {
      for (int j = 0; j < N; ++j) c[j] = i == j ? IA(1) : IA(0);
      IA s = 0;
      for (int l = 0; l < N; ++l) {
        const double ril = R(i, l);
        if (ril == 0) continue;
        const IA ri(ril);
        s += ri * r[l];
        for (int j = 0; j < N; ++j)
          if (K(l, j) != 0) c[j] -= ri * IA(K(l, j));
      }
      IA sum = 0;
      for (int j = 0; j < N; ++j) sum += CGAL::abs(c[j]);
      csum[i] = sum.sup();
      alpha = std::max(alpha, csum[i]);
      Rr[i] = s;
      rr = std::max(rr, CGAL::abs(s).sup());
    }
    if (!(alpha < 0.5)) return false;  // (1 - alpha) would amplify the bound
    const double beta = (IA(rr) / (IA(1) - IA(alpha))).sup();
    for (int i = 0; i < N; ++i) x[i] = IA(xt(i)) + Rr[i] + IA(-1, 1) * (IA(csum[i]) * IA(beta));
  }
  for (int a = 0; a < k; ++a)
    if (!(x[n + a].inf() >= 0)) return false;
  std::vector<char> inW(m, 0);
  for (int a : W) inW[a] = 1;
  for (int i = 0; i < m; ++i) {
    if (inW[i]) continue;
    IA v = -RowRhs(p, i, th);
    for (int j = 0; j < n; ++j)
      if (p.A(i, j) != 0) v += IA(p.A(i, j)) * x[j];
    if (!(v.sup() <= 0)) return false;
  }
  double rad = 0;
  for (int i = 0; i < n; ++i) rad = std::max(rad, CGAL::abs(x[i] - IA(xt(i))).sup());
  *z_out = xt.head(n);
  *z_radius = rad;
  return true;
}

}  // namespace

CertifyReport CertifyRegions(const MpqpProblem& problem, const std::vector<CriticalRegion>& regions,
                             const CertifyOptions& o) {
  if (std::string e = problem.Validate(); !e.empty()) throw std::invalid_argument(e);
  std::vector<int> order(regions.size());
  std::iota(order.begin(), order.end(), 0);
  if (o.max_regions >= 0 && o.max_regions < static_cast<int>(order.size())) {
    std::mt19937_64 rng(o.seed);
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(o.max_regions);
    std::sort(order.begin(), order.end());
  }
  const int threads = std::max(1, o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency()));
  // One QP solver per thread (for the points beyond facets).
  std::vector<online::ActiveSetQp> qps(threads);
  for (auto& qp : qps) {
    std::string err;
    if (!qp.Setup(problem.H, problem.A, {}, {}, &err)) throw std::invalid_argument(err);
  }
  const Eigen::VectorXd lb = Eigen::VectorXd::Constant(problem.num_constraints(), -1e20);
  std::vector<char> fixed(problem.num_parameters(), 0);
  for (int i = 0; i < problem.num_parameters(); ++i)
    fixed[i] = problem.theta_lb(i) == problem.theta_ub(i);
  // Each region's checks go to its own report (merged in region order) and
  // draw from a generator seeded by (seed, region): the same report on any
  // number of threads.
  std::vector<CertifyReport> per(order.size());
  internal::ParallelFor(threads, static_cast<int>(order.size()), [&](int idx, int tid) {
    const int ri = order[idx];
    CertifyReport& rep = per[idx];
    online::ActiveSetQp& qp = qps[tid];
    std::seed_seq sq{static_cast<std::uint32_t>(o.seed), static_cast<std::uint32_t>(o.seed >> 32),
                     static_cast<std::uint32_t>(ri)};
    std::mt19937_64 rng(sq);
    std::normal_distribution<double> nd;
    auto fail = [&](int r, const std::string& w) { rep.failures.push_back({r, w}); };
    // The KKT check of W at theta: the verified enclosure when it decides
    // (every check that passes), else in rationals (rep.points_exact).
    // *z_radius bounds |z - z_exact|_inf (0 when solved exactly).
    auto kkt = [&](const std::vector<int>& W, const Eigen::VectorXd& th, const QVec& thq,
                   Eigen::VectorXd* z, double* z_radius) -> std::string {
      if (!o.exact_only && VerifiedKkt(problem, W, th, z, z_radius)) return {};
      ++rep.points_exact;
      *z_radius = 0;
      return ExactKkt(problem, W, thq, z);
    };
    auto check_law = [&](const Eigen::VectorXd& th, const QVec& thq) {
      const CriticalRegion& R = regions[ri];
      Eigen::VectorXd z;
      double rad = 0;
      const std::string why = kkt(R.active, th, thq, &z, &rad);
      ++rep.points_checked;
      if (!why.empty()) {
        fail(ri, why);
        return;
      }
      // A table may store only the first rows of the law (the first move).
      // With an enclosed optimiser the error is bounded from above.
      const Eigen::Index rows = std::min<Eigen::Index>(R.K.rows(), z.size());
      const double e = ((R.K.topRows(rows) * th + R.k.head(rows) - z.head(rows)).cwiseAbs().maxCoeff() + rad) /
                       std::max(1.0, 1.0 + z.cwiseAbs().maxCoeff() - rad);
      rep.max_law_error = std::max(rep.max_law_error, e);
      if (e > o.law_tolerance) {
        char buf[96];
        std::snprintf(buf, sizeof buf, "stored law differs from the exact optimiser by %.3e (relative)", e);
        fail(ri, buf);
      }
    };
    const CriticalRegion& R = regions[ri];
    ++rep.regions_checked;
    const Eigen::VectorXd& c = R.chebyshev_center;
    const QVec cq = ToQ(c);
    if (!StrictlyInside(R, c, cq, fixed)) {
      char buf[112];
      std::snprintf(buf, sizeof buf,
                    "Chebyshev centre not strictly inside (not certified full-dimensional; radius %.3e)",
                    R.chebyshev_radius);
      fail(ri, buf);
      return;
    }
    check_law(c, cq);
    // Interior points: random directions, half-way to the boundary.
    for (int s = 0; s < o.points_per_region; ++s) {
      Eigen::VectorXd d(c.size());
      for (Eigen::Index i = 0; i < d.size(); ++i) d(i) = fixed[i] ? 0.0 : nd(rng);
      const Eigen::VectorXd Ad = R.Ath * d, sl = R.bth - R.Ath * c;
      double t = std::numeric_limits<double>::infinity();
      for (Eigen::Index i = 0; i < Ad.size(); ++i)
        if (Ad(i) > 0) t = std::min(t, sl(i) / Ad(i));
      if (!std::isfinite(t)) t = 1;
      const Eigen::VectorXd th = c + 0.5 * t * d;
      const QVec thq = ToQ(th);
      if (!StrictlyInside(R, th, thq, fixed)) continue;
      check_law(th, thq);
    }
    // Facets.
    int done = 0;
    std::vector<int> cand;
    for (Eigen::Index f = 0; f < R.Ath.rows() && done < o.facets_per_region; ++f) {
      if (R.facet_kind[f] == kDomainFacet) continue;
      const Eigen::VectorXd a = R.Ath.row(f).transpose();
      const Eigen::VectorXd q = c + (R.bth(f) - a.dot(c)) / a.squaredNorm() * a;
      bool in_facet = true;
      for (Eigen::Index i = 0; i < R.Ath.rows() && in_facet; ++i)
        if (i != f && R.facet_kind[i] != kDomainFacet && R.Ath.row(i).dot(q) >= R.bth(i)) in_facet = false;
      for (Eigen::Index i = 0; i < R.Ath.rows() && in_facet; ++i)
        if (R.facet_kind[i] == kDomainFacet && R.Ath.row(i).dot(q) > R.bth(i) + 1e-12) in_facet = false;
      if (!in_facet) {
        ++rep.facets_skipped;
        continue;
      }
      ++done;
      ++rep.facets_checked;
      const Eigen::VectorXd beyond = q + o.facet_step * (1.0 + q.cwiseAbs().maxCoeff()) * a / a.norm();
      // A step that leaves the domain has no neighbour to find.
      if ((beyond.array() < problem.theta_lb.array()).any() ||
          (beyond.array() > problem.theta_ub.array()).any()) {
        --rep.facets_checked;
        ++rep.facets_skipped;
        continue;
      }
      const auto st = qp.Solve(problem.f + problem.F * beyond, lb,
                               problem.b + problem.B * beyond, false);
      if (st == online::QpStatus::kInfeasible) continue;  // edge of the feasible set
      // The region holding the point: among the candidates when a list is
      // given, else among all regions.
      if (o.candidates) o.candidates(beyond, &cand);
      const std::size_t count = o.candidates ? cand.size() : regions.size();
      int hit = -1;
      for (std::size_t jj = 0; jj < count && hit < 0; ++jj) {
        const std::size_t j = o.candidates ? static_cast<std::size_t>(cand[jj]) : jj;
        if (static_cast<int>(j) != ri && j < regions.size() && regions[j].Contains(beyond, 1e-12))
          hit = static_cast<int>(j);
      }
      if (hit < 0) {
        if (o.complete) {
          fail(ri, "gap beyond facet " + std::to_string(f));
        } else {
          ++rep.facets_uncovered;  // the edge of the stored part: the fallback QP's
        }
        continue;
      }
      Eigen::VectorXd z;
      double rad;
      const std::string why = kkt(regions[hit].active, beyond, ToQ(beyond), &z, &rad);
      if (!why.empty()) fail(hit, "beyond facet " + std::to_string(f) + " of region " +
                                      std::to_string(ri) + ": " + why);
    }
  });
  CertifyReport rep;
  for (const CertifyReport& r : per) {
    rep.regions_checked += r.regions_checked;
    rep.points_checked += r.points_checked;
    rep.facets_checked += r.facets_checked;
    rep.facets_skipped += r.facets_skipped;
    rep.facets_uncovered += r.facets_uncovered;
    rep.points_exact += r.points_exact;
    rep.max_law_error = std::max(rep.max_law_error, r.max_law_error);
    rep.failures.insert(rep.failures.end(), r.failures.begin(), r.failures.end());
  }
  return rep;
}

}  // namespace empc::offline

// ---- tables -> regions ------------------------------------------------------
#include <CGAL/Gmpzf.h>
#include <CGAL/QP_functions.h>
#include <CGAL/QP_models.h>

#include "empc/online/plain_data.h"
#include "empc/online/point_location.h"
#include "mpqp_lp.h"

namespace empc::offline {
namespace {

// The Chebyshev ball of {G s <= h} (rows of unit norm, enabled ones only):
// max rho s.t. G s + rho <= h, rho <= 1, solved exactly (CGAL's LP solver
// over Gmpzf on the double data). Returns rho and the centre rounded to
// doubles; -inf when the LP finds no solution.
double ExactChebyshevBall(const Eigen::MatrixXd& G, const Eigen::VectorXd& h,
                          const std::vector<char>& enabled, Eigen::VectorXd* centre) {
  const int d = static_cast<int>(G.cols());
  CGAL::Quadratic_program<double> lp(CGAL::SMALLER, false, 0, false, 0);
  int row = 0;
  for (Eigen::Index j = 0; j < G.rows(); ++j) {
    if (!enabled[j]) continue;
    for (int c = 0; c < d; ++c)
      if (G(j, c) != 0) lp.set_a(c, row, G(j, c));
    lp.set_a(d, row, 1.0);
    lp.set_b(row, h(j));
    ++row;
  }
  lp.set_u(d, true, 1.0);
  lp.set_c(d, -1.0);
  for (int c = 0; c <= d; ++c) lp.set_l(c, false, 0);  // every variable free (and seen)
  const auto sol = CGAL::solve_linear_program(lp, CGAL::Gmpzf());
  if (!sol.is_optimal()) return -std::numeric_limits<double>::infinity();
  centre->resize(d);
  double rho = 0;
  int c = 0;
  for (auto it = sol.variable_values_begin(); it != sol.variable_values_end(); ++it, ++c) {
    if (c < d) (*centre)(c) = CGAL::to_double(*it);
    else rho = CGAL::to_double(*it);
  }
  return rho;
}

}  // namespace

std::function<void(const Eigen::VectorXd&, std::vector<int>*)> TableCandidates(const regions::Table& t) {
  return [&t](const Eigen::VectorXd& theta, std::vector<int>* out) {
    out->clear();
    if (theta.size() != t.parameter_dim) return;
    const std::int32_t leaf = online::LocateLeaf(t, theta.data());
    if (leaf < 0) return;
    for (std::int32_t c = t.leaf_begin[leaf]; c < t.leaf_begin[leaf + 1]; ++c) out->push_back(t.leaf_region[c]);
  };
}

// Chebyshev radii (normalised coordinates) below which RegionsFromTable
// solves the ball's LP exactly.
constexpr double kExactBallBelow = 1e-6;

TableRegions RegionsFromTable(const regions::Table& t) {
  using online::MatrixFromRowMajor;
  using online::VectorFromStd;
  const regions::ParametricQp& q = t.controller.qp;
  const int n = q.num_variables, m2 = q.num_constraints, p = t.parameter_dim;
  const Eigen::MatrixXd A = MatrixFromRowMajor(q.A, m2, n);
  const Eigen::MatrixXd L = MatrixFromRowMajor(q.L, m2, p);
  const Eigen::MatrixXd U = MatrixFromRowMajor(q.U, m2, p);
  TableRegions out;
  out.complete = t.complete;
  MpqpProblem& P = out.problem;
  P.H = MatrixFromRowMajor(q.H, n, n);
  P.f = VectorFromStd(q.f);
  P.F = MatrixFromRowMajor(q.F, n, p);
  P.theta_lb = VectorFromStd(t.domain_lb);
  P.theta_ub = VectorFromStd(t.domain_ub);
  P.T.resize(0, p);
  P.t.resize(0);
  std::vector<int> code_to_row(2 * m2, -1);
  std::vector<Eigen::RowVectorXd> rows, brow;
  std::vector<double> b;
  for (int k = 0; k < m2; ++k) {
    if (std::abs(q.ub[k]) < regions::kInfinity) {
      code_to_row[2 * k] = static_cast<int>(b.size());
      rows.push_back(A.row(k));
      b.push_back(q.ub[k]);
      brow.push_back(U.row(k));
    }
    if (std::abs(q.lb[k]) < regions::kInfinity) {
      code_to_row[2 * k + 1] = static_cast<int>(b.size());
      rows.push_back(-A.row(k));
      b.push_back(-q.lb[k]);
      brow.push_back(-L.row(k));
    }
  }
  const int m = static_cast<int>(b.size());
  P.A.resize(m, n);
  P.B.resize(m, p);
  P.b.resize(m);
  for (int i = 0; i < m; ++i) {
    P.A.row(i) = rows[i];
    P.B.row(i) = brow[i];
    P.b(i) = b[i];
  }
  internal::ActiveSetLp lp;
  for (int r = 0; r < t.num_regions(); ++r) {
    CriticalRegion cr;
    const int own = t.region_begin[r + 1] - t.region_begin[r];
    cr.Ath.resize(own + 2 * p, p);
    cr.bth.resize(own + 2 * p);
    cr.facet_kind.assign(own + 2 * p, 0);
    for (int j = 0; j < own; ++j) {
      const std::int32_t s = t.region_halfspace[t.region_begin[r] + j];
      const std::int32_t h = s >= 0 ? s : ~s;
      const double sign = s >= 0 ? 1.0 : -1.0;
      const Eigen::Map<const Eigen::RowVectorXd> a(&t.halfspace_normal[static_cast<std::size_t>(h) * p], p);
      cr.Ath.row(j) = sign * a;
      cr.bth(j) = sign * t.halfspace_offset[h];
      // A stored facet on the domain box is a domain facet.
      for (int i = 0; i < p; ++i) {
        Eigen::RowVectorXd e = Eigen::RowVectorXd::Zero(p);
        e(i) = 1;
        if (((cr.Ath.row(j) - e).norm() < 1e-12 && std::abs(cr.bth(j) - P.theta_ub(i)) < 1e-9) ||
            ((cr.Ath.row(j) + e).norm() < 1e-12 && std::abs(cr.bth(j) + P.theta_lb(i)) < 1e-9))
          cr.facet_kind[j] = kDomainFacet;
      }
    }
    for (int i = 0; i < p; ++i) {
      cr.Ath.row(own + 2 * i) = Eigen::RowVectorXd::Unit(p, i);
      cr.bth(own + 2 * i) = P.theta_ub(i);
      cr.Ath.row(own + 2 * i + 1) = -Eigen::RowVectorXd::Unit(p, i);
      cr.bth(own + 2 * i + 1) = -P.theta_lb(i);
      cr.facet_kind[own + 2 * i] = cr.facet_kind[own + 2 * i + 1] = kDomainFacet;
    }
    for (std::int32_t j = t.active_begin[r]; j < t.active_begin[r + 1]; ++j) {
      const int row = code_to_row.at(t.active_row[j]);
      if (row >= 0) cr.active.push_back(row);
    }
    std::sort(cr.active.begin(), cr.active.end());
    const int l = t.region_law[r];
    cr.K = Eigen::Map<const online::RowMajorMatrix>(&t.law_gain[static_cast<std::size_t>(l) * t.law_dim * p], t.law_dim, p);
    cr.k = Eigen::Map<const Eigen::VectorXd>(&t.law_offset[static_cast<std::size_t>(l) * t.law_dim], t.law_dim);
    // Fixed components (lb == ub) are substituted into the region's own
    // rows, so facet normals live in the free components (the domain pins
    // keep them fixed).
    std::vector<int> free;
    for (int i = 0; i < p; ++i)
      if (P.theta_lb(i) < P.theta_ub(i)) free.push_back(i);
    const int d = static_cast<int>(free.size());
    const Eigen::VectorXd mid = 0.5 * (P.theta_lb + P.theta_ub);
    const Eigen::VectorXd half = 0.5 * (P.theta_ub - P.theta_lb);
    for (int j = 0; j < own; ++j)
      for (int i = 0; i < p; ++i)
        if (!(P.theta_lb(i) < P.theta_ub(i)) && cr.Ath(j, i) != 0) {
          cr.bth(j) -= cr.Ath(j, i) * mid(i);
          cr.Ath(j, i) = 0;
        }
    // Chebyshev centre in box-normalised free coordinates s (theta = mid + half .* s).
    Eigen::MatrixXd G(cr.Ath.rows(), d);
    Eigen::VectorXd h(cr.Ath.rows());
    std::vector<char> enabled(cr.Ath.rows(), 1);
    for (Eigen::Index j = 0; j < cr.Ath.rows(); ++j) {
      double rhs = cr.bth(j);
      for (int i = 0; i < p; ++i) rhs -= cr.Ath(j, i) * mid(i);
      for (int c = 0; c < d; ++c) G(j, c) = cr.Ath(j, free[c]) * half(free[c]);
      const double norm = G.row(j).norm();
      if (norm < 1e-14) {
        enabled[j] = 0;  // pins a fixed component only
        G.row(j).setZero();
        h(j) = 0;
      } else {
        G.row(j) /= norm;
        h(j) = rhs / norm;
      }
    }
    Eigen::MatrixXd Gext;
    Eigen::VectorXd hext, centre_s;
    std::vector<char> en_ext;
    cr.chebyshev_radius = d > 0 ? internal::ChebyshevBall(lp, G, h, enabled, Eigen::VectorXd::Zero(d),
                                                          1.0, &centre_s, &Gext, &hext, &en_ext)
                                : 0.0;
    // Slivers (the solver keeps regions down to a radius of 1e-8) are
    // beyond what the double LP resolves from the stored rows: it returned
    // radii of -5e-8 to -2e-9 for 24 of the 12 235 regions of paper-case2
    // N = 5, whose exact radii are 1.1e-8 to 5.6e-8. Those get the exact LP.
    if (d > 0 && !(cr.chebyshev_radius >= kExactBallBelow)) {
      Eigen::VectorXd exact_centre;
      const double rho = ExactChebyshevBall(G, h, enabled, &exact_centre);
      if (rho > 0) {
        cr.chebyshev_radius = rho;
        centre_s = exact_centre;
      }
    }
    cr.chebyshev_center = mid;
    for (int c = 0; c < d; ++c) cr.chebyshev_center(free[c]) = mid(free[c]) + half(free[c]) * centre_s(c);
    out.regions.push_back(std::move(cr));
  }
  return out;
}

}  // namespace empc::offline
