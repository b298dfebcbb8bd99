// SPDX-License-Identifier: MIT
#include "empc/gnuplot_plot.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace empc::cli::plot {
namespace {

namespace fs = std::filesystem;

// gnuplot single-quoted string: only ' needs escaping (as '').
std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("''") : std::string(1, c);
  return out + "'";
}

// POSIX shell single quoting.
std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string Num(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

std::string Range(const std::optional<double>& lo, const std::optional<double>& hi) {
  return "[" + (lo ? Num(*lo) : std::string("*")) + ":" + (hi ? Num(*hi) : std::string("*")) + "]";
}

std::string FirstLine(const std::string& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t^") == std::string::npos) continue;
    last = line;
    if (line.find("error") != std::string::npos || line.find("line ") != std::string::npos) break;
  }
  return last;
}

bool WriteSeries(const Series& s, const fs::path& file, std::string* err) {
  if (s.x.size() != s.y.size()) {
    *err = "series '" + s.label + "': x and y differ in length";
    return false;
  }
  std::ofstream out(file);
  out.precision(17);
  for (size_t i = 0; i < s.x.size(); ++i) {
    if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
      out << s.x[i] << ' ' << s.y[i] << '\n';
    else
      out << '\n';
  }
  if (!out) {
    *err = "cannot write " + file.string();
    return false;
  }
  return true;
}

// "#rrggbb" -> 0xrrggbb for gnuplot's "rgb variable".
long RgbValue(const std::string& c) {
  if (c.size() != 7 || c[0] != '#') return 0xc0c0c0;
  return std::strtol(c.c_str() + 1, nullptr, 16);
}

// Polygons as blank-line separated closed blocks "x y rgb"; only those with
// `pattern` when pattern_filter >= 0.
bool WritePolygons(const std::vector<Polygon>& polys, int pattern_filter, const fs::path& file,
                   std::string* err) {
  std::ofstream out(file);
  out.precision(17);
  for (const Polygon& q : polys) {
    if (q.x.size() != q.y.size() || q.x.size() < 3) {
      *err = "polygon needs >= 3 vertices and x, y of equal length";
      return false;
    }
    if (pattern_filter >= 0 && q.pattern != pattern_filter) continue;
    const long rgb = RgbValue(q.fill);
    for (std::size_t i = 0; i <= q.x.size(); ++i) {
      const std::size_t k = i % q.x.size();
      out << q.x[k] << ' ' << q.y[k] << ' ' << rgb << '\n';
    }
    out << '\n';
  }
  if (!out) {
    *err = "cannot write " + file.string();
    return false;
  }
  return true;
}

bool WriteGrid(const GridField& g, const fs::path& file, std::string* err) {
  if (g.x.empty() || g.y.empty() || g.z.size() != g.x.size() * g.y.size()) {
    *err = "grid field: z must have x.size() * y.size() entries";
    return false;
  }
  std::ofstream out(file);
  out.precision(17);
  for (size_t i = 0; i < g.x.size(); ++i) {
    for (size_t j = 0; j < g.y.size(); ++j) {
      const double z = g.z[i * g.y.size() + j];
      out << g.x[i] << ' ' << g.y[j] << ' ';
      if (std::isfinite(z)) out << z; else out << "NaN";
      out << '\n';
    }
    out << '\n';
  }
  if (!out) {
    *err = "cannot write " + file.string();
    return false;
  }
  return true;
}

std::string SeriesStyle(const Series& s) {
  std::string st = "with " + s.style;
  if (s.style == "points" || s.style == "linespoints") st += " pt 7 ps " + Num(s.point_size);
  if (s.style != "points") st += " lw " + Num(s.width);
  if (s.dashed) st += " dt 2";
  if (!s.color.empty()) st += " lc rgb " + Quote(s.color);
  st += s.label.empty() ? " notitle" : " title " + Quote(s.label);
  return st;
}

}  // namespace

bool GnuplotAvailable(std::string* version) {
  FILE* pipe = popen("gnuplot --version 2>/dev/null", "r");
  if (pipe == nullptr) return false;
  char buf[256] = {0};
  std::string text;
  while (std::fgets(buf, sizeof buf, pipe) != nullptr) text += buf;
  const int rc = pclose(pipe);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  if (version != nullptr) *version = text;
  return rc == 0 && !text.empty();
}

