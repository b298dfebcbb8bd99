// SPDX-License-Identifier: MIT
// empc inspect TABLE --slice D1,D2 ...: a 2D section of a table's partition
// (regions coloured by law, saturated laws hatched, optional closed-loop
// trajectory projected on the section), drawn with gnuplot.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/gnuplot_plot.h"
#include "empc/offline/partition_slice.h"
#include "empc/regions/table_io.h"

namespace empc::cli {
namespace {

using nlohmann::json;

std::vector<std::string> SplitComma(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != ' ') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

int ParseDim(const std::string& tok, const std::vector<std::string>& names) {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (tok == names[i]) return static_cast<int>(i);
  char* end = nullptr;
  const long v = std::strtol(tok.c_str(), &end, 10);
  if (tok.empty() || end != tok.c_str() + tok.size())
    throw UsageError("--slice: '" + tok + "' is neither a component index nor a name (" +
                     names.front() + " .. " + names.back() + ")");
  if (v < 0 || v >= static_cast<long>(names.size()))
    throw UsageError("--slice: component " + tok + " is outside [0, " +
                     std::to_string(names.size() - 1) + "]");
  return static_cast<int>(v);
}

// HSV (h in [0,1), s, v in [0,1]) -> "#rrggbb".
std::string Hsv(double h, double s, double v) {
  const double hh = h * 6;
  const int i = static_cast<int>(hh) % 6;
  const double f = hh - std::floor(hh);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (i) {
    case 1: r = q; g = v; b = p; break;
    case 2: r = p; g = v; b = t; break;
    case 3: r = p; g = q; b = v; break;
    case 4: r = t; g = p; b = v; break;
    case 5: r = v; g = p; b = q; break;
    default: break;
  }
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", static_cast<int>(std::lround(r * 255)),
                static_cast<int>(std::lround(g * 255)), static_cast<int>(std::lround(b * 255)));
  return buf;
}

// theta = [x - x_e; sigma; r - y_e] of every row of an `empc sim`
// trajectory.csv (columns found by name).
std::vector<std::vector<double>> TrajectoryTheta(const std::string& path, const regions::Table& t) {
  if (!t.is_mpc || t.parameter_dim != 10)
    throw std::runtime_error("--trajectory needs an MPC table (theta = [x - x_e; sigma; r - y_e])");
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open trajectory '" + path + "'");
  std::string header;
  if (!std::getline(in, header)) throw std::runtime_error(path + ": empty file");
  const std::vector<std::string> cols = SplitComma(header);
  const char* want[10] = {"psi", "phi", "psidot", "phidot", "omega_m", "omega_t",
                          "sigma_psi", "sigma_phi", "r_psi", "r_phi"};
  int idx[10];
  for (int k = 0; k < 10; ++k) {
    auto it = std::find(cols.begin(), cols.end(), want[k]);
    if (it == cols.end())
      throw std::runtime_error(path + ": no column '" + want[k] + "' (not an empc sim trajectory.csv)");
    idx[k] = static_cast<int>(it - cols.begin());
  }
  const regions::ControllerData& c = t.controller;
  std::vector<std::vector<double>> out;
  std::string line;
  long no = 1;
  while (std::getline(in, line)) {
    ++no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::vector<std::string> f = SplitComma(line);
    std::vector<double> th(10);
    for (int k = 0; k < 10; ++k) {
      if (idx[k] >= static_cast<int>(f.size()))
        throw std::runtime_error(path + ":" + std::to_string(no) + ": too few columns");
      const double v = ParseFiniteDouble(f[idx[k]], path + ":" + std::to_string(no));
      th[k] = k < 6 ? v - c.x_e[k] : k < 8 ? v : v - c.y_e[k - 8];
    }
    out.push_back(std::move(th));
  }
  return out;
}

const char* kSliceClass[3] = {"affine law", "one input saturated", "saturated (constant law)"};

}  // namespace

