// SPDX-License-Identifier: MIT
// empc build | mpqp solve | eval | inspect | bench — explicit tables.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <random>
#include <sstream>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/json_util.h"
#include "empc/solver_hook.h"
#include "empc/offline/explicit_builder.h"
#include "empc/offline/metrics.h"
#include "empc/offline/simulation.h"
#include "empc/online/explicit_controller.h"
#include "empc/online/parametric_qp_solver.h"
#include "empc/regions/table_io.h"
#include "empc/timing_plot.h"

namespace empc::cli {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double Us(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

regions::ArchiveKind FormatFromArgs(const Args& a) {
  const std::string f = a.String("format", "binary");
  if (f == "binary") return regions::ArchiveKind::kBinary;
  if (f == "xml") return regions::ArchiveKind::kXml;
  if (f == "text") return regions::ArchiveKind::kText;
  throw UsageError("--format must be binary, xml or text");
}

void BudgetFromArgs(const Args& a, offline::MpqpOptions& o, bool defaults) {
  o.max_regions = static_cast<int>(a.Integer("max-regions", defaults ? offline::kDefaultMaxRegions : o.max_regions, 1, 100000000));
  o.max_seconds = a.Double("max-seconds", defaults ? offline::kDefaultMaxSeconds : o.max_seconds);
  if (!(o.max_seconds > 0)) throw UsageError("--max-seconds must be > 0");
  if (a.Has("max-memory-mb"))
    o.max_memory_bytes = static_cast<std::size_t>(a.Integer("max-memory-mb", 0, 1, 1 << 24)) << 20;
  o.threads = static_cast<int>(a.Integer("threads", 0, 0, 256));
  o.progress = !a.Flag("quiet");
}

json SummaryJson(const offline::TableBuildReport& r) {
  return {{"regions", r.mpqp.regions},
          {"seconds", r.mpqp.seconds},
          {"complete", r.mpqp.complete},
          {"stop_reason", r.mpqp.stop_reason},
          {"regions_per_second", r.mpqp.seconds > 0 ? r.mpqp.regions / r.mpqp.seconds : 0.0},
          {"frontier_left", r.mpqp.frontier_left},
          {"threads", r.mpqp.threads_used},
          {"peak_bytes", r.mpqp.peak_bytes},
          {"laws", r.table.laws},
          {"halfspaces", r.table.halfspaces},
          {"tree_depth", r.table.depth},
          {"tree_nodes", r.table.nodes},
          {"table_build_seconds", r.table.seconds},
          {"table_build_phases", {{"boxes", r.table.box_seconds}, {"tree", r.table.tree_seconds},
                                  {"order", r.table.order_seconds}, {"lp_solves", r.table.lp_solves}}},
          {"trajectory_points", r.trajectory_points},
          {"trajectory_covered", r.trajectory_covered}};
}

const char* kBuildHelp =
    "usage: empc build --scenario NAME_OR_FILE --out TABLE [--horizon N]\n"
    "                  [--max-regions R] [--max-seconds S] [--max-memory-mb M] [--threads T]\n"
    "                  [--full-optimiser] [--no-seeds] [--format binary|xml|text] [--quiet] [--json]\n"
    "       empc build --jobs FILE --out DIR [--threads T] [--dry-run] [--quiet] [--json]\n"
    "                  (a bundle of tables; details: empc build --jobs X --help)\n\n"
    "Builds the explicit table of a scenario's MPC over its parameter box\n"
    "(scenario field parameter_box, else the closed-loop theta envelope widened\n"
    "by 20 %), exploring outward from the closed-loop trajectory. Without budget\n"
    "options the default budget (6000 regions, 120 s of mp-QP) applies.\n";

}  // namespace

int RunBuild(const Argv& argv) {
  for (const std::string& arg : argv)
    if (arg == "--jobs") return RunBuildJobs(argv);
  Args a(argv, {"scenario", "out", "horizon", "max-regions", "max-seconds", "max-memory-mb",
                "threads", "format"},
         {"full-optimiser", "no-seeds", "quiet", "json"});
  if (a.Has("help")) return std::fputs(kBuildHelp, stdout), 0;
  const offline::Scenario s = offline::LoadScenario(a.String("scenario"));
  const std::string out = a.String("out");
  const regions::ArchiveKind kind = FormatFromArgs(a);
  offline::ScenarioTableOptions o;
  if (a.Has("horizon")) o.horizon = static_cast<int>(a.Integer("horizon", 20, 1, 500));
  BudgetFromArgs(a, o.mpqp, true);
  o.table.full_optimiser = a.Flag("full-optimiser");
  o.seed_with_trajectory = !a.Flag("no-seeds");
  o.solver = MpqpSolver();
  offline::TableBuildReport rep;
  const regions::Table t = offline::BuildScenarioTable(s, o, &rep);
  regions::SaveTable(t, out, kind);
  json j = SummaryJson(rep);
  j["table"] = out;
  j["bytes"] = t.PayloadBytes();
  if (a.Flag("json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s: %ld regions (%s) in %.2f s, %d laws, tree depth %d (table built in %.2f s), "
                "trajectory coverage %ld/%ld -> %s\n",
                s.name.c_str(), rep.mpqp.regions, rep.mpqp.stop_reason.c_str(), rep.mpqp.seconds,
                rep.table.laws, rep.table.depth, rep.table.seconds, rep.trajectory_covered,
                rep.trajectory_points, out.c_str());
  }
  return 0;
}

namespace {

const char* kMpqpHelp =
    "usage: empc mpqp solve PROBLEM.json --out TABLE [--max-regions R] [--max-seconds S]\n"
    "                       [--max-memory-mb M] [--threads T] [--format ..] [--quiet] [--json]\n\n"
    "Solves a general mp-QP\n"
    "  min 1/2 z'Hz + (f + F theta)'z  s.t.  A z <= b + B theta,  theta_lb <= theta <= theta_ub\n"
    "given as JSON {\"H\",\"f\",\"F\",\"A\",\"b\",\"B\",\"theta_lb\",\"theta_ub\"} (matrices as\n"
    "arrays of rows) and stores every critical region with its full optimiser z.\n";

Eigen::MatrixXd MatrixField(const json& j, const char* name, Eigen::Index rows, Eigen::Index cols) {
  if (!j.contains(name)) throw std::runtime_error(std::string("problem: missing field ") + name);
  const json& m = j[name];
  if (!m.is_array()) throw std::runtime_error(std::string("problem.") + name + ": must be an array of rows");
  if (rows >= 0 && static_cast<Eigen::Index>(m.size()) != rows)
    throw std::runtime_error(std::string("problem.") + name + ": expected " + std::to_string(rows) + " rows");
  Eigen::MatrixXd M(m.size(), cols);
  for (std::size_t i = 0; i < m.size(); ++i) {
    if (!m[i].is_array() || static_cast<Eigen::Index>(m[i].size()) != cols)
      throw std::runtime_error(std::string("problem.") + name + "[" + std::to_string(i) +
                               "]: expected " + std::to_string(cols) + " numbers");
    for (Eigen::Index c = 0; c < cols; ++c) {
      if (!m[i][c].is_number()) throw std::runtime_error(std::string("problem.") + name + ": not a number");
      M(i, c) = m[i][c].get<double>();
    }
  }
  return M;
}

Eigen::VectorXd VectorField(const json& j, const char* name, Eigen::Index size) {
  if (!j.contains(name)) throw std::runtime_error(std::string("problem: missing field ") + name);
  const json& v = j[name];
  if (!v.is_array() || (size >= 0 && static_cast<Eigen::Index>(v.size()) != size))
    throw std::runtime_error(std::string("problem.") + name + ": expected " + std::to_string(size) + " numbers");
  Eigen::VectorXd out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number()) throw std::runtime_error(std::string("problem.") + name + ": not a number");
    out(i) = v[i].get<double>();
  }
  return out;
}

