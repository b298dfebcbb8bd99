// SPDX-License-Identifier: MIT
// Point location (see the header). This file is compiled with
// -ffp-contract=off so that the packed kernels round each row's sum exactly
// as the scalar reference Locate does, also in the AVX2 clone.
#include "empc/online/point_location.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "empc/online/vector4.h"

// The float kernels' mask reads in AVX (EMPC_LANE_VERSIONS below) where
// EMPC_CPU_CLONES builds clones: GCC on x86-64 ELF.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__)
#define EMPC_LANE_AVX 1
#include <immintrin.h>
#endif

namespace empc::online {
namespace {

constexpr int kLanes = 4;
// Candidates screened per batch after the first group (stack buffer).
constexpr int kBatch = 256;
// Full tests run this many candidates behind the prefetch of their rows.
constexpr int kPrefetchAhead = 4;
constexpr std::int32_t kPadRow = std::numeric_limits<std::int32_t>::min();

using simd::V4;

// v = A_b theta - c_b for one block (row sums in index order, as Locate).
#define EMPC_BLOCK_VALUES(blk, p, theta, v)                     \
  do {                                                          \
    const double t0_ = (theta)[0];                              \
    (v) = EMPC_LD4(blk) * V4{t0_, t0_, t0_, t0_};               \
    for (int i_ = 1; i_ < (p); ++i_) {                          \
      const double ti_ = (theta)[i_];                           \
      (v) += EMPC_LD4((blk) + kLanes * i_) * V4{ti_, ti_, ti_, ti_}; \
    }                                                           \
    (v) -= EMPC_LD4((blk) + kLanes * (p));                      \
  } while (0)

// Blocks tested: count when every row holds, else -(blocks tested) (exit at
// the first block with a row above tol).
EMPC_CPU_CLONES int TestBlocks(const double* blk, int count, int p, int stride,
                               const double* theta, double tol) noexcept {
  for (int b = 0; b < count; ++b, blk += stride) {
    V4 v;
    EMPC_BLOCK_VALUES(blk, p, theta, v);
    if (v[0] > tol || v[1] > tol || v[2] > tol || v[3] > tol) return -(b + 1);
  }
  return count;
}

// Screen values of candidates [from, to) (from a multiple of four): the
// screen holds each candidate's first stored row, four candidates per block
// (lane l of block g: candidate 4 g + l); out[c - from] = that row at theta.
EMPC_CPU_CLONES void ScreenValues(const double* screen, int from, int to, int p, int stride,
                                  const double* theta, double* out) noexcept {
  const double* blk = screen + static_cast<std::size_t>(from / kLanes) * stride;
  for (int c0 = from; c0 < to; c0 += kLanes, blk += stride) {
    V4 v;
    EMPC_BLOCK_VALUES(blk, p, theta, v);
    for (int l = 0; l < kLanes && c0 + l < to; ++l) out[c0 + l - from] = v[l];
  }
}

// As ScreenValues, but writes to out only the candidates whose screen row
// holds (value <= tol), in order, and returns how many (a group of four
// that all fail costs one comparison: the usual case on a miss).
EMPC_CPU_CLONES int ScreenPassing(const double* screen, int from, int to, int p, int stride,
                                  const double* theta, double tol, int* out) noexcept {
  int n = 0;
  const double* blk = screen + static_cast<std::size_t>(from / kLanes) * stride;
  for (int c0 = from; c0 < to; c0 += kLanes, blk += stride) {
    V4 v;
    EMPC_BLOCK_VALUES(blk, p, theta, v);
    if (!(v[0] <= tol || v[1] <= tol || v[2] <= tol || v[3] <= tol)) continue;
    for (int l = 0; l < kLanes && c0 + l < to; ++l)
      if (v[l] <= tol) out[n++] = c0 + l;
  }
  return n;
}

// Largest row value over the blocks while it stays below `bound`; once it
// does not, returns what it has (>= bound) without reading the rest.
EMPC_CPU_CLONES double MaxValueBelow(const double* blk, int count, int p, int stride,
                                     const double* theta, double bound) noexcept {
  double best = -std::numeric_limits<double>::infinity();
  for (int b = 0; b < count; ++b, blk += stride) {
    V4 v;
    EMPC_BLOCK_VALUES(blk, p, theta, v);
    const double m01 = v[0] > v[1] ? v[0] : v[1], m23 = v[2] > v[3] ? v[2] : v[3];
    const double m = m01 > m23 ? m01 : m23;
    if (m > best) best = m;
    if (!(best < bound)) return best;
  }
  return best;
}

// The interior ball's row radius: false when a row is above tol (as
// TestBlocks rejects), else true with *rho = min over the rows of
// (tol - v_h - rounding) / n_h, n_h the row's scaled norm |W a_h|, as the
// product with its stored inverse (+inf for a row on fixed components
// only, whose value cannot change: q = +inf, or NaN for a zero slack, which
// the comparison skips, or -inf: no ball; padding: 1).
EMPC_CPU_CLONES bool BallRadius(const double* blk, const double* inv_norms, int count, int p,
                                int stride, const double* theta, double tol, double rounding,
                                double* rho) noexcept {
  double best = std::numeric_limits<double>::infinity();
  for (int b = 0; b < count; ++b, blk += stride, inv_norms += kLanes) {
    V4 v;
    EMPC_BLOCK_VALUES(blk, p, theta, v);
    const V4 q = ((V4{tol, tol, tol, tol} - v) - V4{rounding, rounding, rounding, rounding}) *
                 EMPC_LD4(inv_norms);
    for (int l = 0; l < kLanes; ++l) {
      if (v[l] > tol) return false;
      best = q[l] < best ? q[l] : best;
    }
  }
  *rho = best;
  return true;
}

// Largest row value over the blocks and its position (first of ties).
EMPC_CPU_CLONES double MaxValue(const double* blk, int count, int p, int stride,
                                const double* theta, int* where) noexcept {
  double best = -std::numeric_limits<double>::infinity();
  *where = -1;
  for (int b = 0; b < count; ++b, blk += stride) {
    V4 v;
    EMPC_BLOCK_VALUES(blk, p, theta, v);
    for (int l = 0; l < kLanes; ++l)
      if (v[l] > best) {
        best = v[l];
        *where = b * kLanes + l;
      }
  }
  return best;
}


// --- Single-precision filter (see the header) -------------------------------
// Eight rows per block, coefficient i of the eight side by side, then the
// eight accept thresholds alpha and the eight reject thresholds rho:
// d = sum_i A_b[:, i] theta~_i in float; a lane with d <= alpha holds for
// sure, one with d > rho fails for sure, any other is re-tested in double.
constexpr int kFLanes = 8;
// Floats per block: p coefficient rows of eight, then alpha and rho.
constexpr int FStride(int p) { return kFLanes * (p + 2); }
typedef float F8 __attribute__((vector_size(32), aligned(4)));
typedef float F4 __attribute__((vector_size(16), aligned(4)));
#define EMPC_LD8(ptr) (*reinterpret_cast<const F8*>(ptr))

// d for one float block, in two interleaved partial sums (the error bound
// holds for any order of summation).
#define EMPC_FBLOCK_DOT(blk, p, th, d)                                       \
  do {                                                                       \
    const float f0_ = (th)[0];                                               \
    F8 e_ = EMPC_LD8(blk) * F8{f0_, f0_, f0_, f0_, f0_, f0_, f0_, f0_};      \
    F8 o_ = F8{} ;                                                           \
    int i_ = 1;                                                              \
    for (; i_ + 1 < (p); i_ += 2) {                                          \
      const float fa_ = (th)[i_], fb_ = (th)[i_ + 1];                        \
      o_ += EMPC_LD8((blk) + kFLanes * i_) * F8{fa_, fa_, fa_, fa_, fa_, fa_, fa_, fa_};           \
      e_ += EMPC_LD8((blk) + kFLanes * (i_ + 1)) * F8{fb_, fb_, fb_, fb_, fb_, fb_, fb_, fb_};     \
    }                                                                        \
    if (i_ < (p)) {                                                          \
      const float fa_ = (th)[i_];                                            \
      o_ += EMPC_LD8((blk) + kFLanes * i_) * F8{fa_, fa_, fa_, fa_, fa_, fa_, fa_, fa_};           \
    }                                                                        \
    (d) = e_ + o_;                                                           \
  } while (0)

typedef int I8 __attribute__((vector_size(32), aligned(4)));
typedef long long L4 __attribute__((vector_size(32), aligned(4)));
// The float kernels' three reads of a comparison mask (lanes 0 or -1),
// as a policy of their templates, which EMPC_LANE_VERSIONS builds twice.
// Generic: whether any / every lane is set as an OR / AND over the four
// 64-bit quarters (no per-lane branches), the set lanes as bits. GCC
// compiles these to lane extracts and scalar ORs even for x86-64-v3, where
// one vptest / vmovmskps does it (AvxLanes; the worst lookups of the
// 1e5-region table 5 % faster).
struct GenericLanes {
  static bool Any(const I8& m) noexcept {
    const L4 q = reinterpret_cast<L4>(m);
    return (q[0] | q[1] | q[2] | q[3]) != 0;
  }
  static bool All(const I8& m) noexcept {
    const L4 q = reinterpret_cast<L4>(m);
    return (q[0] & q[1] & q[2] & q[3]) == -1;
  }
  static unsigned Bits(const I8& m) noexcept {
    unsigned bits = 0;
    for (int l = 0; l < kFLanes; ++l) bits |= static_cast<unsigned>(m[l] != 0) << l;
    return bits;
  }
};
#ifdef EMPC_LANE_AVX
// (Not always_inline: the kernel templates have no target, so these are
// inlined only once a kernel is, into its x86-64-v3 version.)
struct AvxLanes {
  __attribute__((target("arch=x86-64-v3"))) static inline bool Any(const I8& m) noexcept {
    const __m256i v = reinterpret_cast<__m256i>(m);
    return !_mm256_testz_si256(v, v);
  }
  __attribute__((target("arch=x86-64-v3"))) static inline bool All(const I8& m) noexcept {
    return _mm256_movemask_ps(reinterpret_cast<__m256>(m)) == 0xff;
  }
  __attribute__((target("arch=x86-64-v3"))) static inline unsigned Bits(const I8& m) noexcept {
    return static_cast<unsigned>(_mm256_movemask_ps(reinterpret_cast<__m256>(m)));
  }
};
#endif

// Float test of blocks [from, count) of a region: 1 when every lane holds
// for sure, 0 at the first block with a lane that fails for sure, 2 at the
// first block with undecided lanes (none failing): *undecided = their bits.
// *at = the block it stopped at (count when 1).
// The float kernels are written once as templates on P, the parameter
// dimension when known at compile time (P = 10: the TRMS tables' theta =
// (x, sigma, r)), and each clone holds both instantiations. With p known,
// the compiler keeps theta's p broadcasts in registers across the blocks
// instead of reloading them per block: a hit's full region test of
// paper-case1 took 66-73 ns instead of 106-114 ns (throughput, 2 000
// points). P = 0: p as passed. The dispatch reads the calling kernel's
// own p; Dim<P>(p) is the p a kernel body uses.
#define EMPC_P10_DISPATCH(fn, L, ...) \
  (p == 10 ? fn<10, L>(__VA_ARGS__) : fn<0, L>(__VA_ARGS__))
// A float kernel `name` from its template `name##T<P, Lanes>`: with GCC on
// x86-64 (as EMPC_CPU_CLONES), a baseline and an x86-64-v3 version of the
// same function, the CPU's picked at load time; elsewhere the generic one.
#ifdef EMPC_LANE_AVX
#define EMPC_LANE_VERSIONS(ret, name, params, ...)                                 \
  __attribute__((target("default"))) ret name params noexcept {                    \
    return EMPC_P10_DISPATCH(name##T, GenericLanes, __VA_ARGS__);                  \
  }                                                                                \
  __attribute__((target("arch=x86-64-v3"))) ret name params noexcept {             \
    return EMPC_P10_DISPATCH(name##T, AvxLanes, __VA_ARGS__);                      \
  }
#else
#define EMPC_LANE_VERSIONS(ret, name, params, ...)                                 \
  ret name params noexcept { return EMPC_P10_DISPATCH(name##T, GenericLanes, __VA_ARGS__); }
#endif
template <int P>
constexpr int Dim(int p_dyn) { return P > 0 ? P : p_dyn; }

template <int P, class Lanes>
__attribute__((always_inline)) inline int TestBlocksFT(const float* blk, int from, int count,
                                                       int p_dyn, const float* th, int* at,
                                                       unsigned* undecided) noexcept {
  const int p = Dim<P>(p_dyn), stride = FStride(p);
  // The first block alone (a wrong candidate usually fails there), then
  // groups of up to four with one test of the lanes not held for sure; a
  // group with such a lane is gone through again block by block, from its
  // kept sums (recomputing them made a wrong candidate that fails past its
  // first block, the worst misses' usual case, cost twice its blocks).
  for (int b = from; b < count;) {
    const int e = b == from ? b + 1 : std::min(count, b + 4);
    const float* blk0 = blk + static_cast<std::size_t>(b) * stride;
    I8 unsure = I8{};
    F8 d[4];
    for (int k = 0; k < e - b; ++k) {
      const float* q = blk0 + static_cast<std::size_t>(k) * stride;
      EMPC_FBLOCK_DOT(q, p, th, d[k]);
      unsure |= ~(d[k] <= EMPC_LD8(q + kFLanes * p));
    }
    if (Lanes::Any(unsure)) {
      for (int k = 0; k < e - b; ++k) {
        const float* q = blk0 + static_cast<std::size_t>(k) * stride;
        const I8 held = d[k] <= EMPC_LD8(q + kFLanes * p);
        if (Lanes::All(held)) continue;
        *at = b + k;
        if (Lanes::Any(d[k] > EMPC_LD8(q + kFLanes * (p + 1)))) return 0;
        *undecided = ~Lanes::Bits(held) & 0xffu;
        return 2;
      }
    }
    b = e;
  }
  *at = count;
  return 1;
}
EMPC_LANE_VERSIONS(int, TestBlocksF, (const float* blk, int from, int count, int p, const float* th,
                                int* at, unsigned* undecided),
                   blk, from, count, p, th, at, undecided)

// The interior ball's radius in float (ContainsWithBall with the filter):
// as TestBlocksF, block by block, and for every lane held for sure (d <=
// alpha) q = (alpha - d) * inv, inv = 1 / |W a_h| (+inf on fixed components
// only: q = +inf, or NaN, skipped; padding: alpha = +inf), *rho = min(*rho,
// q). Sound because |d - a'theta| <= E_f and alpha <= b + tol - e_d - E_f
// (FilterRow): a'theta' <= d + E_f + |W a| |W^-1 (theta' - theta)| stays
// below b + tol - e_d, so the double test holds at theta'.
template <int P, class Lanes>
__attribute__((always_inline)) inline int BallBlocksFT(const float* blk, const float* inv, int from,
                                                       int count, int p_dyn, const float* th,
                                                       float* rho, int* at,
                                                       unsigned* undecided) noexcept {
  const int p = Dim<P>(p_dyn), stride = FStride(p);
  const float inf = std::numeric_limits<float>::infinity();
  F8 acc = F8{inf, inf, inf, inf, inf, inf, inf, inf};
  int status = 1;
  int b = from;
  for (; b < count; ++b) {
    const float* q = blk + static_cast<std::size_t>(b) * stride;
    F8 d;
    EMPC_FBLOCK_DOT(q, p, th, d);
    const F8 alpha = EMPC_LD8(q + kFLanes * p);
    const I8 held = d <= alpha;
    const F8 r = (alpha - d) * EMPC_LD8(inv + static_cast<std::size_t>(b) * kFLanes);
    acc = (held & (r < acc)) ? r : acc;
    if (Lanes::All(held)) continue;
    if (Lanes::Any(d > EMPC_LD8(q + kFLanes * (p + 1)))) return 0;
    *undecided = ~Lanes::Bits(held) & 0xffu;
    status = 2;
    break;
  }
  *at = b;
  for (int l = 0; l < kFLanes; ++l) *rho = acc[l] < *rho ? acc[l] : *rho;
  return status;
}
EMPC_LANE_VERSIONS(int, BallBlocksF, (const float* blk, const float* inv, int from, int count, int p,
                                const float* th, float* rho, int* at, unsigned* undecided),
                   blk, inv, from, count, p, th, rho, at, undecided)

// Candidates [from, to) (from a multiple of eight) that no screen row of
// theirs fails for sure, in order, into out; returns how many. Each group of
// eight candidates has `depth` screen blocks in a row (group stride:
// depth blocks), the first `use` of which are read, the next only while a
// lane still passes; *blocks counts the blocks read.
template <int P, class Lanes>
__attribute__((always_inline)) inline int ScreenPassingFT(const float* screen, int from, int to,
                                                          int p_dyn, int depth, int use,
                                                          const float* th, int* out,
                                                          int* blocks) noexcept {
  const int p = Dim<P>(p_dyn), stride = FStride(p);
  // theta in a local copy: the stores to out and *blocks cannot alias it,
  // so its broadcasts stay in registers across the groups (with th itself
  // GCC reloaded all p of them per group).
  float thl[P > 0 ? P : RegionLocator::kMaxFilterDim];
  for (int i = 0; i < p; ++i) thl[i] = th[i];
  int n = 0;
  const float* grp = screen + static_cast<std::size_t>(from / kFLanes) * depth * stride;
  for (int c0 = from; c0 < to; c0 += kFLanes, grp += static_cast<std::size_t>(depth) * stride) {
    I8 m = ~I8{};
    const float* blk = grp;
    for (int q = 0; q < use; ++q, blk += stride) {
      F8 d;
      EMPC_FBLOCK_DOT(blk, p, thl, d);
      ++*blocks;
      // fails for sure above the row (rho), or below its lower end (lam,
      // in a screen block where a region block has alpha)
      m &= (d <= EMPC_LD8(blk + kFLanes * (p + 1))) & (d >= EMPC_LD8(blk + kFLanes * p));
      if (!Lanes::Any(m)) break;
    }
    if (!Lanes::Any(m)) continue;
    for (unsigned pass = Lanes::Bits(m); pass; pass &= pass - 1) {
      const int c = c0 + __builtin_ctz(pass);
      if (c < to) out[n++] = c;
    }
  }
  return n;
}
EMPC_LANE_VERSIONS(int, ScreenPassingF, (const float* screen, int from, int to, int p, int depth,
                                   int use, const float* th, int* out, int* blocks),
                   screen, from, to, p, depth, use, th, out, blocks)


// Nearest's bounds on a row's double value v from its float sum d~ (theta
// in the domain box, where the float bound holds): with FilterRow's
// thresholds, d~ - rho + tol <= v <= d~ - alpha + tol. In float,
// m = fl(d~ - t) is within 2^-24 |m| of d~ - t (exact when it is
// subnormal), so m - 2^-21 |m| <= d~ - rho and m + 2^-21 |m| >= d~ - alpha
// (each rounded once more, still on the right side). The bounds leave out
// the + tol: a row's v reaches a value x when its lower bound reaches
// FloatAtLeast(x - tol) (below).
// (Results through a pointer: no vector return, whose ABI depends on the
// target clone; inlined into each clone.)
__attribute__((always_inline)) inline void LowerBoundF(const float* blk, int p, const float* th,
                                                      F8* lo) noexcept {
  F8 d;
  EMPC_FBLOCK_DOT(blk, p, th, d);
  const F8 m = d - EMPC_LD8(blk + kFLanes * (p + 1));
  *lo = m - (m < 0 ? -m : m) * 0x1p-21f;
}
__attribute__((always_inline)) inline void UpperBoundF(const float* blk, int p, const float* th,
                                                      F8* hi) noexcept {
  F8 d;
  EMPC_FBLOCK_DOT(blk, p, th, d);
  const F8 m = d - EMPC_LD8(blk + kFLanes * p);
  *hi = m + (m < 0 ? -m : m) * 0x1p-21f;
}

// A float threshold above x: the smallest float >= x, one ulp further up
// (the ulp covers the rounding of x itself, computed in double by the
// caller, e.g. best - tol); +inf when x is +inf or beyond the floats. A
// lower bound from LowerBoundF that reaches it shows v >= x + tol.
inline float FloatAtLeast(double x) noexcept {
  const float inf = std::numeric_limits<float>::infinity();
  if (!(x < 3e38)) return inf;
  float f = static_cast<float>(x);
  if (static_cast<double>(f) < x) f = std::nextafter(f, inf);
  return std::nextafter(f, inf);
}

// LowerBoundF of the candidates' screen rows, from the float screens' first
// block per group of eight (lead row 0, or the region's first row): for
// candidates [from, to) (from a multiple of eight, to - from <= kBatch),
// out[c - from] (all eight lanes of a group are written: out has room up to
// the next multiple of eight, lanes past `to` unread). A region without
// rows: -inf (a padding lane).
template <int P, class Lanes>
__attribute__((always_inline)) inline void ScreenLowerFT(const float* screen, int from, int to,
                                                         int p_dyn, int depth, const float* th,
                                                         float* out) noexcept {
  const int p = Dim<P>(p_dyn), stride = FStride(p);
  const float* grp = screen + static_cast<std::size_t>(from / kFLanes) * depth * stride;
  for (int c0 = from; c0 < to; c0 += kFLanes, grp += static_cast<std::size_t>(depth) * stride) {
    F8 lo;
    LowerBoundF(grp, p, th, &lo);
    std::memcpy(out + (c0 - from), &lo, sizeof lo);
  }
}
EMPC_LANE_VERSIONS(void, ScreenLowerF, (const float* screen, int from, int to, int p, int depth,
                                          const float* th, float* out),
                   screen, from, to, p, depth, th, out)

// Nearest's maximum over a region's float blocks [0, count), pass 1: the
// largest LowerBoundF over the rows, stopping once it reaches thr (then
// returns it: with thr = FloatAtLeast(bound - tol) some row's v, so the
// region's largest, reaches bound); padding lanes give -inf. *blocks:
// blocks read.
template <int P, class Lanes>
__attribute__((always_inline)) inline float MaxLowerFT(const float* blk, int count, int p_dyn,
                                                       const float* th, float thr,
                                                       int* blocks) noexcept {
  const int p = Dim<P>(p_dyn), stride = FStride(p);
  const float ninf = -std::numeric_limits<float>::infinity();
  F8 acc = F8{ninf, ninf, ninf, ninf, ninf, ninf, ninf, ninf};
  for (int b = 0; b < count; ++b, blk += stride) {
    F8 lo;
    LowerBoundF(blk, p, th, &lo);
    acc = lo > acc ? lo : acc;
    ++*blocks;
    if (Lanes::Any(acc >= F8{thr, thr, thr, thr, thr, thr, thr, thr})) break;
  }
  float best = ninf;
  for (int l = 0; l < kFLanes; ++l) best = acc[l] > best ? acc[l] : best;
  return best;
}
EMPC_LANE_VERSIONS(float, MaxLowerF, (const float* blk, int count, int p, const float* th, float thr,
                                int* blocks),
                   blk, count, p, th, thr, blocks)

// Pass 2: the lanes of block blk whose UpperBoundF reaches lim (as bits):
// the rows that may attain the maximum.
template <int P, class Lanes>
__attribute__((always_inline)) inline unsigned UpperReachesFT(const float* blk, int p_dyn,
                                                              const float* th, float lim) noexcept {
  const int p = Dim<P>(p_dyn);
  F8 hi;
  UpperBoundF(blk, p, th, &hi);
  return Lanes::Bits(hi >= F8{lim, lim, lim, lim, lim, lim, lim, lim});
}
EMPC_LANE_VERSIONS(unsigned, UpperReachesF, (const float* blk, int p, const float* th, float lim),
                   blk, p, th, lim)


// tree_normal_i' theta as the tree defines it (regions/table.h): four
// partial sums, s_l over the components l, l + 4, l + 8, ... in that order,
// then (s_0 + s_1) + (s_2 + s_3). Every lookup waits on one such sum per
// level, and four short dependency chains finish sooner than one of length
// p: the descent of the default paper-case1 table took 55 ns instead of
// 77 ns per point, taking 3 000 points in turn (the bench's best-of-repeat
// time, where the branches are predicted, hardly changed).
inline double TreeDot(const double* a, const double* theta, int p) noexcept {
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  int i = 0;
  for (; i + 4 <= p; i += 4) {
    s0 += a[i] * theta[i];
    s1 += a[i + 1] * theta[i + 1];
    s2 += a[i + 2] * theta[i + 2];
    s3 += a[i + 3] * theta[i + 3];
  }
  if (i < p) s0 += a[i] * theta[i];
  if (i + 1 < p) s1 += a[i + 1] * theta[i + 1];
  if (i + 2 < p) s2 += a[i + 2] * theta[i + 2];
  return (s0 + s1) + (s2 + s3);
}

// The leaf of theta: node i sends theta left when tree_normal_i' theta <=
// tree_offset_i (TreeDot). Counts the nodes visited. P > 0: the table's p
// known at compile time (the TRMS tables' 10), the same TreeDot unrolled.
template <int P = 0>
inline std::int32_t DescendTree(const regions::Table& t, const double* theta, int* nodes) noexcept {
  const int p = P > 0 ? P : t.parameter_dim;
  std::int32_t code = t.num_nodes() > 0 ? 0 : ~0;
  while (code >= 0) {
    const double v = TreeDot(&t.tree_normal[static_cast<std::size_t>(code) * p], theta, p);
    ++*nodes;
    code = v <= t.tree_offset[code] ? t.tree_left[code] : t.tree_right[code];
  }
  return ~code;
}

}  // namespace

// s_j (a_h' theta - b_h) for the signed halfspace index s (> 0: violated).
double SignedViolation(const regions::Table& t, std::int32_t s, const double* theta) noexcept {
  const int p = t.parameter_dim;
  const std::int32_t h = s >= 0 ? s : ~s;
  const double* a = &t.halfspace_normal[static_cast<std::size_t>(h) * p];
  double v = 0;
  for (int i = 0; i < p; ++i) v += a[i] * theta[i];
  return s >= 0 ? v - t.halfspace_offset[h] : t.halfspace_offset[h] - v;
}

bool InDomain(const regions::Table& t, const double* theta) noexcept {
  for (int i = 0; i < t.parameter_dim; ++i)
    if (!(theta[i] >= t.domain_lb[i] - t.membership_tolerance &&
          theta[i] <= t.domain_ub[i] + t.membership_tolerance))
      return false;
  return true;
}

std::int32_t LocateLeaf(const regions::Table& t, const double* theta) noexcept {
  int nodes = 0;
  return InDomain(t, theta) ? DescendTree(t, theta, &nodes) : -1;
}

LocateResult Locate(const regions::Table& t, const double* theta) noexcept {
  LocateResult res;
  if (!InDomain(t, theta)) return res;  // outside the domain nothing is stored
  res.leaf = DescendTree(t, theta, &res.nodes_visited);
  const std::int32_t first = t.leaf_begin[res.leaf], last = t.leaf_begin[res.leaf + 1];
  // Pass 1, membership: the first candidate (leaf order) whose halfspaces all
  // hold. A candidate is rejected at its first violated halfspace; the table
  // builder orders each region's halfspaces so that the likeliest rejecting
  // one comes first.
  for (std::int32_t c = first; c < last; ++c) {
    const std::int32_t r = t.leaf_region[c];
    bool inside = true;
    for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j) {
      ++res.halfspace_tests;
      if (SignedViolation(t, t.region_halfspace[j], theta) > t.membership_tolerance) {
        inside = false;
        break;
      }
    }
    if (inside) {
      res.region = r;
      res.law = t.region_law[r];
      return res;
    }
  }
  return res;
}

std::int32_t NearestCandidate(const regions::Table& t, std::int32_t leaf, const double* theta,
                              int* tests) noexcept {
  if (leaf < 0 || leaf >= t.num_leaves()) return -1;
  // The candidate with the smallest largest violation; a candidate stops as
  // soon as it cannot beat the best so far (ties: the first in leaf order).
  std::int32_t nearest = -1;
  double best_violation = std::numeric_limits<double>::infinity();
  for (std::int32_t c = t.leaf_begin[leaf]; c < t.leaf_begin[leaf + 1]; ++c) {
    const std::int32_t r = t.leaf_region[c];
    double worst = -std::numeric_limits<double>::infinity();
    for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j) {
      const double slack = SignedViolation(t, t.region_halfspace[j], theta);
      if (tests) ++*tests;
      if (slack > worst) worst = slack;
      if (worst >= best_violation) break;  // cannot win
    }
    if (worst < best_violation) {
      best_violation = worst;
      nearest = r;
    }
  }
  return nearest;
}

bool InRegion(const regions::Table& t, std::int32_t r, const double* theta) noexcept {
  for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j)
    if (SignedViolation(t, t.region_halfspace[j], theta) > t.membership_tolerance) return false;
  return InDomain(t, theta);  // the stored domain bounds every region
}

void EvaluateLaw(const regions::Table& t, std::int32_t law, const double* theta,
                 double* out) noexcept {
  const int p = t.parameter_dim, d = t.law_dim;
  const double* G = &t.law_gain[static_cast<std::size_t>(law) * d * p];
  const double* g = &t.law_offset[static_cast<std::size_t>(law) * d];
  for (int i = 0; i < d; ++i) {
    double v = g[i];
    for (int j = 0; j < p; ++j) v += G[i * p + j] * theta[j];
    out[i] = v;
  }
}


// Lane `lane` of the block at blk := the signed halfspace s as the row
// (s a_h, s b_h) (a sign flip is exact: the row rejects exactly where
// SignedViolation does).
void RegionLocator::PackRow(const regions::Table& t, std::int32_t s, double* blk, int lane) const {
  const std::int32_t h = s >= 0 ? s : ~s;
  const double sign = s >= 0 ? 1.0 : -1.0;
  for (int i = 0; i < p_; ++i)
    blk[kLanes * i + lane] = sign * t.halfspace_normal[static_cast<std::size_t>(h) * p_ + i];
  blk[kLanes * p_ + lane] = sign * t.halfspace_offset[h];
}

void RegionLocator::Setup(const regions::Table& t, bool filter) {
  table_ = &t;
  p_ = t.parameter_dim;
  stride_ = kLanes * (p_ + 1);
  box_lo_.resize(p_);
  box_hi_.resize(p_);
  for (int i = 0; i < p_; ++i) {  // the bounds InDomain compares with, computed as it does
    box_lo_[i] = t.domain_lb[i] - t.membership_tolerance;
    box_hi_[i] = t.domain_ub[i] + t.membership_tolerance;
  }
  SetupFilter(t, filter);
  // The double copies of the rows and screens serve the lookups without the
  // filter only. With it, Locate and Contains read the float blocks and
  // screens; Nearest bounds the rows from them and evaluates in double,
  // from the table as the reference does, only the few rows that may
  // attain a maximum; MaxViolation reads the table. (The two copies were
  // 40 % of the locator's memory.)
  block_begin_.clear();
  blocks_.clear();
  blocks_.shrink_to_fit();
  row_index_.clear();
  row_index_.shrink_to_fit();
  screen_begin_.clear();
  screens_.clear();
  screens_.shrink_to_fit();
  if (!filter_) {
    SetupDoubleBlocks(t);
    SetupDoubleScreens(t);
  }
  SetupBalls(t);  // (in the layout of the rows in use: after the filter)
}

// Region rows in double (the lookups without the filter).
void RegionLocator::SetupDoubleBlocks(const regions::Table& t) {
  const std::int32_t R = t.num_regions();
  block_begin_.assign(static_cast<std::size_t>(R) + 1, 0);
  for (std::int32_t r = 0; r < R; ++r) {
    const std::int32_t rows = t.region_begin[r + 1] - t.region_begin[r];
    block_begin_[r + 1] = block_begin_[r] + (rows + kLanes - 1) / kLanes;
  }
  const std::size_t nblocks = static_cast<std::size_t>(block_begin_[R]);
  blocks_.assign(nblocks * stride_, 0.0);
  row_index_.assign(nblocks * kLanes, kPadRow);
  for (std::int32_t r = 0; r < R; ++r) {
    for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j) {
      const std::int32_t k = j - t.region_begin[r];
      const std::size_t b = static_cast<std::size_t>(block_begin_[r]) + k / kLanes;
      const int lane = k % kLanes;
      PackRow(t, t.region_halfspace[j], &blocks_[b * stride_], lane);
      row_index_[b * kLanes + lane] = t.region_halfspace[j];
    }
    // Padding rows: 0' theta - inf = -inf (always hold, never the largest).
    for (std::int32_t k = t.region_begin[r + 1] - t.region_begin[r];
         k < (block_begin_[r + 1] - block_begin_[r]) * kLanes; ++k) {
      const std::size_t b = static_cast<std::size_t>(block_begin_[r]) + k / kLanes;
      blocks_[b * stride_ + kLanes * p_ + k % kLanes] = std::numeric_limits<double>::infinity();
    }
  }
}

// Leaf screens in double (the lookups without the filter).
void RegionLocator::SetupDoubleScreens(const regions::Table& t) {
  const std::int32_t F = t.num_leaves();
  // Leaf screens: lane l of block g of leaf f holds the first stored row of
  // candidate 4 g + l (lane 0 of the candidate's first block); a region
  // without rows gets 0' theta <= inf (always holds). Lanes past the last
  // candidate are never read.
  screen_begin_.assign(static_cast<std::size_t>(F) + 1, 0);
  for (std::int32_t f = 0; f < F; ++f) {
    const std::int32_t count = t.leaf_begin[f + 1] - t.leaf_begin[f];
    screen_begin_[f + 1] = screen_begin_[f] + (count + kLanes - 1) / kLanes;
  }
  screens_.assign(static_cast<std::size_t>(screen_begin_[F]) * stride_, 0.0);
  for (std::int32_t f = 0; f < F; ++f) {
    for (std::int32_t c = t.leaf_begin[f]; c < t.leaf_begin[f + 1]; ++c) {
      const std::int32_t k = c - t.leaf_begin[f];
      const std::int32_t r = t.leaf_region[c];
      double* dst = &screens_[(static_cast<std::size_t>(screen_begin_[f]) + k / kLanes) * stride_];
      const int lane = k % kLanes;
      if (RegionBlocks(r) == 0) {
        dst[kLanes * p_ + lane] = std::numeric_limits<double>::infinity();
        continue;
      }
      for (int i = 0; i <= p_; ++i) dst[kLanes * i + lane] = RegionRows(r)[kLanes * i];
    }
  }
  // Tables with lead rows: an entry's first lead row replaces its region's
  // first row in the screen (its other lead rows are read from the table's
  // halfspace matrix: no copy).
  if (!t.lead_begin.empty()) {
    for (std::int32_t f = 0; f < F; ++f) {
      for (std::int32_t c = t.leaf_begin[f]; c < t.leaf_begin[f + 1]; ++c) {
        if (t.lead_begin[c + 1] == t.lead_begin[c]) continue;  // the region's first row stays
        const std::int32_t k = c - t.leaf_begin[f];
        PackRow(t, t.lead_halfspace[t.lead_begin[c]],
                &screens_[(static_cast<std::size_t>(screen_begin_[f]) + k / kLanes) * stride_], k % kLanes);
      }
    }
  }
}

// The interior balls' constants. A row value v_h = fl(s (a_h' theta - b_h))
// (p products, p - 1 sums, one difference, no contraction) is within
// delta = g_{p+1} max_h (sum_i |a_hi| M_i + |b_h|) of its exact value for
// every theta in the box (|theta_i| <= M_i, BoxMagnitude), with g_n =
// n u / (1 - n u), u = 2^-53 (Higham, Accuracy and Stability of Numerical
// Algorithms, 2nd ed., sec. 3.1). For theta' = theta + d in the box,
//   fl v_h(theta') <= v_h(theta) + 2 delta + |W a_h| |W^-1 d|,
// so |W^-1 d| < min_h (tol - v_h(theta) - 2 delta) / |W a_h| keeps every row
// within tol (W below; over the free components only: d is 0 on the fixed
// ones). (Subnormal terms: 2^-1074 per operation, added.) No balls
// (balls_ false) when the bound is not finite or p > kMaxDim.
void RegionLocator::SetupBalls(const regions::Table& t) {
  balls_ = false;
  fixed_.clear();
  ball_inv_norm_.clear();
  fball_inv_norm_.clear();
  // The ball's metric: |W^-1 d|_2 with W = diag(w), w_i the domain's
  // half-width (free components; scale 0 on the fixed ones, lb = ub);
  // a_h' d <= |W a_h| |W^-1 d| (Cauchy-Schwarz).
  ball_scale_.assign(static_cast<std::size_t>(p_), 0.0);
  bool finite = true;
  for (int i = 0; i < p_; ++i) {
    if (t.domain_lb[i] == t.domain_ub[i]) {
      fixed_.push_back(i);
      continue;
    }
    ball_scale_[i] = 2 / (t.domain_ub[i] - t.domain_lb[i]);
    finite &= ball_scale_[i] > 0 && ball_scale_[i] < 1e150;
  }
  double worst = 0;  // max_h sum_i |a_hi| M_i + |b_h|
  std::vector<double> inv(static_cast<std::size_t>(t.num_halfspaces()), 0.0);  // 1 / |W a_h|
  for (std::int32_t h = 0; h < t.num_halfspaces(); ++h) {
    const double* a = &t.halfspace_normal[static_cast<std::size_t>(h) * p_];
    double s = std::abs(t.halfspace_offset[h]), n2 = 0;
    for (int i = 0; i < p_; ++i) {
      s += std::abs(a[i]) * BoxMagnitude(i);
      if (ball_scale_[i] > 0) n2 += (a[i] / ball_scale_[i]) * (a[i] / ball_scale_[i]);
    }
    worst = std::max(worst, s);
    inv[h] = 1 / (std::sqrt(n2) * (1 + 1e-12));  // (1e-12: rounding of the norm itself)
  }
  const double u = std::ldexp(1.0, -53), n = p_ + 1;
  const double delta = n * u / (1 - n * u) * worst * (1 + 1e-12) + (p_ + 2) * std::ldexp(1.0, -1074);
  ball_rounding_ = 2 * delta;
  balls_ = ball_rounding_ < 1e-3 && worst < 1e150 && finite && p_ <= InteriorBall::kMaxDim;
  if (!balls_) return;
  // 1 / |W a_h| in the layout of the rows the ball is made from: the float
  // blocks' lanes with the filter (rounding: relative 2^-24, within
  // ContainsWithBall's 1 - 1e-6), else the double blocks'; padding: 1.
  auto code = [](std::int32_t sg) { return static_cast<std::size_t>(sg >= 0 ? sg : ~sg); };
  if (filter_) {
    fball_inv_norm_.assign(static_cast<std::size_t>(fblock_begin_.back()) * kFLanes, 1.0f);
    for (std::int32_t r = 0; r < t.num_regions(); ++r)
      for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j)
        fball_inv_norm_[static_cast<std::size_t>(fblock_begin_[r]) * kFLanes + (j - t.region_begin[r])] =
            static_cast<float>(inv[code(t.region_halfspace[j])]);
  } else {
    ball_inv_norm_.assign(row_index_.size(), 1.0);
    for (std::size_t k = 0; k < row_index_.size(); ++k)
      if (row_index_[k] != kPadRow) ball_inv_norm_[k] = inv[code(row_index_[k])];
  }
}

