// SPDX-License-Identifier: MIT
// Build jobs and bundles: expansion and input hash, resume, determinism
// across thread counts, bundle verification errors, nearest-table selection.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "empc/bundle/bundle.h"
#include "empc/offline/build_jobs.h"

namespace empc::offline {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& tag) {
  const fs::path p = fs::temp_directory_path() /
                     ("empc_jobs_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void Write(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// 3 pitches x 2 constraint sets x 2 horizons on paper-case2 (yaw obstacle).
const char* kGrid = R"({
  "name": "grid",
  "scenario": "paper-case2",
  "grid": {"pitch": {"from": -0.2, "to": 0.2, "step": 0.2},
           "constraint_sets": ["none", "scenario"],
           "horizon": [2, 3]},
  "budget": {"max_regions": 40}
})";

// Two small jobs for build tests (seconds in Release).
const char* kSmall = R"({
  "name": "small",
  "scenario": "paper-case1",
  "grid": {"pitch": [-0.2, 0.2], "horizon": 2},
  "reference": "relative",
  "budget": {"max_regions": 25}
})";

TEST(BuildJobs, ExpandsTheGridInOrderWithExactDecimalPoints) {
  const JobSet s = ExpandJobFile(kGrid, "test", "");
  ASSERT_EQ(s.jobs.size(), 12u);
  EXPECT_EQ(s.name, "grid");
  EXPECT_EQ(s.jobs[0].pitch, -0.2);
  EXPECT_EQ(s.jobs[4].pitch, 0.0);
  EXPECT_EQ(s.jobs[8].pitch, 0.2);  // -0.2 + 2 * 0.2 rounded to the decimal value
  EXPECT_EQ(s.jobs[0].constraint_set, "none");
  EXPECT_EQ(s.jobs[2].constraint_set, "scenario");
  EXPECT_EQ(s.jobs[0].horizon, 2);
  EXPECT_EQ(s.jobs[1].horizon, 3);
  std::set<std::string> names, hashes;
  for (const Job& j : s.jobs) {
    names.insert(j.name);
    hashes.insert(j.input_hash);
    EXPECT_EQ(j.file, j.name + ".empc");
    EXPECT_EQ(j.scenario.name, j.name);
    EXPECT_EQ(j.scenario.mpc.pitch_e, j.pitch);
    EXPECT_EQ(j.options.mpqp.max_regions, 40);
    EXPECT_EQ(j.options.mpqp.threads, 1);
    EXPECT_EQ(j.input_hash.size(), 16u);
    EXPECT_EQ(j.scenario.has_output_constraints(), j.constraint_set == "scenario") << j.name;
  }
  EXPECT_EQ(names.size(), 12u);
  EXPECT_EQ(hashes.size(), 12u);
  EXPECT_EQ(s.jobs[2].scenario.obstacle_low(1), 0.17);
}

TEST(BuildJobs, HashDependsOnInputsNotOnFormatting) {
  const JobSet a = ExpandJobFile(kGrid, "a", "");
  // Same content, other key order and whitespace.
  const JobSet b = ExpandJobFile(R"({"budget":{"max_regions":40},"grid":{"horizon":[2,3],
      "constraint_sets":["none","scenario"],"pitch":[-0.2,0,0.2]},"scenario":"paper-case2","name":"grid"})",
                                 "b", "");
  ASSERT_EQ(a.jobs.size(), b.jobs.size());
  for (std::size_t i = 0; i < a.jobs.size(); ++i) {
    EXPECT_EQ(a.jobs[i].input_hash, b.jobs[i].input_hash);
    EXPECT_EQ(a.jobs[i].canonical, b.jobs[i].canonical);
  }
  std::string other_budget = kGrid;
  other_budget.replace(other_budget.find("40"), 2, "41");
  EXPECT_NE(ExpandJobFile(other_budget, "c", "").jobs[0].input_hash, a.jobs[0].input_hash);
  // The canonical text names the tool and table format versions.
  EXPECT_NE(a.jobs[0].canonical.find(ToolVersion()), std::string::npos);
  EXPECT_NE(a.jobs[0].canonical.find("table_format_version"), std::string::npos);
}

TEST(BuildJobs, RelativeReferenceIsShiftedByTheLinearisationPoint) {
  const JobSet s = ExpandJobFile(kSmall, "t", "");
  ASSERT_EQ(s.jobs.size(), 2u);
  EXPECT_DOUBLE_EQ(s.jobs[0].scenario.reference[0].value, -0.2);  // square offset
  EXPECT_DOUBLE_EQ(s.jobs[1].scenario.reference[0].value, 0.2);
  EXPECT_DOUBLE_EQ(s.jobs[0].scenario.reference[0].amplitude, 0.4);
}

