// SPDX-License-Identifier: MIT
#include "mpqp_kernels.h"

#include <algorithm>
#include <limits>

namespace empc::offline::internal {

typedef long long L4 __attribute__((vector_size(32), aligned(8)));  // a V4 comparison's lanes

// Rows [i, i + 4 NB) of y = G x: their sums in NB vector registers over
// the d columns, stored once.
template <int NB>
__attribute__((always_inline)) inline void RowBlock(const double* G, Eigen::Index ld, int i, int d,
                                                    const double* x, double* y) {
  V4 a[NB];
  for (int b = 0; b < NB; ++b) a[b] = V4{0.0, 0.0, 0.0, 0.0};
  const double* g = G + i;
  for (int j = 0; j < d; ++j, g += ld) {
    const double xj = x[j];
    const V4 xv = {xj, xj, xj, xj};
    for (int b = 0; b < NB; ++b) a[b] += EMPC_LD4(g + 4 * b) * xv;
  }
  for (int b = 0; b < NB; ++b) EMPC_ST4(y + i + 4 * b, a[b]);
}

// Eight rows at a time, their sums in registers over the d columns (the
// column-by-column update of y in memory waited on each store: 61 % of
// this function's samples were its store). Each y_i is still 0 + g_i0 x_0
// + g_i1 x_1 + ... in column order, fused where the clone fuses, so with
// the Release build's flags the results are those of the column-by-column
// loop bit for bit (at -O1 GCC fuses other multiply-adds).
EMPC_CPU_CLONES void MatVec(const double* G, Eigen::Index ld, int m, int d, const double* x,
                             double* y) {
  int i = 0;
  for (; i + 8 <= m; i += 8) RowBlock<2>(G, ld, i, d, x, y);
  for (; i + 4 <= m; i += 4) RowBlock<1>(G, ld, i, d, x, y);
  if (i < m) {
    // The last one to three rows as lanes of one vector (zero beyond m):
    // each lane rounds as a row of the loops above (a scalar loop here
    // would be vectorised across the columns, unfused).
    const int rem = m - i;
    V4 a0 = {0.0, 0.0, 0.0, 0.0};
    const double* g = G + i;
    for (int j = 0; j < d; ++j, g += ld) {
      const double xj = x[j];
      const V4 gj = {g[0], rem > 1 ? g[1] : 0.0, rem > 2 ? g[2] : 0.0, 0.0};
      a0 += gj * V4{xj, xj, xj, xj};
    }
    for (int l = 0; l < rem; ++l) y[i + l] = a0[l];
  }
}

// Ratios for every row (+inf where a row does not count), then the two
// smallest per vector lane, then over the lanes, then the first row at the
// smallest: no branch per row (the branchy scan was ~5 % of a build).
EMPC_CPU_CLONES int FirstHit(const double* g, const double* s, int r, const char* enabled,
                              int also, double* t, double* t1) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const V4 inf4 = {kInf, kInf, kInf, kInf}, tiny = {1e-12, 1e-12, 1e-12, 1e-12};
  int i = 0;
  for (; i + 4 <= r; i += 4) {
    const V4 gi = EMPC_LD4(g + i), q = EMPC_LD4(s + i) / gi;
    V4 ti = gi > tiny ? q : inf4;
    if (enabled) {
      const V4 e = {double(enabled[i]), double(enabled[i + 1]), double(enabled[i + 2]),
                    double(enabled[i + 3])};
      ti = e != V4{} ? ti : inf4;
    }
    EMPC_ST4(t + i, ti);
  }
  for (; i < r; ++i) t[i] = g[i] > 1e-12 && (enabled == nullptr || enabled[i]) ? s[i] / g[i] : kInf;
  if (also >= 0 && also < r) t[also] = g[also] > 1e-12 ? s[also] / g[also] : kInf;
  const int r4 = (r + 3) / 4 * 4;
  for (i = r; i < r4; ++i) t[i] = kInf;
  V4 m1 = {kInf, kInf, kInf, kInf}, m2 = m1;
  for (i = 0; i < r4; i += 4) {
    const V4 x = EMPC_LD4(t + i);
    const V4 lo = x < m1 ? x : m1, hi = x < m1 ? m1 : x;
    m1 = lo;
    m2 = hi < m2 ? hi : m2;
  }
  // The two smallest of the lanes' two smallest.
  double a = kInf, b = kInf;
  for (const double x : {m1[0], m1[1], m1[2], m1[3], m2[0], m2[1], m2[2], m2[3]}) {
    b = x < a ? a : (x < b ? x : b);
    a = x < a ? x : a;
  }
  *t1 = a;
  if (!(b > a * (1 + 1e-7) + 1e-12)) return -1;  // a tie, or no row
  for (i = 0; i < r; ++i)
    if (t[i] == a) return i;
  return -1;
}