bool RegionLocator::ContainsWithBall(std::int32_t r, const double* theta,
                                     InteriorBall* ball) const noexcept {
  ball->region = -1;
  ball->radius2 = -1;
  if (!balls_) {  // the membership test alone
    if (!Contains(r, theta)) return false;
    ball->region = r;
    return true;
  }
  if (!table_ || r < 0 || r >= table_->num_regions() || !InBox(theta)) return false;
  // With the filter: its float rows (HoldsBall, the answer of Contains);
  // without: the reference's row sums (the double blocks), rejected at the
  // first block with a row above tol, as Contains.
  double rho = 0;
  if (filter_) {
    float thf[kMaxFilterDim];
    ToFloat(theta, thf);
    if (!HoldsBall(r, theta, thf, &rho)) return false;
  } else if (!BallRadius(RegionRows(r),
                         &ball_inv_norm_[static_cast<std::size_t>(block_begin_[r]) * kLanes],
                         RegionBlocks(r), p_, stride_, theta, table_->membership_tolerance,
                         ball_rounding_, &rho)) {
    return false;
  }
  ball->region = r;
  for (int i = 0; i < p_; ++i)
    if (ball_scale_[i] > 0)
      rho = std::min(rho, std::min(theta[i] - box_lo_[i], box_hi_[i] - theta[i]) * ball_scale_[i]);
  for (int i = 0; i < p_; ++i) ball->center[i] = theta[i];  // (p <= kMaxDim: balls_)
  // (1 - 1e-6): the relative rounding of rho, of the box distances and of
  // InBall's squared distance, with room to spare.
  ball->radius2 = rho > 0 ? rho * rho * (1 - 1e-6) : -1;
  return true;
}