PlotResult RenderPng(const Figure& figure, const std::string& dir, const std::string& name,
                     bool keep_sources) {
  PlotResult r;
  if (figure.rows < 1 || figure.cols < 1 ||
      figure.panels.size() > static_cast<size_t>(figure.rows * figure.cols)) {
    r.message = "figure '" + name + "': more panels than rows x cols";
    return r;
  }
  if (!GnuplotAvailable()) {
    r.message = "gnuplot not found (install gnuplot-nox to get " + name + ".png)";
    return r;
  }
  std::error_code ec;
  const fs::path out_dir(dir);
  const fs::path data_dir = out_dir / (name + ".data");
  fs::create_directories(data_dir, ec);
  if (ec) {
    r.message = "cannot create " + data_dir.string() + ": " + ec.message();
    return r;
  }
  if (figure.format != "png" && figure.format != "svg") {
    r.message = "figure '" + name + "': format must be png or svg";
    return r;
  }
  const bool svg = figure.format == "svg";
  const fs::path png = out_dir / (name + (svg ? ".svg" : ".png"));
  const fs::path script = out_dir / (name + ".gp");
  const fs::path log = out_dir / (name + ".gnuplot.log");
  r.png_path = png.string();
  r.script_path = script.string();

  std::ostringstream gp;
  gp << "# generated by empc (tools/empc/gnuplot_plot.cc)\n"
     << "set encoding utf8\n"
     << (svg ? "set terminal svg size " : "set terminal pngcairo size ") << figure.width_px
     << "," << figure.height_px << " font 'Sans,10' noenhanced\n"
     << "set output " << Quote(png.string()) << "\n"
     << "set palette defined (0 '#440154', 1 '#3b528b', 2 '#21918c', 3 '#5ec962', 4 '#fde725')\n";

  // Contour lines are traced into tables first (not inside multiplot).
  std::string err;
  for (size_t k = 0; k < figure.panels.size(); ++k) {
    const Panel& p = figure.panels[k];
    if (!p.field) continue;
    const fs::path grid = data_dir / ("p" + std::to_string(k + 1) + "_grid.dat");
    if (!WriteGrid(*p.field, grid, &err)) {
      r.message = "figure '" + name + "' panel " + std::to_string(k + 1) + ": " + err;
      return r;
    }
    if (!p.field->contour_lines) continue;
    gp << "set view map\nset contour base\nunset surface\n";
    if (p.field->levels.empty()) {
      gp << "set cntrparam levels auto 10\n";
    } else {
      gp << "set cntrparam levels discrete ";
      for (size_t i = 0; i < p.field->levels.size(); ++i)
        gp << (i ? "," : "") << Num(p.field->levels[i]);
      gp << "\n";
    }
    const fs::path table = data_dir / ("p" + std::to_string(k + 1) + "_contour.dat");
    gp << "set table " << Quote(table.string()) << "\n"
       << "splot " << Quote(grid.string()) << " using 1:2:3 with lines notitle\n"
       << "unset table\nunset contour\nset surface\n";
  }

  const bool multi = figure.rows * figure.cols > 1;
  if (multi) {
    gp << "set multiplot layout " << figure.rows << "," << figure.cols;
    if (!figure.title.empty()) gp << " title " << Quote(figure.title) << " font 'Sans,12'";
    gp << "\n";
  } else if (!figure.title.empty() && figure.panels.size() == 1 &&
             figure.panels[0].title.empty()) {
    gp << "set title " << Quote(figure.title) << "\n";
  }
  for (size_t k = 0; k < figure.panels.size(); ++k) {
    const Panel& p = figure.panels[k];
    const std::string tag = "p" + std::to_string(k + 1);
    if (!p.title.empty() || multi) gp << "set title " << Quote(p.title) << "\n";
    std::optional<double> x_min = p.x_min, x_max = p.x_max, y_min = p.y_min, y_max = p.y_max;
    if (p.field) {  // image pixels are centred on the grid points
      const std::vector<double>& fx = p.field->x;
      const std::vector<double>& fy = p.field->y;
      const double hx = fx.size() > 1 ? 0.5 * (fx.back() - fx.front()) / (fx.size() - 1) : 0.5;
      const double hy = fy.size() > 1 ? 0.5 * (fy.back() - fy.front()) / (fy.size() - 1) : 0.5;
      if (!x_min) x_min = fx.front() - hx;
      if (!x_max) x_max = fx.back() + hx;
      if (!y_min) y_min = fy.front() - hy;
      if (!y_max) y_max = fy.back() + hy;
    }
    gp << "set xlabel " << Quote(p.x_label) << "\nset ylabel " << Quote(p.y_label) << "\n"
       << "set xrange " << Range(x_min, x_max) << "\n"
       << "set yrange " << Range(y_min, y_max) << "\n"
       << "set grid\n"
       << (p.log_x ? "set logscale x\n" : "unset logscale x\n")
       << (p.log_y ? "set logscale y\n" : "unset logscale y\n");
    if (p.key == "off") gp << "unset key\n"; else gp << "set key " << p.key << "\n";
    std::vector<std::string> items;
    if (p.field) {
      const GridField& f = *p.field;
      const std::string grid = (data_dir / (tag + "_grid.dat")).string();
      gp << "set cblabel " << Quote(f.z_label) << "\n"
         << "set cbrange " << Range(f.z_min, f.z_max) << "\n";
      if (f.color_map) {
        gp << "set colorbox\n";
        items.push_back(Quote(grid) + " using 1:2:3 with image notitle");
      } else {
        gp << "unset colorbox\n";
      }
      if (f.contour_lines) {
        const std::string table = (data_dir / (tag + "_contour.dat")).string();
        items.push_back(Quote(table) + " using 1:2 with lines lc rgb '#000000' lw 1 notitle");
        if (f.label_every > 0)
          items.push_back(Quote(table) + " using 1:2:(sprintf('%g', $3)) every " +
                          std::to_string(f.label_every) +
                          " with labels font ',8' textcolor rgb '#000000' notitle");
      }
    } else {
      gp << "unset colorbox\n";
    }
    if (!p.polygons.empty()) {
      const fs::path file = data_dir / (tag + "_polygons.dat");
      if (!WritePolygons(p.polygons, -1, file, &err)) {
        r.message = "figure '" + name + "' panel " + std::to_string(k + 1) + ": " + err;
        return r;
      }
      items.push_back(Quote(file.string()) +
                      " using 1:2:3 with filledcurves closed fc rgb variable fs solid 1.0 "
                      "border lc rgb '#303030' lw 0.4 notitle");
      std::set<int> patterns;
      for (const Polygon& q : p.polygons)
        if (q.pattern >= 0) patterns.insert(q.pattern);
      for (int pat : patterns) {
        const fs::path hatch = data_dir / (tag + "_hatch" + std::to_string(pat) + ".dat");
        if (!WritePolygons(p.polygons, pat, hatch, &err)) {
          r.message = "figure '" + name + "' panel " + std::to_string(k + 1) + ": " + err;
          return r;
        }
        items.push_back(Quote(hatch.string()) + " using 1:2 with filledcurves closed fs transparent pattern " +
                        std::to_string(pat) + " noborder lc rgb '#000000' notitle");
      }
    }
    for (const PolygonKey& key : p.polygon_keys)
      items.push_back("keyentry with filledcurves fc rgb " + Quote(key.fill) +
                      (key.pattern >= 0 ? " fs pattern " + std::to_string(key.pattern)
                                        : std::string(" fs solid 1.0")) +
                      " title " + Quote(key.label));
    for (size_t j = 0; j < p.series.size(); ++j) {
      const fs::path file = data_dir / (tag + "_s" + std::to_string(j + 1) + ".dat");
      if (!WriteSeries(p.series[j], file, &err)) {
        r.message = "figure '" + name + "' panel " + std::to_string(k + 1) + ": " + err;
        return r;
      }
      items.push_back(Quote(file.string()) + " using 1:2 " + SeriesStyle(p.series[j]));
    }
    for (const HLine& h : p.hlines) {
      std::string item = Num(h.value) + " with lines lw 1.2 lc rgb " + Quote(h.color);
      if (h.dashed) item += " dt 2";
      item += h.label.empty() ? " notitle" : " title " + Quote(h.label);
      items.push_back(item);
    }
    if (items.empty()) {
      // An empty panel still occupies its slot of the layout.
      gp << "set key off\nplot [0:1][0:1] NaN notitle\n";
      continue;
    }
    gp << "plot ";
    for (size_t i = 0; i < items.size(); ++i) gp << (i ? ", \\\n     " : "") << items[i];
    gp << "\n";
  }
  if (multi) gp << "unset multiplot\n";
  gp << "set output\n";

  {
    std::ofstream out(script);
    out << gp.str();
    if (!out) {
      r.message = "cannot write " + script.string();
      return r;
    }
  }
  const std::string cmd =
      "gnuplot " + ShellQuote(script.string()) + " > " + ShellQuote(log.string()) + " 2>&1";
  fs::remove(png, ec);  // so a failed run cannot leave an old picture behind
  const int rc = std::system(cmd.c_str());
  if (rc != 0 || !fs::exists(png)) {
    r.message = "gnuplot failed on " + script.string() + ": " + FirstLine(log.string());
    return r;
  }
  fs::remove(log, ec);
  if (!keep_sources) {
    fs::remove(script, ec);
    fs::remove_all(data_dir, ec);
    r.script_path.clear();
  }
  r.ok = true;
  return r;
}

}  // namespace empc::cli::plot
