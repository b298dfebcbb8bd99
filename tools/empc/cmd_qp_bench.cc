// SPDX-License-Identifier: MIT
// empc qp-bench BATCH.txt: solve a QP batch with the online active-set solver,
// warm-started along the batch (as in closed loop), and report timings.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/json_util.h"
#include "empc/offline/metrics.h"
#include "empc/offline/qp_batch.h"
#include "empc/online/active_set_qp.h"

namespace empc::cli {
namespace {

const char* kHelp =
    "usage: empc qp-bench BATCH.txt [--repeat R] [--cold] [--soft-output-rows K] [--json]\n"
    "                              [--per-sample FILE.csv]\n\n"
    "Solves every QP of the batch (SPEC §6 text format) with the online\n"
    "active-set solver, warm-started from the previous sample unless --cold.\n"
    "Each QP is timed R times (default 5) and its fastest time kept, which\n"
    "filters out scheduler noise; reports median, p99 and max over samples.\n"
    "  --soft-output-rows K  treat rows K.. as soft (exact-penalty slack when\n"
    "                        infeasible); default: rows beyond the first n\n"
    "                        when the first n rows are the identity (MPC input bounds)\n"
    "  --per-sample FILE.csv one line per QP: sample, time_us, iterations,\n"
    "                        status, working-set size (to find the slow samples)\n";

}  // namespace

int RunQpBench(const Argv& argv) {
  Args a(argv, {"repeat", "soft-output-rows", "per-sample"}, {"json", "cold"});
  if (a.Has("help")) return std::fputs(kHelp, stdout), 0;
  if (a.positional().size() != 1) throw UsageError("expected exactly one BATCH file");
  const offline::QpBatch batch = offline::ReadQpBatchFile(a.positional()[0]);
  const int n = static_cast<int>(batch.H.rows()), m = static_cast<int>(batch.A.rows());
  const int repeat = static_cast<int>(a.Integer("repeat", 5, 1, 1000));
  const bool warm = !a.Flag("cold");
  // Default soft rows: everything after an identity block of input bounds.
  long soft_from = m;
  if (m >= n && batch.A.topRows(n).isIdentity(0.0)) soft_from = n;
  soft_from = a.Integer("soft-output-rows", soft_from, 0, m);
  std::vector<std::uint8_t> soft(m, 0);
  for (int i = static_cast<int>(soft_from); i < m; ++i) soft[i] = 1;

  online::ActiveSetQp qp;
  std::string error;
  if (!qp.Setup(batch.H, batch.A, soft, {}, &error)) throw std::runtime_error("QP set-up: " + error);
  std::vector<double> times, iters;
  nlohmann::json solutions = nlohmann::json::array(), status = nlohmann::json::array();
  int failures = 0;
  std::ofstream per_sample;
  if (a.Has("per-sample")) {
    per_sample.open(a.String("per-sample"));
    if (!per_sample) throw std::runtime_error("cannot write " + a.String("per-sample"));
    per_sample << "sample,time_us,iterations,status,working_set\n";
  }
  // Working set carried along the batch, restored before each repetition so
  // that every repetition solves from the same warm start.
  std::vector<int> ws_rows(m);
  std::vector<signed char> ws_sides(m);
  int ws_count = 0;
  for (int k = 0; k < batch.size(); ++k) {
    double best = 1e300;
    online::QpStatus st = online::QpStatus::kNotSetUp;
    for (int r = 0; r < repeat; ++r) {
      if (warm) qp.SetWorkingSet(ws_rows.data(), ws_sides.data(), ws_count);
      const auto t0 = std::chrono::steady_clock::now();
      st = qp.Solve(batch.f[k], batch.lb[k], batch.ub[k], warm);
      const auto t1 = std::chrono::steady_clock::now();
      best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    ws_count = qp.working_set_size();
    for (int i = 0; i < ws_count; ++i) {
      ws_rows[i] = qp.working_set_row(i);
      ws_sides[i] = static_cast<signed char>(qp.working_set_side(i));
    }
    times.push_back(best);
    iters.push_back(qp.iterations());
    if (st != online::QpStatus::kOptimal && st != online::QpStatus::kOptimalSoft) ++failures;
    solutions.push_back(VectorToJson(qp.solution()));
    status.push_back(online::ToString(st));
    if (per_sample.is_open())
      per_sample << k << ',' << best << ',' << qp.iterations() << ',' << online::ToString(st) << ','
                 << ws_count << '\n';
  }
  if (per_sample.is_open() && !(per_sample.flush()))
    throw std::runtime_error("write failed: " + a.String("per-sample"));
  const offline::TimingStats t = offline::ComputeStats(times), it = offline::ComputeStats(iters);
  if (a.Flag("json")) {
    nlohmann::json j = {{"samples", batch.size()}, {"failures", failures},
                        {"n", n}, {"m", m}, {"warm_start", warm}, {"repeat", repeat},
                        {"time_us", {{"median", t.median}, {"p99", t.p99}, {"max", t.max}, {"mean", t.mean}}},
                        {"iterations", {{"median", it.median}, {"p99", it.p99}, {"max", it.max}, {"mean", it.mean}}},
                        {"solutions", solutions}, {"status", status}};
    std::cout << j.dump() << "\n";
  } else {
    std::printf("%d QPs (n = %d, m = %d, %s): time median %.2f us, p99 %.2f us, max %.2f us; "
                "iterations median %.0f, max %.0f; failures %d\n",
                batch.size(), n, m, warm ? "warm-started" : "cold", t.median, t.p99, t.max,
                it.median, it.max, failures);
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace empc::cli
