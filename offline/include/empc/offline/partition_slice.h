// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// 2D sections of an explicit table's partition (for `empc inspect --slice`).
///
/// Two components (dx, dy) of theta are free, the others are fixed at `at`:
/// theta(x, y) = at + x e_dx + y e_dy. A stored halfspace s a'theta <= s b
/// restricted to the section is the halfplane
///     s a_dx x + s a_dy y <= s (b - sum_{k != dx,dy} a_k at_k),
/// and region r's section is the convex polygon cut out of the domain box
/// [lb_dx, ub_dx] x [lb_dy, ub_dy] by its halfplanes. The polygons are
/// computed with CGAL's Epeck kernel (exact predicates and constructions):
/// the right-hand sides are formed in exact rationals from the stored
/// doubles, every vertex is the intersection of two input lines (never a
/// chain of constructions), so a polygon is the exact section of the stored
/// halfspaces and two regions sharing a stored facet can neither overlap
/// nor leave a gap on the section. The membership tolerance of the online
/// lookup (1e-9) is not applied: sections of zero area are dropped.

#include <array>
#include <string>
#include <vector>

#include "empc/regions/table.h"

namespace empc::offline {

/// Gain rows with max |G_ij| <= this count as constant ("saturated").
inline constexpr double kConstantLawTolerance = 1e-10;

struct SlicePolygon {
  int region = -1;
  int law = -1;
  /// Counter-clockwise vertices (rounded to double for plotting).
  std::vector<std::array<double, 2>> vertices;
  double area = 0;  ///< exact area rounded to double
  /// Rows of the law whose gain on theta is zero: all rows = saturated
  /// (constant move), some = partly saturated, none = affine.
  int constant_rows = 0;
};

struct PartitionSlice {
  int dim_x = 0, dim_y = 1;
  std::vector<double> at;          ///< full theta of the section (free entries ignored)
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;  ///< domain box on the section
  int law_rows = 0;                ///< rows per law (for the saturation classes)
  std::vector<SlicePolygon> polygons;  ///< regions with a section of positive area
  double covered_area = 0;         ///< sum of polygon areas
  double box_area() const { return (x_max - x_min) * (y_max - y_min); }
};

/// Number of law rows of `law` with zero gain (see kConstantLawTolerance).
int ConstantLawRows(const regions::Table& t, int law);

/// Section of every region of `t`. Throws std::invalid_argument when the
/// dimensions are out of range or equal, `at` has the wrong size or is not
/// finite, or a fixed component lies outside the domain.
PartitionSlice SlicePartition(const regions::Table& t, int dim_x, int dim_y,
                              const std::vector<double>& at);

/// Names of theta's components for an MPC table ("dpsi", ..., "sigma_psi",
/// ..., "r_psi", "r_phi"); "theta0".. otherwise.
std::vector<std::string> ParameterNames(const regions::Table& t);

}  // namespace empc::offline
