// SPDX-License-Identifier: MIT
#include "empc/online/active_set_qp.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>

#include "empc/online/vector4.h"

namespace empc::online {
namespace internal {

namespace {
constexpr double kAbsent = 1e20;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Hot kernels, built as AVX2/FMA and baseline clones picked at load time
// (empc/online/vector4.h).
using simd::V4;

// sum_i a_i b_i
EMPC_CPU_CLONES double Dot(const double* a, const double* b, int len) noexcept {
  V4 s0 = {0, 0, 0, 0}, s1 = {0, 0, 0, 0};
  int i = 0;
  for (; i + 8 <= len; i += 8) {
    s0 += EMPC_LD4(a + i) * EMPC_LD4(b + i);
    s1 += EMPC_LD4(a + i + 4) * EMPC_LD4(b + i + 4);
  }
  if (i + 4 <= len) {
    s0 += EMPC_LD4(a + i) * EMPC_LD4(b + i);
    i += 4;
  }
  s0 += s1;
  double r = (s0[0] + s0[2]) + (s0[1] + s0[3]);
  for (; i < len; ++i) r += a[i] * b[i];
  return r;
}

// y -= sum_c coef[c] * base[idx[c] * ld + offset + (0..len-1)]  (len entries)
EMPC_CPU_CLONES void MultiAxpy(double* y, int len, const double* base, long ld, const int* idx,
                              const double* coef, int count) noexcept {
  int c = 0;
  for (; c + 8 <= count; c += 8) {
    const double* x0 = base + idx[c] * ld;
    const double* x1 = base + idx[c + 1] * ld;
    const double* x2 = base + idx[c + 2] * ld;
    const double* x3 = base + idx[c + 3] * ld;
    const double* x4 = base + idx[c + 4] * ld;
    const double* x5 = base + idx[c + 5] * ld;
    const double* x6 = base + idx[c + 6] * ld;
    const double* x7 = base + idx[c + 7] * ld;
    const double a0 = coef[c], a1 = coef[c + 1], a2 = coef[c + 2], a3 = coef[c + 3];
    const double a4 = coef[c + 4], a5 = coef[c + 5], a6 = coef[c + 6], a7 = coef[c + 7];
    const V4 b0 = {a0, a0, a0, a0}, b1 = {a1, a1, a1, a1}, b2 = {a2, a2, a2, a2},
             b3 = {a3, a3, a3, a3}, b4 = {a4, a4, a4, a4}, b5 = {a5, a5, a5, a5},
             b6 = {a6, a6, a6, a6}, b7 = {a7, a7, a7, a7};
    int i = 0;
    for (; i + 4 <= len; i += 4)
      EMPC_ST4(y + i, EMPC_LD4(y + i) - (((b0 * EMPC_LD4(x0 + i) + b1 * EMPC_LD4(x1 + i)) +
                                          (b2 * EMPC_LD4(x2 + i) + b3 * EMPC_LD4(x3 + i))) +
                                         ((b4 * EMPC_LD4(x4 + i) + b5 * EMPC_LD4(x5 + i)) +
                                          (b6 * EMPC_LD4(x6 + i) + b7 * EMPC_LD4(x7 + i)))));
    for (; i < len; ++i)
      y[i] -= ((a0 * x0[i] + a1 * x1[i]) + (a2 * x2[i] + a3 * x3[i])) +
              ((a4 * x4[i] + a5 * x5[i]) + (a6 * x6[i] + a7 * x7[i]));
  }
  for (; c + 4 <= count; c += 4) {
    const double* x0 = base + idx[c] * ld;
    const double* x1 = base + idx[c + 1] * ld;
    const double* x2 = base + idx[c + 2] * ld;
    const double* x3 = base + idx[c + 3] * ld;
    const double a0 = coef[c], a1 = coef[c + 1], a2 = coef[c + 2], a3 = coef[c + 3];
    const V4 b0 = {a0, a0, a0, a0}, b1 = {a1, a1, a1, a1}, b2 = {a2, a2, a2, a2},
             b3 = {a3, a3, a3, a3};
    int i = 0;
    for (; i + 4 <= len; i += 4)
      EMPC_ST4(y + i, EMPC_LD4(y + i) - ((b0 * EMPC_LD4(x0 + i) + b1 * EMPC_LD4(x1 + i)) +
                                    (b2 * EMPC_LD4(x2 + i) + b3 * EMPC_LD4(x3 + i))));
    for (; i < len; ++i) y[i] -= (a0 * x0[i] + a1 * x1[i]) + (a2 * x2[i] + a3 * x3[i]);
  }
  for (; c < count; ++c) {
    const double* x0 = base + idx[c] * ld;
    const double a0 = coef[c];
    const V4 b0 = {a0, a0, a0, a0};
    int i = 0;
    for (; i + 4 <= len; i += 4) EMPC_ST4(y + i, EMPC_LD4(y + i) - b0 * EMPC_LD4(x0 + i));
    for (; i < len; ++i) y[i] -= a0 * x0[i];
  }
}

// L x = b in place, L lower (k x k used, column-major, leading dimension ld).
// Blocks of four columns: solve the 4 x 4 diagonal block, then subtract the
// four columns from the rest of x in one fused sweep (x is read and written
// once per block, not once per column).
EMPC_CPU_CLONES void LowerSolve(const double* L, long ld, const double* inv_diag, int k,
                                double* x) noexcept {
  int c = 0;
  for (; c + 4 <= k; c += 4) {
    const double* c0 = L + c * ld;
    const double* c1 = c0 + ld;
    const double* c2 = c1 + ld;
    const double* c3 = c2 + ld;
    const double x0 = x[c] * inv_diag[c];
    const double x1 = (x[c + 1] - c0[c + 1] * x0) * inv_diag[c + 1];
    const double x2 = (x[c + 2] - c0[c + 2] * x0 - c1[c + 2] * x1) * inv_diag[c + 2];
    const double x3 =
        (x[c + 3] - c0[c + 3] * x0 - c1[c + 3] * x1 - c2[c + 3] * x2) * inv_diag[c + 3];
    x[c] = x0;
    x[c + 1] = x1;
    x[c + 2] = x2;
    x[c + 3] = x3;
    const V4 b0 = {x0, x0, x0, x0}, b1 = {x1, x1, x1, x1}, b2 = {x2, x2, x2, x2},
             b3 = {x3, x3, x3, x3};
    int i = c + 4;
    for (; i + 4 <= k; i += 4)
      EMPC_ST4(x + i, EMPC_LD4(x + i) - ((b0 * EMPC_LD4(c0 + i) + b1 * EMPC_LD4(c1 + i)) +
                                        (b2 * EMPC_LD4(c2 + i) + b3 * EMPC_LD4(c3 + i))));
    for (; i < k; ++i) x[i] -= (x0 * c0[i] + x1 * c1[i]) + (x2 * c2[i] + x3 * c3[i]);
  }
  for (; c < k; ++c) {
    const double* col = L + c * ld;
    const double xc = x[c] * inv_diag[c];
    x[c] = xc;
    for (int i = c + 1; i < k; ++i) x[i] -= xc * col[i];
  }
}

// L' x = b in place. Blocks of eight rows from the bottom: eight dot
// products of L's columns with the solved tail of x in one sweep (eight
// independent accumulator chains), then the 8 x 8 triangle.
EMPC_CPU_CLONES void UpperSolve(const double* L, long ld, const double* inv_diag, int k,
                                double* x) noexcept {
  constexpr int kB = 8;
  int p = k - 1;
  for (; p >= 0 && ((p + 1) % kB) != 0; --p) {  // k mod 8 rows at the bottom
    const double* col = L + p * ld;
    double r = x[p];
    for (int i = p + 1; i < k; ++i) r -= col[i] * x[i];
    x[p] = r * inv_diag[p];
  }
  for (; p >= kB - 1; p -= kB) {
    const int p0 = p - (kB - 1);
    const double* c[kB];
    for (int r = 0; r < kB; ++r) c[r] = L + (p0 + r) * ld;
    V4 acc[kB];
    for (int r = 0; r < kB; ++r) acc[r] = V4{0, 0, 0, 0};
    int i = p0 + kB;
    for (; i + 4 <= k; i += 4) {
      const V4 xv = EMPC_LD4(x + i);
      for (int r = 0; r < kB; ++r) acc[r] += EMPC_LD4(c[r] + i) * xv;
    }
    double t[kB];
    for (int r = 0; r < kB; ++r) t[r] = (acc[r][0] + acc[r][2]) + (acc[r][1] + acc[r][3]);
    for (; i < k; ++i)
      for (int r = 0; r < kB; ++r) t[r] += c[r][i] * x[i];
    // The triangle, bottom up, in registers (storing each x_r and loading
    // it back as part of a vector would stall on store forwarding):
    // x_r = (x_r - t_r - sum_{q > r} L(p0+q, p0+r) x_q) / L_rr.
    double xs[kB];
#pragma GCC unroll 8
    for (int r = kB - 1; r >= 0; --r) {
      double v = x[p0 + r] - t[r];
#pragma GCC unroll 8
      for (int q = r + 1; q < kB; ++q) v -= c[r][p0 + q] * xs[q];
      xs[r] = v * inv_diag[p0 + r];
    }
    for (int r = 0; r < kB; ++r) x[p0 + r] = xs[r];
  }
}

// One step of the rank-one Cholesky update (L L' + t t'): with c = r / l_ii,
// s = t_a / l_ii, the column below the diagonal becomes (l + s t) / c and
// t becomes c t - s l_new (len entries).
EMPC_CPU_CLONES void RotateColumn(double* col, double* t, int len, double c, double s) noexcept {
  const double inv_c = 1.0 / c;
  for (int b = 0; b < len; ++b) {
    const double l = (col[b] + s * t[b]) * inv_c;
    col[b] = l;
    t[b] = c * t[b] - s * l;
  }
}
}  // namespace

// kCycled: a working set came back (see Solve); kInaccurate: the search
// ended, but its active rows do not hold at z after the polish (a working
// set too ill-conditioned for its multipliers, see Finish).
enum class CoreStatus { kOptimal, kInfeasible, kMaxIterations, kCycled, kInaccurate };

// Full steps over which a repeated working set is looked for (a cycle).
constexpr int kCycleWindow = 16;
// Relative residual of the active rows at rounding level: Polish corrects
// only above it, and a second pass runs only when the first corrected.
constexpr double kPolishResidual = 1e-13;
// Relative residual of the active rows after one polish above which a
// solution is not trusted (Finish).
constexpr double kInaccurateResidual = 1e-8;

// One dual active-set problem (see the header for the maths). All storage is
// sized in Setup(); Solve() only touches preallocated arrays.
class DualActiveSetCore {
 public:
  bool Setup(const Eigen::MatrixXd& H, const Eigen::MatrixXd& A, const QpOptions& options,
             std::string* error) {
    n_ = static_cast<int>(H.rows());
    m_ = static_cast<int>(A.rows());
    options_ = options;
    Eigen::LLT<Eigen::MatrixXd> llt(H);
    if (llt.info() != Eigen::Success) {
      if (error) *error = "H is not positive definite";
      return false;
    }
    Lh_ = llt.matrixL();
    const double dmax = Lh_.diagonal().cwiseAbs().maxCoeff();
    const double dmin = Lh_.diagonal().cwiseAbs().minCoeff();
    if (!(dmin > 1e-8 * dmax) || !Lh_.allFinite()) {
      if (error) *error = "H is not positive definite (or too badly conditioned)";
      return false;
    }
    row_norm_.resize(m_);
    inv_norm_.resize(m_);
    Eigen::MatrixXd At(n_, m_);
    for (int i = 0; i < m_; ++i) {
      double nrm = A.row(i).norm();
      if (!(nrm > 0.0)) nrm = 1.0;
      row_norm_(i) = nrm;
      inv_norm_(i) = 1.0 / nrm;
      At.col(i) = A.row(i).transpose() / nrm;
    }
    // Mt = L^{-1} Ahat'  (column i = transformed, scaled row i).
    // Hinv_At = H^{-1} Ahat' (column i), K = Ahat H^{-1} Ahat' (= M M').
    Hinv_ = llt.solve(Eigen::MatrixXd::Identity(n_, n_));
    Hinv_ = 0.5 * (Hinv_ + Hinv_.transpose()).eval();
    if (m_ > 0) {
      HinvAt_ = llt.solve(At);
    } else {  // Eigen's triangular solve dislikes zero-column right-hand sides
      HinvAt_.resize(n_, 0);
    }
    At_ = At;
    // Simple-bound rows (one nonzero: ahat_i = +-e_j) are evaluated by
    // indexing; the other rows are kept contiguous for one product.
    unit_col_.assign(m_, -1);
    unit_sign_.assign(m_, 0.0);
    dense_rows_.clear();
    for (int i = 0; i < m_; ++i) {
      int nnz = 0, col = -1;
      for (int j = 0; j < n_; ++j)
        if (At(j, i) != 0.0) ++nnz, col = j;
      if (nnz == 1 && std::abs(std::abs(At(col, i)) - 1.0) == 0.0) {
        unit_col_[i] = col;
        unit_sign_[i] = At(col, i);
      } else {
        dense_rows_.push_back(i);
      }
    }
    AtDense_.resize(n_, static_cast<Eigen::Index>(dense_rows_.size()));
    for (std::size_t d = 0; d < dense_rows_.size(); ++d) AtDense_.col(d) = At.col(dense_rows_[d]);
    dense_val_.setZero(static_cast<Eigen::Index>(dense_rows_.size()));
    K_ = At.transpose() * HinvAt_;
    K_ = 0.5 * (K_ + K_.transpose()).eval();
    // 1 / |m_i| = 1 / sqrt(K_ii): pricing measures distances to hyperplanes.
    inv_mnorm_.resize(m_);
    for (int i = 0; i < m_; ++i) inv_mnorm_(i) = 1.0 / std::sqrt(std::max(K_(i, i), 1e-300));
    L_.setZero(n_, n_);
    inv_diag_.setZero(n_);
    zu_.setZero(n_);
    z_.setZero(n_);
    lam_.setZero(n_);
    alpha_.setZero(n_);
    y_.setZero(n_);
    tmp_.setZero(n_);
    iota_.resize(n_);
    for (int j = 0; j < n_; ++j) iota_[j] = j;
    bl_.setZero(m_);
    lbs_.setZero(m_);
    ubs_.setZero(m_);
    bu_.setZero(m_);
    tol_.setZero(m_);
    mv_.setZero(m_);
    mult_.setZero(m_);
    eq_.assign(m_, 0);
    ws_row_.assign(n_, -1);
    ws_side_.assign(n_, 0);
    ws_pos_.assign(m_, -1);
    pend_row_.assign(m_, -1);
    pend_side_.assign(m_, 0);
    pend_count_ = 0;
    have_pending_ = false;
    k_ = 0;
    return true;
  }

