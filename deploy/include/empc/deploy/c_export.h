// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Export of an explicit table as dependency-free C99 source (a header and
/// a source file: static const arrays + an evaluate function) for targets
/// without C++ or Boost.
///
/// The generated `NAME_evaluate(theta, out)` repeats online::Locate and
/// online::EvaluateLaw operation by operation: the domain test
/// lb_i - tol <= theta_i <= ub_i + tol, the tree descent a'theta <= b -> left,
/// then the first candidate of the leaf (in stored order) with
/// s (a_h'theta - b_h) <= tol for all its signed halfspaces, and
/// out = G_l theta + g_l with the sums taken in the same order. In double
/// precision (and without floating-point contraction: ISO C mode or
/// -ffp-contract=off) the region id and the output are bit-identical to the
/// C++ evaluator. It returns the region id, or -1 when theta is outside every
/// stored region (or not finite): the caller applies its own fallback.
///
/// For an MPC table, `NAME_step` adds the controller wrapper of
/// ExplicitController: theta = [x - x_e; sigma; r - y_e],
/// u = clamp(u_e + du_0, u_min, u_max), sigma += Ts (r - y).

#include <string>

#include "empc/regions/table.h"

namespace empc::deploy {

struct CExportOptions {
  std::string prefix = "empc_table";  ///< C identifier prefix (also the file names)
  bool single_precision = false;      ///< float arrays and arithmetic
  /// Membership tolerance of the float variant (<= 0: the table's). Two
  /// neighbours test one stored hyperplane with opposite signs, so even in
  /// float a point on a shared facet passes one of the two tests.
  double float_tolerance = 0;
};

struct CExport {
  std::string header, source;            ///< file contents
  std::string header_name, source_name;  ///< PREFIX.h, PREFIX.c
};

/// Throws std::invalid_argument for a bad prefix or a table that does not
/// pass Table::Validate().
CExport ExportC(const regions::Table& table, const CExportOptions& options);

/// True when `name` is a C identifier usable as a prefix ([A-Za-z_][A-Za-z0-9_]*).
bool IsCIdentifier(const std::string& name);

}  // namespace empc::deploy
