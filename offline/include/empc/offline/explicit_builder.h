// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Region-building jobs: a scenario's MPC (or a general mp-QP) -> mp-QP
/// solution -> flat table ready to save and deploy.

#include <functional>
#include <optional>
#include <string>

#include "empc/offline/mpqp.h"
#include "empc/offline/scenario.h"
#include "empc/offline/table_builder.h"
#include "empc/regions/table.h"

namespace empc::offline {

/// Budget applied by `empc build` when none is given: finishes within a few
/// minutes on 2 cores (SPEC §6).
inline constexpr int kDefaultMaxRegions = 6000;
inline constexpr double kDefaultMaxSeconds = 120.0;

/// The mp-QP solver a build uses: SolveMpqp when empty; `empc-mpi` passes
/// the distributed solver (same solution, docs/mpi.md).
using MpqpSolverFn = std::function<MpqpSolution(const MpqpProblem&, const MpqpOptions&)>;

struct ScenarioTableOptions {
  std::optional<int> horizon;                 ///< override the scenario's N
  std::optional<Eigen::VectorXd> theta_lb, theta_ub;  ///< override the box
  MpqpOptions mpqp;                           ///< budgets, threads, progress (seeds added)
  TableBuildOptions table;                    ///< first move (default) or full optimiser
  bool seed_with_trajectory = true;           ///< explore outward from the closed loop
  MpqpSolverFn solver;                        ///< empty: SolveMpqp
};

struct TableBuildReport {
  MpqpSummary mpqp;
  TableBuildSummary table;
  long trajectory_points = 0;
  long trajectory_covered = 0;   ///< trajectory thetas inside a stored region
};

/// The table of a scenario. Throws on invalid options or infeasible set-ups.
regions::Table BuildScenarioTable(const Scenario& s, const ScenarioTableOptions& options,
                                  TableBuildReport* report = nullptr);

/// The table of a general mp-QP (stores the full optimiser z).
regions::Table BuildMpqpTable(const MpqpProblem& problem, const MpqpOptions& options,
                              const std::string& name, TableBuildReport* report = nullptr,
                              const MpqpSolverFn& solver = {});

/// Converts solver regions to table-builder input.
std::vector<RegionInput> ToRegionInputs(const std::vector<CriticalRegion>& regions);

/// Version string written into tables.
const char* ToolVersion();

}  // namespace empc::offline