TEST(BuildJobs, MalformedJobFilesNameTheField) {
  auto message = [](const std::string& text) {
    try {
      ExpandJobFile(text, "t", "");
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("{").find("not valid JSON"), std::string::npos);
  EXPECT_NE(message(R"({"name":"x","scenario":"paper-case1","grid":{"pich":[0]}})").find("grid.pich"),
            std::string::npos);
  EXPECT_NE(message(R"({"name":"x","scenario":"paper-case1","grid":{"pitch":{"from":0,"to":0.25,"step":0.1}}})")
                .find("grid.pitch"), std::string::npos);
  EXPECT_NE(message(R"({"name":"x","scenario":"paper-case1","grid":{"pitch":[0,0]}})").find("twice"),
            std::string::npos);
  EXPECT_NE(message(R"({"name":"a/b","scenario":"paper-case1"})").find("jobs.name"), std::string::npos);
  EXPECT_NE(message(R"({"name":"x","scenario":"no-such-file.json"})").find("cannot open scenario"),
            std::string::npos);
  EXPECT_NE(message(R"({"name":"x","scenario":"paper-case1","budget":{"max_regions":0}})")
                .find("budget.max_regions"), std::string::npos);
  // A grid point whose equilibrium input lies outside the bounds.
  const std::string bad_point = message(R"({"name":"x","scenario":"paper-case1","grid":{"pitch":[0.9]}})");
  EXPECT_NE(bad_point.find("job x-p+0.900"), std::string::npos) << bad_point;
  EXPECT_NE(bad_point.find("input_bounds"), std::string::npos) << bad_point;
}

TEST(BuildJobs, SameTablesWhateverTheThreadCountAndResumeSkips) {
  const JobSet s = ExpandJobFile(kSmall, "t", "");
  const std::string d1 = TempDir("t1"), d2 = TempDir("t2");
  RunJobsOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const auto r1 = RunJobs(s, d1, one);
  const auto r2 = RunJobs(s, d2, two);
  for (std::size_t i = 0; i < s.jobs.size(); ++i) {
    ASSERT_EQ(r1[i].status, JobOutcome::Status::kBuilt) << r1[i].error;
    ASSERT_EQ(r2[i].status, JobOutcome::Status::kBuilt) << r2[i].error;
    const std::string a = Read(d1 + "/" + s.jobs[i].file), b = Read(d2 + "/" + s.jobs[i].file);
    ASSERT_FALSE(a.empty());
    EXPECT_EQ(a, b) << s.jobs[i].name << ": table bytes differ between 1 and 2 threads";
    EXPECT_GT(r1[i].entry.regions, 0);
  }
  EXPECT_EQ(Read(d1 + "/manifest.json"), Read(d2 + "/manifest.json"));
  EXPECT_TRUE(bundle::VerifyBundle(d1).empty());

  // Second run: everything skipped, files untouched.
  const std::string before = Read(d1 + "/" + s.jobs[0].file);
  const auto again = RunJobs(s, d1, two);
  for (const JobOutcome& r : again) EXPECT_EQ(r.status, JobOutcome::Status::kSkipped);
  EXPECT_EQ(Read(d1 + "/" + s.jobs[0].file), before);

  // Interrupted run: a leftover temporary file is ignored, a table that
  // does not load is rebuilt, and the result equals the clean build.
  fs::remove(d2 + "/" + s.jobs[1].file);
  Write(d2 + "/" + s.jobs[1].file + ".tmp.12345.0", "partial");
  Write(d2 + "/" + s.jobs[0].file, "garbage");
  const auto resumed = RunJobs(s, d2, one);
  EXPECT_EQ(resumed[0].status, JobOutcome::Status::kBuilt);
  EXPECT_EQ(resumed[1].status, JobOutcome::Status::kBuilt);
  for (const Job& j : s.jobs) EXPECT_EQ(Read(d1 + "/" + j.file), Read(d2 + "/" + j.file));
  EXPECT_TRUE(bundle::VerifyBundle(d2).empty());

  // A table built from other inputs is not "finished" for this job.
  std::string other = kSmall;
  other.replace(other.find("25"), 2, "26");
  const JobSet s2 = ExpandJobFile(other, "t", "");
  EXPECT_FALSE(JobIsFinished(s2.jobs[0], d1));
  EXPECT_TRUE(JobIsFinished(s.jobs[0], d1));
  fs::remove_all(d1);
  fs::remove_all(d2);
}

// Within one job, the mp-QP accepts regions level by level in task order and
// the table builder's LP workers own disjoint regions, so the solver's own
// threads do not change the table either (jobs still run single-threaded).
TEST(BuildJobs, SolverThreadsDoNotChangeTheTable) {
  Job job = ExpandJobFile(R"({"name": "th", "scenario": "paper-case1", "grid": {"horizon": 3},
                              "budget": {"max_regions": 150}})", "t", "").jobs[0];
  const std::string one = regions::SerializeTable(BuildJob(job));
  job.options.mpqp.threads = 2;
  job.options.table.threads = 2;
  TableBuildReport rep;
  const std::string two = regions::SerializeTable(BuildJob(job, &rep));
  EXPECT_EQ(rep.mpqp.threads_used, 2);
  EXPECT_EQ(rep.mpqp.regions, 150);  // cut by the budget (complete: 225)
  EXPECT_EQ(one, two);
}

