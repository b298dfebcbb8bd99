// SPDX-License-Identifier: MIT
#include "mpqp_kernels.h"

#include <limits>

namespace empc::offline::internal {

// Eight rows at a time, their sums in registers over the d columns (the
// column-by-column update of y in memory waited on each store: 61 % of
// this function's samples were its store). Each y_i is still 0 + g_i0 x_0
// + g_i1 x_1 + ... in column order, fused where the clone fuses, so the
// results are those of the column-by-column loop bit for bit.
EMPC_CPU_CLONES void MatVec(const double* G, Eigen::Index ld, int m, int d, const double* x,
                             double* y) {
  int i = 0;
  for (; i + 8 <= m; i += 8) {
    V4 a0 = {0.0, 0.0, 0.0, 0.0}, a1 = a0;
    const double* g = G + i;
    for (int j = 0; j < d; ++j, g += ld) {
      const double xj = x[j];
      const V4 xv = {xj, xj, xj, xj};
      a0 += EMPC_LD4(g) * xv;
      a1 += EMPC_LD4(g + 4) * xv;
    }
    EMPC_ST4(y + i, a0);
    EMPC_ST4(y + i + 4, a1);
  }
  for (; i + 4 <= m; i += 4) {
    V4 a0 = {0.0, 0.0, 0.0, 0.0};
    const double* g = G + i;
    for (int j = 0; j < d; ++j, g += ld) {
      const double xj = x[j];
      a0 += EMPC_LD4(g) * V4{xj, xj, xj, xj};
    }
    EMPC_ST4(y + i, a0);
  }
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

}  // namespace empc::offline::internal