bool RegionLocator::InBall(const InteriorBall& ball, const double* theta) const noexcept {
  if (ball.region < 0 || !(ball.radius2 > 0)) return false;  // (only made when balls_)
  // |W^-1 (theta - center)|^2 over every component (scale 0 on the fixed
  // ones), four partial sums.
  const double* w = ball_scale_.data();
  double s[4] = {0, 0, 0, 0};
  int i = 0;
  for (; i + 4 <= p_; i += 4)
    for (int l = 0; l < 4; ++l) {
      const double d = (theta[i + l] - ball.center[i + l]) * w[i + l];
      s[l] += d * d;
    }
  for (; i < p_; ++i) {
    const double d = (theta[i] - ball.center[i]) * w[i];
    s[0] += d * d;
  }
  const double d2 = (s[0] + s[1]) + (s[2] + s[3]);
  bool same = true;  // fixed components: exactly the center's
  for (const int f : fixed_) same &= theta[f] == ball.center[f];
  same &= d2 < ball.radius2;  // (NaN: false)
  return same;
}

// InDomain without a branch per comparison (NaN fails both, as there).
bool RegionLocator::InBox(const double* theta) const noexcept {
  bool ok = true;
  for (int i = 0; i < p_; ++i) {
    ok &= theta[i] >= box_lo_[i];
    ok &= theta[i] <= box_hi_[i];
  }
  return ok;
}

