// SPDX-License-Identifier: MIT
#include "empc/offline/build_jobs.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

namespace empc::offline {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::string& field, const std::string& why) {
  throw JobFileError("jobs." + field + ": " + why);
}

void OnlyKeys(const json& j, const std::string& where, const std::set<std::string>& allowed) {
  if (!j.is_object()) Fail(where, "must be an object");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!allowed.count(it.key())) Fail(where.empty() ? it.key() : where + "." + it.key(), "unknown field");
}

double Finite(const json& v, const std::string& field) {
  if (!v.is_number()) Fail(field, "must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(field, "must be finite");
  return d;
}

// A list of numbers, or a range {"from", "to", "step"} expanded as
// from + i step (i = 0..n, from the integer i), rounded to 1e-12 so that
// decimal grids give their decimal values (-0.8 + 7 * 0.2 -> 0.6).
std::vector<double> Values(const json& v, const std::string& field) {
  std::vector<double> out;
  if (v.is_number()) {
    out.push_back(Finite(v, field));
  } else if (v.is_array()) {
    if (v.empty()) Fail(field, "must not be empty");
    for (std::size_t i = 0; i < v.size(); ++i) out.push_back(Finite(v[i], field + "[" + std::to_string(i) + "]"));
  } else if (v.is_object()) {
    OnlyKeys(v, field, {"from", "to", "step"});
    for (const char* k : {"from", "to", "step"})
      if (!v.contains(k)) Fail(field + "." + k, "missing required field");
    const double from = Finite(v["from"], field + ".from"), to = Finite(v["to"], field + ".to"),
                 step = Finite(v["step"], field + ".step");
    if (!(step > 0)) Fail(field + ".step", "must be > 0");
    if (to < from) Fail(field, "to must not be below from");
    const double count = (to - from) / step;
    const long n = std::lround(count);
    if (std::abs(count - static_cast<double>(n)) > 1e-9 * std::max(1.0, count))
      Fail(field, "step must divide to - from into an integer number of steps");
    if (n > 1000) Fail(field, "more than 1001 values");
    for (long i = 0; i <= n; ++i) out.push_back(std::round((from + static_cast<double>(i) * step) * 1e12) / 1e12);
  } else {
    Fail(field, "must be a number, an array of numbers or {\"from\", \"to\", \"step\"}");
  }
  std::set<double> seen;
  for (double x : out)
    if (!seen.insert(x).second) Fail(field, "lists a value twice");
  return out;
}

std::string SafeName(const std::string& s, const std::string& field) {
  if (s.empty() || s.size() > 64) Fail(field, "must be 1..64 characters");
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'))
      Fail(field, "may contain only letters, digits, '-', '_' and '.'");
  return s;
}

std::string NameOf(const json& v, const std::string& field) {
  if (!v.contains("name")) Fail(field + ".name", "missing required field");
  if (!v["name"].is_string()) Fail(field + ".name", "must be a string");
  return SafeName(v["name"].get<std::string>(), field + ".name");
}

struct ConstraintSet {
  std::string name;
  bool keep = false;  ///< the base scenario's own output constraints
  json constraints;   ///< replacement output_constraints (when !keep)
};

struct WeightSet {
  std::string name;
  json Q, R;  ///< null: the base scenario's
};

std::string ReadFile(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw JobFileError("cannot open " + what + " '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Shifts a reference signal (scenario JSON) by `by` (reference "relative").
void ShiftReference(json& r, double by, const std::string& field) {
  if (!r.is_object() || !r.contains("type")) Fail(field, "base scenario reference has no type");
  const json type = r["type"];
  if (type == "constant") {
    r["value"] = r.value("value", 0.0) + by;
  } else if (type == "square") {
    r["offset"] = r.value("offset", 0.0) + by;
  } else if (type == "steps" && r.contains("values") && r["values"].is_array()) {
    for (auto& v : r["values"])
      if (v.is_number()) v = v.get<double>() + by;
  } else {
    Fail(field, "cannot shift this reference type");
  }
}

std::string Hex16(std::uint64_t h) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

const char* FormatName(regions::ArchiveKind k) {
  switch (k) {
    case regions::ArchiveKind::kBinary: return "binary";
    case regions::ArchiveKind::kXml: return "xml";
    case regions::ArchiveKind::kText: return "text";
  }
  return "binary";
}

std::string Join(const std::string& dir, const std::string& file) {
  return dir.empty() || dir.back() == '/' ? dir + file : dir + "/" + file;
}

std::string HashMarker(const Job& job) { return "input_hash=" + job.input_hash; }

bundle::ManifestEntry EntryOf(const Job& job, const std::string& bytes, const regions::Table& t) {
  bundle::ManifestEntry e;
  e.name = job.name;
  e.file = job.file;
  e.scenario = job.base_scenario;
  e.pitch = job.pitch;
  e.yaw = job.yaw;
  e.constraint_set = job.constraint_set;
  e.horizon = job.horizon;
  e.weights = job.weights;
  e.format = FormatName(job.format);
  e.table_format_version = regions::kTableFormatVersion;
  e.tool_version = t.tool_version;
  e.input_hash = job.input_hash;
  e.checksum = bundle::FileChecksum(bytes);
  e.bytes = bytes.size();
  e.regions = t.num_regions();
  e.complete = t.complete;
  return e;
}

}  // namespace

const char* ToString(JobOutcome::Status s) noexcept {
  switch (s) {
    case JobOutcome::Status::kBuilt: return "built";
    case JobOutcome::Status::kSkipped: return "skipped";
    case JobOutcome::Status::kFailed: return "failed";
  }
  return "?";
}

JobSet ExpandJobFile(const std::string& text, const std::string& origin, const std::string& base_dir) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw JobFileError("jobs (" + origin + "): not valid JSON: " + e.what());
  }
  try {
    OnlyKeys(j, "", {"name", "description", "scenario", "grid", "reference", "budget", "table"});
    JobSet set;
    set.origin = origin;
    if (!j.contains("name") || !j["name"].is_string()) Fail("name", "missing or not a string");
    set.name = SafeName(j["name"].get<std::string>(), "name");

    // Base scenario: embedded name, file (relative to the job file) or inline object.
    if (!j.contains("scenario")) Fail("scenario", "missing required field");
    const json& sc = j["scenario"];
    std::string base_text, base_origin;
    if (sc.is_string()) {
      const std::string s = sc.get<std::string>();
      const std::vector<std::string> names = EmbeddedScenarioNames();
      if (std::find(names.begin(), names.end(), s) != names.end()) {
        base_text = EmbeddedScenarioText(s);
        base_origin = s;
      } else {
        const std::filesystem::path p(s);
        base_origin = (p.is_absolute() || base_dir.empty()) ? s : (std::filesystem::path(base_dir) / p).string();
        base_text = ReadFile(base_origin, "scenario");
      }
    } else if (sc.is_object()) {
      base_text = sc.dump();
      base_origin = origin + " (inline scenario)";
    } else {
      Fail("scenario", "must be a scenario name, a file path or a scenario object");
    }
    const Scenario base = ParseScenario(base_text, base_origin);  // validates the base
    const json base_json = json::parse(base_text);

    const json grid = j.contains("grid") ? j["grid"] : json::object();
    OnlyKeys(grid, "grid", {"pitch", "yaw", "constraint_sets", "weights", "horizon"});
    const std::vector<double> pitches =
        grid.contains("pitch") ? Values(grid["pitch"], "grid.pitch") : std::vector<double>{base.mpc.pitch_e};
    const std::vector<double> yaws =
        grid.contains("yaw") ? Values(grid["yaw"], "grid.yaw") : std::vector<double>{base.mpc.yaw_e};
    std::vector<int> horizons;
    if (grid.contains("horizon")) {
      const json& h = grid["horizon"];
      const json list = h.is_array() ? h : json::array({h});
      if (list.empty()) Fail("grid.horizon", "must not be empty");
      for (std::size_t i = 0; i < list.size(); ++i) {
        if (!list[i].is_number_integer() || list[i].get<long>() < 1 || list[i].get<long>() > 500)
          Fail("grid.horizon[" + std::to_string(i) + "]", "must be an integer in [1, 500]");
        horizons.push_back(list[i].get<int>());
      }
    } else {
      horizons.push_back(base.mpc.horizon);
    }
    std::vector<ConstraintSet> csets;
    if (grid.contains("constraint_sets")) {
      const json& cs = grid["constraint_sets"];
      if (!cs.is_array() || cs.empty()) Fail("grid.constraint_sets", "must be a non-empty array");
      for (std::size_t i = 0; i < cs.size(); ++i) {
        const std::string w = "grid.constraint_sets[" + std::to_string(i) + "]";
        ConstraintSet c;
        if (cs[i] == "none") {
          c.name = "none";
          c.constraints = json::array();
        } else if (cs[i] == "scenario") {
          c.name = "scenario";
          c.keep = true;
        } else if (cs[i].is_object()) {
          OnlyKeys(cs[i], w, {"name", "output_constraints"});
          c.name = NameOf(cs[i], w);
          if (!cs[i].contains("output_constraints") || !cs[i]["output_constraints"].is_array())
            Fail(w + ".output_constraints", "must be an array (scenario format)");
          c.constraints = cs[i]["output_constraints"];
        } else {
          Fail(w, "must be \"none\", \"scenario\" or {\"name\", \"output_constraints\"}");
        }
        csets.push_back(std::move(c));
      }
    } else {
      csets.push_back({"scenario", true, json()});
    }
    std::vector<WeightSet> wsets;
    if (grid.contains("weights")) {
      const json& ws = grid["weights"];
      if (!ws.is_array() || ws.empty()) Fail("grid.weights", "must be a non-empty array");
      for (std::size_t i = 0; i < ws.size(); ++i) {
        const std::string w = "grid.weights[" + std::to_string(i) + "]";
        OnlyKeys(ws[i], w, {"name", "Q", "R"});
        WeightSet s;
        s.name = NameOf(ws[i], w);
        if (ws[i].contains("Q")) s.Q = ws[i]["Q"];
        if (ws[i].contains("R")) s.R = ws[i]["R"];
        wsets.push_back(std::move(s));
      }
    } else {
      wsets.push_back({"base", json(), json()});  // the base scenario's Q and R
    }
    {
      std::set<std::string> seen;
      for (const auto& c : csets)
        if (!seen.insert(c.name).second) Fail("grid.constraint_sets", "name '" + c.name + "' used twice");
    }
    {
      std::set<std::string> seen;
      for (const auto& w : wsets)
        if (!seen.insert(w.name).second) Fail("grid.weights", "name '" + w.name + "' used twice");
    }

    bool relative = false;
    if (j.contains("reference")) {
      if (j["reference"] == "relative") relative = true;
      else if (j["reference"] != "absolute") Fail("reference", "must be \"absolute\" or \"relative\"");
    }
    int max_regions = kDefaultMaxRegions;
    if (j.contains("budget")) {
      OnlyKeys(j["budget"], "budget", {"max_regions"});
      if (j["budget"].contains("max_regions")) {
        const json& m = j["budget"]["max_regions"];
        if (!m.is_number_integer() || m.get<long>() < 1 || m.get<long>() > 100000000)
          Fail("budget.max_regions", "must be an integer in [1, 1e8]");
        max_regions = m.get<int>();
      }
    }
    bool full_optimiser = false, seeds = true;
    regions::ArchiveKind format = regions::ArchiveKind::kBinary;
    if (j.contains("table")) {
      const json& t = j["table"];
      OnlyKeys(t, "table", {"full_optimiser", "seed_with_trajectory", "format"});
      if (t.contains("full_optimiser")) {
        if (!t["full_optimiser"].is_boolean()) Fail("table.full_optimiser", "must be true or false");
        full_optimiser = t["full_optimiser"].get<bool>();
      }
      if (t.contains("seed_with_trajectory")) {
        if (!t["seed_with_trajectory"].is_boolean()) Fail("table.seed_with_trajectory", "must be true or false");
        seeds = t["seed_with_trajectory"].get<bool>();
      }
      if (t.contains("format")) {
        if (t["format"] == "binary") format = regions::ArchiveKind::kBinary;
        else if (t["format"] == "xml") format = regions::ArchiveKind::kXml;
        else if (t["format"] == "text") format = regions::ArchiveKind::kText;
        else Fail("table.format", "must be binary, xml or text");
      }
    }

    // Expansion order: pitch, yaw, constraint set, weights, horizon (last fastest).
    for (double pitch : pitches)
      for (double yaw : yaws)
        for (const ConstraintSet& cs : csets)
          for (const WeightSet& ws : wsets)
            for (int N : horizons) {
              char point[64];
              std::snprintf(point, sizeof point, "p%+.3f-y%+.3f", pitch, yaw);
              Job job;
              job.name = set.name + "-" + point + "-" + cs.name + "-" + ws.name + "-N" + std::to_string(N);
              job.file = job.name + ".empc";
              job.base_scenario = base.name;
              job.pitch = pitch;
              job.yaw = yaw;
              job.constraint_set = cs.name;
              job.weights = ws.name;
              job.horizon = N;
              json s = base_json;
              s["name"] = job.name;
              s["linearization"] = {{"pitch", pitch}, {"yaw", yaw}};
              s["horizon"] = N;
              if (!cs.keep) s["output_constraints"] = cs.constraints;
              if (!ws.Q.is_null()) s["Q"] = ws.Q;
              if (!ws.R.is_null()) s["R"] = ws.R;
              if (relative) {
                ShiftReference(s["reference"]["pitch"], pitch, "reference (base scenario's reference.pitch)");
                ShiftReference(s["reference"]["yaw"], yaw, "reference (base scenario's reference.yaw)");
              }
              const std::string scenario_text = s.dump();
              try {
                job.scenario = ParseScenario(scenario_text, origin + ": job " + job.name);
              } catch (const ScenarioError& e) {
                throw ScenarioError("jobs (" + origin + "): job " + job.name + ": " + e.what());
              }
              job.options.horizon = N;
              job.options.mpqp.max_regions = max_regions;
              job.options.mpqp.max_seconds = 1e9;  // count budget only: deterministic
              job.options.mpqp.threads = 1;
              job.options.mpqp.progress = false;
              job.options.table.full_optimiser = full_optimiser;
              job.options.table.threads = 1;
              job.options.seed_with_trajectory = seeds;
              job.format = format;
              const json canonical = {
                  {"scenario", json::parse(scenario_text)},
                  {"budget", {{"max_regions", max_regions}}},
                  {"table", {{"full_optimiser", full_optimiser}, {"seed_with_trajectory", seeds}}},
                  {"format", FormatName(format)},
                  {"table_format_version", regions::kTableFormatVersion},
                  {"tool_version", ToolVersion()}};
              job.canonical = canonical.dump();
              job.input_hash = Hex16(regions::Fnv1a64(job.canonical.data(), job.canonical.size()));
              set.jobs.push_back(std::move(job));
            }
    std::set<std::string> names;
    for (const Job& job : set.jobs)
      if (!names.insert(job.name).second) Fail("grid", "two jobs are both named '" + job.name + "'");
    return set;
  } catch (const json::exception& e) {
    throw JobFileError("jobs (" + origin + "): " + e.what());
  }
}

