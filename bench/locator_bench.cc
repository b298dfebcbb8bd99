// SPDX-License-Identifier: MIT
// The packed point location (online::RegionLocator) on a saved table, in
// throughput: each iteration runs one call per point over a fixed set of
// seeded random points of the table's domain, so the time per call is the
// reported `per_call` (branches and caches as warm as a loop over the
// points leaves them). `empc bench` times single calls instead (fastest of
// several per point, with the clock reads); this isolates small changes to
// the kernels from the machine's noise better. docs/explicit.md,
// "Session 16".
//
//   build/bin/locator_bench TABLE.empc [--benchmark_repetitions=6 ...]

#include <benchmark/benchmark.h>

#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "empc/online/point_location.h"
#include "empc/regions/table_io.h"

namespace {

using empc::online::LocateResult;
using empc::online::RegionLocator;

struct Points {
  std::vector<std::vector<double>> first_hits;  // hits at the leaf's first candidate
  std::vector<std::int32_t> first_regions;
  std::vector<std::vector<double>> random;       // every point, hits and misses
  std::vector<std::vector<double>> misses;
  std::vector<std::int32_t> miss_leaves;
};

empc::regions::Table g_table;
RegionLocator g_loc;
Points g_pts;

void Sample(std::size_t n_first, std::size_t n_misses) {
  const empc::regions::Table& t = g_table;
  std::mt19937_64 rng(20261221);
  const int p = t.parameter_dim;
  for (int k = 0; k < 400000 && (g_pts.first_hits.size() < n_first || g_pts.misses.size() < n_misses);
       ++k) {
    std::vector<double> th(p);
    for (int i = 0; i < p; ++i)
      th[i] = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    const LocateResult r = g_loc.Locate(th.data());
    if (g_pts.random.size() < n_first) g_pts.random.push_back(th);
    if (r.region >= 0 && r.region == t.leaf_region[t.leaf_begin[r.leaf]] &&
        g_pts.first_hits.size() < n_first) {
      g_pts.first_hits.push_back(th);
      g_pts.first_regions.push_back(r.region);
    } else if (r.region < 0 && r.leaf >= 0 && g_pts.misses.size() < n_misses) {
      g_pts.misses.push_back(th);
      g_pts.miss_leaves.push_back(r.leaf);
    }
  }
}

// Runs call(k) for every point k < n in each iteration; reports the time
// per call (`per_call`).
template <class Call>
void PerCall(benchmark::State& state, std::size_t n, Call call) {
  std::int64_t sink = 0;
  for (auto _ : state)
    for (std::size_t k = 0; k < n; ++k) sink += call(k);
  benchmark::DoNotOptimize(sink);
  state.counters["points"] = static_cast<double>(n);
  state.counters["per_call"] = benchmark::Counter(
      static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

// Stateless hits at the leaf's first candidate (the usual stateless hit).
void BM_LocateFirstCandidateHits(benchmark::State& state) {
  PerCall(state, g_pts.first_hits.size(),
          [](std::size_t k) { return g_loc.Locate(g_pts.first_hits[k].data()).region; });
}

// The same hits' full region test alone.
void BM_ContainsFirstCandidateHits(benchmark::State& state) {
  PerCall(state, g_pts.first_hits.size(), [](std::size_t k) {
    return static_cast<std::int32_t>(g_loc.Contains(g_pts.first_regions[k], g_pts.first_hits[k].data()));
  });
}

// Stateless lookups of uniform random points (hits and misses).
void BM_LocateRandom(benchmark::State& state) {
  PerCall(state, g_pts.random.size(),
          [](std::size_t k) { return g_loc.Locate(g_pts.random[k].data()).region; });
}

// The fallback's warm start on misses.
void BM_NearestMisses(benchmark::State& state) {
  PerCall(state, g_pts.misses.size(), [](std::size_t k) {
    return g_loc.Nearest(g_pts.miss_leaves[k], g_pts.misses[k].data(), nullptr);
  });
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s TABLE.empc [benchmark flags]\n", argv[0]);
    return 2;
  }
  try {
    g_table = empc::regions::LoadTable(argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "locator_bench: %s\n", e.what());
    return 1;
  }
  g_loc.Setup(g_table);
  Sample(2000, 500);
  std::fprintf(stderr, "table %s: %d regions, filter %s, %zu first-candidate hits, %zu misses\n",
               argv[1], g_table.num_regions(), g_loc.filtered() ? "on" : "off",
               g_pts.first_hits.size(), g_pts.misses.size());
  benchmark::RegisterBenchmark("BM_LocateFirstCandidateHits", BM_LocateFirstCandidateHits);
  benchmark::RegisterBenchmark("BM_ContainsFirstCandidateHits", BM_ContainsFirstCandidateHits);
  benchmark::RegisterBenchmark("BM_LocateRandom", BM_LocateRandom);
  if (!g_pts.misses.empty()) benchmark::RegisterBenchmark("BM_NearestMisses", BM_NearestMisses);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