// The filter's coordinates: x~_i = fl(fl(theta_i - c_i)), c the domain
// box's centre (FilterRow).
void RegionLocator::ToFloat(const double* theta, float* thf) const noexcept {
  for (int i = 0; i < p_; ++i) thf[i] = static_cast<float>(theta[i] - fcentre_[i]);
}

// The filter's bound. The float sum runs in coordinates centred on the
// domain box, x = theta - c: a'theta - b = a'x - B with B = b - a'c. theta
// passed InBox, so |x_i| <= m_i (fhalf_, the box's half-width plus tol,
// rounded up; a fixed component, lb = ub = c_i, has m_i = tol, so it adds
// almost nothing to the error and its two domain rows, which every region
// of cases 2 and 3 has, are decided in float instead of in double). With
// u = 2^-24, x~_i = fl(fl(theta_i - c_i)) = x_i (1 + e), |e| <= u_x = u +
// 2^-53 + 2^-77, a~ = fl(a) and d~ the float sum, |d~ - a'x| <= E_f =
// 2 ((g_p (1 + u_x)^2 + 2 u_x + u_x^2) S' + 2^-149 (sum |a_i| + sum m_i +
// 2p + 2)), S' = sum |a_i| m_i, g_p = p u / (1 - p u) (the dot-product
// bound, Higham, Accuracy and Stability of Numerical Algorithms, 3.1; the
// 2^-149 terms cover gradual underflow of the inputs and of each
// operation; the factor 2 covers the cross terms). B~ = fl(b - sum a_i c_i)
// is within e_c = 2 (p + 5) 2^-53 (|b| + sum |a_i c_i| + tol) of B, which
// also covers the rounding of the thresholds below. The double value the
// reference compares, v, is within e_d = 2 (p + 1) 2^-53 (S + |b|) of
// a'theta - b, S = sum |a_i| M_i (M_i = max |theta_i|, BoxMagnitude). So
//   d~ <= alpha = round_down(B~ + tol - e_d - E_f - e_c)  =>  v <= tol (holds),
//   d~ >  rho   = round_up(B~ + tol + e_d + E_f + e_c)    =>  v >  tol (fails),
// and d~ - rho + tol <= v <= d~ - alpha + tol (Nearest's bounds).
// False when a magnitude is too large for floats (then no filter).
// The largest float <= x (-inf below the floats' range): a threshold that
// a float sum below it is below x too.
inline float FloatAtMost(double x) noexcept {
  const float ninf = -std::numeric_limits<float>::infinity();
  if (!(x > -3e38)) return ninf;
  float f = static_cast<float>(x);
  if (static_cast<double>(f) > x) f = std::nextafter(f, ninf);
  return f;
}

