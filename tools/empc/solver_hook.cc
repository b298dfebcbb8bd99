// SPDX-License-Identifier: MIT
#include "empc/solver_hook.h"

namespace empc::cli {

offline::MpqpSolverFn& MpqpSolver() {
  static offline::MpqpSolverFn solver;
  return solver;
}

JobsRunnerFn& JobsRunner() {
  static JobsRunnerFn runner;
  return runner;
}

}  // namespace empc::cli
