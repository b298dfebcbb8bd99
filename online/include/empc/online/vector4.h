// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Portable 4-wide double vectors and CPU-dispatched clones for the hot
/// loops of online/ (point location, the QP) and of the mp-QP solver
/// (offline/src/mpqp_kernels.h). No -march flag is used anywhere: a
/// function marked EMPC_CPU_CLONES is built twice by GCC, for x86-64-v3
/// (AVX2/FMA) and for the baseline, and the CPU's version is picked at load
/// time, so a binary runs on any x86-64 machine (docs/architecture.md).
/// Internal to the project's sources; not part of the API.

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__)
#define EMPC_CPU_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define EMPC_CPU_CLONES
#endif

namespace empc::simd {
/// Unaligned 4-wide double vector (GCC/Clang vector extension; SSE2 pairs
/// in the baseline clone).
typedef double V4 __attribute__((vector_size(32), aligned(8)));
}  // namespace empc::simd

// Unaligned load / store of a V4 (macros: a function returning a V4 trips
// GCC's -Wpsabi note in the baseline clone).
#define EMPC_LD4(ptr) (*reinterpret_cast<const ::empc::simd::V4*>(ptr))
#define EMPC_ST4(ptr, v) (*reinterpret_cast<::empc::simd::V4*>(ptr) = (v))