// Pass 1 (vectors): q_i = s_i / g_i on the rows that count (at most the
// largest double, so a ratio that overflows still counts; +inf on the
// others), and their minimum q0. Pass 2: the sequential scan, over the
// rows with q_i <= T = q0 (1 + 1e-9) only. It ends at the same row as
// over all rows when no q_i lies in (T, max(q0 (1 + 1e-8), 1e-150)]:
// every other row's ratio then exceeds every such row's by ~1e-8 relative
// (and its products s_i g_b do not underflow), far beyond the products'
// rounding, so such a row never replaces one near the minimum, and the
// first near-minimum row replaces whatever the scan held before it, as it
// does the initial 1 / 0. Otherwise (rare) the scan runs over all rows.
EMPC_CPU_CLONES int RatioTest(const double* g, const double* s, const char* enabled,
                               const char* in_work, int m, double thr, double* q) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  constexpr double kMax = std::numeric_limits<double>::max();
  const V4 inf4 = {kInf, kInf, kInf, kInf}, max4 = {kMax, kMax, kMax, kMax};
  const V4 thr4 = {thr, thr, thr, thr};
  V4 m4 = inf4;
  const auto counts = [&](int k) { return double(enabled[k] != 0 && in_work[k] == 0); };
  int i = 0;
  for (; i + 4 <= m; i += 4) {
    const V4 gi = EMPC_LD4(g + i);
    const V4 e = {counts(i), counts(i + 1), counts(i + 2), counts(i + 3)};
    V4 qi = EMPC_LD4(s + i) / gi;
    qi = qi > max4 ? max4 : qi;  // (NaN stays NaN)
    qi = ((gi > thr4) & (e != V4{})) ? qi : inf4;
    EMPC_ST4(q + i, qi);
    m4 = qi < m4 ? qi : m4;
  }
  double q0 = std::min(std::min(m4[0], m4[1]), std::min(m4[2], m4[3]));
  for (; i < m; ++i) {
    const double qi = s[i] / g[i];
    q[i] = g[i] > thr && enabled[i] && !in_work[i] ? (qi > kMax ? kMax : qi) : kInf;
    q0 = q[i] < q0 ? q[i] : q0;
  }
  if (!(q0 < kInf)) return -1;
  // (at most the largest double: +inf marks the rows that do not count)
  const double cut = std::min(q0 * (1 + 1e-9), kMax);
  const double gap = std::min(std::max(q0 * (1 + 1e-8), 1e-150), kMax);
  double best_s = 1.0, best_g = 0.0;  // s / g of the best row (+inf)
  int best = -1;
  bool near_cut = false;
  const auto consider = [&](int k) {
    if (s[k] * best_g < best_s * g[k]) {
      best_s = s[k];
      best_g = g[k];
      best = k;
    }
  };
  // (q_i <= cut and cut < q_i <= gap as lane masks, a vector at a time;
  // +inf and NaN are in neither)
  const V4 cut4 = {cut, cut, cut, cut}, gap4 = {gap, gap, gap, gap};
  int k = 0;
  for (; k + 4 <= m; k += 4) {
    const V4 qk = EMPC_LD4(q + k);
    const L4 in = qk <= cut4, between = (qk > cut4) & (qk <= gap4);
    near_cut |= (between[0] | between[1] | between[2] | between[3]) != 0;
    if ((in[0] | in[1] | in[2] | in[3]) == 0) continue;
    for (int l = 0; l < 4; ++l)
      if (in[l]) consider(k + l);
  }
  for (; k < m; ++k) {
    if (q[k] <= cut) consider(k);
    near_cut |= q[k] > cut && q[k] <= gap;
  }
  if (!near_cut) return best;
  best_s = 1.0, best_g = 0.0, best = -1;  // the scan over every row that counts
  for (k = 0; k < m; ++k)
    if (q[k] < kInf) consider(k);
  return best;
}

}  // namespace empc::offline::internal