  int n() const { return n_; }
  int m() const { return m_; }
  const Eigen::VectorXd& z() const { return z_; }
  const Eigen::VectorXd& mult() const { return mult_; }
  int ws_size() const { return k_; }
  int ws_row(int p) const { return ws_row_[p]; }
  int ws_side(int p) const { return ws_side_[p]; }

  void Clear() noexcept {
    for (int p = 0; p < k_; ++p) ws_pos_[ws_row_[p]] = -1;
    k_ = 0;
    have_pending_ = false;
    pend_count_ = 0;
  }

  void SetPending(const int* rows, const signed char* sides, int count) noexcept {
    pend_count_ = 0;
    for (int c = 0; c < count && pend_count_ < m_; ++c) {
      if (rows[c] < 0 || rows[c] >= m_ || (sides[c] != 1 && sides[c] != -1)) continue;
      pend_row_[pend_count_] = rows[c];
      pend_side_[pend_count_] = sides[c];
      ++pend_count_;
    }
    have_pending_ = true;
  }

  // f (n), lb/ub (m) are validated by the caller.
  CoreStatus Solve(const Eigen::Ref<const Eigen::VectorXd>& f,
                   const Eigen::Ref<const Eigen::VectorXd>& lb,
                   const Eigen::Ref<const Eigen::VectorXd>& ub, bool warm, int max_iter,
                   int* iterations) noexcept {
    int iters = 0;
    cand_count_ = 0;
    ComputeBounds(f, lb, ub);
    if (!warm) {
      for (int p = 0; p < k_; ++p) ws_pos_[ws_row_[p]] = -1;
      k_ = 0;
      have_pending_ = false;
    } else if (have_pending_) {
      // Rows that agree with the current working set from the start keep
      // their part of the factor (a Cholesky prefix stays valid); only the
      // rest is rebuilt.
      int keep = 0;
      while (keep < k_ && keep < pend_count_ && ws_row_[keep] == pend_row_[keep] &&
             ws_side_[keep] == pend_side_[keep])
        ++keep;
      for (int p = keep; p < k_; ++p) ws_pos_[ws_row_[p]] = -1;
      k_ = keep;
      for (int c = keep; c < pend_count_ && k_ < n_; ++c) {
        const int j = pend_row_[c];
        if (ws_pos_[j] >= 0) continue;
        PrepareDirection(j);
        if (d_ <= options_.dependency_tolerance * K_(j, j)) continue;
        Append(j, pend_side_[c]);
      }
      have_pending_ = false;
    }
    // Drop rows whose active side has no bound any more.
    for (int p = k_ - 1; p >= 0; --p) {
      const int r = ws_row_[p];
      if (eq_[r]) continue;
      if ((ws_side_[p] > 0 && !(bu_(r) < kInf)) || (ws_side_[p] < 0 && !(bl_(r) > -kInf)))
        Remove(p);
    }
    // Equality-constrained multipliers of W; restore dual feasibility by
    // dropping the most wrong-signed multiplier until none is left.
    FreshMultipliers();
    FixDualSigns(0.0, &iters);

    int target = -1;
    int sigma = 0;
    double tau = 0.0;
    CoreStatus status = CoreStatus::kOptimal;
    bool stale = false;  // lam_ updated incrementally since the last refresh
    // Cycle guard. After a full step (and the sign fixes that follow it) the
    // point is the minimiser with W's rows held as equalities, so in exact
    // arithmetic W determines the dual objective, which every step raises:
    // W cannot recur. It can in floating point, on a working set close to
    // rank-deficient (docs/online-mpc.md, "Cycle guard and accuracy
    // check"). From n iterations on, W's hash is kept for the last
    // kCycleWindow full steps; a repeat ends the solve as kCycled
    // (ActiveSetQp::Solve then solves again cold).
    std::uint64_t recent[kCycleWindow] = {};
    int recent_count = 0;
    for (;;) {
      if (iters >= max_iter) {
        status = CoreStatus::kMaxIterations;
        break;
      }
      if (target < 0) {
        // Pricing: the most violated row, measured as the distance to its
        // hyperplane in the transformed space (violation / |m_i|). A full
        // pass costs O(m k); it also keeps the runners-up, and the next
        // additions take the most violated of those that still are (O(k)
        // each) before another full pass. Optimality is only declared by a
        // full pass.
        PickCandidate(&target, &sigma);
        if (target < 0) PriceAll(&target, &sigma);
        if (target < 0) {
          if (!stale) break;  // optimal
          // Confirm with freshly computed multipliers.
          FreshMultipliers();
          FixDualSigns(1e-9, &iters);
          stale = false;
          continue;
        }
        tau = 0.0;
      }
      const int j = target;
      PrepareDirection(j);
      // Current value m_j v, v = -M_W' lambda_W - sigma tau m_j'.
      const double mjv = RowValue(j) - sigma * tau * K_(j, j);
      const double viol = sigma > 0 ? mjv - bu_(j) : bl_(j) - mjv;
      const bool independent = k_ < n_ && d_ > options_.dependency_tolerance * K_(j, j);
      const double t_full = independent ? std::max(viol, 0.0) / d_ : kInf;
      double amax = 0.0;
      for (int p = 0; p < k_; ++p) amax = std::max(amax, std::abs(alpha_(p)));
      const double gtol = options_.dual_tolerance * std::max(1.0, amax);
      double t_part = kInf;
      int q = -1;
      for (int p = 0; p < k_; ++p) {
        if (eq_[ws_row_[p]]) continue;
        const double g = sigma * ws_side_[p] * alpha_(p);
        if (g <= gtol) continue;
        const double ratio = std::max(ws_side_[p] * lam_(p), 0.0) / g;
        if (ratio < t_part || (ratio == t_part && ws_row_[p] < ws_row_[q])) {
          t_part = ratio;
          q = p;
        }
      }
      if (q < 0 && !(t_full < kInf)) {
        status = CoreStatus::kInfeasible;
        break;
      }
      ++iters;
      if (q >= 0 && t_part < t_full) {
        for (int p = 0; p < k_; ++p) lam_(p) -= sigma * t_part * alpha_(p);
        tau += t_part;
        Remove(q);
        continue;  // same target, smaller working set
      }
      for (int p = 0; p < k_; ++p) lam_(p) -= sigma * t_full * alpha_(p);
      tau += t_full;
      Append(j, sigma);
      // GI update of the multipliers: the new row carries sigma * tau. They
      // are recomputed from the factor once the search finds no violated row
      // (and after every drop inside FixDualSigns).
      lam_(k_ - 1) = sigma * tau;
      stale = true;
      FixDualSigns(1e-9, &iters);
      target = -1;
      if (iters < n_) continue;  // (a solve's path is usually shorter: no cost there)
      const std::uint64_t h = WorkingSetHash();
      bool repeat = false;
      for (int c = 0; c < std::min(recent_count, kCycleWindow); ++c) repeat |= recent[c] == h;
      recent[recent_count++ % kCycleWindow] = h;
      if (repeat) {
        status = CoreStatus::kCycled;
        break;
      }
    }
    const bool accurate = Finish(status == CoreStatus::kOptimal ? -1 : target, sigma, tau,
                                 status == CoreStatus::kOptimal);
    if (status == CoreStatus::kOptimal && !accurate) status = CoreStatus::kInaccurate;
    *iterations = iters;
    return status;
  }

