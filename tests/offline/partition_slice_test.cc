// SPDX-License-Identifier: MIT
// 2D sections of table partitions: exact polygons of a known table, areas
// against sampling and against the online point location, no overlaps.
#include "empc/offline/partition_slice.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "empc/offline/explicit_builder.h"
#include "empc/online/explicit_controller.h"
#include "support/sanitized.h"

namespace empc::offline {
namespace {

// z = clip(-theta, -1, 1) on [-2, 2]^2: 9 regions (centre 2x2, four 2x1
// edges with one input saturated, four 1x1 corners with both saturated).
regions::Table ClipTable() {
  MpqpProblem p;
  p.H = Eigen::Matrix2d::Identity();
  p.f = Eigen::Vector2d::Zero();
  p.F = Eigen::Matrix2d::Identity();
  p.A.resize(4, 2);
  p.A << 1, 0, 0, 1, -1, 0, 0, -1;
  p.b = Eigen::Vector4d::Ones();
  p.B = Eigen::MatrixXd::Zero(4, 2);
  p.T.resize(0, 2);
  p.t.resize(0);
  p.theta_lb = Eigen::Vector2d::Constant(-2);
  p.theta_ub = Eigen::Vector2d::Constant(2);
  MpqpOptions o;
  o.progress = false;
  return BuildMpqpTable(p, o, "clip");
}

// Signed distance-like test: p strictly inside the convex CCW polygon with
// margin eps (all edge cross products > eps * edge length).
bool StrictlyInside(const SlicePolygon& q, double x, double y, double eps) {
  const auto& v = q.vertices;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& a = v[i];
    const auto& b = v[(i + 1) % v.size()];
    const double ex = b[0] - a[0], ey = b[1] - a[1];
    const double cross = ex * (y - a[1]) - ey * (x - a[0]);
    if (cross <= eps * std::hypot(ex, ey)) return false;
  }
  return true;
}

// Separating-axis test: the interiors of two convex polygons are disjoint iff
// an edge of one has every vertex of the other on its outer side.
bool InteriorsDisjoint(const SlicePolygon& p, const SlicePolygon& q, double eps) {
  auto separates = [eps](const SlicePolygon& a, const SlicePolygon& b) {
    for (std::size_t i = 0; i < a.vertices.size(); ++i) {
      const auto& s = a.vertices[i];
      const auto& e = a.vertices[(i + 1) % a.vertices.size()];
      const double ex = e[0] - s[0], ey = e[1] - s[1], len = std::hypot(ex, ey);
      bool all_out = true;
      for (const auto& w : b.vertices)
        all_out &= ex * (w[1] - s[1]) - ey * (w[0] - s[0]) <= eps * len;
      if (all_out) return true;
    }
    return false;
  };
  return separates(p, q) || separates(q, p);
}

TEST(PartitionSlice, ClipTableHasTheKnownNineRectangles) {
  const regions::Table t = ClipTable();
  ASSERT_EQ(t.num_regions(), 9);
  const PartitionSlice s = SlicePartition(t, 0, 1, {0, 0});
  ASSERT_EQ(s.polygons.size(), 9u);
  EXPECT_DOUBLE_EQ(s.box_area(), 16.0);
  EXPECT_NEAR(s.covered_area, 16.0, 1e-12);
  int by_area[3] = {0, 0, 0};  // 1, 2, 4
  int by_class[3] = {0, 0, 0};
  for (const SlicePolygon& q : s.polygons) {
    EXPECT_EQ(q.vertices.size(), 4u);
    const int k = std::abs(q.area - 1) < 1e-12 ? 0 : std::abs(q.area - 2) < 1e-12 ? 1 : std::abs(q.area - 4) < 1e-12 ? 2 : -1;
    ASSERT_GE(k, 0) << "unexpected area " << q.area;
    ++by_area[k];
    ++by_class[q.constant_rows];
    // Corners (area 1) have a constant law, edges one constant row, the centre none.
    EXPECT_EQ(q.constant_rows, 2 - k);
  }
  EXPECT_EQ(by_area[0], 4);
  EXPECT_EQ(by_area[1], 4);
  EXPECT_EQ(by_area[2], 1);
  for (std::size_t i = 0; i < s.polygons.size(); ++i)
    for (std::size_t j = i + 1; j < s.polygons.size(); ++j)
      EXPECT_TRUE(InteriorsDisjoint(s.polygons[i], s.polygons[j], 1e-12)) << i << " " << j;
}

TEST(PartitionSlice, RejectsBadDimensionsAndSectionPoints) {
  const regions::Table t = ClipTable();
  EXPECT_THROW(SlicePartition(t, 0, 0, {0, 0}), std::invalid_argument);
  EXPECT_THROW(SlicePartition(t, 0, 2, {0, 0}), std::invalid_argument);
  EXPECT_THROW(SlicePartition(t, -1, 1, {0, 0}), std::invalid_argument);
  EXPECT_THROW(SlicePartition(t, 0, 1, {0}), std::invalid_argument);
  EXPECT_THROW(SlicePartition(t, 0, 1, {0, std::nan("")}), std::invalid_argument);
}

// 10-D MPC tables (N = 3): paper-case1 complete (its box is feasible),
// paper-case2 complete (part of the box is infeasible: yaw >= 0.2) and a
// budgeted paper-case1 table (partial). On each section the exact polygons
// agree with the online point location on sampled points, do not overlap,
// and their areas sum to the sampled covered share.
void CheckSections(const char* scenario, int max_regions) {
  const Scenario sc = LoadScenario(scenario);
  ScenarioTableOptions o;
  o.horizon = 3;
  o.mpqp.max_regions = max_regions;
  o.mpqp.max_seconds = 30;
  o.mpqp.progress = false;
  o.table.random_weight_points = 2000;  // (they order leaf candidates: no part of a section)
  testing::SanitizedTreeOptions(o.table);
  const regions::Table t = BuildScenarioTable(sc, o);
  ASSERT_EQ(t.parameter_dim, 10);
  for (const auto& dims : {std::pair<int, int>{0, 1}, {0, 8}, {2, 6}, {1, 7}}) {
    // Section through the domain's centre.
    std::vector<double> at(10);
    for (int k = 0; k < 10; ++k) at[k] = 0.5 * (t.domain_lb[k] + t.domain_ub[k]);
    if (t.domain_lb[dims.first] == t.domain_ub[dims.first] ||
        t.domain_lb[dims.second] == t.domain_ub[dims.second])
      continue;
    const PartitionSlice s = SlicePartition(t, dims.first, dims.second, at);
    ASSERT_FALSE(s.polygons.empty());
    // Pairwise overlap on bounding-box candidates.
    for (std::size_t i = 0; i < s.polygons.size(); ++i)
      for (std::size_t j = i + 1; j < s.polygons.size(); ++j)
        ASSERT_TRUE(InteriorsDisjoint(s.polygons[i], s.polygons[j], 1e-9))
            << "regions " << s.polygons[i].region << ", " << s.polygons[j].region;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> ux(s.x_min, s.x_max), uy(s.y_min, s.y_max);
    // (each sample scans every polygon; 5 000 under AddressSanitizer,
    // scripts/test.sh)
    const int samples = testing::kSanitized ? 5000 : 20000;
    long located = 0, agreed = 0, inside_some = 0;
    const double eps = 1e-7 * std::max(s.x_max - s.x_min, s.y_max - s.y_min);
    std::vector<double> th = at;
    for (int k = 0; k < samples; ++k) {
      th[dims.first] = ux(rng);
      th[dims.second] = uy(rng);
      const online::LocateResult loc = online::Locate(t, th.data());
      located += loc.region >= 0;
      int containing = -1, count = 0;
      for (const SlicePolygon& q : s.polygons)
        if (StrictlyInside(q, th[dims.first], th[dims.second], eps)) {
          containing = q.region;
          ++count;
        }
      ASSERT_LE(count, 1);
      inside_some += count;
      if (count == 1) agreed += loc.region == containing;
    }
    // Points strictly inside a polygon are located in that region (Locate's
    // membership tolerance 1e-9 may accept a neighbour whose facet is nearly
    // parallel to the section: allow 0.1 %), and the covered share matches
    // sampling.
    std::printf("%s (%d regions) dims %d,%d: %zu polygons, covered share %.4f, located %ld / inside %ld / agreed %ld of %d\n",
                scenario, t.num_regions(), dims.first, dims.second, s.polygons.size(), s.covered_area / s.box_area(), located,
                inside_some, agreed, samples);
    EXPECT_LE(inside_some - agreed, samples / 1000);
    const double share = s.covered_area / s.box_area();
    EXPECT_NEAR(share, double(located) / samples, 4 * std::sqrt(0.25 / samples) + 1e-3)
        << "dims " << dims.first << "," << dims.second;
    EXPECT_LE(std::abs(located - inside_some), samples / 200);
  }
}

TEST(PartitionSlice, CompleteTableWithFeasibleBox) { CheckSections("paper-case1", 4000); }
TEST(PartitionSlice, CompleteTableWithInfeasiblePart) { CheckSections("paper-case2", 4000); }
TEST(PartitionSlice, BudgetedTable) { CheckSections("paper-case1", 40); }

}  // namespace
}  // namespace empc::offline
