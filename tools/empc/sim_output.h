// SPDX-License-Identifier: MIT
#pragma once
// Running a scenario for the CLI and turning the result into metrics.json
// and a paper-style figure (Figs 7-9).

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "empc/gnuplot_plot.h"
#include "empc/offline/metrics.h"
#include "empc/offline/simulation.h"

namespace empc::cli {

struct SimRunOptions {
  std::string controller = "online";  ///< online | explicit
  std::string table;                  ///< table file for explicit
  double duration = 0;
  std::string dump_qps;
};

struct SimRun {
  std::string controller;
  offline::SimResult result;
  offline::ClosedLoopMetrics metrics;
};

SimRun RunScenario(const offline::Scenario& s, const SimRunOptions& options);
nlohmann::json MetricsJson(const offline::Scenario& s, const SimRun& run);
plot::PlotResult PlotClosedLoop(const offline::Scenario& s, const SimRun& run,
                                const SimRun* unconstrained, const std::string& dir,
                                const std::string& name);
void PrintSummary(std::FILE* out, const offline::Scenario& s, const nlohmann::json& metrics);

class Args;
/// The --controller of `empc sim` / `empc rt`: "online", "explicit" (needs
/// --table) or "scheduled" (needs --bundle); `fallback` when not given.
/// Throws UsageError otherwise.
std::string ControllerArg(const Args& a, const std::string& fallback);

/// `empc sim --controller scheduled` (cmd_bundle.cc).
int RunSimScheduled(const Args& a, const offline::Scenario& scenario, double duration,
                    const std::string& out_dir);

}  // namespace empc::cli
