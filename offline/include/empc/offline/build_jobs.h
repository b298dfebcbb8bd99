// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Build jobs (issue 6): a job file (JSON, docs/formats.md) expands a base
/// scenario over a grid of linearisation points x constraint sets x weights
/// x horizons into one Job per table. Each Job carries the full Scenario,
/// the table options and a canonical input hash: FNV-1a 64 of the canonical
/// JSON (sorted keys) of everything that determines the table — the
/// expanded scenario, the budget and table options, the file format, the
/// table format version and the tool version.
///
/// Determinism: a job's budget is a region count (never time), and each job
/// is solved single-threaded, so a table depends only on its Job; parallelism
/// is across jobs. The same job file gives bit-identical table files and
/// manifest whatever the thread count.
///
/// Resume: a job is finished when DIR/<job.file> loads and its build_info
/// carries the job's input hash; finished jobs are skipped. Tables and the
/// manifest are written to a temporary file and renamed, so an interrupted
/// run leaves only complete files (plus ignored *.tmp.* files).
///
/// API stability: ExpandJobFile / LoadJobFile / BuildJob / RunJob /
/// DescribeFinishedJob / RunJobs / MakeManifest are used by the MPI driver;
/// their signatures are kept stable.

#include <cstddef>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "empc/bundle/bundle.h"
#include "empc/offline/explicit_builder.h"
#include "empc/offline/scenario.h"
#include "empc/regions/table.h"
#include "empc/regions/table_io.h"

namespace empc::offline {

/// Malformed job file: the message names the field ("jobs.grid.pitch: ...").
struct JobFileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Job {
  std::string name;            ///< unique, file-name safe
  std::string file;            ///< table file name inside the bundle (name + ".empc")
  std::string base_scenario;   ///< base scenario name
  double pitch = 0, yaw = 0;   ///< linearisation point [rad]
  std::string constraint_set;  ///< constraint-set name
  std::string weights;         ///< weight-set name
  int horizon = 0;
  Scenario scenario;           ///< the expanded scenario (name == job name)
  ScenarioTableOptions options;///< budget (regions only), single-threaded, no progress
  regions::ArchiveKind format = regions::ArchiveKind::kBinary;
  std::string canonical;       ///< canonical JSON of the inputs (what is hashed)
  std::string input_hash;      ///< 16 lower-case hex digits
};

struct JobSet {
  std::string name;    ///< job file's "name"
  std::string origin;  ///< where it came from (for messages)
  std::vector<Job> jobs;
};

/// Expands job-file JSON text. Relative scenario paths are resolved against
/// `base_dir`. Throws JobFileError (or ScenarioError for a bad base or a
/// grid point whose scenario is invalid, e.g. u_e outside the bounds).
JobSet ExpandJobFile(const std::string& json_text, const std::string& origin,
                     const std::string& base_dir);
/// Reads and expands a job file (base_dir = the file's directory).
JobSet LoadJobFile(const std::string& path);

/// Builds the table of one job (deterministic; build_info records the job
/// name and input hash, no timings). Throws on solver set-up errors.
regions::Table BuildJob(const Job& job, TableBuildReport* report = nullptr);

/// True when DIR/job.file exists, loads and was built from job's inputs.
bool JobIsFinished(const Job& job, const std::string& dir);

struct JobOutcome {
  enum class Status { kBuilt, kSkipped, kFailed };
  Status status = Status::kFailed;
  std::string error;        ///< kFailed: one-line reason
  double seconds = 0;       ///< wall time of this job (0 when skipped)
  TableBuildReport report;  ///< kBuilt only
  bundle::ManifestEntry entry;  ///< kBuilt / kSkipped: the table's manifest entry
};
const char* ToString(JobOutcome::Status s) noexcept;

/// Runs one job into `dir` (must exist): skipped when finished, else built
/// and saved atomically. Never throws; failures are reported in the outcome.
JobOutcome RunJob(const Job& job, const std::string& dir);

/// Manifest entry of a finished job's table (loads it; throws BundleError
/// or TableFileError when it is not there or does not load).
bundle::ManifestEntry DescribeFinishedJob(const Job& job, const std::string& dir);

/// The bundle manifest of the given entries, in job order of `set`
/// (entries of jobs not in `set` are dropped; missing jobs are absent).
bundle::Manifest MakeManifest(const JobSet& set, const std::vector<bundle::ManifestEntry>& entries);

struct RunJobsOptions {
  int threads = 1;  ///< jobs run in parallel (each job single-threaded)
  /// Called (serialised, from the worker threads) after each job.
  std::function<void(std::size_t index, const JobOutcome&)> on_done;
};

/// Creates `dir` if needed, runs every job (parallel, resumable), rewrites
/// DIR/manifest.json after each finished job (atomically, so an interrupted
/// run leaves a manifest of what is done) and returns the outcomes in job
/// order.
std::vector<JobOutcome> RunJobs(const JobSet& set, const std::string& dir,
                                const RunJobsOptions& options = {});

}  // namespace empc::offline
