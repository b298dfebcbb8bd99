// SPDX-License-Identifier: MIT
#pragma once
// Message tags and worker-side helpers shared by the distributed mp-QP
// (distributed_mpqp.cc) and the distributed jobs (distributed_jobs.cc).

#include <boost/mpi/communicator.hpp>
#include <boost/mpi/packed_iarchive.hpp>
#include <boost/mpi/status.hpp>

namespace empc::mpi::internal {

// Master -> worker tags; a worker answers kQp, kRegion and kJob with kResult.
enum Tag : int {
  kProblem = 1, kQp = 2, kRegion = 3, kEndProblem = 4, kQuit = 5, kResult = 6,
  kJobSet = 7, kJob = 8, kEndJobs = 9
};

// Receives the master's next message without spinning a core while idle.
boost::mpi::status WaitFromMaster(const boost::mpi::communicator& world, boost::mpi::packed_iarchive& in);

// Worker side of RunJobsDistributed, from its kJobSet message to kEndJobs
// (true) or kQuit (false).
bool ServeJobs(const boost::mpi::communicator& world, boost::mpi::packed_iarchive& first);

}  // namespace empc::mpi::internal
