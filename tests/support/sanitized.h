// SPDX-License-Identifier: MIT
// Test sizes for the sanitized pass of scripts/test.sh: the same code
// paths, less arithmetic (ASan and UBSan slow Eigen-heavy loops 5-7x).
#pragma once

namespace empc::testing {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif

// Tables whose tree is not what a test checks: under the sanitizers the
// tree scores 60 candidate planes per cell instead of 300 (a deeper tree,
// the same builder code). The tree's plane scores are most of a table
// build's time there. (TableBuildOptions: a template, so that tests of
// other layers can include this header.)
template <class TableBuildOptions>
void SanitizedTreeOptions(TableBuildOptions& o) {
  if (kSanitized) o.candidate_hyperplanes = 60;
}

}  // namespace empc::testing