 private:
  void ComputeBounds(const Eigen::Ref<const Eigen::VectorXd>& f,
                     const Eigen::Ref<const Eigen::VectorXd>& lb,
                     const Eigen::Ref<const Eigen::VectorXd>& ub) noexcept {
    // w = L^{-1} f  (forward substitution, H = L L').
    // Unconstrained minimiser zu = -H^{-1} f; the transformed bounds are
    // b_i - ahat_i zu (ahat_i H^{-1} f = m_i w in the v-space of the header).
    // (column sweep with the multiversioned kernel; f may be strided)
    for (int j = 0; j < n_; ++j) tmp_(j) = f(j);
    zu_.setZero();
    MultiAxpy(zu_.data(), n_, Hinv_.data(), Hinv_.outerStride(), iota_.data(), tmp_.data(), n_);
    for (std::size_t d = 0; d < dense_rows_.size(); ++d)
      mv_(dense_rows_[d]) = Dot(AtDense_.col(static_cast<Eigen::Index>(d)).data(), zu_.data(), n_);
    for (int i = 0; i < m_; ++i)
      if (unit_col_[i] >= 0) mv_(i) = unit_sign_[i] * zu_(unit_col_[i]);
    const double ptol = options_.primal_tolerance;
    for (int i = 0; i < m_; ++i) {
      const double mw = -mv_(i);
      const double inv = inv_norm_(i);
      const double l = lb(i), u = ub(i);
      const bool has_lo = std::abs(l) < kAbsent;
      const bool has_up = std::abs(u) < kAbsent;
      const double ls = has_lo ? l * inv : -kInf;
      const double us = has_up ? u * inv : kInf;
      lbs_(i) = ls;
      ubs_(i) = us;
      bl_(i) = ls + mw;
      bu_(i) = us + mw;
      eq_[i] = has_lo && has_up && l == u;
      const double scale = std::max(has_lo ? std::abs(ls) : 0.0, has_up ? std::abs(us) : 0.0);
      // Tolerance relative to the bound and to the size of the shift mw.
      tol_(i) = ptol * (1.0 + scale + std::abs(mw));
    }
  }

