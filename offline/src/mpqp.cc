// SPDX-License-Identifier: MIT
// mp-QP solver: level-synchronous facet-to-facet exploration (docs/mpqp.md).
#include "empc/offline/mpqp.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <unordered_set>

#include <Eigen/Cholesky>

#include "empc/online/active_set_qp.h"
#include "mpqp_internal.h"
#include "mpqp_kernels.h"
#include "mpqp_lp.h"
#include "parallel_for.h"

namespace empc::offline {
namespace internal {
namespace {
constexpr double kAbsent = 1e20;
// Tasks per chunk of a BFS level (phases A-D run per chunk).
constexpr std::size_t kTaskChunk = 4096;
}  // namespace

Eigen::VectorXd Scaled::ToS(const Eigen::VectorXd& theta) const {
  Eigen::VectorXd s(p);
  for (int j = 0; j < p; ++j) s(j) = (theta(free_idx[j]) - theta0(free_idx[j])) / half(free_idx[j]);
  return s;
}

Eigen::VectorXd Scaled::ToTheta(const Eigen::VectorXd& s) const {
  Eigen::VectorXd th = theta0;
  for (int j = 0; j < p; ++j) th(free_idx[j]) += half(free_idx[j]) * s(j);
  return th;
}

Scaled MakeScaled(const MpqpProblem& pr) {
  Scaled S;
  S.n = pr.num_variables();
  S.m = pr.num_constraints();
  S.pf = pr.num_parameters();
  S.theta0 = 0.5 * (pr.theta_lb + pr.theta_ub);
  S.half = 0.5 * (pr.theta_ub - pr.theta_lb);
  for (int i = 0; i < S.pf; ++i) {
    if (pr.theta_ub(i) > pr.theta_lb(i)) {
      S.free_idx.push_back(i);
    } else {
      S.theta0(i) = pr.theta_lb(i);
      S.half(i) = 0;
    }
  }
  S.p = static_cast<int>(S.free_idx.size());
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(S.pf, S.p);
  for (int j = 0; j < S.p; ++j) E(S.free_idx[j], j) = S.half(S.free_idx[j]);
  S.H = pr.H;
  S.A = pr.A;
  S.f_s = pr.f + pr.F * S.theta0;
  S.F_s = pr.F * E;
  S.b_s = pr.b + pr.B * S.theta0;
  S.B_s = pr.B * E;
  // Domain rows.
  const int q = static_cast<int>(pr.T.rows());
  S.Gdom.resize(2 * S.p + q, S.p);
  S.hdom.resize(2 * S.p + q);
  int r = 0;
  for (int j = 0; j < S.p; ++j) {
    S.Gdom.row(r).setZero();
    S.Gdom(r, j) = 1;
    S.hdom(r++) = 1;
    S.Gdom.row(r).setZero();
    S.Gdom(r, j) = -1;
    S.hdom(r++) = 1;
  }
  for (int i = 0; i < q; ++i) {
    Eigen::RowVectorXd a = pr.T.row(i) * E;
    double c = pr.t(i) - pr.T.row(i).dot(S.theta0);
    const double nrm = a.norm();
    if (nrm <= 1e-14 * (1.0 + pr.T.row(i).norm())) {
      if (c < -1e-12) throw std::invalid_argument("mpqp.T: the domain is empty (row " + std::to_string(i) + ")");
      continue;
    }
    S.Gdom.row(r) = a / nrm;
    S.hdom(r++) = c / nrm;
  }
  S.Gdom.conservativeResize(r, S.p);
  S.hdom.conservativeResize(r);
  // Precomputation.
  Eigen::LLT<Eigen::MatrixXd> llt(S.H);
  S.HinvAt = llt.solve(S.A.transpose());
  S.AHA = S.A * S.HinvAt;
  const Eigen::MatrixXd Zu_s = -llt.solve(S.F_s);
  const Eigen::VectorXd zu_s = -llt.solve(S.f_s);
  S.P_s = S.A * Zu_s - S.B_s;
  S.q_s = S.A * zu_s - S.b_s;
  S.Zu_o = -llt.solve(pr.F);
  S.zu_o = -llt.solve(pr.f);
  S.P_o = S.A * S.Zu_o - pr.B;
  S.q_o = S.A * S.zu_o - pr.b;
  S.P_norm = S.P_s.rowwise().norm();
  S.F_o = pr.F;
  S.B_o = pr.B;
  S.f_o = pr.f;
  S.b_o = pr.b;
  S.Hllt = llt;
  return S;
}

Key MakeKey(const std::vector<int>& W, int m) {
  std::vector<std::uint64_t> words((m + 63) / 64, 0);
  for (int i : W) words[i / 64] |= std::uint64_t{1} << (i % 64);
  return Key(reinterpret_cast<const char*>(words.data()), words.size() * 8);
}

void SetupWorkspace(const Scaled& S, Workspace& ws) {
  std::string err;
  online::QpOptions qo;
  qo.max_iterations = 20 * (S.n + S.m) + 100;
  if (!ws.qp.Setup(S.H, S.A, {}, qo, &err)) throw std::invalid_argument("mpqp: QP set-up failed: " + err);
  ws.lb = Eigen::VectorXd::Constant(S.m, -kAbsent);
}

QpOutcome SolveAt(const Scaled& S, Workspace& ws, const Eigen::VectorXd& s,
                  const std::vector<int>* warm, std::vector<int>* W) {
  ws.fq = S.f_s;
  ws.fq.noalias() += S.F_s * s;
  ws.ub = S.b_s;
  ws.ub.noalias() += S.B_s * s;
  if (warm && !warm->empty()) {
    std::vector<signed char> sides(warm->size(), 1);
    ws.qp.SetWorkingSet(warm->data(), sides.data(), static_cast<int>(warm->size()));
    ++ws.qp_solves;
    const auto st = ws.qp.Solve(ws.fq, ws.lb, ws.ub, true);
    if (st == online::QpStatus::kInfeasible) return QpOutcome::kInfeasible;
    if (st != online::QpStatus::kOptimal) return QpOutcome::kFailure;
  } else {
    ws.qp.ClearWorkingSet();
    ++ws.qp_solves;
    const auto st = ws.qp.Solve(ws.fq, ws.lb, ws.ub, false);
    if (st == online::QpStatus::kInfeasible) return QpOutcome::kInfeasible;
    if (st != online::QpStatus::kOptimal) return QpOutcome::kFailure;
  }
  W->clear();
  for (int i = 0; i < ws.qp.working_set_size(); ++i) W->push_back(ws.qp.working_set_row(i));
  std::sort(W->begin(), W->end());
  return QpOutcome::kOptimal;
}

namespace {

// Room along +normal from `point` before another row of {G x <= h} blocks.
double RoomAlong(const Eigen::MatrixXd& G, const Eigen::VectorXd& h, int skip,
                 const Eigen::VectorXd& point, const Eigen::VectorXd& normal) {
  double room = std::numeric_limits<double>::infinity();
  for (int i = 0; i < G.rows(); ++i) {
    if (i == skip) continue;
    const double dot = G.row(i).dot(normal);
    if (dot <= 1e-12) continue;
    room = std::min(room, std::max(h(i) - G.row(i).dot(point), 0.0) / dot);
  }
  return room;
}

// Chebyshev centre of facet `row` of {G x <= h} (the largest (p-1)-ball in
// the facet), from a feasible point on it. Returns the radius.
double FacetCenter(ActiveSetLp& lp, const Eigen::MatrixXd& G, const Eigen::VectorXd& h, int row,
                   const Eigen::VectorXd& start, Eigen::VectorXd* center) {
  const int m = static_cast<int>(G.rows()), d = static_cast<int>(G.cols());
  const Eigen::VectorXd a = G.row(row).transpose();
  Eigen::MatrixXd Ge(m + 2, d + 1);
  Eigen::VectorXd he(m + 2);
  for (int i = 0; i < m; ++i) {
    Ge.row(i).head(d) = G.row(i);
    Ge(i, d) = i == row ? 0.0 : (G.row(i).transpose() - G.row(i).dot(a) * a).norm();
    he(i) = h(i);
  }
  Ge.row(m).head(d) = -a.transpose();
  Ge(m, d) = 0;
  he(m) = -h(row);
  Ge.row(m + 1).setZero();
  Ge(m + 1, d) = 1;
  he(m + 1) = 1;
  std::vector<char> en(m + 2, 1);
  Eigen::VectorXd x(d + 1);
  x.head(d) = start - (a.dot(start) - h(row)) * a;  // onto the hyperplane
  double r0 = 1;
  for (int i = 0; i < m; ++i)
    if (i != row && Ge(i, d) > 1e-12) r0 = std::min(r0, (h(i) - G.row(i).dot(x.head(d))) / Ge(i, d));
  x(d) = std::min(r0, 0.0);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(d + 1);
  c(d) = 1;
  lp.Maximize(Ge, he, en, c, x, std::numeric_limits<double>::infinity());
  *center = x.head(d);
  double r = 1;
  for (int i = 0; i < m; ++i)
    if (i != row && Ge(i, d) > 1e-12) r = std::min(r, (h(i) - G.row(i).dot(*center)) / Ge(i, d));
  return r;
}

// The laws of active sets whose row-scaled Gram matrix (ComputeRegion's
// dependence test) has a Cholesky pivot below this are refined
// (RefineLaw). Measured at the region centres of paper-case2 N = 20
// (20 000 regions), the step changed the law by up to 1.7e-7 (pivot 1e-3
// to 1e-2, 283 regions), 1.1e-8 (1e-2 to 0.1, 2 138) and 5.2e-11 (above
// 0.1, 17 661), relative to 1 + |z|; refining every law cost ~15 % of the
// solver's time, these 12 % nothing measurable.
constexpr double kRefineBelow = 0.1;

// One step of iterative refinement of the law of active set W (k > 0 rows)
// against the problem's own data, X = [K k], L = [KL kl] in theta: the KKT
// equations H X + A_W' L = -[F f], A_W X = [B_W b_W] have the residuals
// R1, R2, and the correction solves the same system by the same Schur
// complement (gw: the Cholesky factor of Gw = A_W H^-1 A_W'):
// dL = Gw^-1 (A_W H^-1 R1 - R2), dX = H^-1 R1 - H^-1 A_W' dL. The law from
// the Schur complement alone carries an error of about cond(Gw) eps
// relative (A H^-1 A' itself is rounded); residuals in double against the
// problem's data bring it down to the KKT system's own conditioning. On
// the default paper-case2 table this took the worst law error that
// `empc certify` found from 1.7e-7 to 6.4e-11 (a residual in long double
// gave the same).
void RefineLaw(const Scaled& S, const std::vector<int>& W, const Eigen::LLT<Eigen::MatrixXd>& gw,
               RegionS* R) {
  const int n = S.n, k = static_cast<int>(W.size()), c = S.pf + 1;
  Eigen::MatrixXd X(n, c), L(k, c), R1(n, c), R2(k, c);
  X << R->K, R->k;
  L << R->KL, R->kl;
  const Eigen::MatrixXd AW = S.A(W, Eigen::all);
  R1 << -S.F_o, -S.f_o;
  R1.noalias() -= S.H * X;
  R1.noalias() -= AW.transpose() * L;
  R2 << S.B_o(W, Eigen::all), S.b_o(W);
  R2.noalias() -= AW * X;
  const Eigen::MatrixXd Y = S.Hllt.solve(R1);
  const Eigen::MatrixXd dL = gw.solve(AW * Y - R2);
  X += Y;
  X.noalias() -= S.HinvAt(Eigen::all, W) * dL;
  L += dL;
  R->K = X.leftCols(S.pf);
  R->k = X.col(S.pf);
  R->KL = L.leftCols(S.pf);
  R->kl = L.col(S.pf);
}

// Relative tolerance of ComputeRegion's check of the law at the centre.
constexpr double kLawCheck = 1e-8;

// Computes the region of active set W. Returns false when it is empty,
// lower dimensional, or its law fails its KKT conditions at the centre.
bool ComputeRegion(const Scaled& S, const MpqpOptions& o, Workspace& ws,
                   const std::vector<int>& W, const Eigen::VectorXd& s_start, RegionS* R,
                   Eigen::VectorXd* lambda_at_start) {
  const int m = S.m, p = S.p, k = static_cast<int>(W.size());
  std::vector<int> notW;
  notW.reserve(m - k);
  {
    std::size_t w = 0;
    for (int i = 0; i < m; ++i) {
      if (w < W.size() && W[w] == i) {
        ++w;
        continue;
      }
      notW.push_back(i);
    }
  }
  Eigen::MatrixXd KL_s(k, p);
  Eigen::VectorXd kl_s(k);
  Eigen::LLT<Eigen::MatrixXd> gw;
  Eigen::MatrixXd AHA_nW;
  double dg_min = 1.0;
  if (k > 0) {
    Eigen::MatrixXd Gw = S.AHA(W, W);
    gw.compute(Gw);
    if (gw.info() != Eigen::Success) return false;
    // Dependence test on the row-scaled Gram D Gw D (D = diag(Gw)^-1/2): its
    // Cholesky diagonal is D L's; rows of very different norms are fine.
    const Eigen::VectorXd dg =
        gw.matrixLLT().diagonal().cwiseQuotient(Gw.diagonal().cwiseSqrt());
    dg_min = dg.minCoeff();
    if (dg_min <= 1e-6) return false;  // numerically dependent rows
    KL_s = gw.solve(S.P_s(W, Eigen::all));
    kl_s = gw.solve(S.q_s(W));
    AHA_nW = S.AHA(notW, W);
  }
  if (lambda_at_start) *lambda_at_start = KL_s * s_start + kl_s;
  // Candidate rows.
  const int nrows_max = static_cast<int>(notW.size()) + k + static_cast<int>(S.Gdom.rows());
  Eigen::MatrixXd G(nrows_max, p);
  Eigen::VectorXd h(nrows_max);
  std::vector<int> kind;
  kind.reserve(nrows_max);
  int r = 0;
  const double ztol = o.zero_tolerance;
  const double kl_norm = k > 0 ? KL_s.norm() + kl_s.norm() : 0.0;
  // (a row of the column-major matrices below is strided: it is copied into
  // a contiguous workspace row, as Eigen would into a temporary, so the
  // reductions below round as they always did, without an allocation per
  // row)
  Eigen::RowVectorXd& arow = ws.candidate_row;
  arow.resize(p);
  auto add_row = [&](const Eigen::Ref<const Eigen::RowVectorXd>& a, double c, double scale,
                     int kd) -> bool {
    const double nrm = a.norm();
    if (nrm <= ztol * (scale + 1e-300)) {
      return c >= -ztol * (scale + 1.0);  // constant row: false = empty region
    }
    const double cn = c / nrm;
    if (kd != kDomainFacet && a.cwiseAbs().sum() / nrm <= cn - o.redundancy_tolerance)
      return true;  // redundant over the whole box
    G.row(r) = a / nrm;
    h(r) = cn;
    kind.push_back(kd);
    ++r;
    return true;
  };
  {
    Eigen::MatrixXd Pn(notW.size(), p);
    Eigen::VectorXd qn(notW.size());
    Pn = S.P_s(notW, Eigen::all);
    qn = S.q_s(notW);
    if (k > 0) {
      Pn.noalias() -= AHA_nW * KL_s;
      qn.noalias() -= AHA_nW * kl_s;
    }
    for (std::size_t t = 0; t < notW.size(); ++t) {
      const int i = notW[t];
      const double scale = S.P_norm(i) + (k > 0 ? AHA_nW.row(t).norm() * kl_norm : 0.0) +
                           std::abs(S.q_s(i));
      arow = Pn.row(t);
      if (!add_row(arow, -qn(t), scale, i)) return false;
    }
    KL_s *= -1.0;  // (its last use: the rows -KL_s lambda <= kl_s, negated in place)
    for (int j = 0; j < k; ++j) {
      const double scale = kl_norm + 1.0;
      arow = KL_s.row(j);
      if (!add_row(arow, kl_s(j), scale, -1 - j)) return false;
    }
    for (int d = 0; d < S.Gdom.rows(); ++d) {
      arow = S.Gdom.row(d);
      add_row(arow, S.hdom(d), 1.0, kDomainFacet);
    }
  }
  G.conservativeResize(r, p);
  h.conservativeResize(r);
  if (ws.lp_record) ws.lp_record->push_back({G, h, s_start});
  std::vector<char> en(r, 1);
  // Chebyshev ball.
  Eigen::VectorXd xc;
  ++ws.lp_solves;
  const double radius =
      internal::ChebyshevBall(ws.lp, G, h, en, s_start, 1.0, &xc, &ws.Gext, &ws.hext, &ws.en_ext);
  if (!(radius >= o.min_radius)) return false;
  // Laws in theta coordinates.
  if (k > 0) {
    R->KL = gw.solve(S.P_o(W, Eigen::all));
    R->kl = gw.solve(S.q_o(W));
    const Eigen::MatrixXd HA = S.HinvAt(Eigen::all, W);
    R->K = S.Zu_o - HA * R->KL;
    R->k = S.zu_o - HA * R->kl;
    if (dg_min < kRefineBelow) RefineLaw(S, W, gw, R);
  } else {
    R->KL.resize(0, S.pf);
    R->kl.resize(0);
    R->K = S.Zu_o;
    R->k = S.zu_o;
  }
  // The stored law's own KKT conditions at the centre theta, from the
  // problem's data: the multipliers lambda = KL theta + kl must be >= 0
  // and every row outside W must hold at z = K theta + k, A_i z <= b_i +
  // B_i theta, both to 1e-8 relative to the terms. The rows above say the
  // centre lies inside by its radius, and they do for a well conditioned
  // W. But for a nearly dependent W (multipliers ~1e7, slivers of radius
  // ~1e-7) they can be so far off that the law breaks a constraint by O(1)
  // at the centre (seen at N = 5: 4 of 2 000 regions of a budgeted
  // paper-case2 table, which exact certification rejects). Such a W is no
  // region: dropped, as a dependent one.
  {
    const Eigen::VectorXd th = S.ToTheta(xc);
    const Eigen::VectorXd lam = R->KL * th + R->kl, z = R->K * th + R->k;
    const Eigen::VectorXd rhs = S.b_s + S.B_s * xc, az = S.A * z;
    const Eigen::VectorXd zabs = z.cwiseAbs();
    bool consistent = true;
    for (int a = 0; a < k && consistent; ++a) consistent = lam(a) >= -kLawCheck * (1.0 + std::abs(lam(a)));
    for (int i : notW) {
      if (!consistent) break;
      const double scale = 1.0 + std::abs(S.b_s(i)) + std::abs(rhs(i) - S.b_s(i)) +
                           S.A.row(i).cwiseAbs().dot(zabs);
      consistent = az(i) - rhs(i) <= kLawCheck * scale;
    }
    if (!consistent) {
      ++ws.inconsistent;
      return false;
    }
  }
  // Facets: rays from the centre along each normal mark the rows they leave
  // through (uniquely); LPs decide the rest, removing redundant rows in turn.
  const Eigen::VectorXd slack = h - G * xc;
  // The rows' Gram matrix, in a workspace buffer that only grows (~100 KB
  // at N = 20: allocating it per region showed in the profile).
  if (ws.gram.rows() < r) ws.gram.resize(r + 16, r + 16);
  auto GG = ws.gram.topLeftCorner(r, r);
  {
    // GG = G G', its lower triangle a column at a time (G's rows i >= j
    // times g_j), then mirrored: half the products of G * G'.
    Eigen::VectorXd& gj = ws.row_scratch;
    gj.resize(p);
    const Eigen::Index ld = ws.gram.rows();
    for (int j = 0; j < r; ++j) {
      gj = G.row(j).transpose();
      MatVec(G.data() + j, G.outerStride(), r - j, p, gj.data(), ws.gram.data() + j * ld + j);
    }
    GG.triangularView<Eigen::StrictlyUpper>() = GG.transpose();
  }
  // fpoint.col(j): a point of row j's facet, when fknown[j] (workspace
  // storage, kept between regions).
  Eigen::MatrixXd& fpoint = ws.facet_points;
  if (fpoint.rows() != p || fpoint.cols() < r) fpoint.resize(p, r + 16);
  std::vector<char>& fknown = ws.facet_point_known;
  fknown.assign(r, 0);
  // The row first hit along xc + t d (t > 0), given gd_i = g_i'd, over the
  // enabled rows (null: all) and row `also`, when it is hit uniquely (-1 on
  // a tie or no hit); *t1 its exit time.
  Eigen::VectorXd& ratios = ws.ratio_scratch;
  if (ratios.size() < r + 3) ratios.resize(r + 3);
  const auto first_hit = [&](const double* gd, const char* enabled, int also, double* t1) {
    return FirstHit(gd, slack.data(), r, enabled, also, ratios.data(), t1);
  };
  // inF: the facets known so far (the set F below); first those a ray hits.
  std::vector<char> inF(r, 0);
  for (int j = 0; j < r; ++j) {
    double t1;
    const int a1 = first_hit(GG.col(j).data(), nullptr, -1, &t1);
    if (a1 >= 0 && !inF[a1]) {
      inF[a1] = 1;
      ++ws.ray_facets;
      fpoint.col(a1) = xc + t1 * G.row(j).transpose();
      fknown[a1] = 1;
    }
  }
  // Redundancy by Clarkson's method: row j is first tested by an LP over F
  // (a subset of the rows, so its optimum bounds the full LP's from above):
  // max g_j's over F <= h_j + tol proves j redundant. Otherwise the LP stops
  // at a point x of F's polytope past row j; the segment from the centre to
  // x leaves the region through the row it hits first (uniquely: a facet,
  // with a point in its relative interior). If that is j, j is a facet;
  // otherwise the row hit joins F and j is tested again. An optimal vertex
  // of an earlier LP over F (kept while it satisfies the rows F gained)
  // answers in place of an LP when it is optimal for g_j too (VertexCache),
  // and one past row j shows that j is no redundant row without an LP. An
  // LP starts at the kept vertex with the largest g_j'v, with its working
  // rows and their factor (session 18: 32 % fewer LP iterations at N = 20
  // than from the centre), else at the centre.
  Eigen::VectorXd x(p), c(p), dir(p), gdir(r);
  Eigen::MatrixXd& Gf = ws.Gf;
  Eigen::VectorXd& hf = ws.hf;
  if (Gf.rows() < r || Gf.cols() != p) Gf.resize(r, p);
  if (hf.size() < r) hf.resize(r);
  int nF = 0;
  const auto append_to_F = [&](int i) {
    Gf.row(nF) = G.row(i);
    hf(nF) = h(i);
    ++nF;
  };
  for (int j = 0; j < r; ++j)
    if (inF[j]) append_to_F(j);
  const auto add_to_F = [&](int i) {
    inF[i] = 1;
    append_to_F(i);
    arow = G.row(i);
    ws.vertices.Prune(arow, h(i));  // F's polytope lost the part beyond row i
  };
  ws.vertices.Clear();
  ws.enf.assign(r, 1);
  const double stop_tol = o.redundancy_tolerance;
  // Decides row j (en[j] = 0 while it is tested) by the tests above; false
  // when a tie or an unfinished LP leaves it to the LP over all rows.
  const auto clarkson = [&](int j) {
    for (int round = 0; round <= r; ++round) {
      ActiveSetLpStatus st;
      double best_value;
      const internal::VertexCache::Vertex* best = ws.vertices.Best(c, &best_value);
      if (best && best_value >= h(j) + stop_tol) {  // a known point of F's polytope past row j
        x = best->x;
        st = ActiveSetLpStatus::kReached;
      } else if (const Eigen::VectorXd* v = ws.vertices.Find(c)) {
        x = *v;
        st = ActiveSetLpStatus::kOptimal;  // (c'v below h_j + tol: checked above)
      } else {
        // From the best known vertex (its working rows and factor; Find
        // found none, so it moved none), else from the centre.
        x = best ? best->x : xc;
        ++ws.lp_solves;
        st = ws.lp.Maximize(Gf.topRows(nF), hf.head(nF), ws.enf, c, x, h(j) + stop_tol, 0, best);
        if (st == ActiveSetLpStatus::kOptimal) ws.vertices.Add(ws.lp, x);
      }
      if (st == ActiveSetLpStatus::kOptimal) {  // redundant over F, so over all rows
        ++ws.lp_redundant;
        return true;
      }
      if (st != ActiveSetLpStatus::kReached) return false;
      // Shoot from the centre towards x (x is past row j, inside F).
      dir = x - xc;
      MatVec(G.data(), G.outerStride(), r, p, dir.data(), gdir.data());
      double t1;
      const int a1 = first_hit(gdir.data(), en.data(), j, &t1);
      if (a1 < 0 || !(t1 < 1.0) || inF[a1]) return false;
      fpoint.col(a1) = xc + t1 * dir;
      fknown[a1] = 1;
      ++ws.ray_facets;
      add_to_F(a1);  // a facet: not tested again
      if (a1 == j) {
        en[j] = 1;
        return true;
      }
    }
    return false;
  };
  for (int j = 0; j < r; ++j) {
    if (inF[j]) continue;
    en[j] = 0;
    c = G.row(j).transpose();
    if (clarkson(j)) continue;
    // The LP over all rows (redundant rows found so far disabled).
    x = xc;
    ++ws.lp_solves;
    const ActiveSetLpStatus st = ws.lp.Maximize(G, h, en, c, x, h(j) + stop_tol);
    if (st == ActiveSetLpStatus::kOptimal) {  // redundant: stays disabled
      ++ws.lp_redundant;
      continue;
    }
    en[j] = 1;
    if (st == ActiveSetLpStatus::kReached) {
      const double den = c.dot(x - xc);
      const double t = den > 0 ? slack(j) / den : 0.0;
      fpoint.col(j) = xc + t * (x - xc);
      fknown[j] = 1;
    } else {
      fknown[j] = 0;  // unknown: kept, no step
    }
    add_to_F(j);
  }
  // Assemble.
  int nf = 0;
  for (int j = 0; j < r; ++j) nf += en[j];
  R->W = W;
  R->G.resize(nf, p);
  R->h.resize(nf);
  R->kind.clear();
  R->kind.reserve(nf);
  R->steps.clear();
  R->steps.reserve(nf);
  int f = 0;
  for (int j = 0; j < r; ++j) {
    if (!en[j]) continue;
    R->G.row(f) = G.row(j);
    R->h(f) = h(j);
    R->kind.push_back(kind[j]);
    ++f;
    if (kind[j] == kDomainFacet || !fknown[j]) continue;
    Step st;
    st.row = f - 1;
    st.point = fpoint.col(j);
    st.normal = G.row(j).transpose();
    double room = std::numeric_limits<double>::infinity();
    MatVec(G.data(), G.outerStride(), r, p, st.point.data(), gdir.data());
    for (int i = 0; i < r; ++i) {
      if (i == j || !en[i]) continue;
      const double dot = GG(i, j);
      if (dot <= 1e-12) continue;
      room = std::min(room, std::max(h(i) - gdir(i), 0.0) / dot);
    }
    st.room = room;
    st.eps = std::min(o.step_size, 0.5 * room);
    if (!(st.eps > 0)) st.eps = o.step_size;
    R->steps.push_back(std::move(st));
  }
  R->xc = xc;
  R->radius = radius;
  return true;
}

std::size_t PeakRss() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
  }
  return 0;
}

// Phases A and C on a pool of threads of this process.
class ThreadExecutor final : public MpqpExecutor {
 public:
  explicit ThreadExecutor(int threads) : threads_(threads) {}
  void Start(const Scaled& S, const MpqpOptions& o) override {
    S_ = &S;
    o_ = &o;
    wss_ = std::vector<Workspace>(threads_);
    for (auto& ws : wss_) SetupWorkspace(S, ws);
  }
  int Parallelism() const override { return threads_; }
  void SolveQps(const std::vector<const Eigen::VectorXd*>& s,
                const std::vector<const std::vector<int>*>& warm, std::vector<QpOutcome>* out,
                std::vector<std::vector<int>>* W) override {
    out->assign(s.size(), QpOutcome::kFailure);
    W->assign(s.size(), {});
    ParallelFor(threads_, static_cast<int>(s.size()), [&](int i, int tid) {
      (*out)[i] = SolveAt(*S_, wss_[tid], *s[i], warm[i], &(*W)[i]);
    });
  }
  void ComputeRegions(const std::vector<const std::vector<int>*>& W,
                      const std::vector<const Eigen::VectorXd*>& s, Clock::time_point deadline,
                      std::vector<RegionResult>* out) override {
    out->assign(W.size(), RegionResult());
    std::atomic<bool> time_up{false};
    ParallelFor(threads_, static_cast<int>(W.size()), [&](int i, int tid) {
      if (time_up.load(std::memory_order_relaxed)) return;
      ComputeRegionItem(*S_, *o_, wss_[tid], *W[i], *s[i], &(*out)[i]);
      if (Clock::now() > deadline) time_up = true;
    });
  }
  void AddCounters(MpqpSummary* sum) override {
    for (const auto& ws : wss_) {
      sum->qp_solves += ws.qp_solves;
      sum->lp_solves += ws.lp_solves;
      sum->lp_redundant += ws.lp_redundant;
      sum->ray_facets += ws.ray_facets;
      sum->inconsistent_regions += ws.inconsistent;
    }
  }

