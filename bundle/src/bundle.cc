// SPDX-License-Identifier: MIT
#include "empc/bundle/bundle.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "empc/regions/table_io.h"

namespace empc::bundle {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::string& origin, const std::string& field, const std::string& why) {
  throw BundleError(origin + ": " + field + ": " + why);
}

const json& Field(const json& j, const std::string& origin, const std::string& where,
                  const char* key) {
  if (!j.contains(key)) Fail(origin, where + key, "missing required field");
  return j.at(key);
}

std::string String(const json& j, const std::string& origin, const std::string& where, const char* key) {
  const json& v = Field(j, origin, where, key);
  if (!v.is_string()) Fail(origin, where + key, "must be a string");
  return v.get<std::string>();
}

double Number(const json& j, const std::string& origin, const std::string& where, const char* key) {
  const json& v = Field(j, origin, where, key);
  if (!v.is_number()) Fail(origin, where + key, "must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(origin, where + key, "must be finite");
  return d;
}

long Integer(const json& j, const std::string& origin, const std::string& where, const char* key,
             long min, long max) {
  const json& v = Field(j, origin, where, key);
  if (!v.is_number_integer()) Fail(origin, where + key, "must be an integer");
  const long x = v.get<long>();
  if (x < min || x > max)
    Fail(origin, where + key, "must be in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
  return x;
}

bool IsHex(const std::string& s, std::size_t digits) {
  if (s.size() != digits) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

std::string Join(const std::string& dir, const std::string& file) {
  return dir.empty() || dir.back() == '/' ? dir + file : dir + "/" + file;
}

}  // namespace

std::string FileChecksum(const std::string& bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx",
                static_cast<unsigned long long>(regions::Fnv1a64(bytes.data(), bytes.size())));
  return buf;
}

std::string ReadFileBytes(const std::string& path) {
  // Only regular files (a FIFO or device would block or never end).
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    if (std::filesystem::exists(path, ec)) throw BundleError("'" + path + "' is not a regular file");
    throw BundleError("cannot open '" + path + "'");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BundleError("cannot open '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw BundleError("cannot read '" + path + "'");
  return ss.str();
}

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  try {
    regions::WriteFileAtomically(path, bytes);
  } catch (const regions::TableFileError& e) {
    throw BundleError(e.what());
  }
}

Manifest ParseManifest(const std::string& text, const std::string& origin) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception&) {
    throw BundleError(origin + ": not valid JSON");
  }
  if (!j.is_object()) throw BundleError(origin + ": expected a JSON object");
  if (String(j, origin, "", "format") != kManifestFormat)
    Fail(origin, "format", std::string("must be \"") + kManifestFormat + "\"");
  const long version = Integer(j, origin, "", "version", 1, 1000000);
  if (version > kManifestVersion)
    Fail(origin, "version", std::to_string(version) + " is newer than this build supports (" +
                                std::to_string(kManifestVersion) + ")");
  Manifest m;
  m.name = String(j, origin, "", "name");
  m.tool_version = String(j, origin, "", "tool_version");
  const json& tables = Field(j, origin, "", "tables");
  if (!tables.is_array()) Fail(origin, "tables", "must be an array");
  for (std::size_t i = 0; i < tables.size(); ++i) {
    const json& t = tables[i];
    const std::string w = "tables[" + std::to_string(i) + "].";
    if (!t.is_object()) Fail(origin, w.substr(0, w.size() - 1), "must be an object");
    ManifestEntry e;
    e.name = String(t, origin, w, "name");
    e.file = String(t, origin, w, "file");
    if (e.file.empty() || e.file.find('/') != std::string::npos || e.file == "." || e.file == "..")
      Fail(origin, w + "file", "must be a plain file name inside the bundle");
    e.scenario = String(t, origin, w, "scenario");
    const json& lin = Field(t, origin, w, "linearization");
    if (!lin.is_object()) Fail(origin, w + "linearization", "must be an object");
    e.pitch = Number(lin, origin, w + "linearization.", "pitch");
    e.yaw = Number(lin, origin, w + "linearization.", "yaw");
    e.constraint_set = String(t, origin, w, "constraint_set");
    e.horizon = static_cast<int>(Integer(t, origin, w, "horizon", 1, 500));
    e.weights = String(t, origin, w, "weights");
    e.format = String(t, origin, w, "format");
    if (e.format != "binary" && e.format != "xml" && e.format != "text")
      Fail(origin, w + "format", "must be binary, xml or text");
    e.table_format_version =
        static_cast<std::uint32_t>(Integer(t, origin, w, "table_format_version", 1, 1000000));
    e.tool_version = String(t, origin, w, "tool_version");
    e.input_hash = String(t, origin, w, "input_hash");
    if (!IsHex(e.input_hash, 16)) Fail(origin, w + "input_hash", "must be 16 lower-case hex digits");
    e.checksum = String(t, origin, w, "checksum");
    if (e.checksum.rfind("fnv1a64:", 0) != 0 || !IsHex(e.checksum.substr(8), 16))
      Fail(origin, w + "checksum", "must be \"fnv1a64:\" and 16 lower-case hex digits");
    e.bytes = static_cast<std::uint64_t>(
        Integer(t, origin, w, "bytes", 0, std::numeric_limits<long>::max()));
    e.regions = Integer(t, origin, w, "regions", 0, std::numeric_limits<long>::max());
    const json& c = Field(t, origin, w, "complete");
    if (!c.is_boolean()) Fail(origin, w + "complete", "must be true or false");
    e.complete = c.get<bool>();
    m.tables.push_back(std::move(e));
  }
  return m;
}