bool RegionLocator::FilterRow(const regions::Table& t, std::int32_t s, float* blk, int lane, double lower,
                              float* lam) const {
  constexpr double u = 0x1p-24, tiny = 0x1p-149;
  constexpr double ux = u + 0x1p-53 + 0x1p-77;
  const std::int32_t h = s >= 0 ? s : ~s;
  const double sign = s >= 0 ? 1.0 : -1.0;
  const double b = sign * t.halfspace_offset[h];
  double S = 0, Sx = 0, sum_a = 0, sum_m = 0, B = b, sum_c = 0, ac = 0;
  for (int i = 0; i < p_; ++i) {
    const double a = sign * t.halfspace_normal[static_cast<std::size_t>(h) * p_ + i];
    if (!(std::abs(a) <= 1e30)) return false;
    blk[kFLanes * i + lane] = static_cast<float>(a);
    S += std::abs(a) * BoxMagnitude(i);
    Sx += std::abs(a) * fhalf_[i];
    sum_a += std::abs(a);
    sum_m += fhalf_[i];
    B -= a * fcentre_[i];
    ac += a * fcentre_[i];  // (a'c, for a lower end below)
    sum_c += std::abs(a * fcentre_[i]);
  }
  if (!(S + std::abs(b) <= 1e35) || !(sum_c <= 1e35)) return false;
  const double gp = p_ * u / (1 - p_ * u);
  const double Ef = 2 * ((gp * (1 + ux) * (1 + ux) + 2 * ux + ux * ux) * Sx + tiny * (sum_a + sum_m + 2 * p_ + 2));
  const double ed = 2 * (p_ + 1) * 0x1p-53 * (S + std::abs(b));
  const double tol = t.membership_tolerance;
  const double ec = 2 * (p_ + 5) * 0x1p-53 * (std::abs(b) + sum_c + tol);
  const double lo = B + tol - ed - Ef - ec, hi = B + tol + ed + Ef + ec;
  const float alpha = FloatAtMost(lo);
  float rho = static_cast<float>(hi);
  if (static_cast<double>(rho) < hi) rho = std::nextafter(rho, std::numeric_limits<float>::infinity());
  blk[kFLanes * p_ + lane] = alpha;
  blk[kFLanes * (p_ + 1) + lane] = rho;
  if (lam) {
    // A lower end L of a'theta over the region (Table::lead_lower): in the
    // float's coordinates a'x = a'theta - a'c >= L - a'c, and d~ >= a'x -
    // E_f, so d~ < lam = round_down(L - a'c - E_f - e_l) shows a'theta < L:
    // theta is outside the region (e_l covers the rounding of L - a'c).
    const double el = 2 * (p_ + 5) * 0x1p-53 * (std::abs(lower) + sum_c);
    *lam = lower > regions::kNoLowerEnd ? FloatAtMost(lower - ac - Ef - el)
                                        : -std::numeric_limits<float>::infinity();
  }
  return true;
}

