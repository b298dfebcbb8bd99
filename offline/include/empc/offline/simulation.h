// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Closed-loop simulation on the nonlinear plant (SPEC §5): fixed-step RK4
/// (<= 1 ms) with Coulomb friction, input held over each sample, the
/// controller sees the full (optionally noisy) state. Sample k is at
/// t_k = k Ts computed from the integer k.

#include <functional>
#include <vector>

#include "empc/offline/scenario.h"
#include "empc/bundle/scheduled_controller.h"
#include "empc/online/explicit_controller.h"
#include "empc/online/mpc_controller.h"
#include "empc/regions/table.h"

namespace empc::offline {

/// One control sample: state before the update, input applied over the next
/// sample, reference, integrator state used for this sample.
struct SimSample {
  double t = 0;
  Vector6 x = Vector6::Zero();
  Eigen::Vector2d u = Eigen::Vector2d::Zero(), r = Eigen::Vector2d::Zero(),
                  sigma = Eigen::Vector2d::Zero();
  online::ControlOutput control;
};

struct SimResult {
  std::string scenario;
  std::vector<SimSample> samples;
  Vector6 final_state = Vector6::Zero();
};

/// What the simulator needs from a controller: one step given the measured
/// state and reference, and the integrator state it uses for that step.
struct SampledController {
  std::function<online::ControlOutput(const Vector6& x_measured, const Eigen::Vector2d& r)> step;
  std::function<Eigen::Vector2d()> sigma;
  /// Optional: reads into the caches what the next step most likely needs
  /// (ExplicitController::Warm); a real-time loop calls it while the
  /// measurement is awaited. Empty for controllers without one.
  std::function<void()> warm;
};

/// Adapter for the online MPC controller.
SampledController Wrap(online::OnlineMpcController& controller);

/// The plant parameters of a scenario: Table 1, perturbed when
/// plant.perturbation > 0 (seeded, uniform in +-perturbation on the
/// inertias and aerodynamic coefficients).
TrmsParameters PlantParameters(const Scenario& s);

/// Runs the closed loop for `duration` seconds (scenario's when <= 0).
/// `on_sample` (optional) is called after every controller step.
SimResult Simulate(const Scenario& s, const SampledController& controller,
                   double duration = 0,
                   const std::function<void(const SimSample&)>& on_sample = {});

/// Builds the scenario's MPC, runs it with the online controller. With a
/// non-empty dump path every QP solved is written in the QP batch format.
SimResult SimulateOnline(const Scenario& s, double duration = 0,
                         const std::string& dump_qps_path = "");

/// Runs the scenario with the explicit controller of `table` (which must be
/// an MPC table; its controller data define the MPC, the scenario defines
/// the plant, references, x0 and duration).
SimResult SimulateExplicit(const Scenario& s, const regions::Table& table, double duration = 0);

/// Adapter for the explicit controller.
SampledController Wrap(online::ExplicitController& controller);

/// Adapter for the gain-scheduled controller.
SampledController Wrap(bundle::ScheduledController& controller);

/// Runs the scenario with a gain-scheduled controller (set up on a bundle):
/// reset to the scenario's sigma0 and the table nearest to x0's pitch; the
/// switches are left in controller.switches().
SimResult SimulateScheduled(const Scenario& s, bundle::ScheduledController& controller,
                            double duration = 0);

/// trajectory.csv (SPEC §6): header row, one row per control sample with the
/// state before the update and the input applied over the next sample.
void WriteTrajectoryCsv(const SimResult& r, const std::string& path);

}  // namespace empc::offline
