// SPDX-License-Identifier: MIT
#include "mpqp_lp.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "mpqp_kernels.h"

namespace empc::offline::internal {

// v -= U U'v with v held in NB vector registers (d <= 4 NB): the k dot
// products, then the k updates, without v going through memory in
// between. U's columns are read 4 NB at a time: past row d a read runs
// into the next column, or into the zero column that pads U (see
// Maximize); those lanes meet v's zero padding in the dot products and are
// never stored.
template <int NB>
__attribute__((always_inline)) inline void ProjectOutRegs(const double* U, int d, int k,
                                                          double* v, double* coef) {
  // v into registers straight from v: whole blocks by vector loads, the
  // last partial one by element (a copy through a stack buffer stalled on
  // store forwarding: 16 % of this function).
  const int whole = d / 4, rem = d - 4 * whole;
  V4 r[NB];
  for (int b = 0; b < NB; ++b) {
    if (b < whole) {
      r[b] = EMPC_LD4(v + 4 * b);
    } else {
      const double* t = v + 4 * b;
      r[b] = V4{rem > 0 ? t[0] : 0.0, rem > 1 ? t[1] : 0.0, rem > 2 ? t[2] : 0.0, 0.0};
    }
  }
  for (int j = 0; j < k; ++j) {
    const double* u = U + static_cast<Eigen::Index>(j) * d;
    V4 acc = EMPC_LD4(u) * r[0];
    for (int b = 1; b < NB; ++b) acc += EMPC_LD4(u + 4 * b) * r[b];
    coef[j] = (acc[0] + acc[2]) + (acc[1] + acc[3]);
  }
  for (int j = 0; j < k; ++j) {
    const double* u = U + static_cast<Eigen::Index>(j) * d;
    const double cj = coef[j];
    const V4 cv = {cj, cj, cj, cj};
    for (int b = 0; b < NB; ++b) r[b] -= cv * EMPC_LD4(u + 4 * b);
  }
  for (int b = 0; b < NB; ++b) {
    if (b < whole) {
      EMPC_ST4(v + 4 * b, r[b]);
    } else {
      for (int i = 0; i < rem; ++i) v[4 * b + i] = r[b][i];
    }
  }
}

EMPC_CPU_CLONES void ActiveSetLp::ProjectOut(Eigen::VectorXd& v, Eigen::VectorXd& coef) const {
  const int d = static_cast<int>(U_.rows());
  const double* U = U_.data();
  double* vd = v.data();
  if (k_ == 0) return;
  switch (d <= 3 ? 0 : (d + 3) / 4) {  // (d >= 4: the over-read stays in U, see Maximize)
    case 1: return ProjectOutRegs<1>(U, d, k_, vd, coef.data());
    case 2: return ProjectOutRegs<2>(U, d, k_, vd, coef.data());
    case 3: return ProjectOutRegs<3>(U, d, k_, vd, coef.data());
    case 4: return ProjectOutRegs<4>(U, d, k_, vd, coef.data());
    default: break;
  }
  for (int j = 0; j < k_; ++j) coef(j) = Dot(U + static_cast<Eigen::Index>(j) * d, vd, d);
  for (int j = 0; j < k_; ++j) {
    const double* u = U + static_cast<Eigen::Index>(j) * d;
    const double cj = coef(j);
    for (int i = 0; i < d; ++i) vd[i] -= cj * u[i];
  }
}

EMPC_CPU_CLONES bool ActiveSetLp::AddRow(const Eigen::Ref<const Eigen::MatrixXd>& G, int row) {
  const int d = static_cast<int>(G.cols());
  if (k_ >= d) return false;
  v_ = G.row(row).transpose();
  ProjectOut(v_, uc_);
  // Re-orthogonalise once (classical Gram-Schmidt twice is enough).
  Eigen::VectorXd& w = gp_;  // scratch of size >= d
  ProjectOut(v_, w);
  uc_.head(k_) += w.head(k_);
  const double nv = v_.norm();
  if (!(nv > 1e-12)) return false;
  U_.col(k_) = v_ / nv;
  R_.col(k_).head(k_) = uc_.head(k_);
  R_(k_, k_) = nv;
  R_.col(k_).tail(d - k_ - 1).setZero();
  work_.push_back(row);
  in_work_[row] = 1;
  ++k_;
  return true;
}

// p -= U (U'p): once more against every working row, when the projection
// cancelled most of c. Near the optimum p is c minus nearly all of it (|p|
// down to 1e-10 |c|), so its rounding error, ~1e-16 |c|, is a large part
// of it; a step t ~ 1e10 along such a p left the working rows by t |g'p|
// ~ 1e-7 (seen in a Chebyshev LP of a paper-case3 region: "optimal" at
// radius -2e-7, where the region's true radius is +5.4e-7; the
// multipliers certify the vertex only if its rows are tight). A second
// projection makes g'p ~ 1e-16 |p| instead. (While |p| > |c| / 10 the
// error is already ~1e-15 of |p|.)
void ActiveSetLp::Reorthogonalise(double cnorm) {
  if (k_ > 0 && p_.norm() < 0.1 * cnorm) ProjectOut(p_, uc_);  // (uc_: AddRow's scratch)
}

EMPC_CPU_CLONES void ActiveSetLp::RemoveRow(int pos) {
  // Delete column pos of R, restore the triangle with Givens rotations
  // applied to the rows of R and the columns of U.
  for (int j = pos; j + 1 < k_; ++j) R_.col(j) = R_.col(j + 1);
  for (int j = pos; j + 1 < k_; ++j) {
    const double a = R_(j, j), b = R_(j + 1, j);
    // (|R_ij| is at most the norm of a working row: 1 for the mp-QP's
    // unit rows, sqrt 2 in the Chebyshev LP, so a^2 + b^2 neither
    // overflows nor underflows where a rotation matters; std::hypot's
    // scaling cost 5 % of a build.)
    const double r = std::sqrt(a * a + b * b);
    if (r == 0) continue;
    const double c = a / r, s = b / r;
    for (int col = j; col + 1 < k_; ++col) {
      const double x = R_(j, col), y = R_(j + 1, col);
      R_(j, col) = c * x + s * y;
      R_(j + 1, col) = -s * x + c * y;
    }
    for (int i = 0; i < U_.rows(); ++i) {
      const double x = U_(i, j), y = U_(i, j + 1);
      U_(i, j) = c * x + s * y;
      U_(i, j + 1) = -s * x + c * y;
    }
  }
  --k_;
  in_work_[work_[pos]] = 0;
  work_.erase(work_.begin() + pos);
}

// B = Aw^-1 by Gauss-Jordan on [Aw I] (Aw's row t: G's row work_[t]),
// with partial pivoting; B's column t then belongs to work_[t]. [Aw I] is
// held row-major (aug_'s columns are its rows), so a row operation is one
// contiguous loop.
EMPC_CPU_CLONES bool ActiveSetLp::FormInverse(const Eigen::Ref<const Eigen::MatrixXd>& G) {
  const int d = static_cast<int>(G.cols());
  if (k_ != d) return false;
  const int w = 2 * d;
  aug_.resize(w, d);
  double* a = aug_.data();
  for (int t = 0; t < d; ++t) {
    double* row = a + static_cast<Eigen::Index>(t) * w;
    for (int j = 0; j < d; ++j) row[j] = G(work_[t], j);
    for (int j = 0; j < d; ++j) row[d + j] = j == t ? 1.0 : 0.0;
  }
  for (int j = 0; j < d; ++j) {
    int piv = j;
    for (int i = j + 1; i < d; ++i)
      if (std::abs(a[i * w + j]) > std::abs(a[piv * w + j])) piv = i;
    if (!(std::abs(a[piv * w + j]) > 1e-13)) return false;
    double* rj = a + static_cast<Eigen::Index>(j) * w;
    if (piv != j) std::swap_ranges(rj, rj + w, a + static_cast<Eigen::Index>(piv) * w);
    const double inv = 1.0 / rj[j];
    for (int c = j; c < w; ++c) rj[c] *= inv;
    for (int i = 0; i < d; ++i) {
      if (i == j) continue;
      double* ri = a + static_cast<Eigen::Index>(i) * w;
      const double f = ri[j];
      if (f == 0.0) continue;
      for (int c = j; c < w; ++c) ri[c] -= f * rj[c];
    }
  }
  B_.resize(d, d);
  for (int t = 0; t < d; ++t)
    for (int r = 0; r < d; ++r) B_(r, t) = a[r * w + d + t];
  return true;
}

// Row q replaces the working row at position t: with alpha = g_q'B, the
// new inverse has column t / alpha_t for q and columns s - alpha_s times
// that for the others (Sherman-Morrison for Aw + e_t (g_q - g_t)'). The
// columns after t move one to the left and q's comes last, the order
// RemoveRow and AddRow leave.
EMPC_CPU_CLONES bool ActiveSetLp::Pivot(const Eigen::Ref<const Eigen::MatrixXd>& G, int t, int q) {
  const int d = static_cast<int>(G.cols());
  double* B = B_.data();
  double* g = v_.data();  // g_q, contiguous
  for (int i = 0; i < d; ++i) g[i] = G(q, i);
  double* alpha = cu_.data();
  for (int s = 0; s < d; ++s) alpha[s] = Dot(g, B + static_cast<Eigen::Index>(s) * d, d);
  const double at = alpha[t];
  if (!(std::abs(at) > 1e-12)) return false;  // (the ratio test keeps |at| > 1e-7 |B e_t|)
  double* z = uc_.data();  // q's new column
  const double* bt = B + static_cast<Eigen::Index>(t) * d;
  for (int i = 0; i < d; ++i) z[i] = bt[i] / at;
  for (int s = 0; s < d; ++s) {
    if (s == t) continue;
    double* bs = B + static_cast<Eigen::Index>(s) * d;
    const double a = alpha[s];
    for (int i = 0; i < d; ++i) bs[i] -= a * z[i];
  }
  std::copy(B + static_cast<Eigen::Index>(t + 1) * d, B + static_cast<Eigen::Index>(d) * d,
            B + static_cast<Eigen::Index>(t) * d);
  std::copy(z, z + d, B + static_cast<Eigen::Index>(d - 1) * d);
  in_work_[work_[t]] = 0;
  work_.erase(work_.begin() + t);
  work_.push_back(q);
  in_work_[q] = 1;
  return true;
}

// The working row to drop at a stationary point, from its multipliers
// mu_ (k_ of them): the most negative below -1e-12 (1 + |c|), or after
// repeated zero steps (more than d + 2) the negative one of the smallest
// row index (Bland's rule, against cycling); -1 when none is negative.
int ActiveSetLp::RowToDrop(int zero_steps, double cnorm) const {
  const int d = static_cast<int>(U_.rows());
  int drop = -1;
  double most = -1e-12 * (1.0 + cnorm);
  for (int i = 0; i < k_; ++i) {
    if (mu_(i) < most) {
      if (zero_steps > d + 2) {
        if (drop < 0 || work_[i] < work_[drop]) drop = i;
      } else {
        most = mu_(i);
        drop = i;
      }
    }
  }
  return drop;
}

EMPC_CPU_CLONES ActiveSetLpStatus ActiveSetLp::Maximize(const Eigen::Ref<const Eigen::MatrixXd>& G,
                                        const Eigen::Ref<const Eigen::VectorXd>& h,
                               const std::vector<char>& enabled, const Eigen::VectorXd& c,
                               Eigen::VectorXd& x, double stop_value, int max_iterations,
                               const LpVertex* start) {
  const int m = static_cast<int>(G.rows());
  const int d = static_cast<int>(G.cols());
  if (max_iterations <= 0) max_iterations = 50 + 4 * m + 10 * d;
  if (U_.rows() != d) {
    // One zero column past the d used: ProjectOut's 4-wide reads of the
    // last column end there (4 ceil(d / 4) <= d + 3 <= 2 d for d >= 3).
    // What it reads there meets v's zero padding, so it must be finite
    // (uninitialised memory could hold a NaN; the kernel test fails so).
    U_.setZero(d, d + 1);
    R_.resize(d, d);
    uc_.resize(d);
    cu_.resize(d);
    v_.resize(d);
    mu_.resize(d);
    p_.resize(d);
  }
  if (gp_.size() < std::max(m, d)) gp_.resize(std::max(m, d) + 16);
  if (ratio_.size() < m) ratio_.resize(m + 16);
  work_.clear();
  in_work_.assign(m, 0);
  k_ = 0;
  if (slack_.size() < m) slack_.resize(m + 16);  // (kept between LPs: the row counts vary)
  MatVec(G.data(), G.outerStride(), m, d, x.data(), slack_.data());
  slack_.head(m) = h - slack_.head(m);
  for (int i = 0; i < m; ++i) slack_(i) = std::max(slack_(i), 0.0);
  // At a vertex (k_ = d) the LP runs on B = Aw^-1 (`vertex`), below.
  bool vertex = false;
  if (start) {
    // The vertex's rows, when they are d enabled rows tight at x (else the
    // LP starts at x with no working row). B is formed afresh from them.
    bool ok = static_cast<int>(start->rows.size()) == d;
    for (int r : start->rows) ok = ok && r >= 0 && r < m && enabled[r] && slack_(r) <= 1e-9;
    if (ok) {
      work_ = start->rows;
      for (int r : work_) in_work_[r] = 1;
      k_ = d;
      vertex = FormInverse(G);
      if (!vertex) {
        for (int r : work_) in_work_[r] = 0;
        work_.clear();
        k_ = 0;
      }
    }
  }
  const double cnorm = c.norm();
  iterations_ = 0;
  int zero_steps = 0;
  bool p_current = false;
  while (iterations_ < max_iterations) {
    ++iterations_;
    if (c.dot(x) >= stop_value) return ActiveSetLpStatus::kReached;
    int drop = -1;  // (vertex: the working row that leaves along p)
    if (vertex) {
      // mu = B'c: c = Aw'mu. Along p = -B e_drop the other working rows
      // stay tight and c'p = -mu_drop > 0 (the edge the projection below
      // would give, scaled); the leaving row's rate g'p = -1 cannot block.
      double* mu = mu_.data();
      for (int t = 0; t < d; ++t) mu[t] = Dot(B_.data() + static_cast<Eigen::Index>(t) * d, c.data(), d);
      drop = RowToDrop(zero_steps, cnorm);
      if (drop < 0) return ActiveSetLpStatus::kOptimal;
      p_ = -B_.col(drop);
    } else {
      // p = c - Aw' mu = (I - U U') c,  R mu = U' c (cu_ = U'c). A row
      // added updates both by its new column of U; a removal recomputes them.
      if (!p_current) {
        p_ = c;
        ProjectOut(p_, cu_);  // p = c - U U'c, cu_ = U'c
        Reorthogonalise(cnorm);
        p_current = true;
      }
      if (p_.norm() <= 1e-11 * (1.0 + cnorm)) {
        // Stationary on the current face: c = Aw' mu. R mu = U'c by
        // columns: mu_i, then its column out of the rows above (no chain
        // of dependent subtractions), with the diagonal's reciprocals
        // formed first (independent divisions; uc_ is AddRow's scratch),
        // so the chain has no division either.
        double* mu = mu_.data();
        double* inv = uc_.data();
        for (int i = 0; i < k_; ++i) inv[i] = 1.0 / R_(i, i);
        for (int i = 0; i < k_; ++i) mu[i] = cu_(i);
        for (int i = k_ - 1; i >= 0; --i) {
          const double* Ri = R_.data() + static_cast<Eigen::Index>(i) * d;
          mu[i] *= inv[i];
          const double mi = mu[i];
          for (int t = 0; t < i; ++t) mu[t] -= mi * Ri[t];
        }
        const int out = RowToDrop(zero_steps, cnorm);
        if (out < 0) return ActiveSetLpStatus::kOptimal;
        RemoveRow(out);
        p_current = false;
        continue;
      }
    }
    // Ratio test along p: the smallest slack_i / gp_i over the rows that
    // can block (gp_i above thr: entering rows stay well independent), as
    // the division-free scan slack_i gp_best < slack_best gp_i picks it
    // (RatioTest).
    auto gp = gp_.head(m);
    MatVec(G.data(), G.outerStride(), m, d, p_.data(), gp.data());
    const int best = RatioTest(gp.data(), slack_.data(), enabled.data(), in_work_.data(), m,
                               1e-7 * p_.norm(), ratio_.data());
    if (best < 0) {
      // Unbounded ray: reach the stop value along it when it is finite.
      const double cp = c.dot(p_);
      if (std::isfinite(stop_value) && cp > 0) {
        x.noalias() += ((stop_value - c.dot(x)) / cp + 1e-12) * p_;
        return ActiveSetLpStatus::kReached;
      }
      return ActiveSetLpStatus::kUnbounded;
    }
    const double best_t = slack_(best) / gp(best);
    x.noalias() += best_t * p_;
    slack_.head(m).noalias() -= best_t * gp;
    for (int i = 0; i < m; ++i) slack_(i) = std::max(slack_(i), 0.0);
    slack_(best) = 0.0;
    zero_steps = best_t <= 1e-14 ? zero_steps + 1 : 0;
    // The blocking row enters (numerically dependent: give up).
    if (vertex) {
      if (!Pivot(G, drop, best)) return ActiveSetLpStatus::kIterationLimit;
      continue;
    }
    if (!AddRow(G, best)) return ActiveSetLpStatus::kIterationLimit;
    if (k_ == d && FormInverse(G)) {  // a vertex: on with B (else with U R, as before)
      vertex = true;
      continue;
    }
    cu_(k_ - 1) = Dot(U_.col(k_ - 1).data(), c.data(), d);
    p_.noalias() -= cu_(k_ - 1) * U_.col(k_ - 1);
    Reorthogonalise(cnorm);
  }
  return ActiveSetLpStatus::kIterationLimit;
}

void VertexCache::Add(const ActiveSetLp& lp, const Eigen::VectorXd& x) {
  if (lp.k_ != x.size()) return;  // not a vertex
  if (n_ < kSize) ++n_;
  if (v_.size() < n_) v_.emplace_back();
  // The slot past the kept ones (or the oldest) to the front, where the
  // copies reuse its storage: no allocation once the slots have their sizes.
  std::rotate(v_.begin(), v_.begin() + (n_ - 1), v_.begin() + n_);
  v_[0].x = x;
  v_[0].B = lp.B_;
  v_[0].rows = lp.work_;
}

const VertexCache::Vertex* VertexCache::Best(const Eigen::VectorXd& c, double* value) const {
  const Vertex* best = nullptr;
  *value = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n_; ++i) {
    const double cv = c.dot(v_[i].x);
    if (cv > *value) {
      *value = cv;
      best = &v_[i];
    }
  }
  return best;
}

