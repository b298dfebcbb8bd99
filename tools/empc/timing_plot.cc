// SPDX-License-Identifier: MIT
#include "empc/timing_plot.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "empc/cli_args.h"

namespace empc::cli {
namespace {

// Histogram over logarithmic bins [e_k, e_{k+1}) shared by both series,
// drawn as a step outline (x: bin edges, y: share of points in the bin).
plot::Series Histogram(const std::vector<double>& v, const std::vector<double>& edges,
                       const std::string& label, const std::string& color) {
  std::vector<double> count(edges.size() - 1, 0.0);
  const double l0 = std::log10(edges.front()), step = std::log10(edges[1]) - l0;
  for (double t : v) {
    const double tt = std::max(t, edges.front());
    const long k = std::clamp(static_cast<long>((std::log10(tt) - l0) / step), 0L,
                              static_cast<long>(count.size()) - 1);
    count[k] += 1.0 / v.size();
  }
  plot::Series s;
  s.label = label;
  s.color = color;
  s.width = 2;
  for (std::size_t k = 0; k < count.size(); ++k) {
    s.x.push_back(edges[k]);
    s.y.push_back(count[k]);
    s.x.push_back(edges[k + 1]);
    s.y.push_back(count[k]);
  }
  return s;
}

plot::Series Cdf(std::vector<double> v, const std::string& label, const std::string& color) {
  std::sort(v.begin(), v.end());
  plot::Series s;
  s.label = label;
  s.color = color;
  s.style = "steps";
  s.width = 2;
  for (std::size_t i = 0; i < v.size(); ++i) {
    s.x.push_back(std::max(v[i], 1e-3));
    s.y.push_back(static_cast<double>(i + 1) / v.size());
  }
  return s;
}

}  // namespace

plot::PlotResult PlotTimings(const std::vector<double>& te, const std::vector<double>& tq,
                             const std::string& title, const std::string& out_file) {
  const std::filesystem::path out(out_file);
  const std::string ext = out.extension().string();
  if (ext != ".png" && ext != ".svg") throw UsageError("--plot must end in .png or .svg");
  plot::Figure fig;
  fig.format = ext.substr(1);
  fig.title = title;
  fig.rows = 1;
  fig.cols = 2;
  fig.width_px = 1200;
  fig.height_px = 500;
  if (te.empty() || tq.empty()) {
    plot::PlotResult r;
    r.message = "no timings to plot";
    return r;
  }
  // 40 logarithmic bins spanning both series (times below 1 ns clamp to 1 ns).
  double lo = 1e300, hi = 0;
  for (const auto* v : {&te, &tq})
    for (double t : *v) {
      lo = std::min(lo, std::max(t, 1e-3));
      hi = std::max(hi, t);
    }
  lo = std::pow(10.0, std::floor(std::log10(lo) * 4) / 4);
  hi = std::pow(10.0, std::ceil(std::log10(std::max(hi, lo * 10)) * 4) / 4);
  std::vector<double> edges;
  const int bins = 40;
  for (int k = 0; k <= bins; ++k) edges.push_back(lo * std::pow(hi / lo, double(k) / bins));

  // Both panels: time per point on the same logarithmic axis.
  const auto time_panel = [&](const char* title, const char* y_label) {
    plot::Panel panel;
    panel.title = title;
    panel.x_label = "time per point [us]";
    panel.y_label = y_label;
    panel.log_x = true;
    panel.x_min = lo;
    panel.x_max = hi;
    return panel;
  };
  plot::Panel h = time_panel("histogram (logarithmic bins)", "share of points");
  h.series = {Histogram(te, edges, "explicit lookup", "#1f77b4"),
              Histogram(tq, edges, "online QP", "#d62728")};
  plot::Panel c = time_panel("empirical CDF", "share of points <= t");
  c.y_min = 0;
  c.y_max = 1.02;
  c.key = "bottom right";
  c.series = {Cdf(te, "explicit lookup", "#1f77b4"), Cdf(tq, "online QP", "#d62728")};
  fig.panels = {h, c};
  const std::string dir = out.has_parent_path() ? out.parent_path().string() : ".";
  return plot::RenderPng(fig, dir, out.stem().string(), false);
}

}  // namespace empc::cli
