// SPDX-License-Identifier: MIT
// empc plant: the nonlinear TRMS in a process of its own, answering the rt
// loop over loopback UDP as the rig's I/O would (rt_wire.h).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/offline/scenario.h"
#include "empc/offline/simulation.h"
#include "empc/rt_io.h"

namespace empc::cli {
namespace {

const char* kHelp =
    "usage: empc plant [--port P] [--scenario NAME_OR_FILE] [--lockstep] [--time-scale F]\n"
    "                  [--drop-every K] [--stop-after K] [--idle-timeout S] [--json]\n\n"
    "Runs the scenario's nonlinear plant (RK4 <= 1 ms, Coulomb friction,\n"
    "measurement noise, x0) and serves the rt wire protocol on 127.0.0.1:P\n"
    "(docs/deploy.md): READ -> STATE (measured state), WRITE -> apply u (held),\n"
    "STOP -> exit. Prints \"port N\" on stdout once it listens.\n"
    "  --port P          UDP port (default 0: any free port)\n"
    "  --lockstep        model time = seq * Ts at each READ (deterministic; equals\n"
    "                    empc sim when nothing is lost). Default: wall clock, the\n"
    "                    input switches when its WRITE arrives\n"
    "  --time-scale F    model seconds per wall second (wall-clock mode), default 1\n"
    "  --drop-every K    do not answer every K-th READ (test of the loop's timeout)\n"
    "  --stop-after K    stop answering after K READs (a plant that hangs)\n"
    "  --idle-timeout S  exit when no packet came for S s (default 10; 0: never)\n"
    "  --json            print the counters as JSON on exit\n";

}  // namespace

int RunPlant(const Argv& argv) {
  Args a(argv, {"port", "scenario", "time-scale", "drop-every", "stop-after", "idle-timeout"},
         {"lockstep", "json"});
  if (a.Has("help")) return std::fputs(kHelp, stdout), 0;
  if (!a.positional().empty()) throw UsageError("unexpected argument '" + a.positional()[0] + "'");
  const offline::Scenario s = offline::LoadScenario(a.String("scenario", "paper-case1"));
  const int port = static_cast<int>(a.Integer("port", 0, 0, 65535));
  const bool lockstep = a.Flag("lockstep");
  const double time_scale = a.Double("time-scale", 1.0);
  if (!(time_scale > 0) || time_scale > 1000) throw UsageError("--time-scale must be in (0, 1000]");
  const long drop_every = a.Integer("drop-every", 0, 0, 1L << 30);
  const long stop_after = a.Integer("stop-after", 0, 0, 1L << 40);
  const double idle = a.Double("idle-timeout", 10);
  if (idle < 0) throw UsageError("--idle-timeout must be >= 0");

  const offline::TrmsParameters params = offline::PlantParameters(s);
  const double Ts = s.mpc.Ts;
  const int substeps = static_cast<int>(std::lround(Ts / s.plant.rk4_step));
  const double h = Ts / substeps;  // as offline::Simulate
  std::mt19937_64 noise_rng(s.plant.noise_seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const bool noisy = (s.plant.noise_std.array() > 0).any();

  rt::UdpSocket sock;
  sock.Bind(port);
  std::printf("port %d\n", sock.port());
  std::fflush(stdout);

  offline::Vector6 x = s.x0;
  Eigen::Vector2d u = Eigen::Vector2d::Zero();  // rig off until the first WRITE
  long k_model = 0;           // lockstep: samples integrated
  double t_model = 0;         // wall clock: model time [s]
  std::int64_t w0 = -1;       // wall time of the first READ
  long reads = 0, writes = 0, dropped = 0, ignored = 0, invalid = 0, bad_inputs = 0;
  bool silent = false, stopped = false;

  // Wall-clock mode: integrate the held input up to the model time of `now`
  // in steps of h and one last partial step.
  auto advance_to_now = [&](std::int64_t now) {
    if (w0 < 0) return;
    const double target = static_cast<double>(now - w0) * 1e-9 * time_scale;
    while (t_model + h <= target) {
      x = offline::Rk4Step(params, x, u, h, s.plant.coulomb);
      t_model += h;
    }
    if (target - t_model > 1e-9) {
      x = offline::Rk4Step(params, x, u, target - t_model, s.plant.coulomb);
      t_model = target;
    }
  };

  std::int64_t last_packet = rt::NowNs();
  while (!stopped) {
    empc_rt_packet in;
    sockaddr_in from;
    const std::int64_t wait_until =
        idle > 0 ? last_packet + static_cast<std::int64_t>(idle * 1e9) : rt::NowNs() + 1000000000;
    const auto rx = sock.ReceiveUntil(wait_until, &in, &from, &invalid);
    const std::int64_t now = rt::NowNs();
    if (rx == rt::UdpSocket::Rx::kTimeout) {
      if (idle > 0) {
        std::fprintf(stderr, "empc plant: no packet for %.1f s, exiting\n", idle);
        break;
      }
      continue;
    }
    if (rx != rt::UdpSocket::Rx::kPacket) continue;
    last_packet = now;
    if (in.type == EMPC_RT_STOP) {
      stopped = true;
      break;
    }
    if (silent) {
      ++ignored;
      continue;
    }
    if (in.type == EMPC_RT_READ) {
      ++reads;
      if (stop_after > 0 && reads > stop_after) {
        silent = true;
        ++ignored;
        std::fprintf(stderr, "empc plant: stopped answering after %ld READs (--stop-after)\n",
                     stop_after);
        continue;
      }
      if (lockstep) {
        // x(seq Ts): each sample is `substeps` RK4 steps with the held input.
        for (; k_model < static_cast<long>(in.seq); ++k_model)
          for (int i = 0; i < substeps; ++i) x = offline::Rk4Step(params, x, u, h, s.plant.coulomb);
        t_model = static_cast<double>(k_model) * Ts;
      } else {
        if (w0 < 0) w0 = now;
        advance_to_now(now);
      }
      offline::Vector6 measured = x;
      if (noisy)
        for (int i = 0; i < 6; ++i) measured(i) += s.plant.noise_std(i) * normal(noise_rng);
      if (drop_every > 0 && reads % drop_every == 0) {
        ++dropped;
        continue;
      }
      empc_rt_packet out{};
      out.type = EMPC_RT_STATE;
      out.seq = in.seq;
      out.t = t_model;
      for (int i = 0; i < 6; ++i) out.x[i] = measured(i);
      sock.Send(out, &from);
    } else if (in.type == EMPC_RT_WRITE) {
      ++writes;
      if (!std::isfinite(in.u[0]) || !std::isfinite(in.u[1])) {
        ++bad_inputs;  // keep the previous input
        continue;
      }
      if (!lockstep) advance_to_now(now);
      u = Eigen::Vector2d(in.u[0], in.u[1]);
    }
  }
  std::fprintf(stderr,
               "empc plant: %ld READs (%ld dropped), %ld WRITEs, %ld ignored, %ld invalid "
               "datagrams, %ld non-finite inputs, model time %.3f s%s\n",
               reads, dropped, writes, ignored, invalid, bad_inputs, t_model,
               stopped ? "" : " (no STOP)");
  if (a.Flag("json"))
    std::cout << nlohmann::json{{"reads", reads},         {"dropped", dropped},
                                {"writes", writes},       {"ignored", ignored},
                                {"invalid", invalid},     {"non_finite_inputs", bad_inputs},
                                {"model_time", t_model},  {"stopped", stopped}}
                     .dump(2)
              << "\n";
  return 0;
}

}  // namespace empc::cli
