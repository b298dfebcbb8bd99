// SPDX-License-Identifier: MIT
// Whole jobs of a job file over MPI ranks (docs/mpi.md): rank 0 hands out
// one job per message to the first idle rank, builds jobs itself on a
// thread, writes each table as it arrives and rewrites the manifest.
#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <boost/mpi/packed_oarchive.hpp>
#include <boost/serialization/string.hpp>

#include "empc/bundle/bundle.h"
#include "empc/mpi/distributed_mpqp.h"
#include "empc/regions/table_io.h"
#include "protocol.h"

namespace empc::mpi {
namespace {

namespace bm = boost::mpi;
using offline::Job;
using offline::JobOutcome;
using offline::JobSet;

struct JobSetMessage {  // what a worker expands the job file from
  std::string text, origin, base_dir;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & text & origin & base_dir;
  }
};
struct JobMessage {
  int index = 0;
  std::string input_hash;  // the worker checks it expanded the same job
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & index & input_hash;
  }
};
struct JobResult {
  int index = 0;
  bool ok = false;
  std::string error;  // one line, when !ok
  std::string bytes;  // the serialised table, when ok
  double seconds = 0;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & index & ok & error & bytes & seconds;
  }
};

std::string Join(const std::string& dir, const std::string& file) {
  return (std::filesystem::path(dir) / file).string();
}

}  // namespace

namespace internal {

bool ServeJobs(const bm::communicator& world, bm::packed_iarchive& first) {
  JobSetMessage m;
  first >> m;
  JobSet set;
  std::string expand_error;
  try {
    set = offline::ExpandJobFile(m.text, m.origin, m.base_dir);
  } catch (const std::exception& e) {
    expand_error = e.what();  // reported with every job this rank is given
  }
  for (;;) {
    bm::packed_iarchive in(world);
    const bm::status st = WaitFromMaster(world, in);
    if (st.tag() == kEndJobs) return true;
    if (st.tag() == kQuit) return false;  // the master gave up
    if (st.tag() != kJob) throw std::runtime_error("empc-mpi worker: unexpected message tag " + std::to_string(st.tag()));
    JobMessage jm;
    in >> jm;
    JobResult r;
    r.index = jm.index;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      if (!expand_error.empty()) throw std::runtime_error("rank " + std::to_string(world.rank()) + ": " + expand_error);
      if (jm.index < 0 || jm.index >= static_cast<int>(set.jobs.size()) ||
          set.jobs[jm.index].input_hash != jm.input_hash)
        throw std::runtime_error("rank " + std::to_string(world.rank()) +
                                 " expanded the job file differently (input hash)");
      const Job& job = set.jobs[jm.index];
      r.bytes = regions::SerializeTable(offline::BuildJob(job), job.format);
      r.ok = true;
    } catch (const std::exception& e) {
      r.error = (jm.index >= 0 && jm.index < static_cast<int>(set.jobs.size()) ? set.jobs[jm.index].name + ": " : "") +
                e.what();
    }
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    bm::packed_oarchive out(world);
    out << r;
    world.send(0, kResult, out);
  }
}

}  // namespace internal