  // m_i v at the current multipliers, v = -M_W' lambda_W (O(k)).
  double RowValue(int i) const noexcept {
    double v = 0.0;
    for (int p = 0; p < k_; ++p) v -= K_(ws_row_[p], i) * lam_(p);
    return v;
  }

  // Pricing score of row i (not in W) with value mv = m_i v: its distance to
  // the violated side's hyperplane, violation / |m_i|; false when no side is
  // violated beyond tolerance.
  bool Score(int i, double mv, double* score, int* side) const noexcept {
    if (mv - bu_(i) > tol_(i)) {
      *score = (mv - bu_(i)) * inv_mnorm_(i);
      *side = 1;
      return true;
    }
    if (bl_(i) - mv > tol_(i)) {
      *score = (bl_(i) - mv) * inv_mnorm_(i);
      *side = -1;
      return true;
    }
    return false;
  }

  // Re-prices the candidates kept by the last PriceAll() at the current
  // multipliers: drops those no longer violated, picks the most violated.
  void PickCandidate(int* target, int* sigma) noexcept {
    double best = 0.0;
    int keep = 0;
    for (int c = 0; c < cand_count_; ++c) {
      const int i = cand_row_[c];
      double score;
      int side;
      if (ws_pos_[i] >= 0 || !Score(i, RowValue(i), &score, &side)) continue;
      cand_row_[keep++] = i;
      if (score > best) {
        best = score;
        *target = i;
        *sigma = side;
      }
    }
    cand_count_ = keep;
  }

