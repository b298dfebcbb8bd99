// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Scenario files: one row of SPEC §5 (linearisation point, weights, bounds,
/// references, horizon, duration, x0, sigma0, plant options, parameter box).
/// The format is documented in docs/formats.md; the three paper cases ship
/// as scenarios/paper-case{1,2,3}.json and are embedded, so their names work
/// from any directory.

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "empc/offline/mpc_formulation.h"

namespace empc::offline {

/// Malformed scenario: the message names the field ("scenario.Q: ...").
struct ScenarioError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// r(t_k) with t_k = k Ts computed from the integer k (SPEC §5).
struct ReferenceSignal {
  enum class Kind { kConstant, kSquare, kSteps };
  Kind kind = Kind::kConstant;
  double value = 0;       ///< constant value, or the square wave's offset
  double amplitude = 0;   ///< square: +-amplitude around value
  double period = 30;     ///< square period [s]
  bool start_positive = true;
  /// steps: value step_values[i] from t = step_times[i] on (times ascending,
  /// the first is 0) — e.g. a staircase for gain scheduling.
  std::vector<double> step_times, step_values;
  double At(long k, double Ts) const;
};

struct PlantOptions {
  bool coulomb = true;
  double rk4_step = 0.001;             ///< <= 1 ms, divides Ts
  double perturbation = 0;             ///< relative +-range on inertias and aero coefficients
  std::uint64_t perturbation_seed = 1;
  Vector6 noise_std = Vector6::Zero(); ///< measurement noise (per state)
  std::uint64_t noise_seed = 2;
};

struct Scenario {
  std::string name, description, origin;
  MpcSpec mpc;              ///< linearisation, Ts, N, Q, R, bounds, sigma0
  double duration = 60;     ///< [s]
  Vector6 x0 = Vector6::Zero();
  std::array<ReferenceSignal, 2> reference;   ///< pitch, yaw
  Eigen::Vector2d obstacle_low{-kNoBound, -kNoBound};   ///< obstacle below (hit if y < it)
  Eigen::Vector2d obstacle_high{kNoBound, kNoBound};    ///< obstacle above (hit if y > it)
  PlantOptions plant;
  /// Parameter box for explicit building (10 each), if the file gives one.
  std::optional<std::pair<Eigen::VectorXd, Eigen::VectorXd>> parameter_box;

  long num_samples() const;  ///< round(duration / Ts)
  Eigen::Vector2d ReferenceAt(long k) const;
  bool has_output_constraints() const;
  /// The same scenario with every output constraint removed (for the paper's
  /// "without the constraint" panels).
  Scenario WithoutOutputConstraints() const;
};

/// Parses scenario JSON text; `origin` names the source in messages.
Scenario ParseScenario(const std::string& json_text, const std::string& origin);
/// "paper-case1".."paper-case3" (embedded) or a path to a JSON file.
Scenario LoadScenario(const std::string& name_or_file);
/// Names of the embedded scenarios.
std::vector<std::string> EmbeddedScenarioNames();
/// JSON text of an embedded scenario (throws ScenarioError if unknown).
std::string EmbeddedScenarioText(const std::string& name);

}  // namespace empc::offline
