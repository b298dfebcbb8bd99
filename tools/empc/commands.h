// SPDX-License-Identifier: MIT
#pragma once
// Subcommand registry of the empc program. Each Run* takes the arguments
// after the subcommand name, writes results to stdout, diagnostics to stderr,
// returns the exit code and may throw (main turns exceptions into a one-line
// error and a non-zero exit).

#include <string>
#include <vector>

namespace empc::cli {

using Argv = std::vector<std::string>;

int RunModel(const Argv& args);
int RunSim(const Argv& args);
int RunQpBench(const Argv& args);
int RunBuild(const Argv& args);
int RunMpqp(const Argv& args);
int RunEval(const Argv& args);
int RunInspect(const Argv& args);
int RunBench(const Argv& args);
int RunCompare(const Argv& args);
int RunCertify(const Argv& args);
/// `empc build --jobs` and `empc deploy` (cmd_bundle.cc).
int RunBuildJobs(const Argv& args);
int RunDeploy(const Argv& args);
/// `empc model trim-study`, `empc model figures` (cmd_model_study.cc).
int RunModelTrimStudy(const Argv& args);
int RunModelFigures(const Argv& args);

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const Argv&);
};

}  // namespace empc::cli
