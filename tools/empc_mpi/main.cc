// SPDX-License-Identifier: MIT
// empc-mpi — `empc build` and `empc mpqp solve` with the mp-QP exploration
// distributed over MPI ranks (docs/mpi.md):
//   mpirun -np K empc-mpi [MPI OPTIONS] build --scenario S --out T [build options]
// Rank 0 runs the command exactly as empc does, with the distributed solver;
// the other ranks evaluate work items until rank 0 releases them.
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>
#include <vector>

#include <boost/mpi/communicator.hpp>
#include <boost/mpi/environment.hpp>
#include <nlohmann/json.hpp>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/mpi/distributed_mpqp.h"
#include "empc/solver_hook.h"

namespace {

const char* kHelp =
    "usage: mpirun -np K empc-mpi [--checkpoint FILE] [--checkpoint-seconds S] [--no-resume]\n"
    "                             [--max-chunk C] [--mpi-stats FILE.json]\n"
    "                             build ... | build --jobs FILE --out DIR | mpqp solve ...\n\n"
    "Runs `empc build` / `empc mpqp solve` (same options, same table) with the\n"
    "mp-QP exploration spread over the MPI ranks: rank 0 keeps the frontier and\n"
    "the regions, every rank evaluates QPs and regions in dynamically assigned\n"
    "chunks. One rank per core (--threads is not used). With --jobs, whole jobs\n"
    "of the job file go to the ranks one at a time (same bundle as empc build\n"
    "--jobs; finished jobs are skipped, so a re-run resumes).\n\n"
    "  --checkpoint FILE         write the explorer state to FILE (atomically) at level\n"
    "                            boundaries and when a budget stops; resume from it if it exists\n"
    "  --checkpoint-seconds S    least time between periodic checkpoints (default 30; 0 = every level)\n"
    "  --no-resume               ignore an existing checkpoint (it is overwritten)\n"
    "  --max-chunk C             most work items per message (default 64)\n"
    "  --mpi-stats FILE          communication statistics as JSON (also one line on stderr)\n\n"
    "As root, Open MPI needs mpirun --allow-run-as-root (or OMPI_ALLOW_RUN_AS_ROOT=1\n"
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1).\n";

struct Command {
  const char* name;
  int (*run)(const empc::cli::Argv&);
};
const Command kCommands[] = {{"build", empc::cli::RunBuild}, {"mpqp", empc::cli::RunMpqp}};

// Takes the empc-mpi options out of argv (anywhere on the line).
empc::cli::Argv TakeMpiOptions(const empc::cli::Argv& in, empc::mpi::DistributedOptions* d,
                               std::string* stats_path) {
  empc::cli::Argv rest;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const std::string& a = in[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= in.size()) throw empc::cli::UsageError(a + " needs a value");
      return in[++i];
    };
    if (a == "--checkpoint") {
      d->checkpoint = value();
    } else if (a == "--checkpoint-seconds") {
      d->checkpoint_seconds = empc::cli::ParseFiniteDouble(value(), a);
      if (d->checkpoint_seconds < 0) throw empc::cli::UsageError("--checkpoint-seconds must be >= 0");
    } else if (a == "--no-resume") {
      d->resume = false;
    } else if (a == "--max-chunk") {
      const double c = empc::cli::ParseFiniteDouble(value(), a);
      if (!(c >= 1 && c <= 1e6) || c != static_cast<int>(c))
        throw empc::cli::UsageError("--max-chunk must be an integer in [1, 1000000]");
      d->max_chunk = static_cast<int>(c);
    } else if (a == "--mpi-stats") {
      *stats_path = value();
    } else {
      rest.push_back(a);
    }
  }
  return rest;
}