// mu = B'c a multiplier at a time, abandoned at the first negative one.
EMPC_CPU_CLONES bool VertexCache::InCone(const Vertex& v, const Eigen::VectorXd& c, double tol) {
  const int d = static_cast<int>(c.size());
  for (int t = d - 1; t >= 0; --t) {
    const double mu = Dot(v.B.data() + static_cast<Eigen::Index>(t) * d, c.data(), d);
    if (!(mu >= tol)) return false;
  }
  return true;
}

void VertexCache::Prune(const Eigen::Ref<const Eigen::RowVectorXd>& g, double h) {
  const double tol = 1e-12 * (1.0 + std::abs(h));
  std::size_t kept = 0;  // (in order; the dropped slots keep their storage past n_)
  for (std::size_t i = 0; i < n_; ++i) {
    if (g.dot(v_[i].x) > h + tol) continue;
    if (i != kept) std::swap(v_[i], v_[kept]);
    ++kept;
  }
  n_ = kept;
}

const Eigen::VectorXd* VertexCache::Find(const Eigen::VectorXd& c) {
  const double tol = -1e-12 * (1.0 + c.norm());
  for (std::size_t i = 0; i < n_; ++i) {
    if (!InCone(v_[i], c, tol)) continue;
    if (i > 0) std::swap(v_[i], v_[0]);
    return &v_[0].x;
  }
  return nullptr;
}

