// SPDX-License-Identifier: MIT
// mp-QP solver benchmark (docs/mpqp.md): regions, regions/s, bytes per
// region, peak memory, trajectory coverage, for the textbook problems and
// the paper cases over their default boxes, 1 and 2 threads.
//   build-mpqp/bin/mpqp_bench --benchmark_filter=Textbook
//   build-mpqp/bin/mpqp_bench --benchmark_filter=PaperN5
//   build-mpqp/bin/mpqp_bench --benchmark_filter=PaperBudget/.*/30   (30 s budgets; /120: the docs table)
//   build-mpqp/bin/mpqp_bench --benchmark_filter=PaperRegions        (20 000 regions, 1 and 2 threads)
#include <benchmark/benchmark.h>

#include <map>
#include <memory>

#include "empc/offline/huge_page_heaps.h"
#include "empc/offline/mpqp.h"
#include "empc/offline/scenario.h"
#include "empc/online/active_set_qp.h"
#include "../tests/offline/mpqp_test_util.h"

namespace {

using namespace empc::offline;

struct PaperProblem {
  MpqpProblem problem;
  ScenarioBox box;
};

const PaperProblem& Paper(int which, int horizon) {
  static std::map<std::pair<int, int>, std::unique_ptr<PaperProblem>> cache;
  auto& slot = cache[{which, horizon}];
  if (!slot) {
    Scenario sc = LoadScenario("paper-case" + std::to_string(which));
    sc.mpc.horizon = horizon;
    slot = std::make_unique<PaperProblem>();
    slot->box = ScenarioDefaultBox(sc);
    slot->problem = MpqpFromMpc(BuildMpc(TrmsParameters{}, sc.mpc), slot->box.theta_lb,
                                slot->box.theta_ub);
  }
  return *slot;
}

// Share of the trajectory thetas inside a region (QP active set lookup
// first, full scan as fallback).
double Coverage(const MpqpProblem& pr, const MpqpSolution& sol,
                const std::vector<Eigen::VectorXd>& pts) {
  std::map<std::vector<int>, int> by;
  for (std::size_t i = 0; i < sol.regions.size(); ++i) by[sol.regions[i].active] = static_cast<int>(i);
  empc::online::ActiveSetQp qp;
  qp.Setup(pr.H, pr.A, {});
  const Eigen::VectorXd lb = Eigen::VectorXd::Constant(pr.num_constraints(), -1e20);
  long in = 0;
  for (const auto& th : pts) {
    bool hit = false;
    if (qp.Solve(pr.f + pr.F * th, lb, pr.b + pr.B * th, false) == empc::online::QpStatus::kOptimal) {
      std::vector<int> W;
      for (int k = 0; k < qp.working_set_size(); ++k) W.push_back(qp.working_set_row(k));
      std::sort(W.begin(), W.end());
      auto it = by.find(W);
      hit = it != by.end() && sol.regions[it->second].Contains(th, 1e-9);
    }
    for (std::size_t r = 0; !hit && r < sol.regions.size(); ++r) hit = sol.regions[r].Contains(th, 1e-9);
    in += hit;
  }
  return pts.empty() ? 1.0 : static_cast<double>(in) / pts.size();
}

void Report(benchmark::State& state, const MpqpSolution& sol) {
  const auto& s = sol.summary;
  state.counters["regions"] = static_cast<double>(s.regions);
  state.counters["regions_per_s"] = s.regions / std::max(1e-9, s.seconds);
  state.counters["bytes_per_region"] = static_cast<double>(s.region_bytes) / std::max(1L, s.regions);
  state.counters["peak_MB"] = s.peak_bytes / 1e6;
  state.counters["rss_MB"] = s.peak_rss_bytes / 1e6;
  state.counters["complete"] = s.complete;
  state.counters["exhausted"] = s.exhausted;
  state.counters["unresolved"] = static_cast<double>(s.unresolved_steps);
  state.counters["qp_solves"] = static_cast<double>(s.qp_solves);
  state.counters["lp_solves"] = static_cast<double>(s.lp_solves);
  state.counters["lp_redundant"] = static_cast<double>(s.lp_redundant);
  state.counters["inconsistent"] = static_cast<double>(s.inconsistent_regions);
  state.counters["threads"] = s.threads_used;
}

MpqpProblem Textbook(int which) {
  switch (which) {
    case 0: return testing::Bemporad2002();
    case 1: return testing::DoubleIntegrator(5);
    case 2: return testing::DoubleIntegrator(10);
    case 3: return testing::DoubleIntegrator(20);
    default: return testing::RandomProblem(405, 9, 12, 5);
  }
}

void BM_Textbook(benchmark::State& state) {
  const MpqpProblem pr = Textbook(static_cast<int>(state.range(0)));
  MpqpOptions o;
  o.threads = static_cast<int>(state.range(1));
  MpqpSolution sol;
  for (auto _ : state) sol = SolveMpqp(pr, o);
  Report(state, sol);
}
// 0 Bemporad 2002, 1-3 double integrator N = 5/10/20, 4 random (p = 5).
BENCHMARK(BM_Textbook)->ArgsProduct({{0, 1, 2, 3, 4}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_PaperN5(benchmark::State& state) {
  const PaperProblem& pp = Paper(static_cast<int>(state.range(0)), 5);
  MpqpOptions o;
  o.threads = static_cast<int>(state.range(1));
  o.seeds = pp.box.trajectory;
  MpqpSolution sol;
  for (auto _ : state) sol = SolveMpqp(pp.problem, o);
  Report(state, sol);
  state.counters["coverage"] = Coverage(pp.problem, sol, pp.box.trajectory);
}
BENCHMARK(BM_PaperN5)->ArgsProduct({{1, 2, 3}, {1, 2}})->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// Paper case range(0), horizon range(1), grown from its trajectory, with
// the budget in o.
void RunPaperSeeded(benchmark::State& state, MpqpOptions o, bool coverage) {
  const PaperProblem& pp = Paper(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  o.seeds = pp.box.trajectory;
  MpqpSolution sol;
  for (auto _ : state) sol = SolveMpqp(pp.problem, o);
  Report(state, sol);
  if (coverage) state.counters["coverage"] = Coverage(pp.problem, sol, pp.box.trajectory);
}

// N = 10, 20: budgeted (range(2) seconds, 2 threads).
void BM_PaperBudget(benchmark::State& state) {
  MpqpOptions o;
  o.threads = 2;
  o.max_seconds = static_cast<double>(state.range(2));
  RunPaperSeeded(state, o, true);
}
BENCHMARK(BM_PaperBudget)->ArgsProduct({{1, 2, 3}, {10, 20}, {30, 120}})->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// Region budget (range(2) regions, range(3) threads): deterministic counts,
// so rates compare across builds and thread counts (a time budget cuts the
// last level at a random point).
void BM_PaperRegions(benchmark::State& state) {
  MpqpOptions o;
  o.threads = static_cast<int>(state.range(3));
  o.max_regions = state.range(2);
  RunPaperSeeded(state, o, false);
}
BENCHMARK(BM_PaperRegions)
    ->ArgsProduct({{1, 2, 3}, {10, 20}, {20000}, {1, 2}})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

}  // namespace

// As `empc build` and `empc mpqp` run: the heap in transparent huge pages
// (empc/offline/huge_page_heaps.h; EMPC_HUGE_PAGES=0 measures without).
int main(int argc, char** argv) {
  empc::offline::ReexecWithHugePageHeaps(argv);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