void RegionLocator::SetupFilter(const regions::Table& t, bool wanted) {
  filter_ = false;
  fstride_ = FStride(p_);
  fblock_begin_.clear();
  fblocks_.clear();
  fscreen_begin_.clear();
  fscreens_.clear();
  if (!wanted || p_ > kMaxFilterDim) return;
  for (int i = 0; i < p_; ++i)
    if (!(BoxMagnitude(i) <= 1e30)) return;  // too large for floats: the double path only
  // The centre c (exactly lb = ub on a fixed component) and the half-widths
  // m_i >= max |theta_i - c_i| over the box, rounded up.
  fcentre_.assign(p_, 0.0);
  fhalf_.assign(p_, 0.0);
  for (int i = 0; i < p_; ++i) {
    const double lb = t.domain_lb[i], ub = t.domain_ub[i];
    fcentre_[i] = lb == ub ? lb : lb + 0.5 * (ub - lb);
    const double m = std::max(fcentre_[i] - box_lo_[i], box_hi_[i] - fcentre_[i]);
    fhalf_[i] = m * (1 + 0x1p-50) + 0x1p-1000;
    if (!(fhalf_[i] <= 1e30)) return;
  }
  const float inf = std::numeric_limits<float>::infinity();
  const std::int32_t R = t.num_regions();
  fblock_begin_.assign(static_cast<std::size_t>(R) + 1, 0);
  for (std::int32_t r = 0; r < R; ++r) {
    const std::int32_t rows = t.region_begin[r + 1] - t.region_begin[r];
    fblock_begin_[r + 1] = fblock_begin_[r] + (rows + kFLanes - 1) / kFLanes;
  }
  // Padding lanes: 0' theta <= +inf, always hold.
  auto pad = [&](float* blk, int lane) {
    blk[kFLanes * p_ + lane] = inf;
    blk[kFLanes * (p_ + 1) + lane] = inf;
  };
  fblocks_.assign(static_cast<std::size_t>(fblock_begin_[R]) * fstride_, 0.0f);
  for (std::int32_t r = 0; r < R; ++r) {
    const std::int32_t rows = t.region_begin[r + 1] - t.region_begin[r];
    for (std::int32_t k = 0; k < (fblock_begin_[r + 1] - fblock_begin_[r]) * kFLanes; ++k) {
      float* blk = &fblocks_[(static_cast<std::size_t>(fblock_begin_[r]) + k / kFLanes) * fstride_];
      if (k >= rows) {
        pad(blk, k % kFLanes);
      } else if (!FilterRow(t, t.region_halfspace[t.region_begin[r] + k], blk, k % kFLanes)) {
        fblocks_.clear();
        fblock_begin_.clear();
        return;
      }
    }
  }
  // Screens: per group of eight candidates, screen_depth_ blocks: block q
  // holds each candidate's lead row q; a candidate with fewer lead rows
  // (or a table without them) fills its lanes with its region's first
  // stored rows that are not lead rows, padding only when the region has
  // no more. (Before, such lanes were padding, which passes: the slowest
  // misses of the default paper-case3 table, over 20 000 random points,
  // gave 129-195 candidates their full test; now 40-53.)
  const std::int32_t F = t.num_leaves();
  screen_depth_ = 1;
  if (!t.lead_begin.empty())
    for (std::size_t c = 0; c + 1 < t.lead_begin.size(); ++c)
      screen_depth_ = std::max(screen_depth_, static_cast<int>(t.lead_begin[c + 1] - t.lead_begin[c]));
  fscreen_begin_.assign(static_cast<std::size_t>(F) + 1, 0);
  for (std::int32_t f = 0; f < F; ++f) {
    const std::int32_t count = t.leaf_begin[f + 1] - t.leaf_begin[f];
    fscreen_begin_[f + 1] = fscreen_begin_[f] + (count + kFLanes - 1) / kFLanes;
  }
  fscreens_.assign(static_cast<std::size_t>(fscreen_begin_[F]) * screen_depth_ * fstride_, 0.0f);
  // A screen block's alpha slot (which no screen reads) holds the lanes'
  // lower-end thresholds instead (FilterRow's lam; -inf: none, as for
  // filled and padding lanes).
  const bool lower_ends = !t.lead_lower.empty();
  for (std::int32_t f = 0; f < F; ++f) {
    for (std::int32_t c = t.leaf_begin[f]; c < t.leaf_begin[f + 1]; ++c) {
      const std::int32_t k = c - t.leaf_begin[f], r = t.leaf_region[c];
      const std::size_t group = static_cast<std::size_t>(fscreen_begin_[f]) + k / kFLanes;
      float* grp = &fscreens_[group * screen_depth_ * fstride_];
      const int lane = k % kFLanes;
      const std::int32_t leads = t.lead_begin.empty() ? 0 : t.lead_begin[c + 1] - t.lead_begin[c];
      const std::int32_t* lead = leads > 0 ? &t.lead_halfspace[t.lead_begin[c]] : nullptr;
      std::int32_t next = t.region_begin[r];  // the region's next stored row to consider
      for (int q = 0; q < screen_depth_; ++q) {
        float* blk = grp + static_cast<std::size_t>(q) * fstride_;
        if (q < leads) {
          // (a row of r: magnitudes passed above)
          FilterRow(t, lead[q], blk, lane,
                    lower_ends ? t.lead_lower[t.lead_begin[c] + q] : regions::kNoLowerEnd,
                    &blk[kFLanes * p_ + lane]);
          continue;
        }
        while (next < t.region_begin[r + 1] &&
               std::find(lead, lead + leads, t.region_halfspace[next]) != lead + leads)
          ++next;
        if (next < t.region_begin[r + 1]) {
          FilterRow(t, t.region_halfspace[next++], blk, lane);
        } else {
          pad(blk, lane);
        }
        blk[kFLanes * p_ + lane] = -std::numeric_limits<float>::infinity();  // (no lower end)
      }
    }
  }
  filter_ = true;
}

// Region r holds theta (as TestBlocks would say): the float test, its
// undecided rows re-tested in double.
bool RegionLocator::HoldsFiltered(std::int32_t r, const double* theta, const float* thf,
                                  LocateResult* res) const noexcept {
  const regions::Table& t = *table_;
  const float* rows = fblocks_.data() + static_cast<std::size_t>(fblock_begin_[r]) * fstride_;
  const int count = fblock_begin_[r + 1] - fblock_begin_[r];
  for (int from = 0;;) {
    int at = 0;
    unsigned undecided = 0;
    const int st = TestBlocksF(rows, from, count, p_, thf, &at, &undecided);
    res->halfspace_tests += kFLanes * (std::min(at + 1, count) - from);
    if (st != 2) return st == 1;
    for (; undecided; undecided &= undecided - 1) {
      const std::int32_t j = t.region_begin[r] + kFLanes * at + __builtin_ctz(undecided);
      ++res->exact_rechecks;
      if (SignedViolation(t, t.region_halfspace[j], theta) > t.membership_tolerance) return false;
    }
    from = at + 1;
  }
}

