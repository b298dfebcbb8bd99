// SPDX-License-Identifier: MIT
// empc plant: the nonlinear TRMS in a process of its own, answering the rt
// loop over loopback UDP as the rig's I/O would (rt_wire.h).
#include <algorithm>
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
    "                  [--drop-every K] [--stop-after K] [--idle-timeout S] [--priority P]\n"
    "                  [--no-rt] [--json]\n\n"
    "Runs the scenario's nonlinear plant (RK4 <= 1 ms, Coulomb friction,\n"
    "measurement noise, x0) and serves the rt wire protocol on 127.0.0.1:P\n"
    "(docs/deploy.md): READ -> STATE (measured state), WRITE -> apply u (held),\n"
    "STOP -> exit. Prints \"port N\" on stdout once it listens.\n"
    "  --port P          UDP port (default 0: any free port)\n"
    "  --lockstep        model time = seq * Ts at each READ (deterministic; equals\n"
    "                    empc sim when nothing is lost). Default: wall clock, the\n"
    "                    input switches when its WRITE arrives\n"
    "  --time-scale F    model seconds per wall second (wall-clock mode), default 1\n"
    "  --drop-every K    do not answer the READs of samples K-1, 2K-1, ... (test of\n"
    "                    the loop's timeout)\n"
    "  --stop-after K    stop answering from the READ of sample K on (a plant that hangs)\n"
    "  --idle-timeout S  exit when no packet came for S s (default 10; 0: never)\n"
    "  --priority P      SCHED_FIFO priority (default 80, with mlockall, where\n"
    "                    permitted: the rig I/O is real-time too); --no-rt: do not try\n"
    "  --json            print the counters as JSON on exit\n";

}  // namespace

int RunPlant(const Argv& argv) {
  Args a(argv, {"port", "scenario", "time-scale", "drop-every", "stop-after", "idle-timeout",
                "priority"},
         {"lockstep", "json", "no-rt"});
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
  const int priority = static_cast<int>(a.Integer("priority", 80, 1, 99));

  const offline::TrmsParameters params = offline::PlantParameters(s);
  const double Ts = s.mpc.Ts;
  const int substeps = static_cast<int>(std::lround(Ts / s.plant.rk4_step));
  const double h = Ts / substeps;  // as offline::Simulate
  std::mt19937_64 noise_rng(s.plant.noise_seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const bool noisy = (s.plant.noise_std.array() > 0).any();

  rt::UdpSocket sock;
  sock.Bind(port);
  bool fifo = false, locked = false;
  rt::EnterRealTimeOrWarn(a.Flag("no-rt"), priority, &fifo, &locked);
  std::printf("port %d\n", sock.port());
  std::fflush(stdout);

  offline::Vector6 x = s.x0;
  Eigen::Vector2d u = Eigen::Vector2d::Zero();  // rig off until the first WRITE
  long k_model = 0;           // lockstep: samples integrated
  double t_model = 0;         // wall clock: model time [s]
  std::int64_t w0 = -1;       // wall time of the first READ
  long reads = 0, writes = 0, dropped = 0, ignored = 0, invalid = 0, bad_inputs = 0;
  bool silent = false, stopped = false;

  // Wall-clock mode: the model runs in real time on its own. Whole RK4 steps
  // of h are taken as wall time passes (the loop wakes every h), so a READ
  // only needs the last partial step (not committed) and is answered at
  // once; a WRITE commits the partial step and switches the input at its
  // arrival time.
  auto model_time = [&](std::int64_t now) {
    return static_cast<double>(now - w0) * 1e-9 * time_scale;
  };
  auto advance_grid = [&](std::int64_t now) {
    if (w0 < 0) return;
    const double target = model_time(now);
    while (t_model + h <= target) {
      x = offline::Rk4Step(params, x, u, h, s.plant.coulomb);
      t_model += h;
    }
  };
  auto state_at = [&](std::int64_t now, double* t) {
    advance_grid(now);
    *t = std::max(t_model, model_time(now));
    return *t - t_model > 1e-9 ? offline::Rk4Step(params, x, u, *t - t_model, s.plant.coulomb) : x;
  };
  // Lockstep: sample k -> k+1 is `substeps` RK4 steps with the held input
  // (as offline::Simulate); done right after WRITE k so that READ k+1 is
  // answered at once.
  auto advance_samples = [&](long to) {
    for (; k_model < to; ++k_model)
      for (int i = 0; i < substeps; ++i) x = offline::Rk4Step(params, x, u, h, s.plant.coulomb);
    t_model = static_cast<double>(k_model) * Ts;
  };
  const std::int64_t tick_ns = std::max<std::int64_t>(
      100000, static_cast<std::int64_t>(h / time_scale * 1e9));

  std::int64_t last_packet = rt::NowNs();
  while (!stopped) {
    empc_rt_packet in;
    sockaddr_in from;
    const std::int64_t idle_until =
        idle > 0 ? last_packet + static_cast<std::int64_t>(idle * 1e9) : rt::NowNs() + 1000000000;
    const bool running = !lockstep && w0 >= 0;
    const auto rx = sock.ReceiveUntil(running ? std::min(idle_until, rt::NowNs() + tick_ns) : idle_until,
                                      &in, &from, &invalid);
    const std::int64_t now = rt::NowNs();
    if (rx == rt::UdpSocket::Rx::kTimeout) {
      if (running) advance_grid(now);
      if (now < idle_until) continue;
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
      if (stop_after > 0 && static_cast<long>(in.seq) >= stop_after) {
        silent = true;
        ++ignored;
        std::fprintf(stderr, "empc plant: stopped answering at sample %ld (--stop-after)\n",
                     stop_after);
        continue;
      }
      offline::Vector6 measured = x;
      double t_measured = t_model;
      if (lockstep) {
        advance_samples(static_cast<long>(in.seq));  // usually done after the last WRITE
        measured = x;
        t_measured = t_model;
      } else {
        if (w0 < 0) w0 = now;
        measured = state_at(now, &t_measured);
      }
      if (noisy)
        for (int i = 0; i < 6; ++i) measured(i) += s.plant.noise_std(i) * normal(noise_rng);
      if (drop_every > 0 && (static_cast<long>(in.seq) + 1) % drop_every == 0) {
        ++dropped;
        continue;
      }
      empc_rt_packet out{};
      out.type = EMPC_RT_STATE;
      out.seq = in.seq;
      out.t = t_measured;
      for (int i = 0; i < 6; ++i) out.x[i] = measured(i);
      sock.Send(out, &from);
    } else if (in.type == EMPC_RT_WRITE) {
      ++writes;
      if (!std::isfinite(in.u[0]) || !std::isfinite(in.u[1])) {
        ++bad_inputs;  // keep the previous input
        continue;
      }
      if (lockstep) {
        u = Eigen::Vector2d(in.u[0], in.u[1]);
        advance_samples(static_cast<long>(in.seq) + 1);
      } else {
        if (w0 >= 0) {
          double t;
          x = state_at(now, &t);  // commit the partial step: the input switches now
          t_model = t;
        }
        u = Eigen::Vector2d(in.u[0], in.u[1]);
      }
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