JobSet LoadJobFile(const std::string& path) {
  const std::string text = ReadFile(path, "job file");
  return ExpandJobFile(text, path, std::filesystem::path(path).parent_path().string());
}

regions::Table BuildJob(const Job& job, TableBuildReport* report) {
  TableBuildReport rep;
  regions::Table t = BuildScenarioTable(job.scenario, job.options, &rep);
  // No timings here: the file must depend only on the job's inputs.
  std::ostringstream info;
  info << "job " << job.name << ", " << HashMarker(job) << ", N " << job.horizon << ", "
       << rep.mpqp.regions << " regions (" << rep.mpqp.stop_reason << "), trajectory coverage "
       << rep.trajectory_covered << "/" << rep.trajectory_points;
  t.build_info = info.str();
  if (report) *report = rep;
  return t;
}

bundle::ManifestEntry DescribeFinishedJob(const Job& job, const std::string& dir) {
  const std::string path = Join(dir, job.file);
  const std::string bytes = bundle::ReadFileBytes(path);
  const regions::Table t = regions::DeserializeTable(bytes, path);
  if (t.build_info.find(HashMarker(job)) == std::string::npos)
    throw bundle::BundleError(path + ": built from other inputs (input hash differs)");
  return EntryOf(job, bytes, t);
}