int RunInspectSlice(const Argv& argv) {
  Args a(argv, {"slice", "at", "at-sample", "trajectory", "out"}, {"json"});
  if (a.positional().size() != 1) throw UsageError("expected exactly one TABLE");
  const std::string out = a.String("out");
  const std::filesystem::path out_path(out);
  const std::string ext = out_path.extension().string();
  if (ext != ".png" && ext != ".svg") throw UsageError("--out must end in .png or .svg");
  const regions::Table t = regions::LoadTable(a.positional()[0]);
  const int p = t.parameter_dim;
  if (p < 2) throw std::runtime_error("a section needs a table with >= 2 parameters");
  const std::vector<std::string> names = offline::ParameterNames(t);
  const std::vector<std::string> dims = SplitComma(a.String("slice"));
  if (dims.size() != 2) throw UsageError("--slice takes two components, e.g. --slice 0,1");
  const int dx = ParseDim(dims[0], names), dy = ParseDim(dims[1], names);
  if (dx == dy) throw UsageError("--slice: the two components must differ");
  // Default section point: 0 where the domain contains it, else the centre.
  std::vector<double> at(p);
  for (int k = 0; k < p; ++k)
    at[k] = (t.domain_lb[k] <= 0 && 0 <= t.domain_ub[k]) ? 0.0 : 0.5 * (t.domain_lb[k] + t.domain_ub[k]);
  if (a.Has("at")) {
    const std::vector<std::string> v = SplitComma(a.String("at"));
    if (static_cast<int>(v.size()) != p)
      throw UsageError("--at needs " + std::to_string(p) + " comma-separated numbers, got " +
                       std::to_string(v.size()));
    for (int k = 0; k < p; ++k) at[k] = ParseFiniteDouble(v[k], "--at[" + std::to_string(k) + "]");
  }
  std::vector<std::vector<double>> traj;
  if (a.Has("at-sample") && !a.Has("trajectory")) throw UsageError("--at-sample needs --trajectory");
  if (a.Has("at-sample") && a.Has("at")) throw UsageError("give --at or --at-sample, not both");
  if (a.Has("trajectory")) traj = TrajectoryTheta(a.String("trajectory"), t);
  long at_sample = -1;
  if (a.Has("at-sample")) {
    if (traj.empty()) throw std::runtime_error(a.String("trajectory") + ": no samples");
    at_sample = a.Integer("at-sample", 0, 0, static_cast<long>(traj.size()) - 1);
    at = traj[at_sample];  // the section through the closed loop's theta at sample K
  }

  offline::PartitionSlice s;
  try {
    s = offline::SlicePartition(t, dx, dy, at);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }

  plot::Figure fig;
  fig.format = ext.substr(1);
  fig.width_px = 900;
  fig.height_px = 760;
  plot::Panel panel;
  std::ostringstream title;
  title << t.scenario << ": section " << names[dx] << " x " << names[dy] << ", "
        << s.polygons.size() << " regions";
  panel.title = title.str();
  panel.x_label = names[dx];
  panel.y_label = names[dy];
  panel.x_min = s.x_min;
  panel.x_max = s.x_max;
  panel.y_min = s.y_min;
  panel.y_max = s.y_max;
  panel.key = "outside bottom center horizontal";
  std::set<int> laws;
  int class_count[3] = {0, 0, 0};
  for (const offline::SlicePolygon& q : s.polygons) {
    plot::Polygon poly;
    for (const auto& v : q.vertices) {
      poly.x.push_back(v[0]);
      poly.y.push_back(v[1]);
    }
    // Colour by law id (golden-ratio hue sequence); saturated laws darker and hatched.
    const int cls = q.constant_rows == 0 ? 0 : q.constant_rows >= s.law_rows ? 2 : 1;
    ++class_count[cls];
    const double hue = std::fmod(q.law * 0.6180339887498949, 1.0);
    poly.fill = Hsv(hue, cls == 0 ? 0.35 : 0.5, cls == 0 ? 0.97 : cls == 1 ? 0.82 : 0.62);
    poly.pattern = cls == 0 ? -1 : cls == 1 ? 6 : 2;
    panel.polygons.push_back(std::move(poly));
    laws.insert(q.law);
  }
  for (int c = 0; c < 3; ++c)
    if (class_count[c] > 0)
      panel.polygon_keys.push_back({kSliceClass[c], c == 0 ? "#e8e8e8" : "#606060",
                                    c == 0 ? -1 : c == 1 ? 6 : 2});
  long in_box = 0;
  if (!traj.empty()) {
    plot::Series line;
    line.label = "closed-loop trajectory (projected)";
    line.color = "#000000";
    line.width = 1.6;
    for (const auto& th : traj) {
      line.x.push_back(th[dx]);
      line.y.push_back(th[dy]);
      in_box += th[dx] >= s.x_min && th[dx] <= s.x_max && th[dy] >= s.y_min && th[dy] <= s.y_max;
    }
    plot::Series start;
    start.style = "points";
    start.label = "start";
    start.color = "#d00000";
    start.point_size = 1.2;
    start.x = {traj.front()[dx]};
    start.y = {traj.front()[dy]};
    panel.series = {line, start};
    if (at_sample >= 0) {
      plot::Series here;
      here.style = "points";
      here.label = "sample " + std::to_string(at_sample) + " (section point)";
      here.color = "#0000d0";
      here.point_size = 1.6;
      here.x = {traj[at_sample][dx]};
      here.y = {traj[at_sample][dy]};
      panel.series.push_back(here);
    }
  }
  fig.panels.push_back(std::move(panel));
  const std::string dir = out_path.has_parent_path() ? out_path.parent_path().string() : ".";
  const plot::PlotResult r = plot::RenderPng(fig, dir, out_path.stem().string(), false);
  if (!r.ok) throw std::runtime_error(r.message);

  const double box = s.box_area();
  if (a.Flag("json")) {
    json polys = json::array();
    for (const auto& q : s.polygons) {
      json v = json::array();
      for (const auto& xy : q.vertices) v.push_back({xy[0], xy[1]});
      polys.push_back({{"region", q.region}, {"law", q.law}, {"area", q.area},
                       {"constant_rows", q.constant_rows}, {"vertices", v}});
    }
    json j = {{"dims", {dx, dy}},
              {"names", {names[dx], names[dy]}},
              {"at", at},
              {"at_sample", at_sample >= 0 ? json(at_sample) : json(nullptr)},
              {"box", {{"x", {s.x_min, s.x_max}}, {"y", {s.y_min, s.y_max}}}},
              {"box_area", box},
              {"covered_area", s.covered_area},
              {"covered_fraction", box > 0 ? s.covered_area / box : 0.0},
              {"regions_on_slice", s.polygons.size()},
              {"laws_on_slice", laws.size()},
              {"affine", class_count[0]},
              {"partly_saturated", class_count[1]},
              {"saturated", class_count[2]},
              {"trajectory_points", traj.size()},
              {"trajectory_points_in_box", in_box},
              {"out", r.png_path},
              {"polygons", polys}};
    std::cout << j.dump() << "\n";
  } else {
    std::printf("%s x %s: %zu regions (%zu laws; %d affine, %d one input saturated, %d saturated), "
                "%.1f %% of the section covered -> %s\n",
                names[dx].c_str(), names[dy].c_str(), s.polygons.size(), laws.size(), class_count[0],
                class_count[1], class_count[2], box > 0 ? 100 * s.covered_area / box : 0.0,
                r.png_path.c_str());
  }
  return 0;
}

}  // namespace empc::cli
