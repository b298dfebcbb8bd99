// SPDX-License-Identifier: MIT
// Scenario files: the shipped paper cases, reference timing, and clear
// errors naming the bad field.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "empc/offline/scenario.h"

namespace empc::offline {
namespace {

std::string ShippedFile(const std::string& name) {
  std::ifstream in(std::string(EMPC_SOURCE_DIR) + "/scenarios/" + name + ".json");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(Scenario, EmbeddedCasesEqualShippedFiles) {
  ASSERT_EQ(EmbeddedScenarioNames().size(), 4u);  // paper-case1..3, pitch-staircase
  for (const std::string& name : EmbeddedScenarioNames())
    EXPECT_EQ(EmbeddedScenarioText(name), ShippedFile(name)) << name;
}

TEST(Scenario, PaperCasesMatchSpecTable) {
  const Scenario c1 = LoadScenario("paper-case1");
  EXPECT_EQ(c1.mpc.horizon, 20);
  EXPECT_DOUBLE_EQ(c1.mpc.Ts, 0.02);
  EXPECT_EQ(c1.num_samples(), 3000);
  EXPECT_DOUBLE_EQ(c1.mpc.Q_diag(0), 6000);
  EXPECT_DOUBLE_EQ(c1.mpc.sigma0(0), -0.9);
  EXPECT_FALSE(c1.has_output_constraints());
  EXPECT_NEAR(c1.x0(0), -0.5369066, 1e-6);
  const Scenario c2 = LoadScenario("paper-case2");
  EXPECT_DOUBLE_EQ(c2.mpc.y_min(1), 0.20);
  EXPECT_DOUBLE_EQ(c2.obstacle_low(1), 0.17);
  EXPECT_TRUE(c2.has_output_constraints());
  EXPECT_FALSE(c2.WithoutOutputConstraints().has_output_constraints());
  const Scenario c3 = LoadScenario("paper-case3");
  EXPECT_DOUBLE_EQ(c3.mpc.pitch_e, -0.5);
  EXPECT_DOUBLE_EQ(c3.mpc.y_min(0), -0.6369);
  EXPECT_DOUBLE_EQ(c3.obstacle_low(0), -0.69);
  EXPECT_DOUBLE_EQ(c3.ReferenceAt(0)(0), -0.5369);
}

// Square wave: +A while fmod(k Ts, 30) < 15, switching exactly at k = 750.
TEST(Scenario, SquareWaveSwitchesAtIntegerSample) {
  const Scenario c1 = LoadScenario("paper-case1");
  EXPECT_DOUBLE_EQ(c1.ReferenceAt(0)(0), 0.4);
  EXPECT_DOUBLE_EQ(c1.ReferenceAt(749)(0), 0.4);
  EXPECT_DOUBLE_EQ(c1.ReferenceAt(750)(0), -0.4);
  EXPECT_DOUBLE_EQ(c1.ReferenceAt(1499)(1), -1.0);
  EXPECT_DOUBLE_EQ(c1.ReferenceAt(1500)(1), 1.0);
  ReferenceSignal neg;
  neg.kind = ReferenceSignal::Kind::kSquare;
  neg.amplitude = 1;
  neg.start_positive = false;
  EXPECT_DOUBLE_EQ(neg.At(0, 0.02), -1);
}

// Each mutation of a valid file must fail with a message naming the field.
TEST(Scenario, MalformedFilesNameTheField) {
  const nlohmann::json base = nlohmann::json::parse(ShippedFile("paper-case2"));
  struct Case { std::function<void(nlohmann::json&)> mutate; std::string field; };
  const std::vector<Case> cases = {
      {[](auto& j) { j.erase("Q"); }, "scenario.Q"},
      {[](auto& j) { j["bogus"] = 1; }, "scenario.bogus"},
      {[](auto& j) { j["Q"] = {1, 2, 3}; }, "scenario.Q"},
      {[](auto& j) { j["Q"][2] = -5; }, "scenario.Q[2]"},
      {[](auto& j) { j["R"][0] = 0; }, "scenario.R[0]"},
      {[](auto& j) { j["Ts"] = 0; }, "scenario.Ts"},
      {[](auto& j) { j["Ts"] = -0.02; }, "scenario.Ts"},
      {[](auto& j) { j["horizon"] = 2.5; }, "scenario.horizon"},
      {[](auto& j) { j["sigma0"] = {1}; }, "scenario.sigma0"},
      {[](auto& j) { j["x0"] = {0, 0, 0}; }, "scenario.x0"},
      {[](auto& j) { j["input_bounds"]["max"] = {0.5, 2.5}; }, "scenario.input_bounds"},
      {[](auto& j) { j["output_constraints"][0]["output"] = "roll"; }, "output_constraints[0].output"},
      {[](auto& j) { j["output_constraints"][0]["obstacle"] = 0.3; }, "output_constraints[0].obstacle"},
      {[](auto& j) { j["reference"]["yaw"]["type"] = "ramp"; }, "reference.yaw.type"},
      {[](auto& j) { j["reference"]["pitch"].erase("amplitude"); }, "reference.pitch.amplitude"},
      {[](auto& j) { j["plant"]["rk4_step"] = 0.005; }, "plant.rk4_step"},
      {[](auto& j) { j["plant"]["rk4_step"] = 0.0003; }, "plant.rk4_step"},
      {[](auto& j) { j["linearization"]["pitch"] = 3; }, "linearization.pitch"},
      {[](auto& j) { j["parameter_box"] = {{"lower", {0}}, {"upper", {1}}}; }, "parameter_box.lower"},
  };
  for (const Case& c : cases) {
    nlohmann::json j = base;
    c.mutate(j);
    try {
      ParseScenario(j.dump(), "test");
      ADD_FAILURE() << "accepted: " << c.field;
    } catch (const ScenarioError& e) {
      EXPECT_NE(std::string(e.what()).find(c.field), std::string::npos)
          << "message '" << e.what() << "' does not name " << c.field;
    }
  }
  EXPECT_THROW(ParseScenario("{not json", "test"), ScenarioError);
  EXPECT_THROW(LoadScenario("/nonexistent/file.json"), ScenarioError);
}

}  // namespace
}  // namespace empc::offline
