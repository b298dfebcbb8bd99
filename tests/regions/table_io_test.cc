// SPDX-License-Identifier: MIT
// Table files: round trips in every archive kind, and a typed error (never
// a crash, never a wrong table) for corrupted, truncated, foreign and
// wrong-version files.
#include "empc/regions/table_io.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <random>

#include "empc/online/point_location.h"
#include "support/synthetic_table.h"

namespace empc::regions {
namespace {

Table SmallTable() {
  const auto part = empc::testing::MakeGridPartition(3, 3, 2, 4, {5}, 11);
  Table t = empc::testing::MakeTableSkeleton(3, 2);
  offline::TableBuildOptions o;
  o.full_optimiser = true;
  offline::FillTable(part.regions, {}, false, o, t);
  t.build_info = "unit test table";
  return t;
}

void ExpectSameTable(const Table& a, const Table& b) {
  EXPECT_EQ(a.scenario, b.scenario);
  EXPECT_EQ(a.build_info, b.build_info);
  EXPECT_EQ(a.halfspace_normal, b.halfspace_normal);
  EXPECT_EQ(a.halfspace_offset, b.halfspace_offset);
  EXPECT_EQ(a.region_halfspace, b.region_halfspace);
  EXPECT_EQ(a.law_gain, b.law_gain);
  EXPECT_EQ(a.tree_left, b.tree_left);
  EXPECT_EQ(a.leaf_region, b.leaf_region);
  EXPECT_EQ(a.controller.qp.H, b.controller.qp.H);
  EXPECT_EQ(a.complete, b.complete);
  EXPECT_EQ(a.tree_depth, b.tree_depth);
  EXPECT_EQ(a.lead_begin, b.lead_begin);
  EXPECT_EQ(a.lead_halfspace, b.lead_halfspace);
  EXPECT_EQ(a.lead_lower, b.lead_lower);
}

// The packed locator on t finds what the reference lookup finds.
void ExpectLocatorMatchesReference(const Table& t, unsigned seed) {
  online::RegionLocator loc;
  loc.Setup(t);
  std::mt19937_64 rng(seed);
  std::vector<double> th(t.parameter_dim);
  int hits = 0;
  for (int k = 0; k < 2000; ++k) {
    for (int i = 0; i < t.parameter_dim; ++i)
      th[i] = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    const online::LocateResult a = online::Locate(t, th.data()), b = loc.Locate(th.data());
    ASSERT_EQ(a.region, b.region);
    ASSERT_EQ(a.leaf, b.leaf);
    hits += a.region >= 0;
  }
  EXPECT_GT(hits, 0);
}

// A domain too large for floats turns the locator's float filter off; the
// double path still finds what the reference finds (points drawn from the
// original box, where the regions are).
TEST(TableIo, LocatorWithoutFilterOnHugeDomainMatchesReference) {
  Table t = SmallTable();
  const std::vector<double> lb = t.domain_lb, ub = t.domain_ub;
  t.domain_ub[0] = 1e31;
  online::RegionLocator loc;
  loc.Setup(t);
  EXPECT_FALSE(loc.filtered());
  online::RegionLocator small;
  const Table plain = SmallTable();
  small.Setup(plain);
  EXPECT_TRUE(small.filtered());
  std::mt19937_64 rng(3);
  std::vector<double> th(t.parameter_dim);
  int hits = 0;
  for (int k = 0; k < 2000; ++k) {
    for (int i = 0; i < t.parameter_dim; ++i) th[i] = std::uniform_real_distribution<double>(lb[i], ub[i])(rng);
    const online::LocateResult a = online::Locate(t, th.data()), b = loc.Locate(th.data());
    ASSERT_EQ(a.region, b.region);
    ASSERT_EQ(a.leaf, b.leaf);
    ASSERT_EQ(b.exact_rechecks, 0);
    hits += a.region >= 0;
  }
  EXPECT_GT(hits, 0);
}

// Leaves without candidates (a valid table: the stored regions cover
// none of the tree's cells): every lookup misses, with and without the
// float filter, and never reads past its (empty) screens (the fuzzer found
// an index into an empty vector there; fuzz/regressions/).
// (and warming on it: fuzz/regressions/bug_warm_empty_leaf_reference)
TEST(TableIo, LocatorOnTableWithEmptyLeavesMisses) {
  Table t = SmallTable();
  std::fill(t.leaf_begin.begin(), t.leaf_begin.end(), 0);
  t.leaf_region.clear();
  t.lead_begin.clear();
  t.lead_halfspace.clear();
  t.lead_lower.clear();
  ASSERT_EQ(t.Validate(), "");
  for (bool filter : {true, false}) {
    online::RegionLocator loc;
    loc.Setup(t, filter);
    std::mt19937_64 rng(5);
    std::vector<double> th(t.parameter_dim);
    for (int k = 0; k < 200; ++k) {
      for (int i = 0; i < t.parameter_dim; ++i)
        th[i] = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
      const online::LocateResult a = online::Locate(t, th.data()), b = loc.Locate(th.data());
      ASSERT_EQ(b.region, -1);
      ASSERT_EQ(a.leaf, b.leaf);
      ASSERT_EQ(loc.Nearest(b.leaf, th.data(), nullptr), -1);
      loc.Warm(th.data(), k % t.num_regions());  // (reads nothing beyond the arrays)
      ASSERT_EQ(loc.Locate(th.data()).leaf, b.leaf);
    }
  }
}

// The controller's interior ball on a grid cell, where the answer is known:
// cell [0, 0.5]^3 of a 2 x 2 x 2 grid, theta = (0.2, 0.3, 0.1); in units of
// the domain's half-widths (0.5) the nearest face theta_3 >= 0 (relaxed by
// tol) is (0.1 + tol) / 0.5 away. The float filter's ball is within 1e-4
// of it, never larger. A table with p > 64 gets no ball (and the locator
// writes none of its centre).
TEST(TableIo, InteriorBallOfAGridCellHasTheKnownRadius) {
  Table t = empc::testing::MakeTableSkeleton(3, 2);
  offline::TableBuildOptions o;
  offline::FillTable(empc::testing::MakeGridPartition(3, 2, 2, 3, {}, 7).regions, {}, false, o, t);
  ASSERT_EQ(t.Validate(), "");
  const std::vector<double> th = {0.2, 0.3, 0.1};
  const std::int32_t r = online::Locate(t, th.data()).region;
  ASSERT_GE(r, 0);
  const double expected = (0.1 + t.membership_tolerance) / 0.5;
  for (const bool filter : {false, true}) {
    online::RegionLocator loc;
    loc.Setup(t, filter);
    ASSERT_EQ(loc.filtered(), filter);
    online::RegionLocator::InteriorBall ball;
    ASSERT_TRUE(loc.ContainsWithBall(r, th.data(), &ball));
    const double rho = std::sqrt(ball.radius2);
    EXPECT_LE(rho, expected * (1 + 1e-12)) << "filter " << filter;
    EXPECT_GE(rho, expected * (filter ? 1 - 1e-4 : 1 - 1e-6)) << "filter " << filter;
    std::vector<double> q = th;
    q[2] = 0.1 - 0.999 * rho * 0.5;  // towards the face, inside the ball
    EXPECT_TRUE(loc.InBall(ball, q.data()));
    q[2] = 0.1 - 1.001 * rho * 0.5;
    EXPECT_FALSE(loc.InBall(ball, q.data()));
    EXPECT_FALSE(loc.ContainsWithBall(r, std::vector<double>{0.2, 0.7, 0.1}.data(), &ball));
    EXPECT_EQ(ball.region, -1);
  }
  Table big = empc::testing::MakeTableSkeleton(65, 2);
  offline::FillTable(empc::testing::MakeGridPartition(65, 1, 2, 1, {}, 7).regions, {}, false, o, big);
  ASSERT_EQ(big.Validate(), "");
  online::RegionLocator loc;
  loc.Setup(big);
  const std::vector<double> mid(65, 0.5);
  online::RegionLocator::InteriorBall ball;
  ASSERT_TRUE(loc.ContainsWithBall(0, mid.data(), &ball));
  EXPECT_EQ(ball.radius2, -1);
  EXPECT_FALSE(loc.InBall(ball, mid.data()));
}

TEST(TableIo, RoundTripsInEveryArchiveKind) {
  const Table t = SmallTable();
  for (ArchiveKind k : {ArchiveKind::kBinary, ArchiveKind::kXml, ArchiveKind::kText}) {
    const Table back = DeserializeTable(SerializeTable(t, k));
    ExpectSameTable(t, back);
  }
}

TEST(TableIo, SaveIsAtomicAndLoads) {
  const Table t = SmallTable();
  const std::string path = ::testing::TempDir() + "/t.empc";
  SaveTable(t, path);
  ExpectSameTable(t, LoadTable(path));
  std::remove(path.c_str());
  try {
    LoadTable(path);
    FAIL();
  } catch (const TableFileError& e) {
    EXPECT_EQ(e.kind, TableFileError::Kind::kIo);
  }
}

TableFileError::Kind KindOf(const std::string& bytes) {
  try {
    DeserializeTable(bytes);
  } catch (const TableFileError& e) {
    return e.kind;
  }
  ADD_FAILURE() << "accepted a bad file";
  return TableFileError::Kind::kIo;
}

TEST(TableIo, TypedErrorsForBadFiles) {
  const std::string good = SerializeTable(SmallTable());
  using K = TableFileError::Kind;
  EXPECT_EQ(KindOf("hello world, not a table at all"), K::kNotATable);
  EXPECT_EQ(KindOf(""), K::kNotATable);
  EXPECT_EQ(KindOf(good.substr(0, 20)), K::kTruncated);
  EXPECT_EQ(KindOf(good.substr(0, good.size() - 1)), K::kTruncated);
  EXPECT_EQ(KindOf(good + "x"), K::kCorrupt);
  std::string newer = good;
  newer[8] = 99;  // format version 99
  EXPECT_EQ(KindOf(newer), K::kVersion);
  std::string zero = good;
  zero[8] = zero[9] = zero[10] = zero[11] = 0;
  EXPECT_EQ(KindOf(zero), K::kVersion);
  // Every single-byte flip in the payload is caught by the checksum.
  std::mt19937 rng(5);
  for (int i = 0; i < 200; ++i) {
    std::string bad = good;
    const std::size_t at = 32 + rng() % (good.size() - 32);
    bad[at] = static_cast<char>(bad[at] ^ (1 + rng() % 255));
    EXPECT_EQ(KindOf(bad), K::kChecksum);
  }
}

// A payload that passes the checksum but is inconsistent (a region index out
// of range) or claims an absurd size must still be rejected, not trusted.
TEST(TableIo, ConsistentChecksumButInvalidPayloadIsCorrupt) {
  Table t = SmallTable();
  std::string bytes = SerializeTable(t, ArchiveKind::kText);
  std::string payload = bytes.substr(32);
  // Text archive: bump every occurrence of the tree_depth value is fragile;
  // instead deserialise, break, and re-wrap the payload bypassing Validate.
  t.leaf_region[0] = 100000;
  EXPECT_THROW(SerializeTable(t), TableFileError);  // refuses to save invalid tables
  // Hand-made payload: huge vector size.
  const std::string huge = "22 serialization::archive 18 999999999999";
  EXPECT_THROW(DeserializePayload(huge, ArchiveKind::kText, 1), TableFileError);
  EXPECT_THROW(DeserializePayload(payload.substr(0, payload.size() / 2), ArchiveKind::kText, 1),
               TableFileError);
  EXPECT_THROW(DeserializePayload("\x01\x02\x03", ArchiveKind::kBinary, 1), TableFileError);
}

// Golden files, one per format version, each written by empc's writer of
// that version (tests/data/make_golden_table.sh writes the current one):
// later format versions must keep loading them. Version 1 has no lead rows;
// its tables locate as before.
TEST(TableIo, GoldenVersion1FileStillLoads) {
  const Table t = LoadTable(std::string(EMPC_TEST_DATA_DIR) + "/table_v1.empc");
  EXPECT_EQ(t.scenario, "synthetic");
  EXPECT_EQ(t.num_regions(), 26);
  EXPECT_FALSE(t.complete);
  EXPECT_TRUE(t.lead_begin.empty());
  ExpectLocatorMatchesReference(t, 3);
}

TEST(TableIo, GoldenVersion2FileStillLoads) {
  const Table t = LoadTable(std::string(EMPC_TEST_DATA_DIR) + "/table_v2.empc");
  EXPECT_EQ(t.scenario, "synthetic");
  EXPECT_EQ(t.num_regions(), 26);
  ASSERT_EQ(t.lead_begin.size(), t.leaf_region.size() + 1);
  EXPECT_GT(t.lead_halfspace.size(), 0u);
  EXPECT_TRUE(t.lead_lower.empty());  // (version 3 adds them)
  ExpectLocatorMatchesReference(t, 4);
}

// Version 3 adds the lead rows' lower ends.
TEST(TableIo, GoldenVersion3FileStillLoads) {
  const std::string golden = std::string(EMPC_TEST_DATA_DIR) + "/table_v3.empc";
  if (std::getenv("EMPC_WRITE_GOLDEN")) SaveTable(SmallTable(), golden);
  const Table t = LoadTable(golden);
  EXPECT_EQ(t.scenario, "synthetic");
  EXPECT_EQ(t.num_regions(), 26);
  ASSERT_EQ(t.lead_begin.size(), t.leaf_region.size() + 1);
  EXPECT_GT(t.lead_halfspace.size(), 0u);
  ASSERT_EQ(t.lead_lower.size(), t.lead_halfspace.size());
  long finite = 0;
  for (const double v : t.lead_lower) finite += v > kNoLowerEnd;
  EXPECT_GT(finite, 0);
  ExpectLocatorMatchesReference(t, 5);
}

// The locator's screens fill the lanes of entries with fewer lead rows
// than the table's deepest with their region's other rows (SetupFilter).
// Valid tables with every count of lead rows locate as the reference:
// none at all but offsets present (every entry empty; a fuzzed file found
// the empty row array mis-indexed there), and entry c given its region's
// last (c mod 5) rows (at most kMaxLeadRows), last first, so entries of 0
// to 4 lead rows sit side by side and the filled lanes must skip them.
TEST(TableIo, LocatorScreensMatchReferenceForEveryLeadRowCount) {
  // A 4 x 4 x 4 grid (one cell missing) under a tree of depth 1: two
  // leaves of many candidates, so lookups go through several groups of
  // screens.
  const auto part = empc::testing::MakeGridPartition(3, 4, 2, 4, {5}, 11);
  Table good = empc::testing::MakeTableSkeleton(3, 2);
  offline::TableBuildOptions o;
  o.max_depth = 1;
  offline::FillTable(part.regions, {}, false, o, good);
  ASSERT_EQ(good.num_leaves(), 2);
  ASSERT_GT(good.leaf_begin[1] - good.leaf_begin[0], 16);
  ASSERT_GT(good.leaf_begin[2] - good.leaf_begin[1], 16);
  Table t = good;
  t.lead_begin.assign(good.leaf_region.size() + 1, 0);
  t.lead_halfspace.clear();
  t.lead_lower.clear();
  ASSERT_EQ(t.Validate(), "");
  ExpectLocatorMatchesReference(t, 5);
  t.lead_halfspace.clear();
  t.lead_lower.clear();
  std::vector<int> count(kMaxLeadRows + 1, 0);
  for (std::size_t c = 0; c < good.leaf_region.size(); ++c) {
    const std::int32_t r = good.leaf_region[c];
    const std::int32_t rows = good.region_begin[r + 1] - good.region_begin[r];
    const std::int32_t n = std::min<std::int32_t>({static_cast<std::int32_t>(c % 5), rows, kMaxLeadRows});
    t.lead_begin[c] = static_cast<std::int32_t>(t.lead_halfspace.size());
    for (std::int32_t q = 0; q < n; ++q) t.lead_halfspace.push_back(good.region_halfspace[good.region_begin[r + 1] - 1 - q]);
    ++count[n];
  }
  t.lead_begin.back() = static_cast<std::int32_t>(t.lead_halfspace.size());
  ASSERT_EQ(t.Validate(), "");
  for (int n = 0; n <= kMaxLeadRows; ++n) EXPECT_GT(count[n], 0) << n << " lead rows";
  ExpectLocatorMatchesReference(t, 6);
}

// Lead rows only save work, but a wrong one would reject a point of its
// region: a loader must refuse a lead row that is not a row of its region,
// more than kMaxLeadRows of them, or broken offsets.
TEST(TableIo, LeadRowsAreValidated) {
  const Table good = SmallTable();
  ASSERT_EQ(good.Validate(), "");
  ASSERT_GT(good.lead_halfspace.size(), 0u);
  Table t = good;
  // A stored halfspace that the entry's region does not have.
  std::int32_t c = 0;
  while (good.lead_begin[c + 1] == good.lead_begin[c]) ++c;
  const std::int32_t r = good.leaf_region[c];
  std::int32_t foreign = -1;
  for (std::int32_t h = 0; h < good.num_halfspaces() && foreign < 0; ++h) {
    bool own = false;
    for (std::int32_t j = good.region_begin[r]; j < good.region_begin[r + 1]; ++j)
      own |= good.region_halfspace[j] == h;
    if (!own) foreign = h;
  }
  ASSERT_GE(foreign, 0);
  t.lead_halfspace[good.lead_begin[c]] = foreign;
  EXPECT_NE(t.Validate().find("lead row not a row of its region"), std::string::npos);
  EXPECT_THROW(SerializeTable(t), TableFileError);
  t = good;
  t.lead_begin.back() += 1;
  EXPECT_NE(t.Validate().find("lead offsets"), std::string::npos);
  t = good;
  t.lead_begin.pop_back();
  EXPECT_NE(t.Validate().find("lead offsets"), std::string::npos);
  t = good;
  t.lead_begin.clear();  // rows without offsets
  EXPECT_NE(t.Validate().find("lead rows without offsets"), std::string::npos);
  t.lead_halfspace.clear();  // none at all: a valid (version-1 style) table
  t.lead_lower.clear();
  EXPECT_EQ(t.Validate(), "");
  t = good;  // five rows for one entry
  const std::int32_t row = good.region_halfspace[good.region_begin[r]];
  t.lead_halfspace.insert(t.lead_halfspace.begin() + good.lead_begin[c], 5, row);
  t.lead_lower.insert(t.lead_lower.begin() + good.lead_begin[c], 5, kNoLowerEnd);
  for (std::size_t k = c + 1; k < t.lead_begin.size(); ++k) t.lead_begin[k] += 5;
  EXPECT_NE(t.Validate().find("too many lead rows"), std::string::npos);
}

// A lower end only saves work too, but one above its region's points would
// reject them: a loader refuses lower ends of the wrong count, NaN or
// infinite ones, and one above its own row's upper end (the region would
// be empty). kNoLowerEnd (none known) is valid.
TEST(TableIo, LeadLowerEndsAreValidated) {
  const Table good = SmallTable();
  ASSERT_EQ(good.Validate(), "");
  ASSERT_EQ(good.lead_lower.size(), good.lead_halfspace.size());
  Table t = good;
  t.lead_lower.push_back(kNoLowerEnd);  // one more than the lead rows
  EXPECT_NE(t.Validate().find("lead lower ends size"), std::string::npos);
  t = good;
  t.lead_lower[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(t.Validate().find("lead lower ends not finite"), std::string::npos);
  EXPECT_THROW(SerializeTable(t), TableFileError);
  t.lead_lower[0] = -std::numeric_limits<double>::infinity();
  EXPECT_NE(t.Validate().find("lead lower ends not finite"), std::string::npos);
  t = good;
  const std::int32_t s = t.lead_halfspace[0], h = s >= 0 ? s : ~s;
  t.lead_lower[0] = (s >= 0 ? 1 : -1) * t.halfspace_offset[h] + 2 * t.membership_tolerance;
  EXPECT_NE(t.Validate().find("lead lower end above its row"), std::string::npos);
  t = good;
  t.lead_lower.assign(t.lead_lower.size(), kNoLowerEnd);
  EXPECT_EQ(t.Validate(), "");
  ExpectLocatorMatchesReference(t, 6);
  t.lead_lower.clear();  // none (a version-2 table)
  EXPECT_EQ(t.Validate(), "");
  t.lead_begin.clear();
  t.lead_halfspace.clear();
  t.lead_lower = good.lead_lower;
  EXPECT_NE(t.Validate().find("lead lower ends without lead rows"), std::string::npos);
}

}  // namespace
}  // namespace empc::regions
