// SPDX-License-Identifier: MIT
#include "empc/solver_hook.h"

namespace empc::cli {

offline::MpqpSolverFn& MpqpSolver() {
  static offline::MpqpSolverFn solver;
  return solver;
}

}  // namespace empc::cli