 private:
  int threads_;
  const Scaled* S_ = nullptr;
  const MpqpOptions* o_ = nullptr;
  std::vector<Workspace> wss_;
};

// The set across facet `row` of P when the facet is not degenerate: P's set
// plus the row that enters there (kind >= 0) or minus the one whose
// multiplier vanishes there (kind -1-i). False for domain facets.
bool NaturalNeighbourSet(const RegionS& P, int row, std::vector<int>* W) {
  if (row < 0 || row >= static_cast<int>(P.kind.size())) return false;
  const int kd = P.kind[row];
  *W = P.W;
  if (kd >= 0) {
    if (std::binary_search(W->begin(), W->end(), kd)) return false;
    W->insert(std::lower_bound(W->begin(), W->end(), kd), kd);
    return true;
  }
  if (kd == kDomainFacet || -1 - kd >= static_cast<int>(W->size())) return false;
  W->erase(W->begin() + (-1 - kd));
  return true;
}

struct Job {
  int task = 0;
  std::vector<int> W;
  Key key;
  bool natural = false;  // the facet's natural neighbour set, not the QP's
};

}  // namespace

std::size_t RegionSBytes(const RegionS& R) {
  std::size_t b = sizeof(RegionS) + R.W.size() * 4 + R.kind.size() * 4;
  b += (R.G.size() + R.h.size() + R.xc.size() + R.K.size() + R.k.size() + R.KL.size() +
        R.kl.size()) * 8;
  return b;
}

