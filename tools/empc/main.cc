// SPDX-License-Identifier: MIT
// empc — command-line front end of trms-empc.
#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/offline/huge_page_heaps.h"

namespace {

using empc::cli::Command;

const Command kCommands[] = {
    {"model", "TRMS model: equilibria, exact linearisation, model report",
     empc::cli::RunModel},
    {"sim", "closed-loop simulation of a scenario on the nonlinear plant", empc::cli::RunSim},
    {"qp-bench", "solve a QP batch with the online solver; timing statistics",
     empc::cli::RunQpBench},
    {"build", "build the explicit table of a scenario (budgeted mp-QP)", empc::cli::RunBuild},
    {"mpqp", "solve a general multi-parametric QP into a table", empc::cli::RunMpqp},
    {"eval", "evaluate a table at parameter points", empc::cli::RunEval},
    {"inspect", "counts, sizes, tree depth and metadata of a table", empc::cli::RunInspect},
    {"bench", "explicit lookup vs online QP timing on the same points", empc::cli::RunBench},
    {"compare", "largest differences between two closed-loop trajectories", empc::cli::RunCompare},
    {"certify", "exact certification of a table's regions", empc::cli::RunCertify},
    {"tune", "tune Q, R, sigma0 of a scenario on the nonlinear closed loop (NLopt)",
     empc::cli::RunTune},
    {"rt", "real-time loop at Ts against a plant process over UDP", empc::cli::RunRt},
    {"plant", "the nonlinear plant as a UDP process (stand-in for the rig I/O)", empc::cli::RunPlant},
    {"export", "a table as dependency-free C99 source (--c DIR)", empc::cli::RunExport},
    {"deploy", "bundles on the controller PC: verify checksums and tables", empc::cli::RunDeploy},
};

void PrintUsage(std::FILE* out) {
  std::fprintf(out,
               "usage: empc <command> [options]   (empc <command> --help for details)\n\n"
               "commands:\n");
  for (const Command& c : kCommands) std::fprintf(out, "  %-10s %s\n", c.name, c.summary);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    PrintUsage(stderr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    PrintUsage(stdout);
    return 0;
  }
  // The region builders hold gigabytes in small allocations: their heap
  // in transparent huge pages (empc/offline/huge_page_heaps.h; once, by
  // re-executing this program; EMPC_HUGE_PAGES=0 turns it off).
  if (name == "build" || name == "mpqp") empc::offline::ReexecWithHugePageHeaps(argv);
  for (const Command& c : kCommands) {
    if (name != c.name) continue;
    try {
      return c.run(empc::cli::Argv(argv + 2, argv + argc));
    } catch (const empc::cli::UsageError& e) {
      std::fprintf(stderr, "empc %s: usage error: %s\n", c.name, e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "empc %s: error: %s\n", c.name, e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "empc: unknown command '%s' (see empc --help)\n", name.c_str());
  return 2;
}
