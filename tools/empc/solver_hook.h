// SPDX-License-Identifier: MIT
#pragma once
// The mp-QP solver behind `build` and `mpqp solve`: empty (SolveMpqp) in
// empc; empc-mpi installs the distributed solver before running a command.

#include "empc/offline/explicit_builder.h"

namespace empc::cli {

offline::MpqpSolverFn& MpqpSolver();

}  // namespace empc::cli