// The tree's plane scores (TreeBuilder::QuickCounts) go to the worker
// threads only in cells of parallel_score_pairs (default 200 000)
// member-plane pairs or more, which a small table reaches only with a lower
// threshold (at the default it took a 720-region table: 6 s, 40 s under
// ASan); the order phase's lookups are threaded too. Same bytes on 1 and 2
// table threads, and the threads did share cells.
TEST(BuildJobs, TableBuilderThreadsDoNotChangeTheTable) {
  Job job = ExpandJobFile(R"({"name": "th", "scenario": "paper-case2", "grid": {"horizon": 3},
                              "budget": {"max_regions": 200}})", "t", "").jobs[0];
  job.options.table.random_weight_points = 2000;  // with the trajectory's: still > 16 chunks of 256
  job.options.table.parallel_score_pairs = 5000;
  job.options.table.threads = 1;
  TableBuildReport rep1;
  const std::string one = regions::SerializeTable(BuildJob(job, &rep1));
  EXPECT_EQ(rep1.table.parallel_score_cells, 0);
  job.options.table.threads = 2;
  TableBuildReport rep;
  const std::string two = regions::SerializeTable(BuildJob(job, &rep));
  EXPECT_EQ(rep.mpqp.regions, 200);
  EXPECT_GT(rep.table.parallel_score_cells, 2) << rep.table.parallel_score_cells;
  EXPECT_EQ(one, two);
}

class BundleVerify : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(TempDir("verify"));
    const JobSet s = ExpandJobFile(kSmall, "t", "");
    for (const JobOutcome& r : RunJobs(s, *dir_)) ASSERT_EQ(r.status, JobOutcome::Status::kBuilt) << r.error;
    files_ = new std::vector<std::string>{s.jobs[0].file, s.jobs[1].file};
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete files_;
  }
  // A fresh copy of the sound bundle to damage.
  std::string Copy(const std::string& tag) {
    const std::string d = TempDir(tag);
    for (const auto& e : fs::directory_iterator(*dir_)) fs::copy(e.path(), d + "/" + e.path().filename().string());
    return d;
  }
  static std::string* dir_;
  static std::vector<std::string>* files_;
};
std::string* BundleVerify::dir_ = nullptr;
std::vector<std::string>* BundleVerify::files_ = nullptr;

bool Mentions(const std::vector<std::string>& problems, const std::string& what) {
  for (const std::string& p : problems)
    if (p.find(what) != std::string::npos) return true;
  return false;
}

TEST_F(BundleVerify, SoundBundleLoadsAndSelectsNearest) {
  EXPECT_TRUE(bundle::VerifyBundle(*dir_).empty());
  const bundle::Bundle b = bundle::Bundle::Load(*dir_);
  ASSERT_EQ(b.size(), 2);
  EXPECT_EQ(b.ConstraintSets(), std::vector<std::string>{"scenario"});
  EXPECT_EQ(b.Select("scenario", -0.5), 0);
  EXPECT_EQ(b.Select("scenario", -0.01), 0);
  EXPECT_EQ(b.Select("scenario", 0.01), 1);
  EXPECT_EQ(b.Select("scenario", 3.0), 1);
  EXPECT_EQ(b.Select("none", 0.0), -1);
  EXPECT_EQ(b.table(1).controller.y_e[0], 0.2);
}

TEST_F(BundleVerify, CorruptedTableIsReported) {
  const std::string d = Copy("corrupt");
  std::string bytes = Read(d + "/" + (*files_)[0]);
  bytes[bytes.size() / 2] ^= 0x5a;
  Write(d + "/" + (*files_)[0], bytes);
  const auto p = bundle::VerifyBundle(d);
  EXPECT_TRUE(Mentions(p, (*files_)[0] + ": checksum")) << ::testing::PrintToString(p);
  EXPECT_TRUE(Mentions(p, "does not load")) << ::testing::PrintToString(p);
  EXPECT_FALSE(Mentions(p, (*files_)[1]));
  EXPECT_THROW(bundle::Bundle::Load(d), bundle::BundleError);
  fs::remove_all(d);
}

