// SPDX-License-Identifier: MIT
// Gain scheduling over a bundle: nearest-table selection with hysteresis,
// bumpless transfer (input jump ~0 at a switch) and the closed loop on the
// pitch staircase (finite, within bounds, bumpless switches).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "empc/bundle/scheduled_controller.h"
#include "empc/offline/build_jobs.h"
#include "empc/offline/equilibrium.h"
#include "empc/offline/metrics.h"
#include "empc/offline/simulation.h"

namespace empc::offline {
namespace {

namespace fs = std::filesystem;

// Three small tables (N = 3, 60 regions) at pitch -0.4, 0, 0.4.
const char* kJobs = R"({
  "name": "sched",
  "scenario": "pitch-staircase",
  "grid": {"pitch": [-0.4, 0.0, 0.4], "horizon": 3},
  "budget": {"max_regions": 60}
})";

class Scheduling : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string((fs::temp_directory_path() / ("empc_sched_" + std::to_string(::getpid()))).string());
    fs::remove_all(*dir_);
    const JobSet s = ExpandJobFile(kJobs, "test", "");
    RunJobsOptions o;
    o.threads = 2;
    for (const JobOutcome& r : RunJobs(s, *dir_, o)) ASSERT_EQ(r.status, JobOutcome::Status::kBuilt) << r.error;
    bundle_ = new bundle::Bundle(bundle::Bundle::Load(*dir_));
  }
  static void TearDownTestSuite() {
    delete bundle_;
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string* dir_;
  static bundle::Bundle* bundle_;
};
std::string* Scheduling::dir_ = nullptr;
bundle::Bundle* Scheduling::bundle_ = nullptr;

// Equilibrium state at `pitch` (rotor speeds of the hover input).
Vector6 EquilibriumState(double pitch) {
  return ComputeEquilibrium(TrmsParameters{}, pitch, 0.0).x_e;
}

TEST_F(Scheduling, NearestTableWithHysteresis) {
  bundle::ScheduledController c;
  bundle::ScheduleOptions o;
  o.hysteresis = 0.02;
  std::string err;
  ASSERT_TRUE(c.Setup(*bundle_, o, &err)) << err;
  ASSERT_EQ(c.tables().size(), 3u);
  EXPECT_EQ(c.Nearest(-1.0), 0);
  EXPECT_EQ(c.Nearest(0.19), 1);
  EXPECT_EQ(c.Nearest(0.21), 2);
  // From the table at 0: the midpoint 0.2 plus h / 2 must be passed.
  EXPECT_EQ(c.Scheduled(1, 0.205), 1);
  EXPECT_EQ(c.Scheduled(1, 0.2095), 1);
  EXPECT_EQ(c.Scheduled(1, 0.2101), 2);
  // Back from the table at 0.4: below 0.2 - h / 2.
  EXPECT_EQ(c.Scheduled(2, 0.195), 2);
  EXPECT_EQ(c.Scheduled(2, 0.1899), 1);
  // Far jumps go to the nearest table directly.
  EXPECT_EQ(c.Scheduled(0, 0.5), 2);
  EXPECT_EQ(c.Scheduled(2, -0.5), 0);
  bundle::ScheduleOptions bad;
  bad.constraint_set = "none";
  EXPECT_FALSE(c.Setup(*bundle_, bad, &err));
  EXPECT_NE(err.find("constraint set 'none'"), std::string::npos) << err;
}

TEST_F(Scheduling, BumplessTransferRemovesTheInputJump) {
  for (bool bumpless : {true, false}) {
    bundle::ScheduledController c;
    bundle::ScheduleOptions o;
    o.bumpless = bumpless;
    std::string err;
    ASSERT_TRUE(c.Setup(*bundle_, o, &err)) << err;
    c.Reset(Eigen::Vector2d(-0.2, 0.05), 0.0);
    ASSERT_EQ(c.active(), 1);
    // Measured pitch past the switching threshold, moving up, reference above.
    Vector6 x = EquilibriumState(0.25);
    x(2) = 0.3;
    const Eigen::Vector2d r(0.3, 0.0);
    const online::ControlOutput out = c.Step(x, r);
    ASSERT_EQ(c.switches().size(), 1u);
    const bundle::SwitchEvent& ev = c.switches()[0];
    EXPECT_EQ(ev.from, 1);
    EXPECT_EQ(ev.to, 2);
    EXPECT_EQ(c.active(), 2);
    EXPECT_TRUE(out.u.allFinite());
    EXPECT_EQ(ev.u_after, out.u);
    // Without transfer the gains and u_e of the two tables differ visibly.
    EXPECT_GT(ev.naive_jump, 1e-2) << "the test point does not exercise the transfer";
    if (bumpless) {
      EXPECT_LT(ev.jump, 1e-8) << "newton steps " << ev.newton_steps;
      EXPECT_GE(ev.newton_steps, 1);
      EXPECT_NE(ev.sigma_after, ev.sigma_before);
    } else {
      EXPECT_EQ(ev.jump, ev.naive_jump);
      EXPECT_EQ(ev.sigma_after, ev.sigma_before);
    }
    // The integrator continues from the re-expressed state.
    EXPECT_TRUE(c.sigma().isApprox(ev.sigma_after + 0.02 * (r - x.head(2)), 1e-12));
  }
}

TEST_F(Scheduling, BadInputNeverSwitches) {
  bundle::ScheduledController c;
  ASSERT_TRUE(c.Setup(*bundle_));
  c.Reset(Eigen::Vector2d::Zero(), 0.0);
  Vector6 x = EquilibriumState(0.0);
  c.Step(x, Eigen::Vector2d::Zero());
  x(0) = std::numeric_limits<double>::quiet_NaN();
  const online::ControlOutput out = c.Step(x, Eigen::Vector2d::Zero());
  EXPECT_EQ(out.status, online::ControlStatus::kBadInput);
  EXPECT_TRUE(out.u.allFinite());
  EXPECT_TRUE(c.switches().empty());
  EXPECT_EQ(c.active(), 1);
}

