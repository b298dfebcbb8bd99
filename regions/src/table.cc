// SPDX-License-Identifier: MIT
#include "empc/regions/table.h"

#include <algorithm>
#include <cmath>

namespace empc::regions {
namespace {

template <typename T>
std::size_t Bytes(const std::vector<T>& v) { return v.size() * sizeof(T); }

bool AllFinite(const std::vector<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// CSR offsets: size count+1, start 0, non-decreasing, end == total.
bool ValidCsr(const std::vector<std::int32_t>& begin, std::size_t count, std::size_t total) {
  if (begin.size() != count + 1 || begin[0] != 0) return false;
  for (std::size_t i = 0; i < count; ++i)
    if (begin[i + 1] < begin[i]) return false;
  return static_cast<std::size_t>(begin[count]) == total;
}

}  // namespace

std::size_t Table::PayloadBytes() const {
  return Bytes(halfspace_normal) + Bytes(halfspace_offset) + Bytes(region_begin) +
         Bytes(region_halfspace) + Bytes(region_law) + Bytes(active_begin) +
         Bytes(active_row) + Bytes(law_gain) + Bytes(law_offset) + Bytes(tree_normal) +
         Bytes(tree_offset) + Bytes(tree_left) + Bytes(tree_right) + Bytes(leaf_begin) +
         Bytes(leaf_region) + Bytes(lead_begin) + Bytes(lead_halfspace) + Bytes(lead_lower);
}

std::string Table::Validate() const {
  if (parameter_dim <= 0 || parameter_dim > 10000) return "parameter_dim out of range";
  const std::size_t p = parameter_dim;
  if (domain_lb.size() != p || domain_ub.size() != p) return "domain size differs from parameter_dim";
  if (!AllFinite(domain_lb) || !AllFinite(domain_ub)) return "domain not finite";
  for (std::size_t i = 0; i < p; ++i)
    if (domain_lb[i] > domain_ub[i]) return "domain lower bound above upper bound";
  if (auto why = controller.qp.Validate(); !why.empty()) return "qp: " + why;
  if (controller.qp.num_parameters != parameter_dim) return "qp parameter dimension differs";
  if (is_mpc) {
    if (auto why = controller.Validate(); !why.empty()) return "controller: " + why;
  }
  const std::size_t H = halfspace_offset.size();
  if (halfspace_normal.size() != H * p) return "halfspace matrix size";
  if (!AllFinite(halfspace_normal) || !AllFinite(halfspace_offset)) return "halfspaces not finite";
  const std::size_t R = region_law.size();
  if (!ValidCsr(region_begin, R, region_halfspace.size())) return "region offsets corrupt";
  for (std::int32_t h : region_halfspace) {
    const std::int64_t idx = h >= 0 ? h : ~static_cast<std::int64_t>(h);
    if (idx < 0 || static_cast<std::size_t>(idx) >= H) return "region halfspace index out of range";
  }
  if (!ValidCsr(active_begin, R, active_row.size())) return "active-set offsets corrupt";
  for (std::int32_t a : active_row)
    if (a < 0 || a >= 2 * controller.qp.num_constraints)
      return "active row out of range";
  if (law_dim <= 0 || law_dim > controller.qp.num_variables) return "law_dim out of range";
  if (full_optimiser != (law_dim == controller.qp.num_variables)) return "full_optimiser flag inconsistent";
  if (law_offset.size() % law_dim) return "law offsets size";
  const std::size_t L = law_offset.size() / law_dim;
  if (law_gain.size() != L * law_dim * p) return "law gains size";
  if (!AllFinite(law_gain) || !AllFinite(law_offset)) return "laws not finite";
  for (std::int32_t l : region_law)
    if (l < 0 || static_cast<std::size_t>(l) >= L) return "region law index out of range";
  const std::size_t nodes = tree_offset.size();
  if (tree_normal.size() != nodes * p || tree_left.size() != nodes || tree_right.size() != nodes)
    return "tree arrays size";
  if (!AllFinite(tree_normal) || !AllFinite(tree_offset)) return "tree not finite";
  if (leaf_begin.empty()) return "tree has no leaves";
  const std::size_t leaves = leaf_begin.size() - 1;
  if (!ValidCsr(leaf_begin, leaves, leaf_region.size())) return "leaf offsets corrupt";
  for (std::int32_t r : leaf_region)
    if (r < 0 || static_cast<std::size_t>(r) >= R) return "leaf region index out of range";
  if (lead_begin.empty()) {
    if (!lead_halfspace.empty()) return "lead rows without offsets";
    if (!lead_lower.empty()) return "lead lower ends without lead rows";
  } else {
    if (!lead_lower.empty() && lead_lower.size() != lead_halfspace.size())
      return "lead lower ends size differs from the lead rows";
    if (!AllFinite(lead_lower)) return "lead lower ends not finite";
    if (!ValidCsr(lead_begin, leaf_region.size(), lead_halfspace.size())) return "lead offsets corrupt";
    for (std::size_t c = 0; c < leaf_region.size(); ++c) {
      if (lead_begin[c + 1] - lead_begin[c] > kMaxLeadRows) return "too many lead rows";
      const auto rows_begin = region_halfspace.begin() + region_begin[leaf_region[c]];
      const auto rows_end = region_halfspace.begin() + region_begin[leaf_region[c] + 1];
      for (std::int32_t k = lead_begin[c]; k < lead_begin[c + 1]; ++k)
        if (std::find(rows_begin, rows_end, lead_halfspace[k]) == rows_end)
          return "lead row not a row of its region";
    }
    // A lower end above its row's upper end (s b_h + tol) would leave the
    // region no point.
    for (std::size_t k = 0; k < lead_lower.size(); ++k) {
      const std::int32_t s = lead_halfspace[k], h = s >= 0 ? s : ~s;
      if (!(lead_lower[k] <= (s >= 0 ? 1 : -1) * halfspace_offset[h] + membership_tolerance))
        return "lead lower end above its row";
    }
  }
  // Children point strictly forward (node i -> child > i), so the tree is
  // acyclic and every descent terminates in at most `nodes` steps.
  for (std::size_t i = 0; i < nodes; ++i) {
    for (std::int32_t c : {tree_left[i], tree_right[i]}) {
      if (c >= 0 && (static_cast<std::size_t>(c) <= i || static_cast<std::size_t>(c) >= nodes))
        return "tree child index invalid";
      if (c < 0 && static_cast<std::size_t>(~static_cast<std::int64_t>(c)) >= leaves)
        return "tree leaf index out of range";
    }
  }
  if (nodes == 0 && leaves != 1) return "a tree without nodes has exactly one leaf";
  if (tree_depth < 0 || static_cast<std::size_t>(tree_depth) > nodes) return "tree depth invalid";
  if (!(membership_tolerance >= 0) || membership_tolerance > 1e-3) return "membership tolerance invalid";
  return {};
}

}  // namespace empc::regions
