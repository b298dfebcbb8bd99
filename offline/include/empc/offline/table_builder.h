// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Turns critical regions (from the mp-QP solver) into a flat regions::Table:
/// halfspaces normalised (|a| = 1) and stored once (a shared facet is one
/// stored hyperplane used with opposite signs), identical laws stored once,
/// active sets mapped to the rows of the stored QP, and a binary
/// point-location tree over region facets (Tøndel, Johansen & Bemporad
/// 2003), whose leaves list candidate regions that are checked exactly.

#include <string>
#include <vector>

#include <Eigen/Dense>

#include "empc/regions/table.h"

namespace empc::offline {

/// One critical region: {theta : Ath theta <= bth}, z*(theta) = K theta + k,
/// optimal active set as row indices of the one-sided QP (A z <= b + B theta).
struct RegionInput {
  Eigen::MatrixXd Ath;
  Eigen::VectorXd bth;
  Eigen::MatrixXd K;
  Eigen::VectorXd k;
  std::vector<int> active;
  Eigen::VectorXd interior;  ///< a point of the region (e.g. Chebyshev centre); empty: domain centre
};

struct TableBuildOptions {
  bool full_optimiser = false;   ///< store z (n rows) instead of du_0 (first law_rows rows)
  int law_rows = 2;              ///< rows of the first move when !full_optimiser
  int max_depth = 48;            ///< tree depth cap
  int candidate_hyperplanes = 300;///< hyperplanes tried per node (cheap bounding-box score)
  int exact_candidates = 1;      ///< best few re-scored with exact LP classification
  int threads = 0;               ///< LP worker threads (0: hardware concurrency)
  /// A cell's plane scores (members x candidate planes) go to the worker
  /// threads from this many member-plane pairs on; smaller cells are scored
  /// on the calling thread (the threads' start-up would cost more).
  long parallel_score_pairs = 200000;
  /// Budget on leaf candidate entries (x regions); the tree grows best-first
  /// (the cell with the most candidates is split next) until it is spent.
  int max_leaf_entries_per_region = 32;
  /// A split is accepted when its larger child keeps at most this share of
  /// the cell's candidates and both children together at most this growth
  /// factor times them (a region cut by the plane goes to both; 2: no limit).
  double max_split_share = 0.95;
  double max_split_growth = 2.0;
  /// Leaf candidates are ordered by how often they contain these points plus
  /// `random_weight_points` seeded uniform points of the domain, so that the
  /// likeliest region of a leaf is checked first.
  std::vector<Eigen::VectorXd> weight_points;
  int random_weight_points = 20000;
  double membership_tolerance = 1e-9;
  /// Progress lines on stderr: each phase as it ends, and the tree's growth
  /// (nodes, leaf entries of the budget) every few seconds.
  bool progress = false;
  std::string Validate() const;
};

struct TableBuildSummary {
  int regions = 0, laws = 0, halfspaces = 0, nodes = 0, leaves = 0, depth = 0;
  double mean_leaf_candidates = 0;
  int max_leaf_candidates = 0;
  double seconds = 0;
  /// Phases: bounding boxes, tree, order (candidate and row order, lead rows).
  double box_seconds = 0, tree_seconds = 0, order_seconds = 0;
  long lp_solves = 0;
  long parallel_score_cells = 0;  ///< cells whose plane scores the worker threads shared
};

/// `table` must arrive with the identity, controller (QP) and domain fields
/// set; this fills halfspaces, regions, laws, active sets and the tree.
/// `g_source[i]` maps one-sided row i to the stored QP's row code (2k upper,
/// 2k+1 lower); pass an empty vector when the one-sided rows are the stored
/// QP's rows (upper sides).
TableBuildSummary FillTable(const std::vector<RegionInput>& regions,
                            const std::vector<int>& g_source, bool complete,
                            const TableBuildOptions& options, regions::Table& table);

}  // namespace empc::offline
