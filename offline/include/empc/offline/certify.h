// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Exact (rational, CGAL::Gmpq) certification of mp-QP critical regions
/// (issue 4). For every region, or a seeded sample of them:
///  - full-dimensionality: the stored Chebyshev centre lies strictly inside
///    every stored halfspace, in exact arithmetic (so an open ball does);
///  - optimality of the stored active set inside the region: at the centre
///    and at sampled interior points the KKT system of the active set is
///    solved exactly; its multipliers must be >= 0 and the other rows
///    satisfied, exactly; the stored affine law must match the exact
///    optimiser within law_tolerance (it is stored in doubles);
///  - no gap across sampled facets: just beyond a facet's point (projection
///    of the centre onto it, when it lies in the facet) some region contains
///    the point and its active set is exactly optimal there, or the QP is
///    infeasible there (checked by the online QP in floating point). For
///    regions that do not claim to cover the domain (a budgeted table,
///    `complete` false) a feasible point beyond a facet that no region
///    holds is the edge of the stored part, where the controller falls back
///    to the QP: counted in `facets_uncovered`, not a failure.
/// "Exactly" means with exact answers: each sign is first taken from a
/// rigorous interval enclosure (CGAL::Interval_nt, outward rounding; for
/// the KKT systems a verified solve with an approximate inverse), and
/// computed in rationals only where the enclosure cannot decide it.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "empc/offline/mpqp.h"
#include "empc/regions/table.h"

namespace empc::offline {

struct CertifyOptions {
  int max_regions = -1;          ///< regions checked (seeded sample); -1 = all
  int points_per_region = 2;     ///< interior points besides the centre
  int facets_per_region = 2;     ///< facets checked for gaps
  double law_tolerance = 1e-7;   ///< |z_stored - z_exact|_inf / (1 + |z_exact|_inf)
  double facet_step = 1e-7;      ///< step beyond a facet (theta units, times 1 + |theta|)
  std::uint64_t seed = 1;
  /// The regions claim every feasible theta of the domain (a complete
  /// partition): a gap beyond a facet is then a failure. False for a
  /// budgeted table, whose gaps are the edge of what it stores.
  bool complete = true;
  /// Solve every KKT system in rationals. By default a verified
  /// floating-point enclosure (interval arithmetic) decides each check it
  /// can, which is every check that passes away from exact ties, and the
  /// rational solve runs only where the enclosure cannot tell. Both give
  /// the same verdicts; this switch is for comparing them.
  bool exact_only = false;
  /// Threads over the regions (0 = hardware concurrency). Each region's
  /// samples come from a generator seeded by (seed, region), so the report
  /// is the same for any thread count.
  int threads = 0;
  /// The gap check's search for the region beyond a facet: when set, it
  /// fills the indices of the regions that may hold theta (e.g. a table's
  /// tree leaf) and only those are tested; else every region is. A list
  /// that misses the region holding theta shows as a gap (a failure or,
  /// when !complete, an uncovered facet), never as a pass.
  std::function<void(const Eigen::VectorXd& theta, std::vector<int>* candidates)> candidates;
};

struct CertifyFailure {
  int region = -1;
  std::string what;
};

struct CertifyReport {
  long regions_checked = 0, points_checked = 0, facets_checked = 0, facets_skipped = 0;
  /// Facets (of those checked) beyond which no region holds the feasible
  /// point: the stored part ends there (only when !complete).
  long facets_uncovered = 0;
  /// KKT checks (interior points and points beyond facets) solved in
  /// rationals because the verified enclosure could not decide them.
  long points_exact = 0;
  double max_law_error = 0;
  std::vector<CertifyFailure> failures;
  bool ok() const { return failures.empty(); }
};

/// Throws std::invalid_argument on an invalid problem. A region's K, k may
/// hold only the leading rows of the optimiser (e.g. the first move); those
/// rows are compared.
CertifyReport CertifyRegions(const MpqpProblem& problem, const std::vector<CriticalRegion>& regions,
                             const CertifyOptions& options = {});

/// The mp-QP and the regions stored in a table (for `empc certify`):
/// one-sided rows from every finite side of the table's QP, regions from the
/// stored halfspaces plus the domain box (box facets marked kDomainFacet),
/// active sets mapped back, Chebyshev centres recomputed by LP, laws as
/// stored (first move or full optimiser).
struct TableRegions {
  MpqpProblem problem;
  std::vector<CriticalRegion> regions;
  bool complete = false;  ///< the table's own flag (CertifyOptions::complete)
};
TableRegions RegionsFromTable(const regions::Table& table);

/// CertifyOptions::candidates from a table's point-location tree (the
/// leaf's regions; none outside the domain). The table must outlive it.
std::function<void(const Eigen::VectorXd&, std::vector<int>*)> TableCandidates(const regions::Table& table);

}  // namespace empc::offline