int RunMaster(const boost::mpi::communicator& world, const empc::cli::Argv& argv) {
  if (argv.empty()) return std::fputs(kHelp, stderr), 2;
  if (argv[0] == "--help" || argv[0] == "-h" || argv[0] == "help") return std::fputs(kHelp, stdout), 0;
  empc::mpi::DistributedOptions dist;
  std::string stats_path;
  const empc::cli::Argv args = TakeMpiOptions(argv, &dist, &stats_path);
  if (args.empty()) throw empc::cli::UsageError("expected a command (build or mpqp solve)");
  const Command* cmd = nullptr;
  for (const Command& c : kCommands)
    if (args[0] == c.name) cmd = &c;
  if (!cmd) throw empc::cli::UsageError("unknown command '" + args[0] + "' (build or mpqp solve)");

  empc::mpi::CommStats stats;
  long regions = 0;
  double seconds = 0;
  bool solved = false;
  empc::cli::JobsRunner() = [&](const std::string& job_file, const empc::offline::JobSet& set,
                                const std::string& dir, const empc::offline::RunJobsOptions& o) {
    return empc::mpi::RunJobsDistributed(world, job_file, set, dir, o);
  };
  empc::cli::MpqpSolver() = [&](const empc::offline::MpqpProblem& p, const empc::offline::MpqpOptions& o) {
    empc::offline::MpqpSolution sol = empc::mpi::SolveDistributed(world, p, o, dist, &stats);
    regions = sol.summary.regions;
    seconds = sol.summary.seconds;
    solved = true;
    return sol;
  };
  const int rc = cmd->run(empc::cli::Argv(args.begin() + 1, args.end()));
  if (solved) {
    const double new_regions = static_cast<double>(std::max(1l, regions - stats.resumed_regions));
    std::fprintf(stderr,
                 "empc-mpi: %d ranks, %ld regions (%ld from the checkpoint) in %.2f s; items %ld on rank 0, %ld on "
                 "workers; %.0f + %.0f bytes sent/received (%.0f per new region), %.3f s communication "
                 "(%.1f us per new region), %.3f s waiting for workers, %ld checkpoints (%.3f s)\n",
                 stats.ranks, regions, stats.resumed_regions, seconds, stats.items_local, stats.items_remote,
                 stats.bytes_sent, stats.bytes_received, (stats.bytes_sent + stats.bytes_received) / new_regions,
                 stats.comm_seconds, 1e6 * stats.comm_seconds / new_regions, stats.wait_seconds,
                 stats.checkpoints_written,
                 stats.checkpoint_seconds);
    if (!stats_path.empty()) {
      const nlohmann::json j = {{"ranks", stats.ranks},
                                {"regions", regions},
                                {"seconds", seconds},
                                {"regions_per_second", seconds > 0 ? regions / seconds : 0.0},
                                {"resumed", stats.resumed},
                                {"resumed_regions", stats.resumed_regions},
                                {"items_local", stats.items_local},
                                {"items_remote", stats.items_remote},
                                {"regions_remote", stats.regions_remote},
                                {"messages_sent", stats.messages_sent},
                                {"messages_received", stats.messages_received},
                                {"bytes_sent", stats.bytes_sent},
                                {"bytes_received", stats.bytes_received},
                                {"bytes_per_new_region", (stats.bytes_sent + stats.bytes_received) / new_regions},
                                {"comm_seconds", stats.comm_seconds},
                                {"comm_us_per_new_region", 1e6 * stats.comm_seconds / new_regions},
                                {"send_seconds", stats.send_seconds},
                                {"receive_seconds", stats.receive_seconds},
                                {"probe_seconds", stats.probe_seconds},
                                {"wait_seconds", stats.wait_seconds},
                                {"checkpoints_written", stats.checkpoints_written},
                                {"checkpoint_seconds", stats.checkpoint_seconds}};
      std::ofstream os(stats_path);
      if (!(os << j.dump(2) << "\n")) throw std::runtime_error("cannot write '" + stats_path + "'");
    }
  }
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  // Funneled: rank 0 builds jobs of a job file on a thread that calls no MPI.
  boost::mpi::environment env(argc, argv, boost::mpi::threading::funneled);
  boost::mpi::communicator world;
  if (world.rank() != 0) {
    try {
      empc::mpi::ServeWorkers(world);
      return 0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "empc-mpi rank %d: error: %s\n", world.rank(), e.what());
      env.abort(1);
    }
  }
  int rc = 0;
  try {
    rc = RunMaster(world, empc::cli::Argv(argv + 1, argv + argc));
  } catch (const empc::cli::UsageError& e) {
    std::fprintf(stderr, "empc-mpi: usage error: %s\n", e.what());
    rc = 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "empc-mpi: error: %s\n", e.what());
    rc = 1;
  }
  empc::mpi::ReleaseWorkers(world);
  return rc;
}