  // Full pricing: primal values m_i v (v = -M_W' lambda_W) of every row; the
  // most violated row becomes the target, the next kCandidates are kept.
  void PriceAll(int* target, int* sigma) noexcept {
    mv_.setZero();
    MultiAxpy(mv_.data(), m_, K_.data(), K_.outerStride(), ws_row_.data(), lam_.data(), k_);
    double best = 0.0;
    int count = 0;  // cand_row_/cand_score_ hold the best ones, descending
    for (int i = 0; i < m_; ++i) {
      double score;
      int side;
      if (ws_pos_[i] >= 0 || !Score(i, mv_(i), &score, &side)) continue;
      if (score > best) {
        best = score;
        *target = i;
        *sigma = side;
      }
      // Insertion into the sorted list of the kCandidates + 1 best.
      int pos = count < kCandidates + 1 ? count++ : kCandidates + 1;
      if (pos == kCandidates + 1) {
        if (!(score > cand_score_[kCandidates])) continue;
        pos = kCandidates;
      }
      while (pos > 0 && cand_score_[pos - 1] < score) {
        cand_score_[pos] = cand_score_[pos - 1];
        cand_row_[pos] = cand_row_[pos - 1];
        --pos;
      }
      cand_score_[pos] = score;
      cand_row_[pos] = i;
    }
    // Entry 0 is the target itself (same score, first index on ties).
    cand_count_ = count > 0 ? count - 1 : 0;
    for (int c = 0; c < cand_count_; ++c) cand_row_[c] = cand_row_[c + 1];
  }

  double Bound(int p) const {
    const int r = ws_row_[p];
    if (eq_[r]) return bu_(r);
    return ws_side_[p] > 0 ? bu_(r) : bl_(r);
  }

  // y = L^{-1} K(W, j), alpha = L^{-T} y, d = K_jj - |y|^2.
  void PrepareDirection(int j) noexcept {
    for (int p = 0; p < k_; ++p) y_(p) = K_(ws_row_[p], j);
    ForwardSolve(y_.data());
    alpha_.head(k_) = y_.head(k_);
    BackwardSolve(alpha_.data());
    d_ = K_(j, j) - Dot(y_.data(), y_.data(), k_);
  }

  // A hash of the working set (rows and sides, in any order): the sum of
  // a 64-bit mix (splitmix64's finaliser) of each entry's code.
  std::uint64_t WorkingSetHash() const noexcept {
    std::uint64_t h = 0;
    for (int p = 0; p < k_; ++p) {
      std::uint64_t x = 2 * static_cast<std::uint64_t>(ws_row_[p]) + (ws_side_[p] > 0) + 1;
      x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
      x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
      h += x ^ (x >> 31);
    }
    return h;
  }

  // Appends row j (PrepareDirection(j) must have been called; d_ > 0).
  void Append(int j, int side) noexcept {
    for (int c = 0; c < k_; ++c) L_(k_, c) = y_(c);
    L_(k_, k_) = std::sqrt(d_);
    inv_diag_(k_) = 1.0 / L_(k_, k_);
    ws_row_[k_] = j;
    ws_side_[k_] = side;
    ws_pos_[j] = k_;
    lam_(k_) = 0.0;
    ++k_;
  }

  // Removes position q: delete row/column q of L, then rank-one update of the
  // trailing block with the deleted column.
  void Remove(int q) noexcept {
    const int pcount = k_ - 1 - q;
    for (int a = 0; a < pcount; ++a) tmp_(a) = L_(q + 1 + a, q);
    {
      double* L = L_.data();
      const Eigen::Index ld = L_.outerStride();
      // Rows below q move up by one (columns before q), columns after q move
      // left by one (and up): contiguous copies within columns.
      for (int c = 0; c < q; ++c) std::copy(L + c * ld + q + 1, L + c * ld + k_, L + c * ld + q);
      for (int c = q + 1; c < k_; ++c)
        std::copy(L + c * ld + c, L + c * ld + k_, L + (c - 1) * ld + (c - 1));
    }
    for (int a = 0; a < pcount; ++a) {
      const int i = q + a;
      const double lii = L_(i, i);
      const double r = std::hypot(lii, tmp_(a));
      const double c = r / lii;
      const double s = tmp_(a) / lii;
      L_(i, i) = r;
      RotateColumn(&L_(i + 1, i), tmp_.data() + a + 1, pcount - a - 1, c, s);
    }
    for (int i = q; i + 1 < k_; ++i) inv_diag_(i) = 1.0 / L_(i, i);
    ws_pos_[ws_row_[q]] = -1;
    for (int p = q; p + 1 < k_; ++p) {
      ws_row_[p] = ws_row_[p + 1];
      ws_side_[p] = ws_side_[p + 1];
      lam_(p) = lam_(p + 1);
      ws_pos_[ws_row_[p]] = p;
    }
    --k_;
  }

