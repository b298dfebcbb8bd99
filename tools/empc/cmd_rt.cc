// SPDX-License-Identifier: MIT
// empc rt: the controller in a real-time loop at Ts against a plant process
// (empc plant, or the user's rig I/O driver) over loopback UDP.
//
// Sample k, with absolute deadline t_k = t_0 + k Ts (CLOCK_MONOTONIC):
//   sleep until t_k (clock_nanosleep, TIMER_ABSTIME); send READ k;
//   wait for STATE k until t_k + rx_timeout;
//   got it:  u_k = controller(x_k, r_k)         (status from the controller)
//   missing: u_k = u_{k-1} held, integrator untouched (link status timeout)
//   send WRITE k (u_k).
// A sample whose WRITE leaves after t_{k+1} is a deadline miss. A loop that
// wakes up after t_{k+1} (the process was not scheduled for a whole period)
// skips sample k: no exchange, input held, link status "overrun", counted as
// a miss; this re-aligns the loop with the clock instead of running the late
// samples back to back.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <stdexcept>

#include "empc/bundle/scheduled_controller.h"
#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/offline/metrics.h"
#include "empc/offline/mpc_formulation.h"
#include "empc/offline/simulation.h"
#include "empc/online/explicit_controller.h"
#include "empc/regions/table_io.h"
#include "empc/rt_io.h"
#include "empc/sim_output.h"

namespace empc::cli {
namespace {

using nlohmann::json;

const char* kHelp =
    "usage: empc rt [--scenario NAME_OR_FILE] [--controller online|explicit|scheduled]\n"
    "               [--table FILE | --bundle DIR [--constraint-set NAME] [--hysteresis H]]\n"
    "               [--duration S] [--horizon N] --out DIR [--plant-port P] [--lockstep]\n"
    "               [--time-scale F] [--rx-timeout-ms T] [--drop-every K] [--stop-after K]\n"
    "               [--give-up K] [--priority P] [--no-rt] [--no-warm] [--no-plot] [--json]\n\n"
    "Runs the controller in a real-time loop at the scenario's Ts (monotonic\n"
    "clock, absolute deadlines; SCHED_FIFO and mlockall where permitted) against\n"
    "the nonlinear plant in another process, over loopback UDP (wire format:\n"
    "docs/deploy.md, deploy/include/empc/deploy/rt_wire.h). Without --plant-port\n"
    "it starts `empc plant` itself. A sample whose state does not arrive within\n"
    "the receive timeout holds the last input (status recorded and counted).\n"
    "Writes DIR/trajectory.csv and DIR/metrics.json as empc sim does, DIR/rt.csv\n"
    "(per-sample link status, jitter, round trip, controller time), DIR/plot.png\n"
    "and, for the spawned plant, its diagnostics in DIR/plant.log.\n"
    "  --scenario        references, duration, Ts and the spawned plant (default paper-case1)\n"
    "  --controller      online (QP each sample) | explicit (default with --table) |\n"
    "                    scheduled (default with --bundle: gain scheduling over the\n"
    "                    bundle's tables on the measured pitch, bumpless transfer)\n"
    "  --constraint-set NAME  the bundle's constraint set to use (default: the first)\n"
    "  --hysteresis H    pitch hysteresis of the table switch [rad] (default 0.02)\n"
    "  --plant-port P    talk to a plant / I/O driver already listening on 127.0.0.1:P\n"
    "  --lockstep        spawned plant advances exactly Ts per READ (deterministic)\n"
    "  --time-scale F    run F times faster than real time (period Ts / F; default 1)\n"
    "  --rx-timeout-ms T wait for the state at most T ms after the deadline (default Ts/2)\n"
    "  --drop-every K    spawned plant drops the READs of samples K-1, 2K-1, ...\n"
    "  --stop-after K    spawned plant stops answering from sample K on\n"
    "  --give-up K       end the run after K consecutive samples without state (default 50)\n"
    "  --priority P      SCHED_FIFO priority of the loop and the spawned plant\n"
    "                    (default 80); --no-rt: do not try\n"
    "  --no-warm         explicit / scheduled control: do not warm the caches while\n"
    "                    the state is awaited (ExplicitController::Warm after each READ)\n"
    "  --json            print metrics.json to stdout as well\n";

enum class Link { kOk, kTimeout, kRefused, kError, kOverrun };
const char* LinkName(Link l) {
  switch (l) {
    case Link::kOk: return "ok";
    case Link::kTimeout: return "timeout";
    case Link::kRefused: return "refused";
    case Link::kError: return "error";
    case Link::kOverrun: return "overrun";
  }
  return "?";
}

struct RtSample {
  Link link = Link::kTimeout;
  double jitter_us = 0;      // wake-up - deadline
  double rtt_us = -1;        // READ sent -> STATE received
  double controller_us = 0;  // controller step
  double cycle_us = 0;       // deadline -> WRITE sent
  bool miss = false;         // WRITE after the next deadline
  double plant_t = NAN;      // plant time stamp of the state
};

// Starts `empc plant` (this executable) with stdout on a pipe and reads its
// "port N" line. The child gets SIGKILL if this process dies.
pid_t SpawnPlant(const std::vector<std::string>& args, const std::string& log, int* port) {
  const int log_fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log_fd < 0) throw std::runtime_error("cannot write " + log + ": " + std::strerror(errno));
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe: " + std::string(std::strerror(errno)));
  std::vector<char*> cargs;
  for (const std::string& s : args) cargs.push_back(const_cast<char*>(s.c_str()));
  cargs.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork: " + std::string(std::strerror(errno)));
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    dup2(fds[1], STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    execv("/proc/self/exe", cargs.data());
    _exit(127);
  }
  close(fds[1]);
  close(log_fd);
  std::string line;
  const std::int64_t until = rt::NowNs() + 10000000000LL;
  char c;
  while (line.find('\n') == std::string::npos) {
    pollfd p{fds[0], POLLIN, 0};
    const long left_ms = static_cast<long>((until - rt::NowNs()) / 1000000);
    if (left_ms <= 0 || poll(&p, 1, static_cast<int>(left_ms)) <= 0) break;
    if (read(fds[0], &c, 1) != 1) break;
    line += c;
  }
  close(fds[0]);
  if (std::sscanf(line.c_str(), "port %d", port) != 1 || *port <= 0) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    throw std::runtime_error("the plant process did not start (no \"port N\" line; see " + log + ")");
  }
  return pid;
}