TEST_F(BundleVerify, MissingTableIsReported) {
  const std::string d = Copy("missing");
  fs::remove(d + "/" + (*files_)[1]);
  const auto p = bundle::VerifyBundle(d);
  ASSERT_EQ(p.size(), 1u) << ::testing::PrintToString(p);
  EXPECT_TRUE(Mentions(p, (*files_)[1] + ": missing")) << p[0];
  fs::remove_all(d);
}

TEST_F(BundleVerify, WrongManifestChecksumIsReported) {
  const std::string d = Copy("wrongsum");
  bundle::Manifest m = bundle::ReadManifest(d);
  m.tables[0].checksum = "fnv1a64:0123456789abcdef";
  bundle::WriteManifest(m, d);
  const auto p = bundle::VerifyBundle(d);
  ASSERT_EQ(p.size(), 1u) << ::testing::PrintToString(p);
  EXPECT_TRUE(Mentions(p, "does not match the manifest's fnv1a64:0123456789abcdef")) << p[0];
  fs::remove_all(d);
}

TEST_F(BundleVerify, MalformedManifestIsOneProblem) {
  for (const std::string& text :
       {std::string("{\"format\": \"empc-bundle\""), std::string("[]"),
        std::string(R"({"format":"empc-bundle","version":1,"name":"x","tool_version":"t","tables":[{"name":"a"}]})"),
        std::string(R"({"format":"other","version":1})")}) {
    const std::string d = Copy("malformed");
    Write(d + "/manifest.json", text);
    const auto p = bundle::VerifyBundle(d);
    ASSERT_EQ(p.size(), 1u) << text;
    EXPECT_NE(p[0].find("manifest.json"), std::string::npos) << p[0];
    fs::remove_all(d);
  }
  const std::string d = TempDir("nomanifest");
  const auto p = bundle::VerifyBundle(d);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NE(p[0].find("cannot open"), std::string::npos) << p[0];
  fs::remove_all(d);
}

TEST_F(BundleVerify, ManifestDisagreeingWithTheTableIsReported) {
  const std::string d = Copy("disagree");
  bundle::Manifest m = bundle::ReadManifest(d);
  m.tables[1].pitch = 0.3;
  m.tables[1].horizon = 7;
  bundle::WriteManifest(m, d);
  const auto p = bundle::VerifyBundle(d);
  EXPECT_EQ(p.size(), 2u) << ::testing::PrintToString(p);
  EXPECT_TRUE(Mentions(p, "horizon 2, manifest says 7"));
  EXPECT_TRUE(Mentions(p, "linearisation point differs"));
  fs::remove_all(d);
}

TEST(BundleSelect, NearestTableOfTheActiveConstraintSet) {
  const std::string d = TempDir("sets");
  const JobSet s = ExpandJobFile(R"({"name": "s", "scenario": "paper-case2",
      "grid": {"pitch": [-0.3, 0.0, 0.3], "constraint_sets": ["none", "scenario"], "horizon": 2},
      "budget": {"max_regions": 20}})", "t", "");
  RunJobsOptions o;
  o.threads = 2;
  for (const JobOutcome& r : RunJobs(s, d, o)) ASSERT_EQ(r.status, JobOutcome::Status::kBuilt) << r.error;
  const bundle::Bundle b = bundle::Bundle::Load(d);
  ASSERT_EQ(b.size(), 6);
  EXPECT_EQ(b.ConstraintSets(), (std::vector<std::string>{"none", "scenario"}));
  for (const std::string set : {"none", "scenario"}) {
    for (double pitch : {-1.0, -0.16, -0.14, 0.1, 0.16, 0.9}) {
      const int i = b.Select(set, pitch);
      ASSERT_GE(i, 0);
      EXPECT_EQ(b.entry(i).constraint_set, set);
      const double want = pitch < -0.15 ? -0.3 : (pitch > 0.15 ? 0.3 : 0.0);
      EXPECT_EQ(b.entry(i).pitch, want) << set << " " << pitch;
      // The table behind the entry: its linearisation and constraints.
      EXPECT_EQ(b.table(i).controller.y_e[0], want);
      EXPECT_EQ(b.table(i).controller.y_min[1] > -regions::kInfinity, set == "scenario");  // yaw >= 0.2
    }
    EXPECT_EQ(b.TablesOf(set).size(), 3u);
  }
  fs::remove_all(d);
}

}  // namespace
}  // namespace empc::offline