void ComputeRegionItem(const Scaled& S, const MpqpOptions& o, Workspace& ws,
                       const std::vector<int>& W, const Eigen::VectorXd& s, RegionResult* out) {
  Eigen::VectorXd lam;
  out->ok = ComputeRegion(S, o, ws, W, s, &out->region, &lam);
  out->reduced = false;
  if (!out->ok && lam.size() > 0) {
    // Degenerate: drop weakly active rows (multiplier ~ 0 at the point).
    const double tol = o.zero_tolerance * (1.0 + lam.cwiseAbs().maxCoeff());
    std::vector<int> W2;
    for (int a = 0; a < lam.size(); ++a)
      if (lam(a) > tol) W2.push_back(W[a]);
    if (W2.size() < W.size()) {
      out->ok = ComputeRegion(S, o, ws, W2, s, &out->region, nullptr);
      if (out->ok) {
        out->reduced = true;
        out->final_W = std::move(W2);
      }
    }
  }
  out->done = true;
}

MpqpSolution SolveMpqpWith(const MpqpProblem& problem, const MpqpOptions& options,
                           MpqpExecutor& executor, MpqpState* state, MpqpCheckpointSink* checkpoint) {
  if (std::string e = problem.Validate(); !e.empty()) throw std::invalid_argument(e);
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument(e);
  for (const auto& sd : options.seeds)
    if (sd.size() != problem.theta_lb.size())
      throw std::invalid_argument("mpqp_options.seeds: a seed has the wrong size");
  const auto t0 = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  const Scaled S = MakeScaled(problem);
  const MpqpOptions& o = options;
  executor.Start(S, o);
  ActiveSetLp lp;  // facet centres of retries (serial)

  MpqpState& st = *state;
  std::vector<Task>& tasks = st.tasks;
  std::vector<RegionS>& regions = st.regions;
  std::unordered_set<Key>& visited = st.visited;
  std::unordered_set<Key>& lowdim = st.lowdim;
  std::size_t& region_bytes = st.region_bytes;
  MpqpSummary& sum = st.summary;

  if (!st.started) {
    // Seeds: user seeds (clipped to the box) then the domain's Chebyshev centre.
    for (const auto& th : o.seeds) {
      Task t;
      t.s = S.ToS(th).cwiseMax(-1.0).cwiseMin(1.0);
      tasks.push_back(std::move(t));
    }
    Eigen::VectorXd xc, hext;
    Eigen::MatrixXd Gext;
    std::vector<char> en(S.Gdom.rows(), 1), en_ext;
    const double r = internal::ChebyshevBall(lp, S.Gdom, S.hdom, en, Eigen::VectorXd::Zero(S.p), 1.0,
                                             &xc, &Gext, &hext, &en_ext);
    if (!(r > o.min_radius)) throw std::invalid_argument("mpqp.T: the domain is lower dimensional or empty");
    Task t;
    t.s = xc;
    tasks.push_back(std::move(t));
    st.started = true;
  } else {
    for (const Task& t : tasks)
      if (t.s.size() != S.p || t.parent >= static_cast<long>(regions.size()))
        throw std::invalid_argument("mpqp: the resumed state does not match the problem");
  }

  bool stopped = false;
  std::string reason = "complete";
  double last_progress = 0;
  const Clock::time_point deadline =
      o.max_seconds >= 1e9 ? Clock::time_point::max()
                           : t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.max_seconds));

  auto make_retry = [&](const Task& t, std::vector<Task>* out) {
    if (t.parent < 0) return;
    if (t.attempt >= o.max_step_retries) {
      ++sum.unresolved_steps;
      return;
    }
    Task r = t;
    ++r.attempt;
    if (r.attempt == 1 && r.step.row >= 0) {
      // Re-centre on the facet: its Chebyshev centre, then a step within the
      // room the other rows leave there.
      const RegionS& P = regions[t.parent];
      Eigen::VectorXd fc;
      ++sum.facet_centres;
      const double rf = FacetCenter(lp, P.G, P.h, r.step.row, r.step.point, &fc);
      ++sum.lp_solves;
      if (rf > o.min_radius) {
        r.step.point = fc;
        r.step.room = RoomAlong(P.G, P.h, r.step.row, fc, r.step.normal);
        r.step.eps = std::min(o.step_size, 0.5 * r.step.room);
        r.s = fc + r.step.eps * r.step.normal;
        out->push_back(std::move(r));
        return;
      }
      ++sum.thin_facets;  // (p-1)-dimensionally negligible facet: not a hole
      return;
    }
    // Larger step, and a deterministic tangential perturbation.
    std::mt19937_64 rng(0x9e3779b97f4a7c15ull * (r.attempt + 1) +
                        static_cast<std::uint64_t>(t.parent) * 1000003ull);
    std::normal_distribution<double> nd;
    Eigen::VectorXd dir(S.p);
    for (int i = 0; i < S.p; ++i) dir(i) = nd(rng);
    dir -= dir.dot(r.step.normal) * r.step.normal;
    if (dir.norm() > 0) dir.normalize();
    // Beyond the room: past a thin (dropped, lower-dimensional) neighbour.
    const double eps = std::max(o.step_size, std::min(4.0 * r.step.room, 1e3 * o.step_size));
    r.step.eps = eps;
    r.s = r.step.point + eps * r.step.normal + (r.attempt > 1 ? eps : 0.0) * dir;
    out->push_back(std::move(r));
  };

  // Keys claimed during the current level (undone when a budget stops it).
  std::vector<Key> level_visited, level_lowdim;
  MpqpSummary level_start_sum;
  std::size_t level_start_regions = 0, level_start_bytes = 0;
  std::vector<QpOutcome> qpOut;
  std::vector<std::vector<int>> qpW;
  std::vector<RegionResult> results;

  while (!tasks.empty()) {
    if (checkpoint) checkpoint->Save(st, false);
    level_start_sum = sum;
    level_start_regions = regions.size();
    level_start_bytes = region_bytes;
    level_visited.clear();
    level_lowdim.clear();
    ++sum.levels;
    // The level's tasks go through phases A-D in chunks of kTaskChunk, so a
    // budget stops a level after the chunk it is met in rather than after
    // solving every QP of the level (chunk sizes are counts: the result does
    // not depend on the thread count). A later chunk's claims see what the
    // earlier chunks' regions taught (lower-dimensional sets, reduced sets).
    std::vector<Task> next;
    std::size_t task_end = 0, jobs_left = 0;
    for (std::size_t task_begin = 0; task_begin < tasks.size() && !stopped; task_begin = task_end) {
      task_end = std::min(tasks.size(), task_begin + kTaskChunk);
      const std::size_t n_chunk = task_end - task_begin;
      // Phase A: QPs at the task points (executor).
      {
        std::vector<const Eigen::VectorXd*> pts(n_chunk);
        std::vector<const std::vector<int>*> warm(n_chunk);
        for (std::size_t i = 0; i < n_chunk; ++i) {
          const Task& t = tasks[task_begin + i];
          pts[i] = &t.s;
          // Retries past the first solve cold: the warm start may steer the dual
          // active set into a degenerate (lower-dimensional) basis.
          warm[i] = t.parent >= 0 && t.attempt < 2 ? &regions[t.parent].W : nullptr;
        }
        executor.SolveQps(pts, warm, &qpOut, &qpW);
      }
      // Phase B: claim new active sets (serial, in task order).
      std::vector<Job> jobs;
      for (std::size_t li = 0; li < n_chunk; ++li) {
        const std::size_t i = task_begin + li;
        const Task& t = tasks[i];
        if (qpOut[li] == QpOutcome::kInfeasible) {
          if (t.parent >= 0) ++sum.infeasible_steps;
          continue;
        }
        if (qpOut[li] == QpOutcome::kFailure) {
          make_retry(t, &next);
          continue;
        }
        Key key = MakeKey(qpW[li], S.m);
        // The facet's natural neighbour: the parent's set with the entering
        // row added (primal facet) or the leaving one removed (dual facet).
        // Where the partition is degenerate, a facet can border several
        // regions and the step point reaches only one of them; when the QP
        // there returns another set, the natural one is built too (from the
        // same point), so a region on the far side is not missed just because
        // the step point lies in its neighbour.
        std::vector<int> Wn;
        if (t.parent >= 0 && NaturalNeighbourSet(regions[t.parent], t.step.row, &Wn) && Wn != qpW[li]) {
          Key nk = MakeKey(Wn, S.m);
          if (!lowdim.count(nk) && visited.insert(nk).second) {
            level_visited.push_back(nk);
            Job j;
            j.task = static_cast<int>(i);
            j.W = std::move(Wn);
            j.key = std::move(nk);
            j.natural = true;
            jobs.push_back(std::move(j));
          }
        }
        if (t.parent >= 0 && qpW[li] == regions[t.parent].W) {
          make_retry(t, &next);  // the step did not leave the region
          continue;
        }
        if (lowdim.count(key)) {
          make_retry(t, &next);
          continue;
        }
        if (!visited.insert(key).second) continue;
        level_visited.push_back(key);
        Job j;
        j.task = static_cast<int>(i);
        j.W = std::move(qpW[li]);
        j.key = std::move(key);
        jobs.push_back(std::move(j));
      }
      // Phase C: regions (executor), in chunks when a region budget could stop
      // the level: a chunk holds what the budget still admits plus a margin
      // for the jobs that give no region, so a budgeted run does not build a
      // whole level it then discards. Chunk sizes follow from counts only, so
      // the result does not depend on the thread count.
      results.assign(jobs.size(), RegionResult());
      std::size_t computed = 0;
      const auto compute_chunk = [&]() {
        std::size_t n = jobs.size() - computed;
        const long left = o.max_regions - static_cast<long>(regions.size());
        if (left >= 0 && static_cast<std::size_t>(left) < n / 2)
          n = std::min(n, static_cast<std::size_t>(left) + static_cast<std::size_t>(left) / 4 + 64);
        std::vector<const std::vector<int>*> ws(n);
        std::vector<const Eigen::VectorXd*> pts(n);
        for (std::size_t i = 0; i < n; ++i) {
          ws[i] = &jobs[computed + i].W;
          pts[i] = &tasks[jobs[computed + i].task].s;
        }
        std::vector<RegionResult> chunk;
        executor.ComputeRegions(ws, pts, deadline, &chunk);
        for (std::size_t i = 0; i < n; ++i) results[computed + i] = std::move(chunk[i]);
        computed += n;
      };
      // Phase D: accept in order (serial).
      std::size_t ji = 0;
      for (; ji < jobs.size(); ++ji) {
        if (ji == computed) compute_chunk();
        Job& j = jobs[ji];
        RegionResult& res = results[ji];
        if (!res.done) break;
        const Task& t = tasks[j.task];
        if (!res.ok) {
          if (j.natural) {
            // No region for the natural set from here: unclaim it (not marked
            // lower dimensional: a QP may still find the set where it is
            // optimal, and the degenerate reduction from that point may work).
            visited.erase(j.key);
            continue;
          }
          if (lowdim.insert(j.key).second) level_lowdim.push_back(j.key);
          ++sum.lower_dimensional;
          make_retry(t, &next);
          continue;
        }
        if (j.natural) ++sum.natural_neighbours;
        if (res.reduced) {
          Key fk = MakeKey(res.final_W, S.m);
          if (!visited.insert(fk).second) continue;
          level_visited.push_back(std::move(fk));
        }
        if (static_cast<long>(regions.size()) >= o.max_regions) {
          stopped = true;
          reason = "max_regions";
          break;
        }
        const std::size_t rb = RegionSBytes(res.region);
        if (region_bytes + rb > o.max_memory_bytes) {
          stopped = true;
          reason = "max_memory";
          break;
        }
        region_bytes += rb;
        const int id = static_cast<int>(regions.size());
        for (Step& sp : res.region.steps) {
          Task nt;
          nt.parent = id;
          nt.s = sp.point + sp.eps * sp.normal;
          nt.step = std::move(sp);
          next.push_back(std::move(nt));
        }
        sum.facets += static_cast<long>(res.region.steps.size());
        res.region.steps.clear();
        res.region.steps.shrink_to_fit();
        regions.push_back(std::move(res.region));
      }
      jobs_left = jobs.size() - ji;
      if (jobs_left > 0 || (task_end < tasks.size() && elapsed() > o.max_seconds)) break;
    }
    if (!stopped && (jobs_left > 0 || task_end < tasks.size())) {
      stopped = true;
      reason = "max_seconds";
    }
    if (!stopped && elapsed() > o.max_seconds && !next.empty()) {
      stopped = true;
      reason = "max_seconds";
    }
    std::size_t task_bytes = next.size() * (sizeof(Task) + 4 * 8 * S.p);
    const std::size_t visited_bytes = (visited.size() + lowdim.size()) * (64 + (S.m + 63) / 64 * 8);
    sum.peak_bytes = std::max(sum.peak_bytes, region_bytes + task_bytes + visited_bytes);
    if (sum.peak_bytes > o.max_memory_bytes && !stopped && !next.empty()) {
      stopped = true;
      reason = "max_memory";
    }
    if (o.progress && (elapsed() - last_progress > 1.0 || stopped || next.empty())) {
      last_progress = elapsed();
      const double rate = regions.size() / std::max(1e-9, elapsed());
      const double eta_regions =
          o.max_regions < 1000000 ? (o.max_regions - static_cast<double>(regions.size())) / std::max(rate, 1e-9) : -1;
      const double eta_time = o.max_seconds - elapsed();
      double eta = eta_regions >= 0 ? std::min(eta_regions, eta_time) : eta_time;
      if (eta > 1e8) eta = -1;
      std::fprintf(stderr,
                   "mpqp: level %ld regions %zu (%.0f/s) frontier %zu elapsed %.1fs eta %s\n",
                   sum.levels, regions.size(), rate, next.size(), elapsed(),
                   eta < 0 ? "unknown (frontier-bound)" : (std::to_string(static_cast<long>(eta)) + "s").c_str());
    }
    if (stopped) {
      sum.frontier_left = static_cast<long>(next.size() + jobs_left + (tasks.size() - task_end));
      if (checkpoint) {
        // Roll the state back to the start of this level (its tasks are still
        // in `tasks`), save it, then restore the partial level for the output.
        std::vector<RegionS> tail(std::make_move_iterator(regions.begin() + level_start_regions),
                                  std::make_move_iterator(regions.end()));
        regions.resize(level_start_regions);
        for (const Key& k : level_visited) visited.erase(k);
        for (const Key& k : level_lowdim) lowdim.erase(k);
        const MpqpSummary now = sum;
        const std::size_t bytes_now = region_bytes;
        sum = level_start_sum;
        region_bytes = level_start_bytes;
        executor.AddCounters(&sum);  // evaluation counters of this run so far
        checkpoint->Save(st, true);
        sum = now;
        region_bytes = bytes_now;
        for (RegionS& R : tail) regions.push_back(std::move(R));
      }
      break;
    }
    tasks = std::move(next);
  }
  if (!stopped && checkpoint) {
    MpqpSummary now = sum;
    executor.AddCounters(&sum);
    checkpoint->Save(st, true);  // the finished exploration: a re-run only rebuilds the output
    sum = now;
  }

  MpqpSolution sol;
  sol.summary = sum;
  MpqpSummary& out_sum = sol.summary;
  out_sum.threads_used = executor.Parallelism();
  out_sum.region_bytes = 0;
  // Output in theta coordinates, sorted canonically by active set.
  std::vector<int> order(regions.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return regions[a].W < regions[b].W; });
  sol.regions.reserve(regions.size());
  for (int idx : order) {
    RegionS& R = regions[idx];
    CriticalRegion cr;
    cr.active = R.W;
    const int nf = static_cast<int>(R.G.rows());
    const int nfixed = S.pf - S.p;
    cr.Ath = Eigen::MatrixXd::Zero(nf + 2 * nfixed, S.pf);
    cr.bth.resize(nf + 2 * nfixed);
    for (int f = 0; f < nf; ++f) {
      double c = R.h(f);
      for (int j = 0; j < S.p; ++j) {
        const int fi = S.free_idx[j];
        cr.Ath(f, fi) = R.G(f, j) / S.half(fi);
        c += R.G(f, j) * S.theta0(fi) / S.half(fi);
      }
      const double nrm = cr.Ath.row(f).norm();
      cr.Ath.row(f) /= nrm;
      cr.bth(f) = c / nrm;
    }
    cr.facet_kind = R.kind;
    int row = nf;
    for (int i = 0; i < S.pf; ++i) {
      if (S.half(i) > 0) continue;
      cr.Ath(row, i) = 1;
      cr.bth(row++) = S.theta0(i);
      cr.Ath(row, i) = -1;
      cr.bth(row++) = -S.theta0(i);
      cr.facet_kind.push_back(kDomainFacet);
      cr.facet_kind.push_back(kDomainFacet);
    }
    cr.K = std::move(R.K);
    cr.k = std::move(R.k);
    cr.KL = std::move(R.KL);
    cr.kl = std::move(R.kl);
    cr.chebyshev_center = S.ToTheta(R.xc);
    cr.chebyshev_radius = R.radius;
    out_sum.region_bytes += cr.bytes();
    sol.regions.push_back(std::move(cr));
    R = RegionS();
  }
  executor.AddCounters(&out_sum);
  out_sum.regions = static_cast<long>(sol.regions.size());
  out_sum.exhausted = !stopped;
  out_sum.complete = !stopped && out_sum.unresolved_steps == 0;
  out_sum.stop_reason =
      stopped ? reason : (out_sum.unresolved_steps == 0 ? "complete" : "exhausted_with_unresolved_steps");
  out_sum.seconds = elapsed();
  out_sum.peak_rss_bytes = PeakRss();
  return sol;
}

}  // namespace internal

MpqpSolution SolveMpqp(const MpqpProblem& problem, const MpqpOptions& options) {
  int threads = options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency());
  internal::ThreadExecutor executor(std::max(1, threads));
  internal::MpqpState state;
  return internal::SolveMpqpWith(problem, options, executor, &state, nullptr);
}

}  // namespace empc::offline
