// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Table bundles (issue 6): a directory with manifest.json and one table
/// file per build job, as written by `empc build --jobs`. The manifest
/// (docs/formats.md) records per table its scenario, linearisation point,
/// constraint set, horizon, weights, file checksum (FNV-1a 64 of the whole
/// file), file format, tool version and the job's input hash.
///
/// This library is what the controller PC links to load a bundle: it needs
/// only empc::regions_io (table files) and nlohmann-json (the manifest), not
/// the offline toolchain.

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "empc/regions/table.h"

namespace empc::bundle {

inline constexpr const char* kManifestName = "manifest.json";
inline constexpr const char* kManifestFormat = "empc-bundle";
inline constexpr int kManifestVersion = 1;

/// Malformed manifest or a bundle that cannot be loaded (one-line message).
struct BundleError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ManifestEntry {
  std::string name;            ///< unique job name
  std::string file;            ///< table file, relative to the bundle directory
  std::string scenario;        ///< base scenario name
  double pitch = 0, yaw = 0;   ///< linearisation point [rad]
  std::string constraint_set;  ///< e.g. "none", "scenario"
  int horizon = 0;
  std::string weights;         ///< name of the weight set
  std::string format;          ///< "binary", "xml" or "text"
  std::uint32_t table_format_version = 0;
  std::string tool_version;
  std::string input_hash;      ///< 16 hex digits (build_jobs.h)
  std::string checksum;        ///< "fnv1a64:" + 16 hex digits of the file bytes
  std::uint64_t bytes = 0;     ///< file size
  long regions = 0;
  bool complete = false;
};

struct Manifest {
  std::string name;          ///< job-file name
  std::string tool_version;  ///< tool that wrote the manifest
  std::vector<ManifestEntry> tables;
};

/// Parses manifest JSON; throws BundleError naming the field.
Manifest ParseManifest(const std::string& text, const std::string& origin);
/// Canonical JSON text (sorted keys, 2-space indent, trailing newline).
std::string ManifestToJson(const Manifest& m);
/// Writes DIR/manifest.json atomically (temporary file, fsync, rename).
void WriteManifest(const Manifest& m, const std::string& dir);
Manifest ReadManifest(const std::string& dir);

/// "fnv1a64:" + 16 lower-case hex digits of FNV-1a 64 over `bytes`.
std::string FileChecksum(const std::string& bytes);
/// Whole file as bytes; throws BundleError if it cannot be read.
std::string ReadFileBytes(const std::string& path);
/// Writes `bytes` to PATH.tmp.<pid>.<n>, fsyncs, renames onto PATH (a reader
/// never sees a partial file; an interrupted write leaves only the
/// temporary, which loaders ignore). Throws BundleError.
void WriteFileAtomic(const std::string& path, const std::string& bytes);

/// Checks a bundle: the manifest parses, names and files are unique, every
/// table file exists, has the recorded size and checksum, loads (header
/// checksum + Table::Validate), is an MPC table whose horizon and
/// linearisation agree with the manifest. One line per problem ("FILE:
/// what"); empty when the bundle is sound.
std::vector<std::string> VerifyBundle(const std::string& dir);

/// A loaded bundle: every table verified and in memory.
class Bundle {
 public:
  /// Loads and verifies; throws BundleError with the first problem.
  static Bundle Load(const std::string& dir);

  const Manifest& manifest() const { return manifest_; }
  const std::string& directory() const { return dir_; }
  int size() const { return static_cast<int>(tables_.size()); }
  const regions::Table& table(int i) const { return tables_.at(i); }
  const ManifestEntry& entry(int i) const { return manifest_.tables.at(i); }

  /// Distinct constraint-set names, in manifest order.
  std::vector<std::string> ConstraintSets() const;
  /// Tables of a constraint set (indices), in manifest order.
  std::vector<int> TablesOf(const std::string& constraint_set) const;
  /// The table of `constraint_set` whose linearisation pitch is nearest to
  /// `pitch` (ties: nearest yaw, then the first in the manifest); -1 if the
  /// set has no table.
  int Select(const std::string& constraint_set, double pitch, double yaw = 0) const;

 private:
  std::string dir_;
  Manifest manifest_;
  std::vector<regions::Table> tables_;
};

}  // namespace empc::bundle
