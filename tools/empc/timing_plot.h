// SPDX-License-Identifier: MIT
#pragma once
// Timing figure of `empc bench --plot`: histogram (logarithmic bins) and
// empirical CDF of the explicit lookup and online QP times on the same points.

#include <string>
#include <vector>

#include "empc/gnuplot_plot.h"

namespace empc::cli {

/// `out_file` ends in .png or .svg (throws UsageError otherwise).
plot::PlotResult PlotTimings(const std::vector<double>& explicit_us,
                             const std::vector<double>& online_us, const std::string& title,
                             const std::string& out_file);

}  // namespace empc::cli