offline::MpqpProblem ParseProblem(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open problem '" + path + "'");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": not valid JSON");
  }
  if (!j.is_object()) throw std::runtime_error(path + ": expected a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    static const std::set<std::string> known = {"H", "f", "F", "A", "b", "B", "theta_lb", "theta_ub", "name"};
    if (!known.count(it.key())) throw std::runtime_error("problem: unknown field " + it.key());
  }
  offline::MpqpProblem p;
  const json& H = j.at("H");
  if (!H.is_array() || H.empty()) throw std::runtime_error("problem.H: must be a non-empty array of rows");
  const Eigen::Index n = H.size();
  p.H = MatrixField(j, "H", n, n);
  p.f = VectorField(j, "f", n);
  p.theta_lb = VectorField(j, "theta_lb", -1);
  const Eigen::Index np = p.theta_lb.size();
  p.theta_ub = VectorField(j, "theta_ub", np);
  p.F = MatrixField(j, "F", n, np);
  p.A = MatrixField(j, "A", -1, n);
  const Eigen::Index m = p.A.rows();
  p.b = VectorField(j, "b", m);
  p.B = MatrixField(j, "B", m, np);
  p.T.resize(0, np);
  p.t.resize(0);
  if (auto why = p.Validate(); !why.empty()) throw std::runtime_error("problem: " + why);
  return p;
}

}  // namespace

int RunMpqp(const Argv& argv) {
  if (argv.empty() || argv[0] == "--help") {
    std::fputs(kMpqpHelp, argv.empty() ? stderr : stdout);
    return argv.empty() ? 2 : 0;
  }
  if (argv[0] != "solve") throw UsageError("unknown mpqp subcommand '" + argv[0] + "'");
  Args a(Argv(argv.begin() + 1, argv.end()),
         {"out", "max-regions", "max-seconds", "max-memory-mb", "threads", "format"},
         {"quiet", "json"});
  if (a.Has("help")) return std::fputs(kMpqpHelp, stdout), 0;
  if (a.positional().size() != 1) throw UsageError("expected exactly one PROBLEM.json");
  const std::string out = a.String("out");
  const regions::ArchiveKind kind = FormatFromArgs(a);
  const offline::MpqpProblem p = ParseProblem(a.positional()[0]);
  offline::MpqpOptions o;
  BudgetFromArgs(a, o, false);
  offline::TableBuildReport rep;
  const regions::Table t = offline::BuildMpqpTable(p, o, a.positional()[0], &rep, MpqpSolver());
  regions::SaveTable(t, out, kind);
  json j = SummaryJson(rep);
  j["table"] = out;
  if (a.Flag("json")) std::cout << j.dump(2) << "\n";
  else std::printf("%ld regions (%s) in %.3f s -> %s\n", rep.mpqp.regions,
                   rep.mpqp.complete ? "complete" : rep.mpqp.stop_reason.c_str(), rep.mpqp.seconds,
                   out.c_str());
  return 0;
}

namespace {

// Exact evaluation of a table's QP at theta (the fallback path of eval).
void SetupTableQp(const regions::Table& t, bool soft, online::ParametricQpSolver& qp) {
  std::string err;
  if (!qp.Setup(t.controller.qp, soft, {}, &err)) throw std::runtime_error("table QP: " + err);
}

std::vector<Eigen::VectorXd> ReadPoints(const std::string& path, int p) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open points '" + path + "'");
  std::vector<Eigen::VectorXd> pts;
  std::string line;
  long no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    std::vector<double> v;
    std::string tok;
    while (ls >> tok) v.push_back(ParseFiniteDouble(tok, path + ":" + std::to_string(no)));
    if (static_cast<int>(v.size()) != p)
      throw std::runtime_error(path + ":" + std::to_string(no) + ": expected " + std::to_string(p) +
                               " numbers, got " + std::to_string(v.size()));
    pts.push_back(Eigen::Map<Eigen::VectorXd>(v.data(), p));
  }
  return pts;
}