std::vector<JobOutcome> RunJobsDistributed(const bm::communicator& world, const std::string& job_file,
                                           const JobSet& set, const std::string& dir,
                                           const offline::RunJobsOptions& o) {
  using internal::kEndJobs;
  using internal::kJob;
  using internal::kJobSet;
  using internal::kResult;
  if (world.rank() != 0) throw std::logic_error("RunJobsDistributed: call on rank 0 only");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw bundle::BundleError("cannot create bundle directory '" + dir + "'");
  const std::size_t n = set.jobs.size();
  std::vector<JobOutcome> outcomes(n);
  std::vector<bool> done(n, false);
  std::mutex mu;  // outcomes, done, manifest, on_done (main thread and the local builder)
  auto record = [&](std::size_t i, JobOutcome&& r) {
    std::lock_guard<std::mutex> lock(mu);
    outcomes[i] = std::move(r);
    done[i] = true;
    if (outcomes[i].status == JobOutcome::Status::kBuilt) {
      std::vector<bundle::ManifestEntry> entries;
      for (std::size_t k = 0; k < n; ++k)
        if (done[k] && outcomes[k].status != JobOutcome::Status::kFailed) entries.push_back(outcomes[k].entry);
      try {
        bundle::WriteManifest(offline::MakeManifest(set, entries), dir);
      } catch (const std::exception&) {
        // rewritten after the last job (which then throws)
      }
    }
    if (o.on_done) o.on_done(i, outcomes[i]);
  };

  // Finished jobs (their table carries the input hash) are skipped.
  std::vector<int> pending;
  for (std::size_t i = 0; i < n; ++i) {
    JobOutcome r;
    try {
      r.entry = offline::DescribeFinishedJob(set.jobs[i], dir);
      r.status = JobOutcome::Status::kSkipped;
      record(i, std::move(r));
    } catch (const std::exception&) {
      pending.push_back(static_cast<int>(i));
    }
  }
  std::atomic<std::size_t> next{0};  // into pending, shared with the local builder

  // The workers expand the same job file.
  JobSetMessage m;
  m.text = bundle::ReadFileBytes(job_file);
  m.origin = job_file;
  m.base_dir = std::filesystem::path(job_file).parent_path().string();
  for (int r = 1; r < world.size(); ++r) {
    bm::packed_oarchive out(world);
    out << m;
    world.send(r, kJobSet, out);
  }

  // Rank 0 builds jobs too, on a thread (no MPI calls there).
  std::thread local([&] {
    for (std::size_t k = next++; k < pending.size(); k = next++)
      record(pending[k], offline::RunJob(set.jobs[pending[k]], dir));
  });
  struct Joiner {
    std::thread& t;
    ~Joiner() {
      if (t.joinable()) t.join();
    }
  } joiner{local};

  std::vector<int> running(world.size(), -1);  // job index per rank, -1 idle
  auto give = [&](int rank) {
    const std::size_t k = next++;
    if (k >= pending.size()) return false;
    JobMessage jm{pending[k], set.jobs[pending[k]].input_hash};
    bm::packed_oarchive out(world);
    out << jm;
    world.send(rank, kJob, out);
    running[rank] = pending[k];
    return true;
  };
  int busy = 0;
  for (int r = 1; r < world.size(); ++r) busy += give(r);
  while (busy > 0) {
    auto st = world.iprobe(bm::any_source, kResult);
    if (!st) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));  // jobs take seconds
      continue;
    }
    bm::packed_iarchive in(world);
    world.recv(st->source(), kResult, in);
    JobResult res;
    in >> res;
    const int src = st->source();
    --busy;
    JobOutcome out;
    out.seconds = res.seconds;
    const int i = running[src];
    running[src] = -1;
    if (res.index != i) throw std::runtime_error("empc-mpi: rank " + std::to_string(src) + " answered the wrong job");
    const Job& job = set.jobs[i];
    if (res.ok) {
      try {
        bundle::WriteFileAtomic(Join(dir, job.file), res.bytes);
        out.entry = offline::DescribeFinishedJob(job, dir);
        out.status = JobOutcome::Status::kBuilt;
      } catch (const std::exception& e) {
        out.status = JobOutcome::Status::kFailed;
        out.error = job.name + ": " + e.what();
      }
    } else {
      out.status = JobOutcome::Status::kFailed;
      out.error = res.error;
    }
    record(i, std::move(out));
    busy += give(src);
  }
  for (int r = 1; r < world.size(); ++r) world.send(r, kEndJobs);
  local.join();
  std::vector<bundle::ManifestEntry> entries;
  for (const JobOutcome& r : outcomes)
    if (r.status != JobOutcome::Status::kFailed) entries.push_back(r.entry);
  bundle::WriteManifest(offline::MakeManifest(set, entries), dir);
  return outcomes;
}

}  // namespace empc::mpi
