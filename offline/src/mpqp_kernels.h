// SPDX-License-Identifier: MIT
#pragma once
// The mp-QP solver's dense loops (private), built twice, for AVX2/FMA and
// for the baseline, with the CPU's version picked at load time
// (EMPC_CPU_CLONES, empc/online/vector4.h, as online/ does). Not a
// compile flag: Eigen fixes its vector width per translation unit, and it
// must match across them (a build with only the mp-QP files at x86-64-v3
// crashed). So these are plain loops over raw columns, which the clones
// vectorise, in place of Eigen's out-of-line kernels, which stay in the
// baseline build.

#include <Eigen/Core>

#include "empc/online/vector4.h"

namespace empc::offline::internal {

using simd::V4;

// a'b with four partial sums (one running sum, which the compiler may not
// reorder, would wait on each addition). Inlined into its clone callers.
__attribute__((always_inline)) inline double Dot(const double* a, const double* b, int n) {
  V4 acc = {0.0, 0.0, 0.0, 0.0};
  int i = 0;
  for (; i + 4 <= n; i += 4) acc += EMPC_LD4(a + i) * EMPC_LD4(b + i);
  double s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
  for (; i < n; ++i) s += a[i] * b[i];
  return s;
}

// y = G x, G column-major m x d with leading dimension ld.
void MatVec(const double* G, Eigen::Index ld, int m, int d, const double* x, double* y);

// The row a ray leaves through first: over rows i with g_i > 1e-12 (g_i
// the row's rate along the ray, s_i >= 0 its slack at the ray's start)
// that are enabled (`enabled` null: all; row `also` in any case), the
// smallest s_i / g_i. Returns its row and sets *t1 to it when it is
// unique (the second smallest is larger by 1e-7 relative + 1e-12), else
// -1 (a tie or no such row; *t1 is then the smallest or +inf). `scratch`
// holds at least r + 3 doubles.
int FirstHit(const double* g, const double* s, int r, const char* enabled, int also,
             double* scratch, double* t1);

// The LP's ratio test: over the rows i < m with g_i > thr, enabled[i] and
// !in_work[i], the one first in index order that the scan
//   best = -1;  for i: if (s_i g_best < s_best g_i) best = i
// (s_best / g_best = 1 / 0 before the first) keeps; -1 when there is
// none. The same row as that scan, found by a vector pass over the
// ratios s_i / g_i and the scan over the rows near their minimum only.
// `scratch` holds at least m doubles.
int RatioTest(const double* g, const double* s, const char* enabled, const char* in_work, int m,
              double thr, double* scratch);

}  // namespace empc::offline::internal