  // Solves (L L') x = rhs in place on x (first k_ entries).
  void CholSolve(Eigen::VectorXd& x) noexcept {
    ForwardSolve(x.data());
    BackwardSolve(x.data());
  }

  // L x = b in place.
  void ForwardSolve(double* x) const noexcept {
    LowerSolve(L_.data(), L_.outerStride(), inv_diag_.data(), k_, x);
  }

  // L' x = b in place.
  void BackwardSolve(double* x) const noexcept {
    UpperSolve(L_.data(), L_.outerStride(), inv_diag_.data(), k_, x);
  }

  // lambda_W = -(M_W M_W')^{-1} b_W.
  void FreshMultipliers() noexcept {
    for (int p = 0; p < k_; ++p) lam_(p) = -Bound(p);
    CholSolve(lam_);
  }

  // Drops the most wrong-signed multiplier while one is below -tol*(1+max|lambda|).
  void FixDualSigns(double rel_tol, int* iters) noexcept {
    for (;;) {
      double lmax = 0.0;
      for (int p = 0; p < k_; ++p) lmax = std::max(lmax, std::abs(lam_(p)));
      const double thr = -rel_tol * (1.0 + lmax);
      int worst = -1;
      double wv = thr;
      for (int p = 0; p < k_; ++p) {
        if (eq_[ws_row_[p]]) continue;
        const double sv = ws_side_[p] * lam_(p);
        if (sv < wv) {
          wv = sv;
          worst = p;
        }
      }
      if (worst < 0) return;
      Remove(worst);
      ++*iters;
      FreshMultipliers();
    }
  }

  // Refinement in z-space: with the residual r = b_W - Ahat_W z of the active
  // rows (original scaled data, no large intermediate numbers), apply the
  // minimum-H-norm correction dz = H^{-1} Ahat_W' G^{-1} r (Ahat_W dz = r) and
  // lambda -= G^{-1} r, which keeps Hz + f + Ahat'lambda = 0.
  // Returns the largest |r_p| / (1 + |b_p|) found (before the correction,
  // which is skipped when that is already at rounding level,
  // kPolishResidual).
  double Polish() noexcept {
    double worst = 0.0;
    for (int p = 0; p < k_; ++p) {
      const int r = ws_row_[p];
      const double b = (eq_[r] || ws_side_[p] > 0) ? ubs_(r) : lbs_(r);
      const double az = unit_col_[r] >= 0 ? unit_sign_[r] * z_(unit_col_[r]) : At_.col(r).dot(z_);
      y_(p) = b - az;
      const double rel = std::abs(y_(p)) / (1.0 + std::abs(b));
      worst = rel > worst || std::isnan(rel) ? rel : worst;
    }
    if (!(worst > kPolishResidual)) return worst;
    CholSolve(y_);
    for (int p = 0; p < k_; ++p) {
      z_.noalias() += y_(p) * HinvAt_.col(ws_row_[p]);
      lam_(p) -= y_(p);
    }
    return worst;
  }

  // v = -M_W' lambda_W (- sigma tau m_target'), z = L^{-T}(v - w), multipliers.
  // With polish: returns false when the active rows still miss their bounds
  // by more than kInaccurateResidual (relative) after one correction, where
  // a sound factor leaves rounding level. It happened when a row whose
  // component orthogonal to W was 1e-12 of its norm, just above the
  // dependency tolerance, entered with multipliers of 1e16 at a theta
  // whose hard rows are infeasible: a lower input bound missed by 0.19,
  // reported optimal. (The pricing cannot see this: it reads K lambda,
  // which that cancellation ruins alike.)
  bool Finish(int target, int sigma, double tau, bool polish) noexcept {
    // z = L^{-T}(v - w) = zu - H^{-1} Ahat_W' lambda_W (- sigma tau H^{-1} ahat_t').
    z_ = zu_;
    MultiAxpy(z_.data(), n_, HinvAt_.data(), HinvAt_.outerStride(), ws_row_.data(), lam_.data(), k_);
    if (target >= 0 && std::isfinite(tau)) z_.noalias() -= (sigma * tau) * HinvAt_.col(target);
    bool accurate = true;
    if (polish && Polish() > kPolishResidual) accurate = !(Polish() > kInaccurateResidual);
    if (!z_.allFinite()) {
      z_.setZero();
      accurate = false;
    }
    mult_.setZero();
    for (int p = 0; p < k_; ++p) {
      const int r = ws_row_[p];
      double l = lam_(p);
      if (!eq_[r]) l = ws_side_[p] > 0 ? std::max(l, 0.0) : std::min(l, 0.0);
      mult_(r) = std::isfinite(l) ? l / row_norm_(r) : 0.0;
    }
    return accurate;
  }

