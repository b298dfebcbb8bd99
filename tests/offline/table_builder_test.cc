// SPDX-License-Identifier: MIT
// Table building (de-duplication, tree) and exact point location on a
// synthetic grid partition whose answer is known.
#include <gtest/gtest.h>

#include <random>

#include "empc/online/explicit_controller.h"
#include "support/synthetic_table.h"

namespace empc {
namespace {

void ExpectLocatesCells(int p, int cells, const std::set<int>& missing, unsigned seed) {
  const auto part = testing::MakeGridPartition(p, cells, 2, 5, missing, seed);
  regions::Table t = testing::MakeTableSkeleton(p, 2);
  offline::TableBuildOptions o;
  o.full_optimiser = true;  // law_rows == n == 2
  const auto s = offline::FillTable(part.regions, {}, missing.empty(), o, t);
  ASSERT_EQ(t.Validate(), "");
  EXPECT_EQ(s.regions, static_cast<int>(part.regions.size()));
  EXPECT_EQ(s.laws, std::min<int>(5, s.regions));  // laws repeat every 5 cells
  // Grid cells share facets: (cells + 1) hyperplanes per axis.
  EXPECT_EQ(s.halfspaces, p * (cells + 1));
  std::mt19937 rng(seed + 1);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> theta(p), out(2);
  int misses = 0;
  for (int k = 0; k < 20000; ++k) {
    int cell = 0, stride = 1;
    for (int i = 0; i < p; ++i) {
      theta[i] = u(rng);
      const int c = std::min(cells - 1, static_cast<int>(theta[i] * cells));
      cell += c * stride;
      stride *= cells;
    }
    // Skip points within 1e-7 of a cell boundary (either answer is right).
    bool near = false;
    for (int i = 0; i < p; ++i) {
      const double f = theta[i] * cells;
      near |= std::abs(f - std::round(f)) < 1e-7;
    }
    if (near) continue;
    const online::LocateResult loc = online::Locate(t, theta.data());
    EXPECT_EQ(online::LocateLeaf(t, theta.data()), loc.leaf);  // the tree alone
    if (missing.count(cell)) {
      EXPECT_EQ(loc.region, -1);
      ++misses;
      continue;
    }
    ASSERT_GE(loc.region, 0);
    EXPECT_EQ(part.cell_index[loc.region][0], static_cast<int>(theta[0] * cells));
    online::EvaluateLaw(t, loc.law, theta.data(), out.data());
    const Eigen::VectorXd expected =
        part.regions[loc.region].K * Eigen::Map<Eigen::VectorXd>(theta.data(), p) +
        part.regions[loc.region].k;
    EXPECT_NEAR(out[0], expected(0), 1e-12);
    EXPECT_NEAR(out[1], expected(1), 1e-12);
  }
  if (!missing.empty()) {
    EXPECT_GT(misses, 0);
  }
  // A point outside the domain is never located.
  std::vector<double> outside(p, 1.5);
  EXPECT_EQ(online::Locate(t, outside.data()).region, -1);
  EXPECT_EQ(online::LocateLeaf(t, outside.data()), -1);
  ::testing::Test::RecordProperty("tree_depth", t.tree_depth);
}

TEST(TableBuilder, LocatesEveryCellOfA2dGrid) { ExpectLocatesCells(2, 12, {}, 1); }
TEST(TableBuilder, LocatesEveryCellOfA4dGrid) { ExpectLocatesCells(4, 4, {}, 2); }
TEST(TableBuilder, MissingCellsAreReportedAsMisses) { ExpectLocatesCells(3, 5, {0, 7, 33, 124}, 3); }

TEST(TableBuilder, TreeIsLogarithmicOnAGrid) {
  const auto part = testing::MakeGridPartition(2, 16, 2, 3, {}, 4);
  regions::Table t = testing::MakeTableSkeleton(2, 2);
  offline::TableBuildOptions o;
  o.full_optimiser = true;
  const auto s = offline::FillTable(part.regions, {}, true, o, t);
  EXPECT_LE(s.depth, 12);            // 256 cells: log2 = 8, plus slack
  EXPECT_EQ(s.max_leaf_candidates, 1);
}

TEST(TableBuilder, OptionsOutOfRangeAreRejected) {
  EXPECT_EQ(offline::TableBuildOptions{}.Validate(), "");
  offline::TableBuildOptions o;
  o.parallel_score_pairs = 0;
  EXPECT_NE(o.Validate().find("parallel_score_pairs"), std::string::npos);
  const auto part = testing::MakeGridPartition(2, 4, 2, 3, {}, 5);
  regions::Table t = testing::MakeTableSkeleton(2, 2);
  o.full_optimiser = true;
  EXPECT_THROW(offline::FillTable(part.regions, {}, true, o, t), std::invalid_argument);
}

}  // namespace
}  // namespace empc