// HoldsFiltered with the interior ball's radius (BallBlocksF; a row left
// to the double test gives (tol - v - 2 delta) / |W a_h|, as BallRadius,
// with the lane's float 1 / |W a_h|).
bool RegionLocator::HoldsBall(std::int32_t r, const double* theta, const float* thf,
                              double* rho) const noexcept {
  const regions::Table& t = *table_;
  const std::size_t b0 = static_cast<std::size_t>(fblock_begin_[r]);
  const float* rows = fblocks_.data() + b0 * fstride_;
  const float* inv = fball_inv_norm_.data() + b0 * kFLanes;
  const int count = fblock_begin_[r + 1] - fblock_begin_[r];
  const double tol = t.membership_tolerance;
  float rho_f = std::numeric_limits<float>::infinity();
  double rho_d = std::numeric_limits<double>::infinity();
  for (int from = 0;;) {
    int at = 0;
    unsigned undecided = 0;
    const int st = BallBlocksF(rows, inv, from, count, p_, thf, &rho_f, &at, &undecided);
    if (st == 0) return false;
    if (st == 1) break;
    for (; undecided; undecided &= undecided - 1) {
      const std::int32_t s = t.region_halfspace[t.region_begin[r] + kFLanes * at + __builtin_ctz(undecided)];
      const double v = SignedViolation(t, s, theta);
      if (v > tol) return false;
      const double q = (tol - v - ball_rounding_) * inv[kFLanes * at + __builtin_ctz(undecided)];
      rho_d = q < rho_d ? q : rho_d;
    }
    from = at + 1;
  }
  *rho = std::min(rho_d, static_cast<double>(rho_f));
  return true;
}

void RegionLocator::PrefetchRegion(std::int32_t r, int blocks) const noexcept {
  const char* rows = reinterpret_cast<const char*>(RegionRows(r));
  const int bytes = std::min(blocks, RegionBlocks(r)) * stride_ * static_cast<int>(sizeof(double));
  for (int off = 0; off < bytes; off += 64) __builtin_prefetch(rows + off);
}

LocateResult RegionLocator::Locate(const double* theta, bool region_change) const noexcept {
  LocateResult res;
  if (!table_) return res;
  const regions::Table& t = *table_;
  if (!InBox(theta)) return res;
  res.leaf = p_ == 10 ? DescendTree<10>(t, theta, &res.nodes_visited) : DescendTree(t, theta, &res.nodes_visited);
  if (filter_) return LocateFiltered(theta, res, region_change);
  const double tol = t.membership_tolerance;
  // The leaf's screen (the first row of every candidate, streamed) rejects
  // the candidates whose first row fails, as the reference does at that
  // row; the others get the full test of their rows, in leaf order. The
  // first group of four is screened alone (a hit is usually there), then
  // batches that double up to kBatch (4, 4, 8, 16, ...: a hit at position
  // c costs the screens of at most ~2c candidates, where fixed batches of
  // kBatch screened 256 first), whose survivors are tested with their rows
  // prefetched a few candidates ahead (they are scattered over the packed
  // copy, so the tests would otherwise wait on memory one by one).
  const std::int32_t first = t.leaf_begin[res.leaf];
  const int count = t.leaf_begin[res.leaf + 1] - first;
  const double* screen = screens_.data() + static_cast<std::size_t>(screen_begin_[res.leaf]) * stride_;
  int passed[kBatch];
  for (int from = 0; from < count;) {
    const int to = std::min(count, from == 0 ? kLanes : from + std::min(kBatch, from));
    const int n = ScreenPassing(screen, from, to, p_, stride_, theta, tol, passed);
    res.halfspace_tests += kLanes * ((to - from + kLanes - 1) / kLanes);
    for (int k = 0; k < n; ++k) {
      const std::int32_t c = first + passed[k];
      // (two blocks: a wrong candidate is usually rejected there)
      if (k + kPrefetchAhead < n) PrefetchRegion(t.leaf_region[first + passed[k + kPrefetchAhead]], 2);
      if ((from > 0 || region_change) && !t.lead_begin.empty()) {
        // Past the first group of four (where a stateless hit usually is,
        // and lead rows would only add to its test) or after a region
        // change (Locate's comment): the entry's other lead rows
        // (the first is the screen's), which usually reject a wrong
        // candidate, then the region's rows.
        bool rejected = false;
        for (std::int32_t j = t.lead_begin[c] + 1; j < t.lead_begin[c + 1] && !rejected; ++j) {
          ++res.halfspace_tests;
          rejected = SignedViolation(t, t.lead_halfspace[j], theta) > tol;
        }
        if (rejected) continue;
      }
      const std::int32_t r = t.leaf_region[c];
      const int tested = TestBlocks(RegionRows(r), RegionBlocks(r), p_, stride_, theta, tol);
      res.halfspace_tests += kLanes * (tested >= 0 ? tested : -tested);
      if (tested >= 0) {
        res.region = r;
        res.law = t.region_law[r];
        return res;
      }
    }
    from = to;
  }
  return res;
}

// Locate's candidate scan with the float filter: the same steps on the
// float screen and blocks, eight per block, the first group being the
// first eight candidates. A screen row that does not fail for sure passes;
// the full test decides exactly (HoldsFiltered), so the first candidate
// that holds is the reference's.
LocateResult RegionLocator::LocateFiltered(const double* theta, LocateResult res,
                                           bool region_change) const noexcept {
  const regions::Table& t = *table_;
  float thf[kMaxFilterDim];
  ToFloat(theta, thf);
  const std::int32_t first = t.leaf_begin[res.leaf];
  const int count = t.leaf_begin[res.leaf + 1] - first;
  const float* screen =
      fscreens_.data() + static_cast<std::size_t>(fscreen_begin_[res.leaf]) * screen_depth_ * fstride_;
  // A stateless lookup tests the first candidate (the one that most often
  // holds in the leaf's cell) before any screen.
  const bool first_tested = !region_change && count > 0;
  if (first_tested && HoldsFiltered(t.leaf_region[first], theta, thf, &res)) {
    res.region = t.leaf_region[first];
    res.law = t.region_law[res.region];
    return res;
  }
  int passed[kBatch];
  for (int from = 0; from < count;) {
    // Batches grow geometrically (8, 8, 16, 32, ... kBatch): a hit at
    // position c is then screened over at most ~2c candidates, not kBatch.
    const int to = std::min(count, from == 0 ? kFLanes : from + std::min(kBatch, from));
    // The first group by its first screen row only (a stateless hit is
    // usually there, and more rows would only add to its test), the
    // others, and the first after a region change, by all their lead rows.
    int blocks = 0;
    const int n = ScreenPassingF(screen, from, to, p_, screen_depth_,
                                 from == 0 && !region_change ? 1 : screen_depth_, thf, passed,
                                 &blocks);
    res.halfspace_tests += kFLanes * blocks;
    for (int k = 0; k < n; ++k) {
      const std::int32_t c = first + passed[k];
      if (k + kPrefetchAhead < n) PrefetchFiltered(t.leaf_region[first + passed[k + kPrefetchAhead]]);
      if (passed[k] == 0 && first_tested) continue;
      const std::int32_t r = t.leaf_region[c];
      if (HoldsFiltered(r, theta, thf, &res)) {
        res.region = r;
        res.law = t.region_law[r];
        return res;
      }
    }
    from = to;
  }
  return res;
}

void RegionLocator::PrefetchFiltered(std::int32_t r) const noexcept {
  const char* rows = reinterpret_cast<const char*>(fblocks_.data() + static_cast<std::size_t>(fblock_begin_[r]) * fstride_);
  const int bytes = std::min(1, fblock_begin_[r + 1] - fblock_begin_[r]) * fstride_ * static_cast<int>(sizeof(float));
  for (int off = 0; off < bytes; off += 64) __builtin_prefetch(rows + off);
}

// Region r's largest row value v_h (SignedViolation, the reference's) when
// it is below `bound`, else a value >= bound, from the float blocks (theta
// in the domain box, thf its floats). With FilterRow's thresholds,
// d~_h - rho_h + tol <= v_h <= d~_h - alpha_h + tol. Pass 1 (MaxLowerF)
// drops r once a row's lower bound reaches bound; otherwise the largest
// lower bound Lmax <= max v_h, and the maximum is attained among the rows
// whose upper bound reaches Lmax (UpperReachesF), evaluated in double.
// Float thresholds are rounded outwards (an ulp beyond the double value).
double RegionLocator::MaxViolationBelowF(std::int32_t r, const double* theta, const float* thf,
                                         double bound, int* tests) const noexcept {
  const regions::Table& t = *table_;
  const double inf = std::numeric_limits<double>::infinity();
  const float finf = std::numeric_limits<float>::infinity();
  const float* rows = fblocks_.data() + static_cast<std::size_t>(fblock_begin_[r]) * fstride_;
  const int count = fblock_begin_[r + 1] - fblock_begin_[r];
  const float thr = FloatAtLeast(bound - t.membership_tolerance);
  int blocks = 0;
  const float lmax = MaxLowerF(rows, count, p_, thf, thr, &blocks);
  if (tests) *tests += kFLanes * blocks;
  if (lmax >= thr) return bound;  // (cannot win: some row's value reaches bound)
  if (count == 0) return -inf;    // (no rows: as the reference's maximum over none)
  // lmax <= max_h (d~_h - rho_h) <= max_h v_h - tol, and the row attaining
  // max_h v_h has d~ - alpha >= v - tol >= lmax: its UpperBoundF reaches
  // lim (one ulp below lmax). Only such rows are evaluated.
  const float lim = lmax > -finf ? std::nextafter(lmax, -finf) : lmax;
  double worst = -inf;
  for (int b = 0; b < count; ++b) {
    for (unsigned m = UpperReachesF(rows + static_cast<std::size_t>(b) * fstride_, p_, thf, lim); m;
         m &= m - 1) {
      const int k = kFLanes * b + __builtin_ctz(m);
      if (k >= t.region_begin[r + 1] - t.region_begin[r]) break;  // (padding lanes)
      const double v = SignedViolation(t, t.region_halfspace[t.region_begin[r] + k], theta);
      if (tests) ++*tests;
      worst = v > worst ? v : worst;
    }
  }
  return worst;
}