TEST(SchedulingSets, ConstraintSetChangeIsATransferToTheNewSet) {
  const std::string dir = (fs::temp_directory_path() / ("empc_sets_" + std::to_string(::getpid()))).string();
  fs::remove_all(dir);
  const JobSet s = ExpandJobFile(R"({"name": "cs", "scenario": "paper-case2",
      "grid": {"pitch": [0.0], "constraint_sets": ["none", "scenario"], "horizon": 3},
      "budget": {"max_regions": 40}})", "t", "");
  for (const JobOutcome& r : RunJobs(s, dir)) ASSERT_EQ(r.status, JobOutcome::Status::kBuilt) << r.error;
  const bundle::Bundle b = bundle::Bundle::Load(dir);
  bundle::ScheduledController c;
  bundle::ScheduleOptions o;
  o.constraint_set = "none";
  std::string err;
  ASSERT_TRUE(c.Setup(b, o, &err)) << err;
  EXPECT_FALSE(c.SetConstraintSet("bogus"));
  c.Reset(Eigen::Vector2d(-0.9, 0.3), 0.0);
  // Yaw well above the constraint yaw >= 0.2 (it stays inactive).
  Vector6 x = EquilibriumState(0.0);
  x(1) = 0.6;
  const Eigen::Vector2d r(0.0, 0.6);
  for (int k = 0; k < 5; ++k) c.Step(x, r);
  EXPECT_TRUE(c.switches().empty());
  EXPECT_EQ(b.entry(c.active()).constraint_set, "none");
  ASSERT_TRUE(c.SetConstraintSet("scenario"));
  const online::ControlOutput out = c.Step(x, r);
  ASSERT_EQ(c.switches().size(), 1u);
  const bundle::SwitchEvent& ev = c.switches()[0];
  EXPECT_EQ(b.entry(ev.from).constraint_set, "none");
  EXPECT_EQ(b.entry(ev.to).constraint_set, "scenario");
  EXPECT_EQ(c.constraint_set(), "scenario");
  EXPECT_EQ(b.entry(c.active()).constraint_set, "scenario");
  EXPECT_EQ(ev.u_after, out.u);
  EXPECT_LT(ev.jump, 1e-8);
  // Same linearisation: the laws agree where the constraint is inactive, so
  // even the naive switch barely moves the input.
  EXPECT_LT(ev.naive_jump, 1e-6);
  fs::remove_all(dir);
}

TEST_F(Scheduling, StaircaseClosedLoopIsFiniteBoundedAndBumpless) {
  const Scenario s = LoadScenario("pitch-staircase");
  bundle::ScheduledController c;
  std::string err;
  ASSERT_TRUE(c.Setup(*bundle_, {}, &err)) << err;
  const SimResult r = SimulateScheduled(s, c);
  ASSERT_EQ(static_cast<long>(r.samples.size()), s.num_samples());
  for (const SimSample& smp : r.samples) {
    ASSERT_TRUE(smp.x.allFinite() && smp.u.allFinite()) << "t = " << smp.t;
    ASSERT_TRUE((smp.u.array() >= s.mpc.u_min.array() - 1e-12).all() &&
                (smp.u.array() <= s.mpc.u_max.array() + 1e-12).all()) << "t = " << smp.t;
  }
  // The staircase crosses both switching thresholds upwards.
  ASSERT_GE(c.switches().size(), 2u);
  for (const bundle::SwitchEvent& ev : c.switches()) EXPECT_LT(ev.jump, 1e-6) << "sample " << ev.sample;
  EXPECT_EQ(c.active(), 2);  // ends near 0.6
  // Warm before every step (as empc rt does) changes nothing: the same run.
  bundle::ScheduledController w;
  ASSERT_TRUE(w.Setup(*bundle_, {}, &err)) << err;
  w.Reset(s.mpc.sigma0, s.x0(0));
  SampledController warmed = Wrap(w);
  ASSERT_TRUE(static_cast<bool>(warmed.warm));
  const auto plain_step = warmed.step;
  warmed.step = [&](const Vector6& x, const Eigen::Vector2d& ref) {
    w.Warm();
    return plain_step(x, ref);
  };
  const SimResult rw = Simulate(s, warmed);
  ASSERT_EQ(rw.samples.size(), r.samples.size());
  for (std::size_t k = 0; k < r.samples.size(); ++k)
    ASSERT_TRUE(rw.samples[k].u == r.samples[k].u && rw.samples[k].x == r.samples[k].x) << "sample " << k;
  EXPECT_EQ(w.switches().size(), c.switches().size());
  EXPECT_NEAR(r.samples.back().x(0), 0.6, 0.05);
  EXPECT_NEAR(r.samples.back().x(1), 0.0, 0.05);
  // Scheduling tracks the staircase better than the single table at 0.
  const int at0 = bundle_->Select("scenario", 0.0);
  ASSERT_EQ(bundle_->entry(at0).pitch, 0.0);
  const SimResult single = SimulateExplicit(s, bundle_->table(at0));
  const ClosedLoopMetrics ms = ComputeMetrics(s, r), m0 = ComputeMetrics(s, single);
  EXPECT_LT(ms.axes[0].iae, m0.axes[0].iae);
  EXPECT_TRUE(ms.inputs_within_bounds);
}

}  // namespace
}  // namespace empc::offline
