// SPDX-License-Identifier: MIT
// empc build --jobs FILE --out DIR  |  empc deploy verify BUNDLE — bundles.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>

#include "empc/bundle/bundle.h"
#include "empc/bundle/scheduled_controller.h"
#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/offline/build_jobs.h"
#include "empc/offline/metrics.h"
#include "empc/offline/simulation.h"
#include "empc/sim_output.h"
#include "empc/solver_hook.h"

extern char** environ;  // for posix_spawnp (POSIX)

namespace empc::cli {
namespace {

using nlohmann::json;

const char* kBuildJobsHelp =
    "usage: empc build --jobs FILE --out DIR [--threads T] [--dry-run] [--quiet] [--json]\n\n"
    "Expands the job file (docs/jobs.md: base scenario x linearisation points x\n"
    "constraint sets x weights x horizons, region-count budget) and builds one\n"
    "table per job into the bundle directory DIR, with DIR/manifest.json.\n"
    "Jobs run in parallel (--threads, default 1; each job is single-threaded),\n"
    "and a job whose table in DIR was built from the same inputs (input hash)\n"
    "is skipped, so an interrupted build resumes. Output is bit-identical\n"
    "whatever the thread count. --dry-run lists the jobs and their hashes.\n";

const char* kDeployHelp =
    "usage: empc deploy verify BUNDLE [--json]\n"
    "       empc deploy pack BUNDLE_DIR --out FILE.tar\n\n"
    "verify: checks a bundle (a directory, or a .tar made by pack): the manifest\n"
    "parses, every table file exists, has the recorded size and checksum, loads\n"
    "(header checksum, structural validation) and matches its manifest entry\n"
    "(horizon, linearisation, regions). One line per problem on stdout (or a\n"
    "JSON report with --json); exit 0 when sound, 1 otherwise.\n"
    "pack: verifies the directory, then writes manifest.json and the listed\n"
    "tables into one tar archive (Debian tar; written to a temporary file and\n"
    "renamed).\n";

// Runs `tar` with argv (no shell), its output discarded; returns the exit code.
int RunTar(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  std::vector<std::string> storage = args;
  storage.insert(storage.begin(), "tar");
  for (std::string& a : storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "tar", &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("cannot run tar (is it installed?)");
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) throw std::runtime_error("waiting for tar failed");
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

bool IsArchive(const std::string& path) {
  return std::filesystem::is_regular_file(path) && path.size() > 4 &&
         path.compare(path.size() - 4, 4, ".tar") == 0;
}

// Extracted copy of an archive in a fresh temporary directory (removed by
// the destructor).
struct Extracted {
  std::string dir;
  explicit Extracted(const std::string& archive) {
    std::string templ = (std::filesystem::temp_directory_path() / "empc_bundle_XXXXXX").string();
    if (!::mkdtemp(templ.data())) throw std::runtime_error("cannot create a temporary directory");
    dir = templ;
    if (RunTar({"-xf", archive, "-C", dir, "--no-same-owner", "--no-same-permissions"}) != 0) {
      std::filesystem::remove_all(dir);
      throw std::runtime_error(archive + ": not a readable tar archive");
    }
    // A bundle archive holds plain files only (no links, devices, directories).
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
      if (!e.is_regular_file() || e.is_symlink()) {
        const std::string name = std::filesystem::relative(e.path(), dir).string();
        std::filesystem::remove_all(dir);
        throw std::runtime_error(archive + ": member '" + name + "' is not a plain file");
      }
    }
  }
  ~Extracted() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

}  // namespace

int RunBuildJobs(const Argv& argv) {
  Args a(argv, {"jobs", "out", "threads"}, {"dry-run", "quiet", "json"});
  if (a.Has("help")) return std::fputs(kBuildJobsHelp, stdout), 0;
  const offline::JobSet set = offline::LoadJobFile(a.String("jobs"));
  const bool as_json = a.Flag("json"), quiet = a.Flag("quiet");
  if (a.Flag("dry-run")) {
    json list = json::array();
    for (const offline::Job& j : set.jobs) {
      list.push_back({{"name", j.name}, {"file", j.file}, {"input_hash", j.input_hash}});
      if (!as_json) std::printf("%s  %s\n", j.input_hash.c_str(), j.name.c_str());
    }
    if (as_json) std::cout << json{{"name", set.name}, {"jobs", list}}.dump(2) << "\n";
    return 0;
  }
  const std::string out = a.String("out");
  offline::RunJobsOptions o;
  o.threads = static_cast<int>(a.Integer("threads", 1, 1, 256));
  std::size_t finished = 0;
  o.on_done = [&](std::size_t i, const offline::JobOutcome& r) {
    ++finished;
    if (quiet) return;
    if (r.status == offline::JobOutcome::Status::kFailed) {
      std::fprintf(stderr, "[%zu/%zu] FAILED %s\n", finished, set.jobs.size(), r.error.c_str());
    } else if (r.status == offline::JobOutcome::Status::kSkipped) {
      std::fprintf(stderr, "[%zu/%zu] skipped %s (finished, same inputs)\n", finished, set.jobs.size(),
                   set.jobs[i].name.c_str());
    } else {
      std::fprintf(stderr, "[%zu/%zu] built %s: %ld regions (%s), %.2f s\n", finished, set.jobs.size(),
                   set.jobs[i].name.c_str(), r.entry.regions, r.report.mpqp.stop_reason.c_str(), r.seconds);
    }
  };
  const std::vector<offline::JobOutcome> outcomes =
      JobsRunner() ? JobsRunner()(a.String("jobs"), set, out, o) : offline::RunJobs(set, out, o);
  int built = 0, skipped = 0, failed = 0;
  json list = json::array();
  for (std::size_t i = 0; i < outcomes.size(); ++i) {
    const offline::JobOutcome& r = outcomes[i];
    built += r.status == offline::JobOutcome::Status::kBuilt;
    skipped += r.status == offline::JobOutcome::Status::kSkipped;
    failed += r.status == offline::JobOutcome::Status::kFailed;
    json j = {{"name", set.jobs[i].name}, {"status", offline::ToString(r.status)},
              {"input_hash", set.jobs[i].input_hash}, {"seconds", r.seconds}};
    if (r.status == offline::JobOutcome::Status::kFailed) j["error"] = r.error;
    else j.update({{"file", r.entry.file}, {"regions", r.entry.regions}, {"complete", r.entry.complete},
                   {"checksum", r.entry.checksum}});
    list.push_back(j);
  }
  if (as_json) {
    std::cout << json{{"bundle", out}, {"built", built}, {"skipped", skipped}, {"failed", failed},
                      {"jobs", list}}.dump(2) << "\n";
  } else {
    std::printf("%s: %d built, %d skipped, %d failed -> %s/%s\n", set.name.c_str(), built, skipped,
                failed, out.c_str(), bundle::kManifestName);
  }
  if (failed > 0) {
    std::string first;
    for (const offline::JobOutcome& r : outcomes)
      if (r.status == offline::JobOutcome::Status::kFailed) {
        first = r.error;
        break;
      }
    std::fprintf(stderr, "empc build: %d of %zu jobs failed (first: %s)\n", failed, outcomes.size(), first.c_str());
    return 1;
  }
  return 0;
}

int RunDeploy(const Argv& argv) {
  if (argv.empty() || argv[0] == "--help") {
    std::fputs(kDeployHelp, argv.empty() ? stderr : stdout);
    return argv.empty() ? 2 : 0;
  }
  if (argv[0] == "pack") {
    Args a(Argv(argv.begin() + 1, argv.end()), {"out"}, {});
    if (a.Has("help")) return std::fputs(kDeployHelp, stdout), 0;
    if (a.positional().size() != 1) throw UsageError("expected exactly one BUNDLE directory");
    const std::string dir = a.positional()[0], out = a.String("out");
    const std::vector<std::string> problems = bundle::VerifyBundle(dir);
    if (!problems.empty())
      throw std::runtime_error("not packed, the bundle has " + std::to_string(problems.size()) +
                               " problem(s); first: " + problems.front());
    std::vector<std::string> args = {"-cf", out + ".tmp", "-C", dir, "--", bundle::kManifestName};
    const bundle::Manifest m = bundle::ReadManifest(dir);
    for (const bundle::ManifestEntry& e : m.tables) args.push_back(e.file);
    if (RunTar(args) != 0 || std::rename((out + ".tmp").c_str(), out.c_str()) != 0) {
      std::remove((out + ".tmp").c_str());
      throw std::runtime_error("tar failed writing " + out);
    }
    std::printf("%s: %zu tables -> %s\n", dir.c_str(), m.tables.size(), out.c_str());
    return 0;
  }
  if (argv[0] != "verify") throw UsageError("unknown deploy subcommand '" + argv[0] + "'");
  Args a(Argv(argv.begin() + 1, argv.end()), {}, {"json"});
  if (a.Has("help")) return std::fputs(kDeployHelp, stdout), 0;
  if (a.positional().size() != 1) throw UsageError("expected exactly one BUNDLE directory or .tar");
  std::unique_ptr<Extracted> extracted;
  if (IsArchive(a.positional()[0])) extracted = std::make_unique<Extracted>(a.positional()[0]);
  const std::string dir = extracted ? extracted->dir : a.positional()[0];
  const std::vector<std::string> problems = bundle::VerifyBundle(dir);
  if (a.Flag("json")) {
    long tables = 0;
    try {
      tables = static_cast<long>(bundle::ReadManifest(dir).tables.size());
    } catch (const std::exception&) {
    }
    std::cout << json{{"bundle", a.positional()[0]}, {"ok", problems.empty()}, {"tables", tables}, {"problems", problems}}.dump(2)
              << "\n";
  } else if (problems.empty()) {
    std::printf("%s: ok (%zu tables)\n", a.positional()[0].c_str(), bundle::ReadManifest(dir).tables.size());
  } else {
    for (const std::string& p : problems) std::printf("%s\n", p.c_str());
  }
  if (!problems.empty()) {
    std::fprintf(stderr, "empc deploy verify: %zu problem(s) in %s\n", problems.size(), a.positional()[0].c_str());
    return 1;
  }
  return 0;
}

namespace {

// Pitch, yaw, inputs and the active table's linearisation pitch, scheduled
// against the single-table baseline.
plot::PlotResult PlotScheduled(const offline::Scenario& s, const SimRun& run, const SimRun* base,
                               const std::vector<double>& active_pitch, const std::string& base_label,
                               const std::string& dir) {
  plot::Figure fig;
  fig.title = s.name + ": gain-scheduled explicit MPC" + (base ? " vs " + base_label : "") +
              ", N = " + std::to_string(s.mpc.horizon);
  fig.rows = 4;
  fig.cols = 1;
  fig.width_px = 1000;
  fig.height_px = 1250;
  auto series = [](const SimRun& r, auto get, const std::string& label, const std::string& color, bool steps) {
    plot::Series out;
    for (const auto& smp : r.result.samples) {
      out.x.push_back(smp.t);
      out.y.push_back(get(smp));
    }
    out.label = label;
    out.color = color;
    if (steps) out.style = "steps";
    return out;
  };
  const char* names[2] = {"pitch psi [rad]", "yaw phi [rad]"};
  for (int ax = 0; ax < 2; ++ax) {
    plot::Panel p;
    p.title = ax == 0 ? "pitch" : "yaw";
    p.x_label = "t [s]";
    p.y_label = names[ax];
    plot::Series ref = series(run, [ax](const offline::SimSample& m) { return m.r(ax); }, "reference", "#c0392b", true);
    ref.dashed = true;
    p.series.push_back(ref);
    if (base) p.series.push_back(series(*base, [ax](const offline::SimSample& m) { return m.x(ax); }, base_label, "#e67e22", false));
    p.series.push_back(series(run, [ax](const offline::SimSample& m) { return m.x(ax); }, "scheduled", "#1f4e9c", false));
    p.key = "bottom right";
    fig.panels.push_back(p);
  }
  plot::Panel pu;
  pu.title = "inputs";
  pu.x_label = "t [s]";
  pu.y_label = "u [V]";
  if (base) {
    plot::Series a = series(*base, [](const offline::SimSample& m) { return m.u(0); }, "u_m " + base_label, "#e67e22", true);
    plot::Series b = series(*base, [](const offline::SimSample& m) { return m.u(1); }, "u_t " + base_label, "#f5b041", true);
    a.width = b.width = 1.0;
    pu.series = {a, b};
  }
  pu.series.push_back(series(run, [](const offline::SimSample& m) { return m.u(0); }, "u_m scheduled", "#1f4e9c", true));
  pu.series.push_back(series(run, [](const offline::SimSample& m) { return m.u(1); }, "u_t scheduled", "#27ae60", true));
  pu.hlines = {{s.mpc.u_max(0), "limits", "#808080", true}, {s.mpc.u_min(0), "", "#808080", true}};
  fig.panels.push_back(pu);
  plot::Panel pa;
  pa.title = "active table (linearisation pitch) and measured pitch";
  pa.x_label = "t [s]";
  pa.y_label = "[rad]";
  plot::Series act;
  for (std::size_t k = 0; k < run.result.samples.size(); ++k) {
    act.x.push_back(run.result.samples[k].t);
    act.y.push_back(active_pitch[k]);
  }
  act.label = "active table";
  act.color = "#8e44ad";
  act.style = "steps";
  pa.series = {act, series(run, [](const offline::SimSample& m) { return m.x(0); }, "pitch", "#1f4e9c", false)};
  pa.key = "bottom right";
  fig.panels.push_back(pa);
  return plot::RenderPng(fig, dir, "plot", false);
}

}  // namespace

int RunSimScheduled(const Args& a, const offline::Scenario& scenario, double duration,
                    const std::string& out_dir) {
  const bundle::Bundle b = bundle::Bundle::Load(a.String("bundle"));
  bundle::ScheduleOptions so;
  so.constraint_set = a.String("constraint-set", "");
  so.hysteresis = a.Double("hysteresis", so.hysteresis);
  if (!(so.hysteresis >= 0)) throw UsageError("--hysteresis must be >= 0");
  so.bumpless = !a.Flag("no-bumpless");
  bundle::ScheduledController c;
  std::string err;
  if (!c.Setup(b, so, &err)) throw std::runtime_error(err);
  for (int i : c.tables())
    if (std::abs(b.table(i).controller.sampling_time - scenario.mpc.Ts) > 1e-12)
      throw std::runtime_error(b.entry(i).file + ": sampling time differs from the scenario's");
  SimRun run;
  run.controller = "scheduled";
  run.result = offline::SimulateScheduled(scenario, c, duration);
  run.metrics = offline::ComputeMetrics(scenario, run.result);
  // Active table per sample (from the switch log).
  std::vector<double> active_pitch(run.result.samples.size());
  {
    int table = c.tables()[c.Nearest(scenario.x0(0))];
    std::size_t next = 0;
    for (std::size_t k = 0; k < active_pitch.size(); ++k) {
      while (next < c.switches().size() && c.switches()[next].sample == static_cast<long>(k)) table = c.switches()[next++].to;
      active_pitch[k] = b.entry(table).pitch;
    }
  }
  json metrics = MetricsJson(scenario, run);
  metrics["bundle"] = b.directory();
  metrics["constraint_set"] = b.entry(c.tables()[0]).constraint_set;
  metrics["hysteresis"] = so.hysteresis;
  metrics["bumpless"] = so.bumpless;
  json sw = json::array();
  double max_jump = 0, max_naive = 0;
  for (const bundle::SwitchEvent& ev : c.switches()) {
    sw.push_back({{"sample", ev.sample}, {"t", ev.sample * scenario.mpc.Ts}, {"pitch", ev.pitch},
                  {"from", b.entry(ev.from).name}, {"to", b.entry(ev.to).name},
                  {"from_pitch", b.entry(ev.from).pitch}, {"to_pitch", b.entry(ev.to).pitch},
                  {"u_before", {ev.u_before(0), ev.u_before(1)}}, {"u_after", {ev.u_after(0), ev.u_after(1)}},
                  {"jump", ev.jump}, {"naive_jump", ev.naive_jump}, {"newton_steps", ev.newton_steps},
                  {"sigma_before", {ev.sigma_before(0), ev.sigma_before(1)}},
                  {"sigma_after", {ev.sigma_after(0), ev.sigma_after(1)}}});
    max_jump = std::max(max_jump, ev.jump);
    max_naive = std::max(max_naive, ev.naive_jump);
  }
  metrics["switches"] = sw;
  metrics["switch_count"] = c.switches().size();
  metrics["max_switch_jump"] = max_jump;
  metrics["max_naive_switch_jump"] = max_naive;
  offline::WriteTrajectoryCsv(run.result, out_dir + "/trajectory.csv");

  SimRun base;
  std::string base_label;
  const bool with_base = !a.Flag("no-baseline");
  if (with_base) {
    const double bp = a.Double("baseline-pitch", scenario.mpc.pitch_e);
    const int bi = b.Select(b.entry(c.tables()[0]).constraint_set, bp);
    char label[64];
    std::snprintf(label, sizeof label, "single table at %+.2f", b.entry(bi).pitch);
    base_label = label;
    base.controller = "explicit";
    base.result = offline::SimulateExplicit(scenario, b.table(bi), duration);
    base.metrics = offline::ComputeMetrics(scenario, base.result);
    json bm = MetricsJson(scenario, base);
    bm["table"] = b.entry(bi).name;
    bm["linearization_pitch"] = b.entry(bi).pitch;
    metrics["baseline"] = bm;
    metrics["comparison"] = {
        {"pitch_iae", {{"scheduled", run.metrics.axes[0].iae}, {"baseline", base.metrics.axes[0].iae}}},
        {"yaw_iae", {{"scheduled", run.metrics.axes[1].iae}, {"baseline", base.metrics.axes[1].iae}}}};
    offline::WriteTrajectoryCsv(base.result, out_dir + "/trajectory_baseline.csv");
  }
  {
    std::ofstream m(out_dir + "/metrics.json");
    m << metrics.dump(2) << "\n";
    if (!m) throw std::runtime_error("cannot write " + out_dir + "/metrics.json");
  }
  if (!a.Flag("no-plot")) {
    const plot::PlotResult p = PlotScheduled(scenario, run, with_base ? &base : nullptr, active_pitch, base_label, out_dir);
    if (!p.ok) std::fprintf(stderr, "warning: plot.png not written: %s\n", p.message.c_str());
  }
  PrintSummary(stderr, scenario, metrics);
  std::fprintf(stderr, "  %zu switches, max input jump %.2e V (without transfer %.2e V)\n",
               c.switches().size(), max_jump, max_naive);
  if (with_base)
    std::fprintf(stderr, "  pitch IAE scheduled %.4f vs %s %.4f; yaw IAE %.4f vs %.4f\n",
                 run.metrics.axes[0].iae, base_label.c_str(), base.metrics.axes[0].iae,
                 run.metrics.axes[1].iae, base.metrics.axes[1].iae);
  if (a.Flag("json")) std::cout << metrics.dump(2) << "\n";
  return 0;
}

}  // namespace empc::cli