const char* kEvalHelp =
    "usage: empc eval TABLE --points FILE [--json]\n\n"
    "Evaluates the table at parameter points (one point per line, p numbers).\n"
    "Per point: status region (served from a stored region), fallback (outside\n"
    "the stored regions: exact online QP) or infeasible (the QP has no\n"
    "solution), the region id, and the optimiser (all of z where the table\n"
    "stores it, else du_0).\n";

}  // namespace

int RunEval(const Argv& argv) {
  Args a(argv, {"points"}, {"json"});
  if (a.Has("help")) return std::fputs(kEvalHelp, stdout), 0;
  if (a.positional().size() != 1) throw UsageError("expected exactly one TABLE");
  const regions::Table t = regions::LoadTable(a.positional()[0]);
  const auto pts = ReadPoints(a.String("points"), t.parameter_dim);
  online::ParametricQpSolver hard;
  SetupTableQp(t, false, hard);
  json out = json::array();
  Eigen::VectorXd law(t.law_dim);
  long counts[3] = {0, 0, 0};
  for (const Eigen::VectorXd& th : pts) {
    const online::LocateResult loc = online::Locate(t, th.data());
    json pt;
    if (loc.region >= 0) {
      online::EvaluateLaw(t, loc.law, th.data(), law.data());
      pt = {{"status", "region"}, {"region", loc.region}, {"z", VectorToJson(law)}};
      ++counts[0];
    } else {
      const online::QpStatus st = hard.Solve(th);
      if (st == online::QpStatus::kOptimal) {
        pt = {{"status", "fallback"}, {"region", nullptr},
              {"z", VectorToJson(hard.qp().solution().head(t.law_dim))}};
        ++counts[1];
      } else {
        pt = {{"status", "infeasible"}, {"region", nullptr}, {"z", nullptr},
              {"qp_status", online::ToString(st)}};
        ++counts[2];
      }
    }
    out.push_back(pt);
  }
  if (a.Flag("json")) {
    std::cout << json{{"points", out}, {"counts", {{"region", counts[0]}, {"fallback", counts[1]}, {"infeasible", counts[2]}}}}.dump() << "\n";
  } else {
    for (const json& pt : out) {
      std::printf("%s", pt["status"].get<std::string>().c_str());
      if (!pt["region"].is_null()) std::printf(" %d", pt["region"].get<int>());
      if (!pt["z"].is_null())
        for (const auto& v : pt["z"]) std::printf(" %.12g", v.get<double>());
      std::printf("\n");
    }
    std::fprintf(stderr, "%ld in region, %ld fallback, %ld infeasible\n", counts[0], counts[1], counts[2]);
  }
  return 0;
}

namespace {

const char* kInspectHelp =
    "usage: empc inspect TABLE [--json]\n"
    "       empc inspect TABLE --slice D1,D2 [--at THETA | --at-sample K] [--trajectory FILE]\n"
    "                          --out FILE.png|svg [--json]\n\n"
    "Counts, sizes, tree depth, parameter domain and metadata of a table.\n\n"
    "With --slice: a 2D section of the partition, drawn with gnuplot. Components\n"
    "D1, D2 of theta are free (index 0..p-1 or, for MPC tables, a name: dpsi dphi\n"
    "dpsidot dphidot domega_m domega_t sigma_psi sigma_phi r_psi r_phi), the others\n"
    "are fixed. Regions are coloured by law; hatched: one input saturated (law row\n"
    "with zero gain), cross-hatched: saturated (constant law). Polygons are exact\n"
    "(CGAL) sections of the stored halfspaces with the domain box.\n"
    "  --slice D1,D2       the two free components\n"
    "  --at THETA          p comma-separated numbers: the fixed components (free ones\n"
    "                      ignored); default 0 where the domain contains\n"
    "                      it, else the domain's centre\n"
    "  --at-sample K       section through the trajectory's theta at sample K (0-based)\n"
    "  --trajectory FILE   overlay an empc sim trajectory.csv, projected on the section\n"
    "                      (theta = [x - x_e; sigma; r - y_e]; MPC tables)\n"
    "  --out FILE          FILE.png or FILE.svg\n"
    "  --json              summary and every polygon (vertices, area, law) to stdout\n";

}  // namespace