// Waits up to `ms` for the child, then kills it.
void ReapPlant(pid_t pid, int ms) {
  for (int i = 0; i < ms / 10; ++i) {
    if (waitpid(pid, nullptr, WNOHANG) == pid) return;
    usleep(10000);
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
}

// SIGINT / SIGTERM end the run after the current sample; the outputs are
// still written.
volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void OnSignal(int) { g_interrupted = 1; }

json StatsJson(std::vector<double> v) {
  const offline::TimingStats s = offline::ComputeStats(std::move(v));
  return {{"median", s.median}, {"p99", s.p99}, {"max", s.max}, {"mean", s.mean}};
}

}  // namespace

int RunRt(const Argv& argv) {
  Args a(argv,
         {"scenario", "controller", "table", "bundle", "constraint-set", "hysteresis", "duration",
          "horizon", "out", "plant-port", "time-scale", "rx-timeout-ms", "drop-every",
          "stop-after", "give-up", "priority"},
         {"lockstep", "no-rt", "no-warm", "no-plot", "json"});
  if (a.Has("help")) return std::fputs(kHelp, stdout), 0;
  if (!a.positional().empty()) throw UsageError("unexpected argument '" + a.positional()[0] + "'");
  const std::string scenario_arg = a.String("scenario", "paper-case1");
  offline::Scenario s = offline::LoadScenario(scenario_arg);
  s.mpc.horizon = static_cast<int>(a.Integer("horizon", s.mpc.horizon, 1, 500));
  if (a.Has("table") && a.Has("bundle")) throw UsageError("--table and --bundle exclude each other");
  const std::string controller =
      ControllerArg(a, a.Has("table") ? "explicit" : a.Has("bundle") ? "scheduled" : "online");
  const double duration = a.Double("duration", s.duration);
  if (!(duration > 0) || duration > 1e5) throw UsageError("--duration must be in (0, 1e5] s");
  const std::string out_dir = a.String("out");
  const double time_scale = a.Double("time-scale", 1.0);
  if (!(time_scale > 0) || time_scale > 1000) throw UsageError("--time-scale must be in (0, 1000]");
  const double Ts = s.mpc.Ts;
  const std::int64_t period_ns = std::llround(Ts / time_scale * 1e9);
  const long K = std::lround(duration / Ts);
  if (K < 1) throw UsageError("--duration is shorter than one sample");
  const double rx_ms = a.Double("rx-timeout-ms", period_ns * 0.5e-6);
  const std::int64_t rx_timeout_ns = std::llround(rx_ms * 1e6);
  if (!(rx_timeout_ns > 0 && rx_timeout_ns < period_ns))
    throw UsageError("--rx-timeout-ms must be in (0, Ts / time-scale)");
  const long give_up = a.Integer("give-up", 50, 1, 1L << 30);
  const int priority = static_cast<int>(a.Integer("priority", 80, 1, 99));
  if (a.Has("plant-port") && (a.Has("drop-every") || a.Has("stop-after") || a.Flag("lockstep")))
    throw UsageError("--drop-every, --stop-after and --lockstep configure the spawned plant; "
                     "not with --plant-port");

  // ---- controller ----------------------------------------------------------------
  std::unique_ptr<regions::Table> table;
  online::ExplicitController explicit_ctl;
  online::OnlineMpcController online_ctl;
  std::unique_ptr<bundle::Bundle> bun;
  bundle::ScheduledController scheduled_ctl;
  offline::SampledController ctl;
  Eigen::Vector2d held;
  std::string error;
  if (controller == "explicit") {
    table = std::make_unique<regions::Table>(regions::LoadTable(a.String("table")));
    if (table->scenario != s.name)
      std::fprintf(stderr, "warning: table was built for scenario '%s', running '%s'\n",
                   table->scenario.c_str(), s.name.c_str());
    if (!explicit_ctl.Setup(*table, {}, &error))
      throw std::runtime_error("explicit controller set-up failed: " + error);
    if (std::abs(table->controller.sampling_time - Ts) > 1e-12)
      throw std::runtime_error("table sampling time differs from the scenario's");
    ctl = offline::Wrap(explicit_ctl);
    held = Eigen::Map<const Eigen::Vector2d>(table->controller.u_e.data());
  } else if (controller == "scheduled") {
    bun = std::make_unique<bundle::Bundle>(bundle::Bundle::Load(a.String("bundle")));
    bundle::ScheduleOptions so;
    so.constraint_set = a.String("constraint-set", "");
    so.hysteresis = a.Double("hysteresis", so.hysteresis);
    if (!(so.hysteresis >= 0)) throw UsageError("--hysteresis must be >= 0");
    if (!scheduled_ctl.Setup(*bun, so, &error))
      throw std::runtime_error("scheduled controller set-up failed: " + error);
    for (int i : scheduled_ctl.tables())
      if (std::abs(bun->table(i).controller.sampling_time - Ts) > 1e-12)
        throw std::runtime_error(bun->entry(i).file + ": sampling time differs from the scenario's");
    scheduled_ctl.Reset(s.mpc.sigma0, s.x0(0));
    ctl = offline::Wrap(scheduled_ctl);
    const regions::ControllerData& d = bun->table(scheduled_ctl.active()).controller;
    held = Eigen::Map<const Eigen::Vector2d>(d.u_e.data())
               .cwiseMax(Eigen::Map<const Eigen::Vector2d>(d.u_min.data()))
               .cwiseMin(Eigen::Map<const Eigen::Vector2d>(d.u_max.data()));
  } else {
    const offline::CondensedMpc mpc = offline::BuildMpc(offline::TrmsParameters{}, s.mpc);
    if (!online_ctl.Setup(mpc.ToControllerData(), {}, &error))
      throw std::runtime_error("controller set-up failed: " + error);
    ctl = offline::Wrap(online_ctl);
    held = online_ctl.u_e().cwiseMax(online_ctl.u_min()).cwiseMin(online_ctl.u_max());
  }
  std::filesystem::create_directories(out_dir);

  // ---- plant --------------------------------------------------------------------
  int port = 0;
  pid_t child = -1;
  if (a.Has("plant-port")) {
    port = static_cast<int>(a.Integer("plant-port", 0, 1, 65535));
  } else {
    char scale[32];
    std::snprintf(scale, sizeof scale, "%.17g", time_scale);
    std::vector<std::string> args = {"empc", "plant", "--port", "0", "--scenario", scenario_arg,
                                     "--time-scale", scale, "--idle-timeout", "5"};
    if (a.Flag("lockstep")) args.push_back("--lockstep");
    if (a.Flag("no-rt")) args.push_back("--no-rt");
    args.push_back("--priority");
    args.push_back(std::to_string(priority));
    for (const char* opt : {"drop-every", "stop-after"})
      if (a.Has(opt)) {
        args.push_back(std::string("--") + opt);
        args.push_back(std::to_string(a.Integer(opt, 0, 1, 1L << 40)));
      }
    child = SpawnPlant(args, out_dir + "/plant.log", &port);
  }
  rt::UdpSocket sock;
  sock.Connect(port);

  // ---- real-time set-up -----------------------------------------------------------
  bool fifo = false, locked = false;
  rt::EnterRealTimeOrWarn(a.Flag("no-rt"), priority, &fifo, &locked);

  offline::SimResult result;
  result.scenario = s.name;
  result.samples.reserve(K);
  std::vector<RtSample> rts;
  rts.reserve(K);
  long late = 0, invalid = 0, consecutive = 0, max_consecutive = 0, first_held = -1, streak = -1;
  bool gave_up = false;
  offline::Vector6 last_x = s.x0;
  g_interrupted = 0;
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  const bool warm = !a.Flag("no-warm");
  const std::int64_t t0 = rt::NowNs() + 20000000;  // 20 ms to settle
  for (long k = 0; k < K && !g_interrupted; ++k) {
    const std::int64_t deadline = t0 + k * period_ns;
    rt::SleepUntilNs(deadline);
    RtSample q;
    const std::int64_t wake = rt::NowNs();
    q.jitter_us = static_cast<double>(wake - deadline) * 1e-3;
    empc_rt_packet pk{};
    pk.type = EMPC_RT_READ;
    pk.seq = static_cast<std::uint32_t>(k);
    empc_rt_packet in{};
    const bool overrun = wake > deadline + period_ns;
    if (overrun) q.link = Link::kOverrun;
    else sock.Send(pk);
    // While the state is on its way: the table's memory the step will most
    // likely need back into the caches (explicit control; docs/explicit.md,
    // "Session 13"), off the time from the state's arrival to the input.
    if (!overrun && ctl.warm && warm) ctl.warm();
    // Woken late: the plant still gets up to rx_timeout, never past t_{k+1}.
    const std::int64_t rx_until = std::max(deadline + rx_timeout_ns,
                                           std::min(wake + rx_timeout_ns, deadline + period_ns));
    while (!overrun) {
      const auto rx = sock.ReceiveUntil(rx_until, &in, nullptr, &invalid);
      if (rx == rt::UdpSocket::Rx::kPacket) {
        if (in.type == EMPC_RT_STATE && in.seq == pk.seq) {
          q.link = Link::kOk;
          q.rtt_us = static_cast<double>(rt::NowNs() - wake) * 1e-3;
          break;
        }
        ++late;  // an answer to an earlier READ (or a stray packet): discarded
        continue;
      }
      q.link = rx == rt::UdpSocket::Rx::kTimeout   ? Link::kTimeout
               : rx == rt::UdpSocket::Rx::kRefused ? Link::kRefused
                                                   : Link::kError;
      break;
    }
    offline::SimSample smp;
    smp.t = static_cast<double>(k) * Ts;
    smp.r = s.ReferenceAt(k);
    smp.sigma = ctl.sigma();
    if (q.link == Link::kOk) {
      const offline::Vector6 x = Eigen::Map<const offline::Vector6>(in.x);
      q.plant_t = in.t;
      const std::int64_t c0 = rt::NowNs();
      smp.control = ctl.step(x, smp.r);
      q.controller_us = static_cast<double>(rt::NowNs() - c0) * 1e-3;
      smp.x = x;
      if (x.allFinite()) last_x = x;
      held = smp.control.u;
      consecutive = 0;
    } else {
      // No measurement: hold the last input, leave the integrator alone.
      smp.x = last_x;
      smp.control.u = held;
      smp.control.status = online::ControlStatus::kBadInput;
      if (first_held < 0) first_held = k;
      if (!overrun) {  // the plant's silence, not our own lateness
        if (consecutive == 0) streak = k;
        max_consecutive = std::max(max_consecutive, ++consecutive);
      }
    }
    smp.u = smp.control.u;
    empc_rt_packet w{};
    w.type = EMPC_RT_WRITE;
    w.seq = pk.seq;
    w.flags = q.link == Link::kOk ? 0u : EMPC_RT_FLAG_HELD;
    w.u[0] = smp.u(0);
    w.u[1] = smp.u(1);
    if (!overrun) sock.Send(w);
    const std::int64_t sent = rt::NowNs();
    q.cycle_us = static_cast<double>(sent - deadline) * 1e-3;
    q.miss = overrun || sent > deadline + period_ns;
    result.samples.push_back(smp);
    rts.push_back(q);
    if (consecutive >= give_up) {
      gave_up = true;
      break;
    }
  }
  {
    empc_rt_packet stop{};
    stop.type = EMPC_RT_STOP;
    stop.seq = static_cast<std::uint32_t>(rts.size());
    sock.Send(stop);
  }
  if (child > 0) ReapPlant(child, 2000);
  result.final_state = last_x;

  // ---- outputs ---------------------------------------------------------------------
  offline::WriteTrajectoryCsv(result, out_dir + "/trajectory.csv");
  {
    std::FILE* f = std::fopen((out_dir + "/rt.csv").c_str(), "w");
    if (!f) throw std::runtime_error("cannot write " + out_dir + "/rt.csv");
    std::fprintf(f, "k,link,jitter_us,rtt_us,controller_us,cycle_us,miss,plant_t\n");
    for (std::size_t k = 0; k < rts.size(); ++k) {
      const RtSample& q = rts[k];
      std::fprintf(f, "%zu,%s,%.3f,%.3f,%.3f,%.3f,%d,%.6f\n", k, LinkName(q.link), q.jitter_us,
                   q.rtt_us, q.controller_us, q.cycle_us, q.miss ? 1 : 0, q.plant_t);
    }
    if (std::fclose(f) != 0) throw std::runtime_error("failed writing " + out_dir + "/rt.csv");
  }
  SimRun run;
  run.controller = controller;
  run.result = result;
  run.metrics = offline::ComputeMetrics(s, result);
  json metrics = MetricsJson(s, run);
  std::map<std::string, long> links;
  std::vector<double> jitter, ctl_us, rtt, cycle;
  long misses = 0;
  for (const RtSample& q : rts) {
    ++links[LinkName(q.link)];
    jitter.push_back(q.jitter_us);
    cycle.push_back(q.cycle_us);
    misses += q.miss;
    if (q.link == Link::kOk) {
      ctl_us.push_back(q.controller_us);
      rtt.push_back(q.rtt_us);
    }
  }
  const long held_samples = static_cast<long>(rts.size()) - links["ok"];
  metrics["rt"] = {{"samples_planned", K},
                   {"samples_run", rts.size()},
                   {"Ts", Ts},
                   {"time_scale", time_scale},
                   {"period_us", period_ns * 1e-3},
                   {"rx_timeout_us", rx_timeout_ns * 1e-3},
                   {"plant", child > 0 ? (a.Flag("lockstep") ? "spawned, lockstep" : "spawned, wall clock")
                                       : "external 127.0.0.1:" + std::to_string(port)},
                   {"sched_fifo", fifo},
                   {"mlockall", locked},
                   {"warm", warm && static_cast<bool>(ctl.warm)},
                   {"link_status", links},
                   {"held_samples", held_samples},
                   {"first_held_sample", first_held},
                   {"max_consecutive_unanswered", max_consecutive},
                   {"late_packets", late},
                   {"invalid_datagrams", invalid},
                   {"deadline_misses", misses},
                   {"gave_up", gave_up},
                   {"interrupted", g_interrupted != 0},
                   {"jitter_us", StatsJson(jitter)},
                   {"controller_us", StatsJson(ctl_us)},
                   {"round_trip_us", StatsJson(rtt)},
                   {"cycle_us", StatsJson(cycle)}};
  if (controller == "scheduled") {
    // Table switches of the gain-scheduled controller and their input jumps.
    json sw = json::array();
    double max_jump = 0;
    for (const bundle::SwitchEvent& ev : scheduled_ctl.switches()) {
      sw.push_back({{"sample", ev.sample}, {"pitch", ev.pitch}, {"from", bun->entry(ev.from).name},
                    {"to", bun->entry(ev.to).name}, {"jump", ev.jump}});
      max_jump = std::max(max_jump, ev.jump);
    }
    metrics["scheduling"] = {{"bundle", bun->directory()}, {"switches", sw},
                             {"max_jump", max_jump}};
  }
  {
    std::ofstream m(out_dir + "/metrics.json");
    m << metrics.dump(2) << "\n";
    if (!m) throw std::runtime_error("cannot write " + out_dir + "/metrics.json");
  }
  if (!a.Flag("no-plot") && !result.samples.empty()) {
    const plot::PlotResult p = PlotClosedLoop(s, run, nullptr, out_dir, "plot");
    if (!p.ok) std::fprintf(stderr, "warning: plot.png not written: %s\n", p.message.c_str());
  }
  if (!result.samples.empty()) PrintSummary(stderr, s, metrics);
  const json& r = metrics["rt"];
  std::fprintf(stderr,
               "  rt: %zu of %ld samples at %.1f ms; jitter median %.1f / p99 %.1f / max %.1f us; "
               "controller median %.1f / p99 %.1f / max %.1f us; %ld deadline misses; %ld held "
               "(no state in time)\n",
               rts.size(), K, period_ns * 1e-6, r["jitter_us"]["median"].get<double>(),
               r["jitter_us"]["p99"].get<double>(), r["jitter_us"]["max"].get<double>(),
               r["controller_us"]["median"].get<double>(), r["controller_us"]["p99"].get<double>(),
               r["controller_us"]["max"].get<double>(), misses, held_samples);
  if (a.Flag("json")) std::cout << metrics.dump(2) << "\n";
  if (g_interrupted) {
    std::fprintf(stderr, "empc rt: interrupted after %zu samples; outputs written to %s\n",
                 rts.size(), out_dir.c_str());
    return 130;
  }
  if (gave_up)
    throw std::runtime_error("plant stopped answering: " + std::to_string(give_up) +
                             " consecutive samples without state from sample " +
                             std::to_string(streak) + "); outputs written to " + out_dir);
  return 0;
}

}  // namespace empc::cli