std::int32_t RegionLocator::Nearest(std::int32_t leaf, const double* theta,
                                    int* tests) const noexcept {
  if (!table_ || leaf < 0 || leaf >= table_->num_leaves()) return -1;
  const regions::Table& t = *table_;
  // As online::NearestCandidate: the smallest largest violation, first in
  // leaf order on ties. A candidate's largest violation is at least its
  // screen row's value, so one at or above the best so far cannot win and
  // its rows are not read; for the others the maximum over their rows stops
  // once it reaches the best (the reference drops candidates the same way),
  // with the rows of the next few prefetched. (Evaluating the candidates
  // with the smallest screen values first, for an early tight bound, was
  // slower: the screen row is rarely a region's most violated one.)
  // With the filter, the screen rows' values are bounded from below by the
  // float screens (ScreenLowerF; skipping on the bound is as safe as on the
  // value) and the regions' maxima come from the float blocks
  // (MaxViolationBelowF), for theta in the domain box; outside it the float
  // bound does not hold, and the reference itself answers.
  if (filter_ && !InBox(theta)) return NearestCandidate(t, leaf, theta, tests);
  const std::int32_t first = t.leaf_begin[leaf];
  const int count = t.leaf_begin[leaf + 1] - first;
  float thf[kMaxFilterDim];
  if (filter_) ToFloat(theta, thf);
  const float* fscreen =
      filter_ ? fscreens_.data() + static_cast<std::size_t>(fscreen_begin_[leaf]) * screen_depth_ * fstride_
              : nullptr;
  const double* screen =
      filter_ ? nullptr : screens_.data() + static_cast<std::size_t>(screen_begin_[leaf]) * stride_;
  std::int32_t nearest = -1;
  double best = std::numeric_limits<double>::infinity();
  // A candidate whose screen value row0 reaches skip cannot win: skip is
  // best (double screen values) or FloatAtLeast(best - tol) (the float
  // screens' LowerBoundF, which reaches it only when the value reaches best).
  double skip = best;
  double row0[kBatch];
  float row0f[kBatch];
  for (int from = 0; from < count; from += kBatch) {
    const int to = std::min(count, from + kBatch);
    if (filter_) {
      ScreenLowerF(fscreen, from, to, p_, screen_depth_, thf, row0f);
      std::copy(row0f, row0f + (to - from), row0);  // (exact)
      if (tests) *tests += kFLanes * ((to - from + kFLanes - 1) / kFLanes);
    } else {
      ScreenValues(screen, from, to, p_, stride_, theta, row0);
      if (tests) *tests += kLanes * ((to - from + kLanes - 1) / kLanes);
    }
    int ahead = from;  // candidates before it had their rows prefetched (or were skipped)
    for (int c = from; c < to; ++c) {
      if (!(row0[c - from] < skip)) continue;
      for (ahead = std::max(ahead, c + 1); ahead < to && ahead <= c + kPrefetchAhead; ++ahead)
        if (row0[ahead - from] < skip) {
          if (filter_) PrefetchFiltered(t.leaf_region[first + ahead]);
          else PrefetchRegion(t.leaf_region[first + ahead], 1);
        }
      const std::int32_t r = t.leaf_region[first + c];
      double worst;
      if (filter_) {
        worst = MaxViolationBelowF(r, theta, thf, best, tests);
      } else {
        worst = MaxValueBelow(RegionRows(r), RegionBlocks(r), p_, stride_, theta, best);
        if (tests) *tests += kLanes * RegionBlocks(r);
      }
      if (worst < best) {
        best = worst;
        nearest = r;
        skip = filter_ ? FloatAtLeast(best - t.membership_tolerance) : best;
      }
    }
  }
  return nearest;
}

bool RegionLocator::Contains(std::int32_t r, const double* theta) const noexcept {
  if (!table_ || r < 0 || r >= table_->num_regions()) return false;
  if (filter_) {
    if (!InBox(theta)) return false;  // (and the float bound needs it)
    float thf[kMaxFilterDim];
    ToFloat(theta, thf);
    LocateResult scratch;
    return HoldsFiltered(r, theta, thf, &scratch);
  }
  return TestBlocks(RegionRows(r), RegionBlocks(r), p_, stride_, theta,
                    table_->membership_tolerance) >= 0 &&
         InBox(theta);
}

double RegionLocator::MaxViolation(std::int32_t r, const double* theta,
                                   std::int32_t* argmax) const noexcept {
  *argmax = kPadRow;
  if (!table_ || r < 0 || r >= table_->num_regions()) return std::numeric_limits<double>::infinity();
  if (filter_) {  // (no double blocks: the table's rows, the same sums)
    double best = -std::numeric_limits<double>::infinity();
    for (std::int32_t j = table_->region_begin[r]; j < table_->region_begin[r + 1]; ++j) {
      const double v = SignedViolation(*table_, table_->region_halfspace[j], theta);
      if (v > best) {
        best = v;
        *argmax = table_->region_halfspace[j];
      }
    }
    return best;
  }
  int where = -1;
  const double v = MaxValue(RegionRows(r), RegionBlocks(r), p_, stride_, theta, &where);
  if (where >= 0) *argmax = row_index_[static_cast<std::size_t>(block_begin_[r]) * kLanes + where];
  return v;
}

// Reads one value per cache line of [p, p + bytes) (a read, unlike a
// prefetch, also fills the TLB), into *sum.
template <typename T>
inline void TouchLines(const T* p, std::size_t count, double* sum) noexcept {
  const char* c = reinterpret_cast<const char*>(p);
  const std::size_t bytes = count * sizeof(T);
  for (std::size_t off = 0; off < bytes; off += 64) *sum += static_cast<double>(c[off]);
  if (bytes > 0) *sum += static_cast<double>(c[bytes - 1]);
}

void RegionLocator::Warm(const double* theta, std::int32_t region) const noexcept {
  if (!table_) return;
  const regions::Table& t = *table_;
  // The lookups the next sample may run, on theta and into scratch (their
  // code as well as their data): the region's rows with its ball, and a
  // region change's tree path and leaf.
  double sum = 0;
  if (region >= 0 && region < t.num_regions()) {
    InteriorBall ball;
    sum += ContainsWithBall(region, theta, &ball);
  }
  const LocateResult loc = Locate(theta, /*region_change=*/true);
  // Then the leaf's list and the screens and first blocks of its first
  // kWarmCandidates candidates, which that lookup may have stopped short of.
  const std::int32_t leaf = loc.leaf;
  const std::int32_t first = leaf >= 0 ? t.leaf_begin[leaf] : 0;
  const int count = leaf >= 0 ? std::min(kWarmCandidates, t.leaf_begin[leaf + 1] - first) : 0;
  if (count > 0) {  // (an empty leaf has nothing more to read)
    TouchLines(t.leaf_region.data() + first, static_cast<std::size_t>(count), &sum);
    if (filter_) {
      const std::size_t groups = static_cast<std::size_t>((count + kFLanes - 1) / kFLanes);
      TouchLines(fscreens_.data() + static_cast<std::size_t>(fscreen_begin_[leaf]) * screen_depth_ * fstride_,
                 groups * screen_depth_ * fstride_, &sum);
    } else {
      TouchLines(screens_.data() + static_cast<std::size_t>(screen_begin_[leaf]) * stride_,
                 static_cast<std::size_t>((count + kLanes - 1) / kLanes) * stride_, &sum);
    }
    for (int c = 0; c < count; ++c) {
      const std::int32_t r = t.leaf_region[first + c];
      if (filter_) {
        if (fblock_begin_[r + 1] > fblock_begin_[r])
          TouchLines(fblocks_.data() + static_cast<std::size_t>(fblock_begin_[r]) * fstride_, fstride_, &sum);
      } else if (RegionBlocks(r) > 0) {
        TouchLines(RegionRows(r), stride_, &sum);
      }
    }
  }
  __asm__ volatile("" : : "x"(sum));  // (the reads are kept)
}

std::size_t RegionLocator::bytes() const {
  return (blocks_.size() + screens_.size() + box_lo_.size() + box_hi_.size() +
          ball_inv_norm_.size() + ball_scale_.size()) * sizeof(double) +
         (fblocks_.size() + fscreens_.size() + fball_inv_norm_.size()) * sizeof(float) +
         (block_begin_.size() + row_index_.size() + screen_begin_.size() + fblock_begin_.size() +
          fscreen_begin_.size()) * sizeof(std::int32_t);
}

}  // namespace empc::online
