// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Distributed mp-QP exploration over MPI (issue 8, docs/mpi.md).
///
/// Rank 0 (the master) runs the exploration of offline::SolveMpqp — the same
/// level-synchronous BFS, the same serial claim and accept phases — and
/// farms out the two kinds of work item of every level (the QP at a point;
/// the critical region of an active set) to all ranks in chunks, dynamically
/// (a rank that returns a chunk gets the next one; the master works on items
/// itself between messages). Work items and regions travel as
/// Boost.Serialization archives (Boost.MPI packed archives). A work item's
/// result does not depend on the rank that computes it, so the solution is
/// the one of a single-process SolveMpqp: the same regions in the same order.
///
/// The master checkpoints its state (regions found, claimed active sets,
/// the frontier) atomically to a file at level boundaries; a re-run with the
/// same file resumes where the last checkpoint left off.

#include <cstddef>
#include <string>

#include <boost/mpi/communicator.hpp>

#include "empc/offline/build_jobs.h"
#include "empc/offline/mpqp.h"

namespace empc::mpi {

struct DistributedOptions {
  std::string checkpoint;           ///< checkpoint file ("" = none)
  double checkpoint_seconds = 30;   ///< least time between periodic checkpoints (0: every level)
  bool resume = true;               ///< continue from `checkpoint` when it exists
  int max_chunk = 64;               ///< most work items per message
};

/// Communication measured on the master.
struct CommStats {
  int ranks = 1;
  long messages_sent = 0, messages_received = 0;
  double bytes_sent = 0, bytes_received = 0;
  double comm_seconds = 0;          ///< send + receive + probe: the master's communication time
  double send_seconds = 0;          ///< packing and sending work chunks
  double receive_seconds = 0;       ///< receiving and unpacking results
  double probe_seconds = 0;         ///< polling for results between own items
  double wait_seconds = 0;          ///< master idle, waiting for a worker's chunk (not comm cost)
  long items_local = 0, items_remote = 0;   ///< work items computed by the master / by workers
  long regions_remote = 0;          ///< regions received from workers
  double checkpoint_seconds = 0;    ///< writing checkpoints
  long checkpoints_written = 0;
  bool resumed = false;             ///< started from a checkpoint
  long resumed_regions = 0;         ///< regions in that checkpoint
};

/// Rank 0: solves the mp-QP with every rank of `world` (the other ranks must
/// be in ServeWorkers). Throws std::invalid_argument / std::runtime_error
/// like SolveMpqp, and on an unreadable or mismatching checkpoint.
offline::MpqpSolution SolveDistributed(const boost::mpi::communicator& world,
                                       const offline::MpqpProblem& problem,
                                       const offline::MpqpOptions& options,
                                       const DistributedOptions& dist, CommStats* stats = nullptr);

/// Rank 0: runs the jobs of a job file over all ranks (whole jobs, one per
/// message, dynamically; rank 0 builds jobs on a thread of its own while it
/// serves the others). Same contract and files as offline::RunJobs: finished
/// jobs (input hash in the table) are skipped, each table is written
/// atomically by rank 0 as soon as it arrives and the manifest is rewritten,
/// so a rank that dies loses only the jobs in progress. The workers expand
/// the job file themselves (text and base directory sent by rank 0; scenario
/// files it names must be readable on every node) and check every job's
/// input hash. Needs MPI_THREAD_FUNNELED (the worker thread calls no MPI).
std::vector<offline::JobOutcome> RunJobsDistributed(const boost::mpi::communicator& world,
                                                    const std::string& job_file, const offline::JobSet& set,
                                                    const std::string& dir,
                                                    const offline::RunJobsOptions& options);

/// Ranks != 0: evaluate work items and jobs for the master until ReleaseWorkers.
void ServeWorkers(const boost::mpi::communicator& world);

/// Rank 0: lets every worker return from ServeWorkers.
void ReleaseWorkers(const boost::mpi::communicator& world);

}  // namespace empc::mpi
