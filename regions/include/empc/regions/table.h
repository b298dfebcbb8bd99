// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Explicit-MPC table: the contract between offline/ and online/ (plain,
/// flat, index-based data; no dependencies).
///
/// The parameter theta (dimension p) lies in the box domain_lb <= theta <=
/// domain_ub. Region r is the polytope
///     { theta : s_j a_{h_j}' theta <= s_j b_{h_j},  j in region r }
/// where (a_h, b_h) are rows of one shared halfspace matrix and s_j = +1 for
/// a stored index h_j >= 0, s_j = -1 for a stored index ~h_j < 0 (two
/// neighbouring regions share one stored hyperplane with opposite signs).
/// In region r the optimiser is affine:  v(theta) = G_l theta + g_l  with
/// l = region_law[r]; v is the first move du_0 (law_dim = m) or the full
/// optimiser z (law_dim = n). Identical laws are stored once.
///
/// Point location: a binary tree whose internal node i tests
///     tree_normal_i' theta <= tree_offset_i  ->  left child, else right,
/// (children >= 0 are nodes, child < 0 is leaf ~child). The product is
/// defined to the last bit, so that every evaluator sends a point on a
/// hyperplane the same way: partial sums s_l over the components l, l + 4,
/// l + 8, ... in that order (products and sums rounded separately), then
/// (s_0 + s_1) + (s_2 + s_3). A leaf lists candidate regions; a candidate is
/// used only after its halfspaces prove that theta lies in it (the table may
/// cover only part of the domain).
///
/// Format versions: 1, the fields above; 2 adds the leaf entries' lead rows
/// (lead_begin, lead_halfspace), a speed hint that version-1 files lack; 3
/// adds their lower ends (lead_lower), which make each lead row a slab.

#include <cstdint>
#include <string>
#include <vector>

#include "empc/regions/controller_data.h"

namespace empc::regions {

/// Bumped when the layout changes; older versions stay loadable (regions_io).
inline constexpr std::uint32_t kTableFormatVersion = 3;
/// Most lead rows per leaf entry.
inline constexpr int kMaxLeadRows = 4;
/// lead_lower's "no lower end known" (finite, so that every archive kind
/// stores it).
inline constexpr double kNoLowerEnd = -1e300;

struct Table {
  // ---- identity ------------------------------------------------------------
  std::string scenario;       ///< scenario name or problem file
  std::string tool_version;   ///< empc version that built it
  std::string build_info;     ///< free text: options, budgets, timings
  bool is_mpc = false;        ///< controller metadata (x_e, u_e, ...) valid
  /// The QP (always) and, when is_mpc, the controller metadata. The QP is the
  /// exact fallback for theta outside the stored regions.
  ControllerData controller;

  // ---- parameter domain and coverage ----------------------------------------
  std::int32_t parameter_dim = 0;           ///< p
  std::vector<double> domain_lb, domain_ub; ///< box of theta (p each)
  bool complete = false;   ///< every feasible theta of the domain lies in a region

  // ---- shared halfspaces -----------------------------------------------------
  std::vector<double> halfspace_normal;  ///< H x p, row-major
  std::vector<double> halfspace_offset;  ///< H

  // ---- regions (CSR) -----------------------------------------------------------
  std::vector<std::int32_t> region_begin;      ///< R + 1 offsets into region_halfspace
  std::vector<std::int32_t> region_halfspace;  ///< signed halfspace indices (see above)
  std::vector<std::int32_t> region_law;        ///< R
  std::vector<std::int32_t> active_begin;      ///< R + 1 offsets into active_row
  /// Optimal active set of each region, as codes 2 k (upper side of row k of
  /// controller.qp) or 2 k + 1 (lower side): the fallback's warm start.
  std::vector<std::int32_t> active_row;

  // ---- laws ------------------------------------------------------------------
  std::int32_t law_dim = 0;           ///< rows of each law (m: first move, n: full z)
  bool full_optimiser = false;        ///< law_dim == n (z), else first move only
  std::vector<double> law_gain;       ///< L x law_dim x p, row-major per law
  std::vector<double> law_offset;     ///< L x law_dim

  // ---- point-location tree ----------------------------------------------------
  std::vector<double> tree_normal;        ///< nodes x p
  std::vector<double> tree_offset;        ///< nodes
  std::vector<std::int32_t> tree_left, tree_right;  ///< child: >= 0 node, < 0 leaf ~child
  std::vector<std::int32_t> leaf_begin;   ///< leaves + 1 offsets into leaf_region
  std::vector<std::int32_t> leaf_region;  ///< candidate regions per leaf
  std::int32_t tree_depth = 0;
  /// Lead rows of leaf entry c (an index into leaf_region): the signed
  /// halfspaces lead_halfspace[lead_begin[c] .. lead_begin[c + 1]), at most
  /// kMaxLeadRows, all rows of region leaf_region[c], that within the leaf's
  /// cell most often reject a point outside the region (the first alone
  /// rejects most). The locator tests them first. They only save work: a
  /// point is in the region when every row of the region holds. Both empty
  /// when the table has none (format version 1).
  std::vector<std::int32_t> lead_begin;      ///< leaf entries + 1, or empty
  std::vector<std::int32_t> lead_halfspace;
  /// Lower ends of the lead rows (format version 3; empty before, or when
  /// not computed), one per lead_halfspace entry: for lead row s of entry c
  /// (region r = leaf_region[c]), every theta that r's membership test
  /// accepts (each row within membership_tolerance, theta in the domain box
  /// within it) and the tree sends to c's leaf has  s a_h' theta >=
  /// lead_lower[k]  (kNoLowerEnd: none known). With the row itself, s a_h'
  /// theta <= s b_h + tol, the lead row is a slab: a theta below its lower
  /// end is outside r. A speed hint like the lead rows: the packed locator
  /// rejects by it what r's rows would reject (the builder proves each end
  /// by weak LP duality); online::Locate, the reference, does not read it.
  /// Validate cannot check the claim: a file edited past its checksum with
  /// an end too high makes the packed locator pass over a region that holds
  /// theta (it still returns only regions whose rows hold theta), so the
  /// controller falls back to the exact QP there; `empc bench` reports
  /// such points (misses inside a stored region, exit 1).
  std::vector<double> lead_lower;
  /// Tolerance of the membership test  s a'theta <= s b + tol (|a| = 1).
  double membership_tolerance = 1e-9;

  std::int32_t num_regions() const { return static_cast<std::int32_t>(region_law.size()); }
  std::int32_t num_laws() const {
    return law_dim > 0 ? static_cast<std::int32_t>(law_offset.size() / law_dim) : 0;
  }
  std::int32_t num_halfspaces() const { return static_cast<std::int32_t>(halfspace_offset.size()); }
  std::int32_t num_nodes() const { return static_cast<std::int32_t>(tree_offset.size()); }
  std::int32_t num_leaves() const {
    return leaf_begin.empty() ? 0 : static_cast<std::int32_t>(leaf_begin.size() - 1);
  }
  /// Bytes of the numeric payload (halfspaces, regions, laws, tree).
  std::size_t PayloadBytes() const;

  /// Full structural check: sizes, index ranges, finiteness, CSR monotonicity,
  /// tree acyclicity. "" when consistent; a loader must reject anything else.
  std::string Validate() const;
};

}  // namespace empc::regions
