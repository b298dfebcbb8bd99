// SPDX-License-Identifier: MIT
// empc sim: closed loop of a scenario on the nonlinear plant.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/gnuplot_plot.h"
#include "empc/json_util.h"
#include "empc/offline/metrics.h"
#include "empc/offline/qp_batch.h"
#include "empc/offline/simulation.h"
#include "empc/sim_output.h"

namespace empc::cli {
namespace {

const char* kHelp =
    "usage: empc sim --scenario NAME_OR_FILE --controller online|explicit [--table FILE]\n"
    "                [--duration S] [--horizon N] --out DIR [--dump-qps FILE] [--no-plot]\n"
    "                [--no-unconstrained] [--json]\n"
    "       empc sim --scenario NAME_OR_FILE --controller scheduled --bundle DIR --out DIR\n"
    "                [--constraint-set NAME] [--hysteresis H] [--no-bumpless]\n"
    "                [--baseline-pitch P | --no-baseline] [--duration S] [--no-plot] [--json]\n\n"
    "Runs the closed loop on the nonlinear TRMS model (RK4 <= 1 ms, Coulomb\n"
    "friction, input held over each sample) and writes DIR/trajectory.csv,\n"
    "DIR/metrics.json and DIR/plot.png. For a scenario with output\n"
    "constraints the same run without them is simulated too (plot panels and\n"
    "metrics \"unconstrained\"), unless --no-unconstrained.\n"
    "  --scenario       paper-case1 | paper-case2 | paper-case3 | path to a JSON file\n"
    "  --controller     online (active-set QP each sample) | explicit (table + fallback)\n"
    "                   | scheduled (gain scheduling over a bundle's tables on the measured\n"
    "                   pitch, hysteresis H rad (0.02), bumpless transfer; also runs the\n"
    "                   bundle's table nearest to --baseline-pitch (default: the scenario's\n"
    "                   linearisation) alone for comparison; docs/jobs.md)\n"
    "  --horizon N      override the scenario's prediction horizon\n"
    "  --dump-qps FILE  write every QP solved (constrained run) in the QP batch format\n"
    "  --json           print metrics.json to stdout as well\n";

}  // namespace

int RunSim(const Argv& argv) {
  Args a(argv, {"scenario", "controller", "table", "duration", "out", "dump-qps", "horizon",
                "bundle", "constraint-set", "hysteresis", "baseline-pitch"},
         {"json", "no-plot", "no-unconstrained", "no-bumpless", "no-baseline"});
  if (a.Has("help")) return std::fputs(kHelp, stdout), 0;
  offline::Scenario scenario = offline::LoadScenario(a.String("scenario"));
  scenario.mpc.horizon = static_cast<int>(a.Integer("horizon", scenario.mpc.horizon, 1, 500));
  const std::string controller = ControllerArg(a, "online");
  const double duration = a.Double("duration", scenario.duration);
  if (!(duration > 0) || duration > 1e5) throw UsageError("--duration must be in (0, 1e5] s");
  const std::string out_dir = a.String("out");
  std::filesystem::create_directories(out_dir);
  if (controller == "scheduled") return RunSimScheduled(a, scenario, duration, out_dir);

  SimRunOptions options;
  options.controller = controller;
  options.table = a.String("table", "");
  options.duration = duration;
  options.dump_qps = a.String("dump-qps", "");
  const SimRun run = RunScenario(scenario, options);
  SimRun free_run;
  const bool compare = scenario.has_output_constraints() && !a.Flag("no-unconstrained");
  if (compare) {
    SimRunOptions o2 = options;
    o2.dump_qps.clear();
    o2.controller = "online";  // the table holds the constrained MPC only
    free_run = RunScenario(scenario.WithoutOutputConstraints(), o2);
  }

  WriteTrajectoryCsv(run.result, out_dir + "/trajectory.csv");
  nlohmann::json metrics = MetricsJson(scenario, run);
  if (compare) {
    metrics["unconstrained"] = MetricsJson(scenario, free_run);
    WriteTrajectoryCsv(free_run.result, out_dir + "/trajectory_unconstrained.csv");
  }
  {
    std::ofstream m(out_dir + "/metrics.json");
    m << metrics.dump(2) << "\n";
    if (!m) throw std::runtime_error("cannot write " + out_dir + "/metrics.json");
  }
  if (!a.Flag("no-plot")) {
    const plot::PlotResult p = PlotClosedLoop(scenario, run, compare ? &free_run : nullptr,
                                              out_dir, "plot");
    if (!p.ok) std::fprintf(stderr, "warning: plot.png not written: %s\n", p.message.c_str());
  }
  PrintSummary(stderr, scenario, metrics);
  if (a.Flag("json")) std::cout << metrics.dump(2) << "\n";
  return 0;
}

}  // namespace empc::cli