  int n_ = 0, m_ = 0;
  QpOptions options_;
  Eigen::MatrixXd Lh_;      // H = Lh Lh'
  Eigen::MatrixXd Hinv_;    // H^{-1}
  Eigen::MatrixXd HinvAt_;  // n x m, column i = H^{-1} a_i' / |a_i|
  Eigen::MatrixXd K_;    // m x m Gram matrix Mt' Mt
  Eigen::VectorXd inv_mnorm_;  // 1 / sqrt(K_ii)
  Eigen::VectorXd row_norm_, inv_norm_;
  Eigen::MatrixXd L_;    // Cholesky factor of K(W, W), lower, k x k used
  Eigen::VectorXd inv_diag_;  // 1 / L_(p, p)
  Eigen::VectorXd zu_, z_, lam_, alpha_, y_, tmp_;
  Eigen::MatrixXd At_;   // n x m, column i = a_i' / |a_i|
  std::vector<int> unit_col_;      // j when row i is +-e_j (after scaling), else -1
  std::vector<double> unit_sign_;  // that sign
  std::vector<int> dense_rows_;    // the other rows
  Eigen::MatrixXd AtDense_;        // their columns of At_
  Eigen::VectorXd dense_val_;
  Eigen::VectorXd bl_, bu_, tol_, mv_, mult_;
  Eigen::VectorXd lbs_, ubs_;  // lb/|a|, ub/|a|
  double d_ = 0.0;
  std::vector<std::uint8_t> eq_;
  std::vector<int> ws_row_, ws_side_, ws_pos_;
  std::vector<int> iota_;  // 0, 1, ..., n-1
  std::vector<int> pend_row_;
  std::vector<signed char> pend_side_;
  int pend_count_ = 0;
  bool have_pending_ = false;
  int k_ = 0;
  // Runners-up of the last full pricing (PriceAll), re-priced by PickCandidate.
  static constexpr int kCandidates = 8;
  int cand_row_[kCandidates + 1];
  double cand_score_[kCandidates + 1];
  int cand_count_ = 0;
};

}  // namespace internal

const char* ToString(QpStatus s) noexcept {
  switch (s) {
    case QpStatus::kOptimal: return "optimal";
    case QpStatus::kOptimalSoft: return "optimal_soft";
    case QpStatus::kInfeasible: return "infeasible";
    case QpStatus::kMaxIterations: return "max_iterations";
    case QpStatus::kInaccurate: return "inaccurate";
    case QpStatus::kBadInput: return "bad_input";
    case QpStatus::kNotSetUp: return "not_set_up";
  }
  return "unknown";
}

std::string QpOptions::Validate() const {
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(soft_penalty > 0.0) || !std::isfinite(soft_penalty))
    return "soft_penalty must be positive and finite";
  if (!(soft_quadratic > 0.0) || !std::isfinite(soft_quadratic))
    return "soft_quadratic must be positive and finite";
  if (!(primal_tolerance > 0.0) || !(primal_tolerance < 1e-2))
    return "primal_tolerance must be in (0, 1e-2)";
  if (!(dependency_tolerance > 0.0) || !(dependency_tolerance < 1e-2))
    return "dependency_tolerance must be in (0, 1e-2)";
  if (!(dual_tolerance > 0.0) || !(dual_tolerance < 1e-2))
    return "dual_tolerance must be in (0, 1e-2)";
  return "";
}

ActiveSetQp::ActiveSetQp() = default;
ActiveSetQp::~ActiveSetQp() = default;
ActiveSetQp::ActiveSetQp(ActiveSetQp&&) noexcept = default;
ActiveSetQp& ActiveSetQp::operator=(ActiveSetQp&&) noexcept = default;

bool ActiveSetQp::Setup(const Eigen::MatrixXd& H, const Eigen::MatrixXd& A,
                        const std::vector<std::uint8_t>& soft_rows, const QpOptions& options,
                        std::string* error) {
  setup_ = false;
  status_ = QpStatus::kNotSetUp;
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  const std::string opt = options.Validate();
  if (!opt.empty()) return fail("options: " + opt);
  const int n = static_cast<int>(H.rows());
  if (n < 1 || H.cols() != n) return fail("H must be square and non-empty");
  if (A.cols() != n && A.rows() > 0) return fail("A must have as many columns as H");
  const int m = static_cast<int>(A.rows());
  if (!soft_rows.empty() && static_cast<int>(soft_rows.size()) != m)
    return fail("soft_rows must be empty or have one flag per row of A");
  if (!H.allFinite() || !A.allFinite()) return fail("H or A has non-finite entries");
  if ((H - H.transpose()).cwiseAbs().maxCoeff() > 1e-12 * (1.0 + H.cwiseAbs().maxCoeff()))
    return fail("H is not symmetric");
  Eigen::MatrixXd Aeff = A;
  if (m == 0) Aeff.resize(0, n);
  options_ = options;
  n_ = n;
  m_ = m;
  hard_ = std::make_unique<internal::DualActiveSetCore>();
  if (!hard_->Setup(H, Aeff, options, error)) return false;

  row_norm_.resize(m);
  for (int i = 0; i < m; ++i) {
    const double nrm = Aeff.row(i).norm();
    row_norm_(i) = nrm > 0.0 ? nrm : 1.0;
  }
  soft_index_.clear();
  for (int i = 0; i < m; ++i)
    if (!soft_rows.empty() && soft_rows[i] != 0) soft_index_.push_back(i);
  num_soft_ = static_cast<int>(soft_index_.size());
  soft_.reset();
  if (num_soft_ > 0) {
    // Variables (z, s). Rows 0..m-1: hard rows as given, soft rows as the
    // upper side a_i z/|a_i| - s <= ub_i/|a_i|; rows m..m+ns-1: the lower
    // sides a_i z/|a_i| + s >= lb_i/|a_i|; last row s >= 0.
    const int ns = num_soft_;
    Eigen::MatrixXd Hs = Eigen::MatrixXd::Zero(n + 1, n + 1);
    Hs.topLeftCorner(n, n) = H;
    Hs(n, n) = options.soft_quadratic * options.soft_penalty;
    Eigen::MatrixXd As = Eigen::MatrixXd::Zero(m + ns + 1, n + 1);
    As.topLeftCorner(m, n) = Aeff;
    for (int k = 0; k < ns; ++k) {
      const int i = soft_index_[k];
      const double nrm = row_norm_(i);
      As.row(i).head(n) = Aeff.row(i) / nrm;
      As(i, n) = -1.0;
      As.row(m + k).head(n) = Aeff.row(i) / nrm;
      As(m + k, n) = 1.0;
    }
    As(m + ns, n) = 1.0;
    soft_ = std::make_unique<internal::DualActiveSetCore>();
    if (!soft_->Setup(Hs, As, options, error)) return false;
    f_soft_.setZero(n + 1);
    lb_soft_.setZero(m + ns + 1);
    ub_soft_.setZero(m + ns + 1);
  }
  z_.setZero(n);
  y_.setZero(m);
  ws_rows_.assign(n + 1, -1);
  ws_sides_.assign(n + 1, 0);
  ws_count_ = 0;
  iterations_ = 0;
  slack_ = 0.0;
  setup_ = true;
  return true;
}

namespace {
// The status of a phase that did not end optimal (a cycle from a cold start
// counts as the iteration cap).
QpStatus Unsolved(internal::CoreStatus cs) noexcept {
  switch (cs) {
    case internal::CoreStatus::kInfeasible: return QpStatus::kInfeasible;
    case internal::CoreStatus::kInaccurate: return QpStatus::kInaccurate;
    default: return QpStatus::kMaxIterations;
  }
}
}  // namespace

