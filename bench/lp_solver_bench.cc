// SPDX-License-Identifier: MIT
// The mp-QP solver's LP sub-solves with three LP solvers (docs/mpqp.md, "LP
// sub-solver"): our dense active-set LP (offline/src/mpqp_lp.h), GLPK's
// simplex and COIN-OR Clp. The LPs are the real ones: the candidate rows of
// regions of the paper cases (recorded by ComputeRegion through
// Workspace::lp_record), each replayed as the solver uses them:
//   1. Chebyshev ball: max r  s.t.  G s + r 1 <= h, r <= 1;
//   2. for every row j in turn: max g_j's over the other enabled rows;
//      j is redundant (and stays disabled) when the maximum is <= h_j + 1e-9.
// (The solver first marks facets by rays from the centre, without LPs; that
// step is the same for every LP solver and is left out here, so every row
// gets an LP.) GLPK and Clp keep one problem per region and re-solve from
// the previous basis (their warm start); ours starts every LP at the centre
// and stops as soon as the objective passes h_j + 1e-9 (a facet). Counters:
// us_per_region, us_per_lp, and disagreements with ours (Chebyshev radius
// beyond 1e-7 or a different redundancy decision).
//   build/bin/lp_solver_bench
#include <benchmark/benchmark.h>

#include <coin/ClpSimplex.hpp>
#include <glpk.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <vector>

#include "empc/offline/mpqp.h"
#include "empc/offline/scenario.h"
#include "mpqp_internal.h"
#include "mpqp_lp.h"

namespace {

using namespace empc::offline;
using internal::LpInstance;

constexpr double kRedundancyTol = 1e-9;  // MpqpOptions::redundancy_tolerance

// Candidate rows of up to `max_regions` distinct regions met along the
// closed-loop trajectory of paper-case`which` with horizon N.
const std::vector<LpInstance>& Instances(int which, int horizon) {
  static std::map<std::pair<int, int>, std::unique_ptr<std::vector<LpInstance>>> cache;
  auto& slot = cache[{which, horizon}];
  if (slot) return *slot;
  slot = std::make_unique<std::vector<LpInstance>>();
  Scenario sc = LoadScenario("paper-case" + std::to_string(which));
  sc.mpc.horizon = horizon;
  const ScenarioBox box = ScenarioDefaultBox(sc);
  const MpqpProblem pr = MpqpFromMpc(BuildMpc(TrmsParameters{}, sc.mpc), box.theta_lb, box.theta_ub);
  const internal::Scaled S = internal::MakeScaled(pr);
  internal::Workspace ws;
  internal::SetupWorkspace(S, ws);
  const MpqpOptions o;
  std::set<std::vector<int>> seen;
  constexpr std::size_t kMaxRegions = 200;
  for (std::size_t t = 0; t < box.trajectory.size() && slot->size() < kMaxRegions; ++t) {
    const Eigen::VectorXd s = S.ToS(box.trajectory[t]);
    std::vector<int> W;
    if (internal::SolveAt(S, ws, s, nullptr, &W) != internal::QpOutcome::kOptimal) continue;
    if (!seen.insert(W).second) continue;
    internal::RegionResult res;
    ws.lp_record = slot.get();
    internal::ComputeRegionItem(S, o, ws, W, s, &res);
    ws.lp_record = nullptr;
  }
  return *slot;
}

struct Outcome {
  double radius = std::numeric_limits<double>::quiet_NaN();
  std::vector<char> redundant;
  long lps = 0;
};

// Ours, as ComputeRegion calls it.
Outcome SolveOurs(const LpInstance& in, internal::ActiveSetLp& lp) {
  const int m = static_cast<int>(in.G.rows());
  Outcome out;
  std::vector<char> en(m, 1), en_ext;
  Eigen::MatrixXd Gext;
  Eigen::VectorXd hext, xc;
  out.radius = internal::ChebyshevBall(lp, in.G, in.h, en, in.start, 1.0, &xc, &Gext, &hext, &en_ext);
  ++out.lps;
  out.redundant.assign(m, 0);
  Eigen::VectorXd x, c;
  for (int j = 0; j < m; ++j) {
    en[j] = 0;
    x = xc;
    c = in.G.row(j).transpose();
    ++out.lps;
    if (lp.Maximize(in.G, in.h, en, c, x, in.h(j) + kRedundancyTol) ==
        internal::ActiveSetLpStatus::kOptimal) {
      out.redundant[j] = 1;
      continue;
    }
    en[j] = 1;
  }
  return out;
}

// GLPK: one problem per region, columns s (free) and r (<= 1, fixed at 0
// for the redundancy LPs), re-solved from the previous basis.
Outcome SolveGlpk(const LpInstance& in) {
  const int m = static_cast<int>(in.G.rows()), d = static_cast<int>(in.G.cols());
  glp_prob* lp = glp_create_prob();
  glp_set_obj_dir(lp, GLP_MAX);
  glp_add_rows(lp, m);
  glp_add_cols(lp, d + 1);
  for (int i = 0; i < m; ++i) glp_set_row_bnds(lp, i + 1, GLP_UP, 0.0, in.h(i));
  for (int j = 0; j < d; ++j) glp_set_col_bnds(lp, j + 1, GLP_FR, 0.0, 0.0);
  glp_set_col_bnds(lp, d + 1, GLP_UP, 0.0, 1.0);
  std::vector<int> ia(1), ja(1);
  std::vector<double> ar(1);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j <= d; ++j) {
      const double v = j < d ? in.G(i, j) : 1.0;
      if (v == 0.0) continue;
      ia.push_back(i + 1);
      ja.push_back(j + 1);
      ar.push_back(v);
    }
  glp_load_matrix(lp, static_cast<int>(ia.size()) - 1, ia.data(), ja.data(), ar.data());
  glp_set_obj_coef(lp, d + 1, 1.0);
  glp_smcp parm;
  glp_init_smcp(&parm);
  parm.msg_lev = GLP_MSG_OFF;
  parm.presolve = GLP_OFF;
  Outcome out;
  glp_simplex(lp, &parm);
  ++out.lps;
  if (glp_get_status(lp) == GLP_OPT) out.radius = glp_get_obj_val(lp);
  glp_set_col_bnds(lp, d + 1, GLP_FX, 0.0, 0.0);
  glp_set_obj_coef(lp, d + 1, 0.0);
  out.redundant.assign(m, 0);
  for (int j = 0; j < m; ++j) {
    for (int k = 0; k < d; ++k) glp_set_obj_coef(lp, k + 1, in.G(j, k));
    glp_set_row_bnds(lp, j + 1, GLP_FR, 0.0, 0.0);
    glp_simplex(lp, &parm);
    ++out.lps;
    if (glp_get_status(lp) == GLP_OPT && glp_get_obj_val(lp) <= in.h(j) + kRedundancyTol) {
      out.redundant[j] = 1;
      continue;
    }
    glp_set_row_bnds(lp, j + 1, GLP_UP, 0.0, in.h(j));
  }
  glp_delete_prob(lp);
  return out;
}

