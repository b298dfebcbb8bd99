// SPDX-License-Identifier: MIT
#pragma once
// The mp-QP solver behind `build` and `mpqp solve` and the jobs runner of
// `build --jobs`: empty (SolveMpqp, RunJobs) in empc; empc-mpi installs the
// distributed ones before running a command.

#include <functional>
#include <string>
#include <vector>

#include "empc/offline/build_jobs.h"
#include "empc/offline/explicit_builder.h"

namespace empc::cli {

offline::MpqpSolverFn& MpqpSolver();

/// The runner behind `build --jobs` (empty: offline::RunJobs); empc-mpi
/// installs the one that spreads whole jobs over the ranks.
using JobsRunnerFn = std::function<std::vector<offline::JobOutcome>(
    const std::string& job_file, const offline::JobSet& set, const std::string& dir,
    const offline::RunJobsOptions& options)>;
JobsRunnerFn& JobsRunner();

}  // namespace empc::cli