bool JobIsFinished(const Job& job, const std::string& dir) {
  try {
    DescribeFinishedJob(job, dir);
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

JobOutcome RunJob(const Job& job, const std::string& dir) {
  JobOutcome out;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    try {
      out.entry = DescribeFinishedJob(job, dir);
      out.status = JobOutcome::Status::kSkipped;
      return out;
    } catch (const std::exception&) {
      // not finished (absent, stale inputs or damaged): build it
    }
    const regions::Table t = BuildJob(job, &out.report);
    const std::string bytes = regions::SerializeTable(t, job.format);
    bundle::WriteFileAtomic(Join(dir, job.file), bytes);
    out.entry = EntryOf(job, bytes, t);
    out.status = JobOutcome::Status::kBuilt;
  } catch (const std::exception& e) {
    out.status = JobOutcome::Status::kFailed;
    out.error = job.name + ": " + e.what();
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

bundle::Manifest MakeManifest(const JobSet& set, const std::vector<bundle::ManifestEntry>& entries) {
  std::map<std::string, const bundle::ManifestEntry*> by_name;
  for (const bundle::ManifestEntry& e : entries) by_name[e.name] = &e;
  bundle::Manifest m;
  m.name = set.name;
  m.tool_version = ToolVersion();
  for (const Job& job : set.jobs)
    if (auto it = by_name.find(job.name); it != by_name.end()) m.tables.push_back(*it->second);
  return m;
}

std::vector<JobOutcome> RunJobs(const JobSet& set, const std::string& dir, const RunJobsOptions& o) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw bundle::BundleError("cannot create bundle directory '" + dir + "'");
  std::vector<JobOutcome> outcomes(set.jobs.size());
  std::vector<bool> done(set.jobs.size(), false);
  std::mutex mu;
  std::atomic<std::size_t> next{0};
  auto record = [&](std::size_t i, JobOutcome&& r) {
    std::lock_guard<std::mutex> lock(mu);
    outcomes[i] = std::move(r);
    done[i] = true;
    std::vector<bundle::ManifestEntry> entries;
    for (std::size_t k = 0; k < outcomes.size(); ++k)
      if (done[k] && outcomes[k].status != JobOutcome::Status::kFailed) entries.push_back(outcomes[k].entry);
    if (outcomes[i].status == JobOutcome::Status::kBuilt) {
      try {
        bundle::WriteManifest(MakeManifest(set, entries), dir);
      } catch (const std::exception&) {
        // retried after the last job (which then throws)
      }
    }
    if (o.on_done) o.on_done(i, outcomes[i]);
  };
  auto worker = [&] {
    for (std::size_t i = next++; i < set.jobs.size(); i = next++) record(i, RunJob(set.jobs[i], dir));
  };
  const int threads = std::max(1, std::min<int>(o.threads, static_cast<int>(set.jobs.size())));
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  std::vector<bundle::ManifestEntry> entries;
  for (const JobOutcome& r : outcomes)
    if (r.status != JobOutcome::Status::kFailed) entries.push_back(r.entry);
  bundle::WriteManifest(MakeManifest(set, entries), dir);
  return outcomes;
}

}  // namespace empc::offline