// Clp: the same, with its primal simplex re-solving from the last basis.
Outcome SolveClp(const LpInstance& in) {
  const int m = static_cast<int>(in.G.rows()), d = static_cast<int>(in.G.cols());
  std::vector<CoinBigIndex> start(d + 2);
  std::vector<int> index;
  std::vector<double> value;
  for (int j = 0; j <= d; ++j) {
    start[j] = static_cast<CoinBigIndex>(index.size());
    for (int i = 0; i < m; ++i) {
      const double v = j < d ? in.G(i, j) : 1.0;
      if (v == 0.0) continue;
      index.push_back(i);
      value.push_back(v);
    }
  }
  start[d + 1] = static_cast<CoinBigIndex>(index.size());
  std::vector<double> collb(d + 1, -COIN_DBL_MAX), colub(d + 1, COIN_DBL_MAX), obj(d + 1, 0.0);
  colub[d] = 1.0;
  obj[d] = 1.0;
  std::vector<double> rowlb(m, -COIN_DBL_MAX), rowub(in.h.data(), in.h.data() + m);
  ClpSimplex model;
  model.setLogLevel(0);
  model.loadProblem(d + 1, m, start.data(), index.data(), value.data(), collb.data(), colub.data(),
                    obj.data(), rowlb.data(), rowub.data());
  model.setOptimizationDirection(-1);  // maximise
  Outcome out;
  model.primal();
  ++out.lps;
  if (model.isProvenOptimal()) out.radius = model.primalColumnSolution()[d];
  model.setColumnBounds(d, 0.0, 0.0);
  model.setObjectiveCoefficient(d, 0.0);
  out.redundant.assign(m, 0);
  for (int j = 0; j < m; ++j) {
    for (int k = 0; k < d; ++k) model.setObjectiveCoefficient(k, in.G(j, k));
    model.setRowUpper(j, COIN_DBL_MAX);
    model.primal();  // from the previous basis (Clp keeps its status arrays)
    ++out.lps;
    double v = 0;
    for (int k = 0; k < d; ++k) v += in.G(j, k) * model.primalColumnSolution()[k];
    if (model.isProvenOptimal() && v <= in.h(j) + kRedundancyTol) {
      out.redundant[j] = 1;
      continue;
    }
    model.setRowUpper(j, in.h(j));
  }
  return out;
}

enum Solver { kOurs = 0, kGlpk = 1, kClp = 2 };

Outcome Solve(Solver which, const LpInstance& in, internal::ActiveSetLp& lp) {
  switch (which) {
    case kGlpk: return SolveGlpk(in);
    case kClp: return SolveClp(in);
    default: return SolveOurs(in, lp);
  }
}

void BM_RegionLps(benchmark::State& state) {
  const Solver which = static_cast<Solver>(state.range(0));
  const std::vector<LpInstance>& inst = Instances(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  internal::ActiveSetLp lp;
  // Agreement with ours (outside the timing).
  long disagree = 0, lps = 0, rows = 0, redundant = 0;
  for (const LpInstance& in : inst) {
    const Outcome a = Solve(which, in, lp), ref = SolveOurs(in, lp);
    lps += a.lps;
    rows += static_cast<long>(in.G.rows());
    for (char r : a.redundant) redundant += r;
    bool same = std::abs(a.radius - ref.radius) <= 1e-7 && a.redundant == ref.redundant;
    disagree += !same;
  }
  double seconds = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    for (const LpInstance& in : inst) benchmark::DoNotOptimize(Solve(which, in, lp));
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const double passes = static_cast<double>(state.iterations());
  state.counters["regions"] = static_cast<double>(inst.size());
  state.counters["rows_per_region"] = inst.empty() ? 0.0 : static_cast<double>(rows) / inst.size();
  state.counters["redundant_share"] = rows ? static_cast<double>(redundant) / rows : 0.0;
  state.counters["disagreements"] = static_cast<double>(disagree);
  state.counters["us_per_region"] = inst.empty() ? 0.0 : 1e6 * seconds / (passes * inst.size());
  state.counters["us_per_lp"] = lps ? 1e6 * seconds / (passes * lps) : 0.0;
}
// solver (0 ours, 1 GLPK, 2 Clp) x case x N.
BENCHMARK(BM_RegionLps)
    ->ArgsProduct({{kOurs, kGlpk, kClp}, {1, 2, 3}, {5, 20}})
    ->ArgNames({"solver", "case", "N"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
