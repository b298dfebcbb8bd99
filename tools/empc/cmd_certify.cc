// SPDX-License-Identifier: MIT
// empc certify TABLE: exact certification of a table's regions (interval
// enclosures, rationals where they cannot decide).
#include <cstdio>
#include <iostream>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/json_util.h"
#include "empc/offline/certify.h"
#include "empc/regions/table_io.h"

namespace empc::cli {

int RunCertify(const Argv& argv) {
  Args a(argv, {"max-regions", "points", "facets", "seed", "threads"}, {"json", "exact"});
  if (a.Has("help"))
    return std::fputs(
               "usage: empc certify TABLE [--max-regions K] [--points P] [--facets F] [--seed S] [--threads T] [--exact] [--json]\n\n"
               "Checks with exact answers, for every region or a seeded\n"
               "sample of K: the region is full-dimensional (its Chebyshev centre is strictly\n"
               "inside), the stored law satisfies the KKT conditions of its active set at the\n"
               "centre and P interior points, and neighbours meet without gaps beyond F sampled\n"
               "facets. In a budgeted (incomplete) table a feasible point beyond a facet that no\n"
               "region holds is the edge of the stored part, served by the fallback QP: counted,\n"
               "not a failure. Exits 1 and lists what fails when anything does.\n\n"
               "Every sign is taken from a rigorous interval enclosure (CGAL::Interval_nt; a\n"
               "verified solve for the KKT systems) and recomputed in rationals (CGAL::Gmpq)\n"
               "where the enclosure cannot decide it. --exact solves every KKT system in\n"
               "rationals (same verdicts, ~300x slower at N = 20).\n",
               stdout),
           0;
  if (a.positional().size() != 1) throw UsageError("expected exactly one TABLE");
  const regions::Table t = regions::LoadTable(a.positional()[0]);
  const offline::TableRegions tr = offline::RegionsFromTable(t);
  offline::CertifyOptions o;
  o.max_regions = static_cast<int>(a.Integer("max-regions", -1, -1, 100000000));
  o.points_per_region = static_cast<int>(a.Integer("points", 2, 0, 1000));
  o.facets_per_region = static_cast<int>(a.Integer("facets", 2, 0, 1000));
  o.seed = static_cast<std::uint64_t>(a.Integer("seed", 1, 0, 1L << 40));
  o.complete = tr.complete;
  o.exact_only = a.Flag("exact");
  o.candidates = offline::TableCandidates(t);  // the gap check searches the tree's leaf
  o.threads = static_cast<int>(a.Integer("threads", 0, 0, 1024));
  const offline::CertifyReport r = offline::CertifyRegions(tr.problem, tr.regions, o);
  nlohmann::json failures = nlohmann::json::array();
  for (const auto& f : r.failures) failures.push_back({{"region", f.region}, {"what", f.what}});
  if (a.Flag("json")) {
    std::cout << nlohmann::json{{"ok", r.ok()},
                                {"regions_checked", r.regions_checked},
                                {"points_checked", r.points_checked},
                                {"facets_checked", r.facets_checked},
                                {"facets_skipped", r.facets_skipped},
                                {"complete", tr.complete},
                                {"facets_uncovered", r.facets_uncovered},
                                {"points_exact", r.points_exact},
                                {"max_law_error", r.max_law_error},
                                {"failures", failures}}
                     .dump(2)
              << "\n";
  } else {
    std::printf("%s: %ld regions, %ld points, %ld facets checked exactly; max law error %.2e; %s\n",
                a.positional()[0].c_str(), r.regions_checked, r.points_checked, r.facets_checked,
                r.max_law_error, r.ok() ? "certified" : "FAILURES:");
    std::printf("  KKT systems solved in rationals (the enclosure could not decide): %ld\n", r.points_exact);
    if (!tr.complete)
      std::printf("  budgeted table: %ld of the facets checked border the part not stored (the fallback QP serves it)\n",
                  r.facets_uncovered);
    for (const auto& f : r.failures) std::printf("  region %d: %s\n", f.region, f.what.c_str());
  }
  return r.ok() ? 0 : 1;
}

}  // namespace empc::cli