std::string ManifestToJson(const Manifest& m) {
  json tables = json::array();
  for (const ManifestEntry& e : m.tables)
    tables.push_back({{"name", e.name},
                      {"file", e.file},
                      {"scenario", e.scenario},
                      {"linearization", {{"pitch", e.pitch}, {"yaw", e.yaw}}},
                      {"constraint_set", e.constraint_set},
                      {"horizon", e.horizon},
                      {"weights", e.weights},
                      {"format", e.format},
                      {"table_format_version", e.table_format_version},
                      {"tool_version", e.tool_version},
                      {"input_hash", e.input_hash},
                      {"checksum", e.checksum},
                      {"bytes", e.bytes},
                      {"regions", e.regions},
                      {"complete", e.complete}});
  const json j = {{"format", kManifestFormat},
                  {"version", kManifestVersion},
                  {"name", m.name},
                  {"tool_version", m.tool_version},
                  {"tables", tables}};
  return j.dump(2) + "\n";
}

void WriteManifest(const Manifest& m, const std::string& dir) {
  WriteFileAtomic(Join(dir, kManifestName), ManifestToJson(m));
}

Manifest ReadManifest(const std::string& dir) {
  const std::string path = Join(dir, kManifestName);
  return ParseManifest(ReadFileBytes(path), path);
}

