// SPDX-License-Identifier: MIT
#pragma once
// Small gnuplot front end for the empc tools: a Figure is a rows x cols grid
// of Panels; each panel holds line series, dashed horizontal reference lines
// (limits, constraints, obstacles), and optionally one gridded field shown as
// a colour map with contour lines (or as a plain colour map), and filled
// polygons (partition sections). RenderPng() writes the data files and a
// gnuplot script into an output directory and runs `gnuplot` (pngcairo, or
// svg with Figure::format = "svg") to produce NAME.png / NAME.svg. It never
// throws for plotting
// problems: a missing gnuplot or a failed run comes back as PlotResult::ok =
// false with a one-line message, and the caller decides whether that is an
// error or a warning.

#include <optional>
#include <string>
#include <vector>

namespace empc::cli::plot {

/// One curve. `style`: "lines", "points", "linespoints" or "steps". A NaN
/// in x or y breaks the line (gnuplot "blank line").
struct Series {
  std::vector<double> x, y;
  std::string label;           ///< key entry; empty = no key entry
  std::string style = "lines";
  std::string color;           ///< "#rrggbb"; empty = gnuplot's default cycle
  double width = 1.5;
  bool dashed = false;
  double point_size = 0.5;     ///< for "points" / "linespoints"
};

/// Horizontal reference line y = value across the panel (dashed by default).
struct HLine {
  double value = 0;
  std::string label;
  std::string color = "#808080";
  bool dashed = true;
};

/// Field z(x_i, y_j) on a rectangular grid, z[i * y.size() + j].
struct GridField {
  std::vector<double> x, y, z;
  std::string z_label;                        ///< colour-box label
  std::optional<double> z_min, z_max;         ///< colour range (auto if unset)
  bool contour_lines = true;                  ///< draw contour lines
  int label_every = 60;                       ///< label each n-th contour point; 0 = none
  std::vector<double> levels;                 ///< contour levels; empty = auto
  bool color_map = true;                      ///< colour map under the lines
};

/// Filled, closed polygon; `pattern` >= 0 draws gnuplot fill pattern
/// `pattern` (hatching) in black over the fill.
struct Polygon {
  std::vector<double> x, y;
  std::string fill = "#c0c0c0";  ///< "#rrggbb"
  int pattern = -1;
};

/// Key entry for a class of polygons (drawn as a filled box).
struct PolygonKey {
  std::string label;
  std::string fill = "#c0c0c0";
  int pattern = -1;
};

struct Panel {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  std::vector<HLine> hlines;
  std::optional<GridField> field;
  std::vector<Polygon> polygons;        ///< drawn below the series
  std::vector<PolygonKey> polygon_keys;
  bool log_x = false, log_y = false;    ///< logarithmic axes
  /// Axis ranges; unset = autoscale (a field panel defaults to its grid).
  std::optional<double> x_min, x_max, y_min, y_max;
  std::string key = "top right";  ///< gnuplot "set key ..." argument; "off" hides
};

struct Figure {
  std::string title;
  int rows = 1, cols = 1;
  int width_px = 1000, height_px = 700;
  std::string format = "png";  ///< "png" (pngcairo) or "svg"
  std::vector<Panel> panels;  ///< row-major, at most rows * cols
};

struct PlotResult {
  bool ok = false;
  std::string png_path, script_path;
  std::string message;  ///< one line; set when !ok
};

/// True when `gnuplot --version` runs; `version` receives its output line.
bool GnuplotAvailable(std::string* version = nullptr);

/// Writes DIR/NAME.gp, DIR/NAME.data/* and runs gnuplot to make DIR/NAME.png
/// (DIR/NAME.svg for format "svg"; DIR is created). With keep_sources = false the script and data are
/// deleted after a successful run.
PlotResult RenderPng(const Figure& figure, const std::string& dir, const std::string& name,
                     bool keep_sources = true);

}  // namespace empc::cli::plot