double ChebyshevBall(ActiveSetLp& lp, const Eigen::MatrixXd& G, const Eigen::VectorXd& h,
                     const std::vector<char>& enabled, const Eigen::VectorXd& x0, double r_cap,
                     Eigen::VectorXd* center, Eigen::MatrixXd* Gext, Eigen::VectorXd* hext,
                     std::vector<char>* en_ext, const Eigen::VectorXd* weight,
                     ActiveSetLpStatus* status) {
  const int m = static_cast<int>(G.rows());
  const int d = static_cast<int>(G.cols());
  const auto w = [&](int i) { return weight ? (*weight)(i) : 1.0; };
  Gext->resize(m + 1, d + 1);
  hext->resize(m + 1);
  Gext->topLeftCorner(m, d) = G;
  if (weight) {
    Gext->col(d).head(m) = *weight;
  } else {
    Gext->col(d).head(m).setOnes();
  }
  hext->head(m) = h;
  Gext->row(m).setZero();
  (*Gext)(m, d) = 1.0;
  (*hext)(m) = r_cap;
  en_ext->assign(enabled.begin(), enabled.end());
  en_ext->push_back(1);
  double r0 = r_cap;
  for (int i = 0; i < m; ++i)
    if (enabled[i]) r0 = std::min(r0, (h(i) - G.row(i).dot(x0)) / w(i));
  Eigen::VectorXd x(d + 1);
  x.head(d) = x0;
  x(d) = r0;
  Eigen::VectorXd c = Eigen::VectorXd::Zero(d + 1);
  c(d) = 1.0;
  const ActiveSetLpStatus st = lp.Maximize(*Gext, *hext, *en_ext, c, x, std::numeric_limits<double>::infinity());
  if (status) *status = st;
  *center = x.head(d);
  // The radius actually achieved by the returned centre.
  double r = r_cap;
  for (int i = 0; i < m; ++i)
    if (enabled[i]) r = std::min(r, (h(i) - G.row(i).dot(*center)) / w(i));
  return r;
}

}  // namespace empc::offline::internal