QpStatus ActiveSetQp::Solve(const Eigen::Ref<const Eigen::VectorXd>& f,
                            const Eigen::Ref<const Eigen::VectorXd>& lb,
                            const Eigen::Ref<const Eigen::VectorXd>& ub, bool warm_start) noexcept {
  if (!setup_) return status_ = QpStatus::kNotSetUp;
  iterations_ = 0;
  slack_ = 0.0;
  if (f.size() != n_ || lb.size() != m_ || ub.size() != m_) return status_ = QpStatus::kBadInput;
  if (!f.allFinite()) return status_ = QpStatus::kBadInput;
  for (int i = 0; i < m_; ++i) {
    if (std::isnan(lb(i)) || std::isnan(ub(i)) || lb(i) > ub(i)) return status_ = QpStatus::kBadInput;
  }
  // Each phase: a warm start that cycles or ends inaccurate (CoreStatus)
  // gets one cold solve with the iterations left; a cold solve's verdict
  // stands.
  const int max_iter = options_.max_iterations;
  auto run = [&](internal::DualActiveSetCore& core, const Eigen::Ref<const Eigen::VectorXd>& fp,
                 const Eigen::Ref<const Eigen::VectorXd>& lbp,
                 const Eigen::Ref<const Eigen::VectorXd>& ubp) {
    int it = 0;
    internal::CoreStatus cs =
        core.Solve(fp, lbp, ubp, warm_start, std::max(1, max_iter - iterations_), &it);
    iterations_ += it;
    if (warm_start && (cs == internal::CoreStatus::kCycled || cs == internal::CoreStatus::kInaccurate) &&
        iterations_ < max_iter) {
      cs = core.Solve(fp, lbp, ubp, false, max_iter - iterations_, &it);
      iterations_ += it;
    }
    return cs;
  };
  internal::CoreStatus cs = run(*hard_, f, lb, ub);
  if (cs == internal::CoreStatus::kOptimal) {
    status_ = QpStatus::kOptimal;
    MapOutputs(false);
    return status_;
  }
  // The soft problem follows an infeasible hard one, and one that cycled or
  // ended inaccurate even cold too: the multipliers blow up as the hard rows
  // become infeasible (the dual is unbounded), which is where both were
  // seen, and where the hard rows are feasible the exact penalty returns
  // their optimum. Only the iteration cap ends the solve here.
  const bool to_soft = num_soft_ > 0 && cs != internal::CoreStatus::kMaxIterations;
  if (!to_soft) {
    status_ = Unsolved(cs);
    MapOutputs(false);
    return status_;
  }
  // Soft problem.
  const int ns = num_soft_;
  f_soft_.head(n_) = f;
  f_soft_(n_) = options_.soft_penalty;
  lb_soft_.head(m_) = lb;
  ub_soft_.head(m_) = ub;
  for (int k = 0; k < ns; ++k) {
    const int i = soft_index_[k];
    const double nrm = row_norm_(i);  // the norm the soft rows were scaled with
    const bool has_lo = std::abs(lb(i)) < internal::kAbsent;
    const bool has_up = std::abs(ub(i)) < internal::kAbsent;
    lb_soft_(i) = -internal::kInf;
    ub_soft_(i) = has_up ? ub(i) / nrm : internal::kInf;
    lb_soft_(m_ + k) = has_lo ? lb(i) / nrm : -internal::kInf;
    ub_soft_(m_ + k) = internal::kInf;
  }
  lb_soft_(m_ + ns) = 0.0;
  ub_soft_(m_ + ns) = internal::kInf;
  cs = run(*soft_, f_soft_, lb_soft_, ub_soft_);
  if (cs == internal::CoreStatus::kOptimal) {
    status_ = QpStatus::kOptimalSoft;
    slack_ = std::max(0.0, soft_->z()(n_));
  } else {
    status_ = Unsolved(cs);
  }
  MapOutputs(true);
  return status_;
}

void ActiveSetQp::MapOutputs(bool soft) noexcept {
  if (!soft) {
    z_ = hard_->z();
    y_ = hard_->mult();
    ws_count_ = 0;
    for (int p = 0; p < hard_->ws_size(); ++p) {
      ws_rows_[ws_count_] = hard_->ws_row(p);
      ws_sides_[ws_count_] = static_cast<signed char>(hard_->ws_side(p));
      ++ws_count_;
    }
    return;
  }
  const int ns = num_soft_;
  z_ = soft_->z().head(n_);
  const Eigen::VectorXd& ms = soft_->mult();
  for (int i = 0; i < m_; ++i) y_(i) = ms(i);
  for (int k = 0; k < ns; ++k) {
    const int i = soft_index_[k];
    const double nrm = row_norm_(i);
    // Soft rows were passed scaled by 1/|a_i|: rescale to the original row.
    y_(i) = (ms(i) + ms(m_ + k)) / nrm;
  }
  ws_count_ = 0;
  for (int p = 0; p < soft_->ws_size() && ws_count_ < n_ + 1; ++p) {
    int r = soft_->ws_row(p);
    if (r == m_ + ns) continue;  // slack bound
    if (r >= m_) r = soft_index_[r - m_];
    ws_rows_[ws_count_] = r;
    ws_sides_[ws_count_] = static_cast<signed char>(soft_->ws_side(p));
    ++ws_count_;
  }
}

const Eigen::VectorXd& ActiveSetQp::solution() const { return z_; }
const Eigen::VectorXd& ActiveSetQp::multipliers() const { return y_; }
int ActiveSetQp::iterations() const { return iterations_; }
double ActiveSetQp::slack() const { return slack_; }
int ActiveSetQp::working_set_size() const { return ws_count_; }
int ActiveSetQp::working_set_row(int k) const { return ws_rows_[k]; }
int ActiveSetQp::working_set_side(int k) const { return ws_sides_[k]; }

void ActiveSetQp::SetWorkingSet(const int* rows, const signed char* sides, int count) noexcept {
  if (!setup_) return;
  hard_->SetPending(rows, sides, count);
}

void ActiveSetQp::ClearWorkingSet() noexcept {
  if (!setup_) return;
  hard_->Clear();
  if (soft_) soft_->Clear();
  ws_count_ = 0;
}

}  // namespace empc::online