int RunInspect(const Argv& argv) {
  Args a(argv, {"slice", "at", "at-sample", "trajectory", "out"}, {"json"});
  if (a.Has("help")) return std::fputs(kInspectHelp, stdout), 0;
  if (a.Has("slice")) return RunInspectSlice(argv);
  for (const char* o : {"at", "at-sample", "trajectory", "out"})
    if (a.Has(o)) throw UsageError(std::string("--") + o + " needs --slice");
  if (a.positional().size() != 1) throw UsageError("expected exactly one TABLE");
  const auto t0 = Clock::now();
  const regions::Table t = regions::LoadTable(a.positional()[0]);
  const double load_us = Us(t0, Clock::now());
  int max_leaf = 0;
  for (int l = 0; l < t.num_leaves(); ++l) max_leaf = std::max(max_leaf, t.leaf_begin[l + 1] - t.leaf_begin[l]);
  long lower_ends = 0;  // lead rows with a lower end (format version 3)
  for (const double v : t.lead_lower) lower_ends += v > regions::kNoLowerEnd;
  json j = {{"regions", t.num_regions()},
            {"laws", t.num_laws()},
            {"halfspaces", t.num_halfspaces()},
            {"tree_depth", t.tree_depth},
            {"tree_nodes", t.num_nodes()},
            {"tree_leaves", t.num_leaves()},
            {"max_leaf_candidates", max_leaf},
            {"mean_leaf_candidates", t.num_leaves() ? double(t.leaf_region.size()) / t.num_leaves() : 0.0},
            {"lead_rows", t.lead_halfspace.size()},
            {"lead_rows_with_lower_end", lower_ends},
            {"bytes", t.PayloadBytes()},
            {"bytes_per_region", t.num_regions() ? double(t.PayloadBytes()) / t.num_regions() : 0.0},
            {"parameter_dim", t.parameter_dim},
            {"domain", {{"lower", t.domain_lb}, {"upper", t.domain_ub}}},
            {"complete", t.complete},
            {"law_dim", t.law_dim},
            {"full_optimiser", t.full_optimiser},
            {"scenario", t.scenario},
            {"is_mpc", t.is_mpc},
            {"tool_version", t.tool_version},
            {"build_info", t.build_info},
            {"format_version", regions::kTableFormatVersion},
            {"load_us", load_us}};
  if (t.is_mpc)
    j["mpc"] = {{"horizon", t.controller.horizon}, {"Ts", t.controller.sampling_time},
                {"x_e", t.controller.x_e}, {"u_e", t.controller.u_e}, {"y_e", t.controller.y_e},
                {"u_min", t.controller.u_min}, {"u_max", t.controller.u_max}};
  if (a.Flag("json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s: %d regions, %d laws, %d halfspaces, tree depth %d (%d nodes, %d leaves, <= %d "
                "candidates per leaf, %zu lead rows, %ld with a lower end), %zu bytes, p = %d, %s\n",
                a.positional()[0].c_str(), t.num_regions(), t.num_laws(), t.num_halfspaces(),
                t.tree_depth, t.num_nodes(), t.num_leaves(), max_leaf, t.lead_halfspace.size(),
                lower_ends, t.PayloadBytes(),
                t.parameter_dim, t.complete ? "complete" : "partial (fallback outside)");
    std::printf("  %s\n", t.build_info.c_str());
  }
  return 0;
}

namespace {

const char* kBenchHelp =
    "usage: empc bench --table TABLE [--points FILE] [--random K] [--seed S] [--repeat R]\n"
    "                  [--cold-every C] [--plot FILE.png|svg] [--json]\n\n"
    "Times explicit lookup (tree + membership + law, on the packed regions the\n"
    "controller uses) against the online QP on the same parameter points: the\n"
    "closed-loop trajectory of the table's scenario (online control) and K\n"
    "random points of the table's domain (default 2000), or the points of\n"
    "FILE. Each point is timed R times (default 5) and the fastest kept.\n"
    "Reports median, p99, max (explicit also for hits and misses apart), the\n"
    "work counts (tree nodes, halfspace tests, QP iterations), the lookup on\n"
    "the table as stored (reference) and the points where the two lookups\n"
    "disagree on the region, the leaf or, on a miss, the nearest candidate\n"
    "(the fallback's warm start, also timed) (must be 0; exit 1 otherwise).\n"
    "Every miss is checked against a scan of all stored regions: a point more\n"
    "than 1e-7 inside a region the tree's leaf did not list fails the bench\n"
    "too (points within 1e-7 of a region's boundary are counted apart).\n"
    "On the trajectory it also times the controller as it runs every sample\n"
    "(ExplicitController::Evaluate in closed-loop order: the previous\n"
    "sample's region first, the tree only if theta left it, and the law), the\n"
    "fastest of R passes per sample; its input must equal the tree lookup's\n"
    "law within 1e-9 V (exit 1 otherwise). With cold caches: every C-th\n"
    "sample of the closed loop (--cold-every C, default 10; 0: none) is timed\n"
    "once after a 64 MiB sweep has pushed the table, the locator and the QP\n"
    "out of the caches (as when other work runs in the 20 ms between two\n"
    "samples), for the controller and for the online QP alike, and for the\n"
    "controller once more with ExplicitController::Warm called after the\n"
    "sweep (what a real-time loop can do while the measurement is awaited).\n"
    "  --plot FILE   histogram and CDF of both times per point (gnuplot; .png or .svg)\n";

}  // namespace