namespace {

// Problems of one table file against its manifest entry (appended to out);
// the loaded table when sound.
bool CheckTable(const std::string& dir, const ManifestEntry& e, std::vector<std::string>* out,
                regions::Table* loaded) {
  const std::string path = Join(dir, e.file);
  std::string bytes;
  try {
    bytes = ReadFileBytes(path);
  } catch (const BundleError& err) {
    out->push_back(e.file + ": missing or unreadable table file (manifest entry '" + e.name + "': " +
                   err.what() + ")");
    return false;
  }
  bool ok = true;
  if (bytes.size() != e.bytes) {
    out->push_back(e.file + ": size " + std::to_string(bytes.size()) + " bytes, manifest says " +
                   std::to_string(e.bytes));
    ok = false;
  }
  const std::string sum = FileChecksum(bytes);
  if (sum != e.checksum) {
    out->push_back(e.file + ": checksum " + sum + " does not match the manifest's " + e.checksum);
    ok = false;
  }
  regions::Table t;
  try {
    t = regions::DeserializeTable(bytes, path);
  } catch (const regions::TableFileError& err) {
    out->push_back(e.file + ": does not load (" + regions::ToString(err.kind) + "): " + err.what());
    return false;
  }
  if (!t.is_mpc) {
    out->push_back(e.file + ": not an MPC table (no controller data)");
    return false;
  }
  const regions::ControllerData& d = t.controller;
  if (d.horizon != e.horizon) {
    out->push_back(e.file + ": horizon " + std::to_string(d.horizon) + ", manifest says " +
                   std::to_string(e.horizon));
    ok = false;
  }
  if (d.y_e.size() != 2 || std::abs(d.y_e[0] - e.pitch) > 1e-12 || std::abs(d.y_e[1] - e.yaw) > 1e-12) {
    out->push_back(e.file + ": linearisation point differs from the manifest's (pitch " +
                   std::to_string(e.pitch) + ", yaw " + std::to_string(e.yaw) + ")");
    ok = false;
  }
  if (t.num_regions() != e.regions) {
    out->push_back(e.file + ": " + std::to_string(t.num_regions()) + " regions, manifest says " +
                   std::to_string(e.regions));
    ok = false;
  }
  if (ok && loaded) *loaded = std::move(t);
  return ok;
}

std::vector<std::string> Verify(const std::string& dir, Manifest* manifest,
                                std::vector<regions::Table>* tables) {
  std::vector<std::string> problems;
  Manifest m;
  try {
    m = ReadManifest(dir);
  } catch (const BundleError& e) {
    problems.push_back(e.what());
    return problems;
  }
  std::set<std::string> names, files;
  for (const ManifestEntry& e : m.tables) {
    if (!names.insert(e.name).second) problems.push_back(e.file + ": duplicate table name '" + e.name + "'");
    if (!files.insert(e.file).second) problems.push_back(e.file + ": listed twice in the manifest");
  }
  if (m.tables.empty()) problems.push_back(std::string(kManifestName) + ": lists no tables");
  if (tables) tables->assign(m.tables.size(), regions::Table{});
  for (std::size_t i = 0; i < m.tables.size(); ++i)
    CheckTable(dir, m.tables[i], &problems, tables ? &(*tables)[i] : nullptr);
  if (manifest) *manifest = std::move(m);
  return problems;
}

}  // namespace

std::vector<std::string> VerifyBundle(const std::string& dir) { return Verify(dir, nullptr, nullptr); }

Bundle Bundle::Load(const std::string& dir) {
  Bundle b;
  b.dir_ = dir;
  const std::vector<std::string> problems = Verify(dir, &b.manifest_, &b.tables_);
  if (!problems.empty())
    throw BundleError("bundle " + dir + ": " + problems.front() +
                      (problems.size() > 1 ? " (and " + std::to_string(problems.size() - 1) + " more)" : ""));
  return b;
}

std::vector<std::string> Bundle::ConstraintSets() const {
  std::vector<std::string> out;
  for (const ManifestEntry& e : manifest_.tables)
    if (std::find(out.begin(), out.end(), e.constraint_set) == out.end()) out.push_back(e.constraint_set);
  return out;
}

std::vector<int> Bundle::TablesOf(const std::string& constraint_set) const {
  std::vector<int> out;
  for (int i = 0; i < size(); ++i)
    if (manifest_.tables[i].constraint_set == constraint_set) out.push_back(i);
  return out;
}

int Bundle::Select(const std::string& constraint_set, double pitch, double yaw) const {
  int best = -1;
  double best_dp = 0, best_dy = 0;
  for (int i = 0; i < size(); ++i) {
    const ManifestEntry& e = manifest_.tables[i];
    if (e.constraint_set != constraint_set) continue;
    const double dp = std::abs(e.pitch - pitch), dy = std::abs(e.yaw - yaw);
    if (best < 0 || dp < best_dp || (dp == best_dp && dy < best_dy)) {
      best = i;
      best_dp = dp;
      best_dy = dy;
    }
  }
  return best;
}

}  // namespace empc::bundle
