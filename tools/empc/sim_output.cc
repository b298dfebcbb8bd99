// SPDX-License-Identifier: MIT
#include "empc/sim_output.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "empc/cli_args.h"
#include "empc/regions/table_io.h"

namespace empc::cli {
namespace {

using nlohmann::json;

json Finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json Stats(const offline::TimingStats& s) {
  return {{"median", s.median}, {"p99", s.p99}, {"max", s.max}, {"mean", s.mean}};
}

}  // namespace

SimRun RunScenario(const offline::Scenario& s, const SimRunOptions& o) {
  SimRun run;
  run.controller = o.controller;
  if (o.controller == "online") {
    run.result = offline::SimulateOnline(s, o.duration, o.dump_qps);
  } else {
    const regions::Table table = regions::LoadTable(o.table);
    if (!table.is_mpc) throw std::runtime_error(o.table + ": not an MPC table");
    if (table.scenario != s.name && table.scenario + "-unconstrained" != s.name)
      std::fprintf(stderr, "warning: table was built for scenario '%s', simulating '%s'\n",
                   table.scenario.c_str(), s.name.c_str());
    run.result = offline::SimulateExplicit(s, table, o.duration);
  }
  run.metrics = offline::ComputeMetrics(s, run.result);
  return run;
}

json MetricsJson(const offline::Scenario& s, const SimRun& run) {
  const offline::ClosedLoopMetrics& m = run.metrics;
  json axes = json::object();
  for (const auto& ax : m.axes) {
    json segs = json::array();
    for (const auto& g : ax.segments)
      segs.push_back({{"t_start", g.t_start}, {"t_end", g.t_end}, {"reference", g.reference},
                      {"step", g.step}, {"final_error", g.final_error},
                      {"overshoot", g.overshoot}, {"overshoot_percent", g.overshoot_percent},
                      {"rise_time", g.rise_time < 0 ? json(nullptr) : json(g.rise_time)},
                      {"settling_time", g.settling_time < 0 ? json(nullptr) : json(g.settling_time)}});
    json errors = json::array();
    for (const auto& g : ax.segments) errors.push_back(g.final_error);
    axes[ax.name] = {{"iae", ax.iae}, {"errors_at_half_period_ends", errors},
                     {"max_abs_error_last_second", ax.max_abs_error_last_second},
                     {"segments", segs}};
  }
  json status = json::object();
  for (const auto& kv : m.status_counts) status[kv.first] = kv.second;
  json j = {{"scenario", s.name},
            {"controller", run.controller},
            {"samples", m.samples},
            {"duration", m.samples * s.mpc.Ts},
            {"horizon", s.mpc.horizon},
            {"axes", axes},
            {"max_abs_u", {m.max_abs_u[0], m.max_abs_u[1]}},
            {"inputs_within_bounds", m.inputs_within_bounds},
            {"worst_output_constraint_violation", m.worst_constraint_violation},
            {"min_obstacle_clearance", Finite(m.min_obstacle_clearance)},
            {"obstacle_hit", m.obstacle_hit},
            {"qp_time_us", Stats(m.solve_us)},
            {"qp_iterations", Stats(m.iterations)},
            {"status_counts", status}};
  if (run.controller == "explicit" || run.controller == "scheduled") {
    j["hit_rate"] = m.hit_rate;
    j["lookup_time_us"] = Stats(m.lookup_us);
  }
  return j;
}

plot::PlotResult PlotClosedLoop(const offline::Scenario& s, const SimRun& run,
                                const SimRun* free_run, const std::string& dir,
                                const std::string& name) {
  const bool two = free_run != nullptr;
  plot::Figure fig;
  fig.title = s.name + " (" + run.controller + " MPC, N = " + std::to_string(s.mpc.horizon) + ")";
  fig.rows = 3;
  fig.cols = two ? 2 : 1;
  fig.width_px = two ? 1500 : 900;
  fig.height_px = 1000;
  auto panels_for = [&](const SimRun& r, const std::string& tag, bool constrained) {
    std::vector<plot::Panel> out(3);
    const char* axis_names[2] = {"pitch psi [rad]", "yaw phi [rad]"};
    for (int ax = 0; ax < 2; ++ax) {
      plot::Panel& p = out[ax];
      p.title = tag + (ax == 0 ? ": pitch" : ": yaw");
      p.x_label = "t [s]";
      p.y_label = axis_names[ax];
      plot::Series y, ref;
      for (const auto& smp : r.result.samples) {
        y.x.push_back(smp.t);
        y.y.push_back(smp.x(ax));
        ref.x.push_back(smp.t);
        ref.y.push_back(smp.r(ax));
      }
      y.label = ax == 0 ? "psi" : "phi";
      y.color = "#1f4e9c";
      ref.label = "reference";
      ref.color = "#c0392b";
      ref.dashed = true;
      ref.style = "steps";
      p.series = {ref, y};
      if (constrained) {
        if (std::isfinite(s.mpc.y_min(ax)))
          p.hlines.push_back({s.mpc.y_min(ax), "constraint", "#e67e22", true});
        if (std::isfinite(s.mpc.y_max(ax)))
          p.hlines.push_back({s.mpc.y_max(ax), "constraint", "#e67e22", true});
      }
      if (std::isfinite(s.obstacle_low(ax)))
        p.hlines.push_back({s.obstacle_low(ax), "obstacle", "#000000", false});
      if (std::isfinite(s.obstacle_high(ax)))
        p.hlines.push_back({s.obstacle_high(ax), "obstacle", "#000000", false});
    }
    plot::Panel& pu = out[2];
    pu.title = tag + ": inputs";
    pu.x_label = "t [s]";
    pu.y_label = "u [V]";
    plot::Series um, ut;
    for (const auto& smp : r.result.samples) {
      um.x.push_back(smp.t);
      um.y.push_back(smp.u(0));
      ut.x.push_back(smp.t);
      ut.y.push_back(smp.u(1));
    }
    um.label = "u_m";
    um.color = "#1f4e9c";
    ut.label = "u_t";
    ut.color = "#27ae60";
    um.style = ut.style = "steps";
    pu.series = {um, ut};
    pu.hlines = {{s.mpc.u_max(0), "limits", "#808080", true}, {s.mpc.u_min(0), "", "#808080", true}};
    pu.y_min = std::min(s.mpc.u_min(0), s.mpc.u_min(1)) - 0.3;
    pu.y_max = std::max(s.mpc.u_max(0), s.mpc.u_max(1)) + 0.3;
    return out;
  };
  if (two) {
    const auto left = panels_for(*free_run, "without output constraint", false);
    const auto right = panels_for(run, "with output constraint", true);
    for (int row = 0; row < 3; ++row) {
      fig.panels.push_back(left[row]);
      fig.panels.push_back(right[row]);
    }
  } else {
    fig.panels = panels_for(run, s.name, true);
  }
  return plot::RenderPng(fig, dir, name, false);
}

void PrintSummary(std::FILE* out, const offline::Scenario& s, const json& m) {
  std::fprintf(out, "%s (%s): %ld samples, max|u| = [%.3f, %.3f] V, inputs within bounds: %s\n",
               s.name.c_str(), m["controller"].get<std::string>().c_str(),
               m["samples"].get<long>(), m["max_abs_u"][0].get<double>(),
               m["max_abs_u"][1].get<double>(), m["inputs_within_bounds"].get<bool>() ? "yes" : "NO");
  for (const char* ax : {"pitch", "yaw"}) {
    const json& a = m["axes"][ax];
    std::fprintf(out, "  %-5s IAE %.4f, error at half-period ends:", ax, a["iae"].get<double>());
    for (const auto& e : a["errors_at_half_period_ends"]) std::fprintf(out, " %.2e", e.get<double>());
    std::fprintf(out, "\n");
  }
  if (s.has_output_constraints()) {
    std::fprintf(out, "  worst output-constraint violation %.2e rad, min obstacle clearance %s\n",
                 m["worst_output_constraint_violation"].get<double>(),
                 m["min_obstacle_clearance"].is_null()
                     ? "n/a"
                     : std::to_string(m["min_obstacle_clearance"].get<double>()).c_str());
    if (m.contains("unconstrained"))
      std::fprintf(out, "  without the constraint: min obstacle clearance %s (%s)\n",
                   m["unconstrained"]["min_obstacle_clearance"].is_null()
                       ? "n/a"
                       : std::to_string(m["unconstrained"]["min_obstacle_clearance"].get<double>()).c_str(),
                   m["unconstrained"]["obstacle_hit"].get<bool>() ? "obstacle HIT" : "clear");
  }
  if (m.contains("hit_rate"))
    std::fprintf(out, "  explicit table hit rate %.4f; lookup time median %.3f us, p99 %.3f us, max %.3f us\n",
                 m["hit_rate"].get<double>(), m["lookup_time_us"]["median"].get<double>(),
                 m["lookup_time_us"]["p99"].get<double>(), m["lookup_time_us"]["max"].get<double>());
  const json& t = m["qp_time_us"];
  if (m["qp_iterations"]["max"].get<double>() > 0 || !m.contains("hit_rate"))
  std::fprintf(out, "  QP time: median %.2f us, p99 %.2f us, max %.2f us; iterations median %.0f, max %.0f\n",
               t["median"].get<double>(), t["p99"].get<double>(), t["max"].get<double>(),
               m["qp_iterations"]["median"].get<double>(), m["qp_iterations"]["max"].get<double>());
}

std::string ControllerArg(const Args& a, const std::string& fallback) {
  const std::string controller = a.String("controller", fallback);
  if (controller != "online" && controller != "explicit" && controller != "scheduled")
    throw UsageError("--controller must be 'online', 'explicit' or 'scheduled'");
  if (controller == "explicit" && !a.Has("table"))
    throw UsageError("--controller explicit needs --table FILE");
  if (controller == "scheduled" && !a.Has("bundle"))
    throw UsageError("--controller scheduled needs --bundle DIR");
  return controller;
}

}  // namespace empc::cli