int RunBench(const Argv& argv) {
  Args a(argv, {"table", "points", "random", "seed", "repeat", "cold-every", "plot"}, {"json"});
  if (a.Has("help")) return std::fputs(kBenchHelp, stdout), 0;
  const std::string plot_file = a.String("plot", "");
  if (!plot_file.empty()) {
    const std::string ext = std::filesystem::path(plot_file).extension().string();
    if (ext != ".png" && ext != ".svg") throw UsageError("--plot must end in .png or .svg");
  }
  const std::string path = a.String("table");
  const auto t0 = Clock::now();
  const regions::Table t = regions::LoadTable(path);
  const double load_us = Us(t0, Clock::now());
  if (!t.is_mpc) throw std::runtime_error(path + ": bench needs an MPC table");
  const auto t_pack = Clock::now();
  online::RegionLocator locator;
  locator.Setup(t);
  const double pack_us = Us(t_pack, Clock::now());
  // What two clock reads cost (part of every timed lookup): the fastest of
  // 1e5 back-to-back pairs.
  double timer_us = 1e300;
  for (int k = 0; k < 100000; ++k) {
    const auto c0 = Clock::now();
    timer_us = std::min(timer_us, Us(c0, Clock::now()));
  }
  const int repeat = static_cast<int>(a.Integer("repeat", 5, 1, 1000));
  std::vector<Eigen::VectorXd> pts;
  long trajectory_points = 0;
  std::vector<offline::SimSample> trajectory;  // (x, sigma, r) of the trajectory points
  if (a.Has("points")) {
    pts = ReadPoints(a.String("points"), t.parameter_dim);
  } else {
    // Closed-loop trajectory of the table's scenario under online control.
    try {
      offline::Scenario s = offline::LoadScenario(t.scenario);
      s.mpc.horizon = t.controller.horizon;
      const offline::CondensedMpc mpc = offline::BuildMpc(offline::TrmsParameters{}, s.mpc);
      const offline::SimResult r = offline::SimulateOnline(s);
      for (const auto& smp : r.samples) pts.push_back(mpc.Parameter(smp.x, smp.sigma, smp.r));
      trajectory_points = static_cast<long>(pts.size());
      trajectory = r.samples;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "warning: no trajectory for scenario '%s' (%s); random points only\n",
                   t.scenario.c_str(), e.what());
    }
    const long K = a.Integer("random", 2000, 0, 10000000);
    std::mt19937_64 rng(static_cast<std::uint64_t>(a.Integer("seed", 1, 0, 1L << 40)));
    for (long k = 0; k < K; ++k) {
      Eigen::VectorXd th(t.parameter_dim);
      for (int i = 0; i < t.parameter_dim; ++i)
        th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
      pts.push_back(th);
    }
  }
  online::ParametricQpSolver online_qp;
  SetupTableQp(t, true, online_qp);
  std::vector<double> te, tq, tr, te_hit, te_miss, tn, tnr, nodes, tests, iters;
  long hits = 0, agree = 0, compared = 0, disagreements = 0;
  // Misses that a scan of every stored region contradicts: the tree's leaf
  // did not list a region holding theta (inside by more than 1e-7: a wrong
  // tree, must be 0; within 1e-7 of the region's boundary: reported).
  long tree_misses_inside = 0, tree_misses_boundary = 0;
  // Halfspaces that involve a free component (a fixed one, lb = ub, puts
  // every point on its rows, so those only exclude).
  std::vector<char> free_row(t.num_halfspaces(), 0);
  for (std::int32_t h = 0; h < t.num_halfspaces(); ++h)
    for (int i = 0; i < t.parameter_dim; ++i)
      free_row[h] |= t.domain_ub[i] > t.domain_lb[i] && t.halfspace_normal[h * t.parameter_dim + i] != 0;
  double worst_diff = 0;
  Eigen::VectorXd law(t.law_dim);
  for (const Eigen::VectorXd& th : pts) {
    double best_e = 1e300, best_q = 1e300;
    online::LocateResult loc;
    for (int r = 0; r < repeat; ++r) {
      const auto a0 = Clock::now();
      loc = locator.Locate(th.data());
      if (loc.region >= 0) online::EvaluateLaw(t, loc.law, th.data(), law.data());
      const auto a1 = Clock::now();
      best_e = std::min(best_e, Us(a0, a1));
    }
    double best_r = 1e300;
    online::LocateResult ref;
    for (int r = 0; r < repeat; ++r) {
      const auto a0 = Clock::now();
      ref = online::Locate(t, th.data());
      if (ref.region >= 0) online::EvaluateLaw(t, ref.law, th.data(), law.data());
      const auto a1 = Clock::now();
      best_r = std::min(best_r, Us(a0, a1));
    }
    tr.push_back(best_r);
    disagreements += ref.region != loc.region || ref.leaf != loc.leaf;
    // On a miss the controller also looks for the nearest candidate (the
    // fallback QP's warm start): packed and as stored.
    if (loc.region < 0 && loc.leaf >= 0) {
      double best_n = 1e300, best_nr = 1e300;
      std::int32_t near = -1, near_ref = -1;
      for (int r = 0; r < repeat; ++r) {
        const auto a0 = Clock::now();
        near = locator.Nearest(loc.leaf, th.data(), nullptr);
        const auto a1 = Clock::now();
        near_ref = online::NearestCandidate(t, loc.leaf, th.data(), nullptr);
        const auto a2 = Clock::now();
        best_n = std::min(best_n, Us(a0, a1));
        best_nr = std::min(best_nr, Us(a1, a2));
      }
      tn.push_back(best_n);
      tnr.push_back(best_nr);
      disagreements += near != near_ref;
    }
    if (loc.region < 0 && loc.leaf >= 0) {
      // Depth of theta in each region over its rows on free components.
      double deepest = std::numeric_limits<double>::infinity();
      for (std::int32_t r = 0; r < t.num_regions(); ++r) {
        double worst = -std::numeric_limits<double>::infinity();
        for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1] && worst < deepest; ++j) {
          const std::int32_t s = t.region_halfspace[j];
          const double v = online::SignedViolation(t, s, th.data());
          if (free_row[s >= 0 ? s : ~s]) worst = std::max(worst, v);
          else if (v > t.membership_tolerance) worst = std::numeric_limits<double>::infinity();
        }
        deepest = std::min(deepest, worst);
      }
      tree_misses_inside += deepest < -1e-7;
      tree_misses_boundary += deepest >= -1e-7 && deepest <= t.membership_tolerance;
    }
    // Online QP, warm-started along the point sequence as in closed loop.
    std::vector<int> rows(online_qp.qp().working_set_size());
    std::vector<signed char> sides(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      rows[i] = online_qp.qp().working_set_row(static_cast<int>(i));
      sides[i] = static_cast<signed char>(online_qp.qp().working_set_side(static_cast<int>(i)));
    }
    online::QpStatus st = online::QpStatus::kNotSetUp;
    for (int r = 0; r < repeat; ++r) {
      online_qp.mutable_qp().SetWorkingSet(rows.data(), sides.data(), static_cast<int>(rows.size()));
      const auto a0 = Clock::now();
      st = online_qp.Solve(th);
      const auto a1 = Clock::now();
      best_q = std::min(best_q, Us(a0, a1));
    }
    te.push_back(best_e);
    (loc.region >= 0 ? te_hit : te_miss).push_back(best_e);
    tq.push_back(best_q);
    nodes.push_back(loc.nodes_visited);
    tests.push_back(loc.halfspace_tests);
    iters.push_back(online_qp.qp().iterations());
    if (loc.region >= 0) {
      ++hits;
      if (st == online::QpStatus::kOptimal) {
        ++compared;
        const double d = (law.head(2) - online_qp.qp().solution().head(2)).cwiseAbs().maxCoeff();
        worst_diff = std::max(worst_diff, d);
        agree += d <= 1e-7;
      }
    }
  }
  // The controller's own lookup along the closed loop, sample after sample
  // (ExplicitController::Evaluate: theta, the previous sample's region
  // first, the tree only when theta left it, and the law): what runs every
  // Ts on the controller PC. Each pass replays the trajectory from a reset
  // controller, so every sample starts from the same state in every pass,
  // and the fastest pass per sample is kept. Its input must equal the tree
  // lookup's law (1e-9 V).
  std::vector<double> tc;
  long sequential_hits = 0;
  double sequential_diff = 0;
  // What each sample took (the same in every pass): 0 the previous region's
  // interior ball, 1 the previous region's rows, 2 the tree (a new region,
  // or a miss and its QP).
  std::vector<int> step_kind;
  if (!trajectory.empty()) {
    online::ExplicitController ctrl;
    std::string err;
    if (!ctrl.Setup(t, {}, &err)) throw std::runtime_error("bench: controller setup: " + err);
    tc.assign(trajectory.size(), 1e300);
    step_kind.assign(trajectory.size(), 2);
    for (int r = 0; r < repeat; ++r) {
      ctrl.Reset(trajectory.front().sigma);
      std::int32_t previous = -1;
      for (std::size_t k = 0; k < trajectory.size(); ++k) {
        const offline::SimSample& smp = trajectory[k];
        const auto a0 = Clock::now();
        const online::ControlOutput out = ctrl.Evaluate(smp.x, smp.sigma, smp.r);
        const auto a1 = Clock::now();
        tc[k] = std::min(tc[k], Us(a0, a1));
        if (r > 0) continue;
        const bool same = out.status == online::ControlStatus::kRegion && out.region == previous;
        step_kind[k] = same ? (ctrl.last_locate().halfspace_tests == 0 ? 0 : 1) : 2;
        previous = out.status == online::ControlStatus::kRegion ? out.region : -1;
        if (out.status != online::ControlStatus::kRegion) continue;
        ++sequential_hits;
        online::EvaluateLaw(t, t.region_law[out.region], pts[k].data(), law.data());
        for (int i = 0; i < 2; ++i)
          sequential_diff = std::max(sequential_diff, std::abs(out.u(i) - t.controller.u_e[i] - law(i)));
      }
    }
  }
  // Hits and misses apart: a miss is the lookup proving that no stored
  // region holds theta (the whole leaf), and the fallback QP follows it.
  const auto stats_json = [](const std::vector<double>& v) {
    if (v.empty()) return json{{"points", 0}};
    const auto st = offline::ComputeStats(v);
    return json{{"points", v.size()}, {"median", st.median}, {"p99", st.p99}, {"max", st.max}};
  };
  // Cold caches: the closed loop once more, every C-th sample timed after a
  // sweep of 64 MiB (twice the L3 of the machines here) has evicted the
  // table, the locator and the QP, as when other work runs in the 20 ms
  // between two samples; the online QP the same way, warm-started along the
  // same samples. (The warm times above keep the fastest of R passes.)
  const long cold_every = a.Integer("cold-every", 10, 0, 1000000);
  std::vector<double> tc_cold, tc_cold_tree, tq_cold, tc_warmed, tc_warmed_tree, t_warm;
  if (!trajectory.empty() && cold_every > 0) {
    std::vector<unsigned char> sweep(std::size_t{64} << 20, 1);
    unsigned swept = 0;
    const auto evict = [&] {
      for (std::size_t i = 0; i < sweep.size(); i += 64) swept += sweep[i];
    };
    // step(k) over the trajectory in order; every C-th after the sweep,
    // then prepare(k) (untimed), then timed. The measurement itself arrives
    // fresh, in cache, on the controller PC: prepare reads it.
    const auto cold_pass = [&](auto&& step, auto&& prepare, std::vector<double>* times) {
      for (std::size_t k = 0; k < trajectory.size(); ++k) {
        if (k % cold_every != 0) {
          step(k);
          continue;
        }
        evict();
        prepare(k);
        const auto a0 = Clock::now();
        step(k);
        times->push_back(Us(a0, Clock::now()));
      }
    };
    // warm: ExplicitController::Warm after the sweep (its time apart), as
    // a real-time loop can call it while the measurement is awaited.
    const auto replay = [&](bool warm, std::vector<double>* all, std::vector<double>* tree) {
      online::ExplicitController ctrl;
      std::string err;
      if (!ctrl.Setup(t, {}, &err)) throw std::runtime_error("bench: controller setup: " + err);
      ctrl.Reset(trajectory.front().sigma);
      const auto step = [&](std::size_t k) {
        const offline::SimSample& smp = trajectory[k];
        ctrl.Evaluate(smp.x, smp.sigma, smp.r);
      };
      cold_pass(step, [&](std::size_t k) {
        const offline::SimSample& smp = trajectory[k];
        swept += static_cast<unsigned>(smp.x.sum() + smp.sigma.sum() + smp.r.sum() != 0);
        if (!warm) return;
        const auto w0 = Clock::now();
        ctrl.Warm();
        t_warm.push_back(Us(w0, Clock::now()));
      }, all);
      for (std::size_t i = 0; i < all->size(); ++i)  // (timed: samples 0, C, 2C, ...)
        if (step_kind[i * cold_every] == 2) tree->push_back((*all)[i]);
    };
    replay(false, &tc_cold, &tc_cold_tree);
    replay(true, &tc_warmed, &tc_warmed_tree);
    online::ParametricQpSolver cold_qp;
    SetupTableQp(t, true, cold_qp);
    cold_pass([&](std::size_t k) { cold_qp.Solve(pts[k]); },
              [&](std::size_t k) { swept += static_cast<unsigned>(pts[k].sum() != 0); }, &tq_cold);
    __asm__ volatile("" : : "r"(swept));  // (the sweep's reads are not optimised away)
  }
  json cold = json::object();
  if (!tc_cold.empty()) {
    const auto c = offline::ComputeStats(tc_cold), q = offline::ComputeStats(tq_cold);
    cold = {{"every", cold_every},
            {"controller_us", stats_json(tc_cold)},
            {"controller_tree_steps_us", stats_json(tc_cold_tree)},
            {"online_us", stats_json(tq_cold)},
            {"warmed_controller_us", stats_json(tc_warmed)},
            {"warmed_controller_tree_steps_us", stats_json(tc_warmed_tree)},
            {"warm_us", stats_json(t_warm)},
            {"speedup", {{"median", c.median > 0 ? q.median / c.median : 0.0},
                         {"max", c.max > 0 ? q.max / c.max : 0.0}}}};
  }
  const auto se = offline::ComputeStats(te), sq = offline::ComputeStats(tq),
             sr = offline::ComputeStats(tr);
  // Closed loop against closed loop: the QP warm-started sample after
  // sample along the trajectory (the online controller's work) against the
  // controller's explicit evaluation of the same samples in the same order.
  json speedup_closed_loop = json::object();
  if (!tc.empty() && trajectory_points > 0) {
    const auto qt = offline::ComputeStats(
        std::vector<double>(tq.begin(), tq.begin() + trajectory_points));
    const auto ct = offline::ComputeStats(tc);
    speedup_closed_loop = {{"online_us", {{"median", qt.median}, {"p99", qt.p99}, {"max", qt.max}}},
                           {"median", ct.median > 0 ? qt.median / ct.median : 0.0},
                           {"max", ct.max > 0 ? qt.max / ct.max : 0.0}};
  }
  std::vector<double> by_kind[3];  // tc by step_kind
  for (std::size_t k = 0; k < tc.size(); ++k) by_kind[step_kind[k]].push_back(tc[k]);
  const long sequential_ball = static_cast<long>(by_kind[0].size());  // (in the interior ball)
  json by_step = json::object();
  if (!tc.empty())
    by_step = {{"ball", stats_json(by_kind[0])},
               {"previous_region", stats_json(by_kind[1])},
               {"tree", stats_json(by_kind[2])}};
  const auto sn = offline::ComputeStats(nodes), st = offline::ComputeStats(tests),
             si = offline::ComputeStats(iters);
  const double hit_rate = pts.empty() ? 0 : double(hits) / pts.size();
  json j = {{"points", pts.size()},
            {"trajectory_points", trajectory_points},
            {"hit_rate", hit_rate},
            {"explicit_us", {{"median", se.median}, {"p99", se.p99}, {"max", se.max}}},
            {"online_us", {{"median", sq.median}, {"p99", sq.p99}, {"max", sq.max}}},
            {"reference_locate_us", {{"median", sr.median}, {"p99", sr.p99}, {"max", sr.max}}},
            {"explicit_hits_us", stats_json(te_hit)},
            {"controller_sequential_us", stats_json(tc)},
            {"controller_sequential_hits", sequential_hits},
            {"controller_sequential_ball_hits", sequential_ball},
            {"controller_sequential_by_step", by_step},
            {"controller_sequential_max_du0_difference", sequential_diff},
            {"controller_cold_caches", cold},
            {"explicit_misses_us", stats_json(te_miss)},
            {"nearest_us", stats_json(tn)},
            {"reference_nearest_us", stats_json(tnr)},
            {"locator_disagreements", disagreements},
            {"tree_misses_inside", tree_misses_inside},
            {"tree_misses_boundary", tree_misses_boundary},
            {"speedup", {{"median", se.median > 0 ? sq.median / se.median : 0.0},
                         {"max", se.max > 0 ? sq.max / se.max : 0.0}}},
            {"speedup_closed_loop", speedup_closed_loop},
            {"tree_nodes", {{"median", sn.median}, {"max", sn.max}}},
            {"halfspace_tests", {{"median", st.median}, {"max", st.max}}},
            {"qp_iterations", {{"median", si.median}, {"max", si.max}}},
            {"hits_compared", compared},
            {"hits_agreeing_1e-7", agree},
            {"max_abs_du0_difference", worst_diff},
            {"load_us", load_us},
            {"pack_us", pack_us},
            {"timer_overhead_us", timer_us},
            {"locator_bytes", locator.bytes()},
            {"table_bytes", t.PayloadBytes()},
            {"regions", t.num_regions()}};
  if (!plot_file.empty()) {
    char title[256];
    std::snprintf(title, sizeof title, "%s: %zu points, hit rate %.3f (explicit: lookup only; misses fall back to the QP)",
                  t.scenario.c_str(), pts.size(), hit_rate);
    const plot::PlotResult pr = PlotTimings(te, tq, title, plot_file);
    if (!pr.ok) throw std::runtime_error("--plot: " + pr.message);
    j["plot"] = pr.png_path;
  }
  if (a.Flag("json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%zu points, hit rate %.4f\n", pts.size(), hit_rate);
    std::printf("  explicit: median %.3f us, p99 %.3f us, max %.3f us (tree nodes median %.0f, halfspace tests median %.0f)\n",
                se.median, se.p99, se.max, sn.median, st.median);
    for (const auto& [name, v] : {std::pair{"hits", &te_hit}, std::pair{"misses", &te_miss}}) {
      if (v->empty()) continue;
      const auto st = offline::ComputeStats(*v);
      std::printf("    %s (%zu points): median %.3f us, p99 %.3f us, max %.3f us\n", name, v->size(),
                  st.median, st.p99, st.max);
    }
    if (!tn.empty()) {
      const auto a = offline::ComputeStats(tn), b = offline::ComputeStats(tnr);
      std::printf("    nearest candidate on a miss (the fallback's warm start): median %.3f us, "
                  "max %.3f us (as stored: %.3f / %.3f us)\n",
                  a.median, a.max, b.median, b.max);
    }
    if (!tc.empty()) {
      const auto c = offline::ComputeStats(tc);
      std::printf("  controller along the closed loop (%zu samples in turn: previous region's "
                  "interior ball, its rows, tree if needed, law): median %.3f us, p99 %.3f us, "
                  "max %.3f us; %ld hits (%ld in the ball), input vs the tree lookup's law: max "
                  "diff %.2e V\n",
                  tc.size(), c.median, c.p99, c.max, sequential_hits, sequential_ball, sequential_diff);
      const auto step_line = [](const char* what, const std::vector<double>& v) {
        if (v.empty()) return std::string(what) + " 0";
        const auto st = offline::ComputeStats(v);
        char buf[160];
        std::snprintf(buf, sizeof buf, "%s %zu (median %.3f, max %.3f us)", what, v.size(),
                      st.median, st.max);
        return std::string(buf);
      };
      std::printf("    by step: %s; %s; %s\n", step_line("in the ball", by_kind[0]).c_str(),
                  step_line("by the previous region's rows", by_kind[1]).c_str(),
                  step_line("by the tree (region changes, misses)", by_kind[2]).c_str());
      if (!speedup_closed_loop.empty())
        std::printf("    against the online QP on the same samples in the same order (median %.3f "
                    "us, max %.3f us): %.1fx median, %.1fx worst\n",
                    speedup_closed_loop["online_us"]["median"].get<double>(),
                    speedup_closed_loop["online_us"]["max"].get<double>(),
                    speedup_closed_loop["median"].get<double>(),
                    speedup_closed_loop["max"].get<double>());
    }
    if (!tc_cold.empty()) {
      const auto c = offline::ComputeStats(tc_cold), q = offline::ComputeStats(tq_cold),
                 w = offline::ComputeStats(tc_warmed), wu = offline::ComputeStats(t_warm);
      // " (K region changes: median M, max X us)", or "" when none was timed
      const auto changes = [](const std::vector<double>& v) {
        if (v.empty()) return std::string();
        const auto st = offline::ComputeStats(v);
        char buf[120];
        std::snprintf(buf, sizeof buf, " (%zu region changes: median %.3f, max %.3f us)", v.size(),
                      st.median, st.max);
        return std::string(buf);
      };
      std::printf("  with cold caches (every %ld-th sample, after a 64 MiB sweep): controller median "
                  "%.3f us, max %.3f us%s; online QP median %.3f us, max %.3f us: %.1fx median, "
                  "%.1fx worst\n",
                  cold_every, c.median, c.max, changes(tc_cold_tree).c_str(), q.median, q.max,
                  c.median > 0 ? q.median / c.median : 0, c.max > 0 ? q.max / c.max : 0);
      std::printf("    warmed first (ExplicitController::Warm after the sweep, median %.3f us, max "
                  "%.3f us): controller median %.3f us, max %.3f us%s; %.1fx median, %.1fx worst "
                  "against the cold QP\n",
                  wu.median, wu.max, w.median, w.max, changes(tc_warmed_tree).c_str(),
                  w.median > 0 ? q.median / w.median : 0, w.max > 0 ? q.max / w.max : 0);
    }
    std::printf("  online QP: median %.3f us, p99 %.3f us, max %.3f us (iterations median %.0f, max %.0f)\n",
                sq.median, sq.p99, sq.max, si.median, si.max);
    std::printf("  speed-up: %.1fx median, %.1fx worst; explicit vs QP on hits: max |du0 diff| %.2e\n",
                se.median > 0 ? sq.median / se.median : 0, se.max > 0 ? sq.max / se.max : 0, worst_diff);
    std::printf("  lookup on the table as stored: median %.3f us, p99 %.3f us, max %.3f us; "
                "disagreements with the packed lookup (region, leaf, nearest): %ld\n",
                sr.median, sr.p99, sr.max, disagreements);
    std::printf("  misses inside a stored region the tree did not list (a scan of all regions): "
                "%ld (+ %ld within 1e-7 of its boundary)\n",
                tree_misses_inside, tree_misses_boundary);
    std::printf("  table: %d regions, %zu bytes, loaded in %.0f us; packed copy %zu bytes in %.0f us\n",
                t.num_regions(), t.PayloadBytes(), load_us, locator.bytes(), pack_us);
    std::printf("  every time above includes two clock reads: %.3f us\n", timer_us);
  }
  return disagreements == 0 && tree_misses_inside == 0 && sequential_diff <= 1e-9 ? 0 : 1;
}

}  // namespace empc::cli
