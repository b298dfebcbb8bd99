// SPDX-License-Identifier: MIT
#include "empc/offline/simulation.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <stdexcept>

#include "empc/offline/qp_batch.h"

namespace empc::offline {

SampledController Wrap(online::OnlineMpcController& c) {
  SampledController s;
  s.step = [&c](const Vector6& x, const Eigen::Vector2d& r) { return c.Step(x, r); };
  s.sigma = [&c]() { return c.sigma(); };
  return s;
}

TrmsParameters PlantParameters(const Scenario& s) {
  TrmsParameters p;
  if (s.plant.perturbation <= 0) return p;
  std::mt19937_64 rng(s.plant.perturbation_seed);
  std::uniform_real_distribution<double> d(-s.plant.perturbation, s.plant.perturbation);
  for (double* v : {&p.I_m1, &p.I_t1, &p.I_psi, &p.I_phi, &p.I_c, &p.C_Tm_pos, &p.C_Tm_neg,
                    &p.C_Tt_pos, &p.C_Tt_neg, &p.C_Rm_pos, &p.C_Rm_neg, &p.C_Rt_pos,
                    &p.C_Rt_neg})
    *v *= 1.0 + d(rng);
  return p;
}

SimResult Simulate(const Scenario& s, const SampledController& controller, double duration,
                   const std::function<void(const SimSample&)>& on_sample) {
  const TrmsParameters plant = PlantParameters(s);
  const double Ts = s.mpc.Ts;
  const long K = duration > 0 ? std::lround(duration / Ts) : s.num_samples();
  const int substeps = static_cast<int>(std::lround(Ts / s.plant.rk4_step));
  const double h = Ts / substeps;
  std::mt19937_64 noise_rng(s.plant.noise_seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const bool noisy = (s.plant.noise_std.array() > 0).any();

  SimResult result;
  result.scenario = s.name;
  result.samples.reserve(K);
  Vector6 x = s.x0;
  for (long k = 0; k < K; ++k) {
    SimSample smp;
    smp.t = static_cast<double>(k) * Ts;
    smp.x = x;
    smp.r = s.ReferenceAt(k);
    smp.sigma = controller.sigma();
    Vector6 measured = x;
    if (noisy)
      for (int i = 0; i < 6; ++i) measured(i) += s.plant.noise_std(i) * normal(noise_rng);
    smp.control = controller.step(measured, smp.r);
    smp.u = smp.control.u;
    for (int i = 0; i < substeps; ++i) x = Rk4Step(plant, x, smp.u, h, s.plant.coulomb);
    if (on_sample) on_sample(smp);
    result.samples.push_back(smp);
  }
  result.final_state = x;
  return result;
}

SimResult SimulateOnline(const Scenario& s, double duration, const std::string& dump_qps_path) {
  const CondensedMpc mpc = BuildMpc(TrmsParameters{}, s.mpc);
  online::OnlineMpcController controller;
  std::string error;
  if (!controller.Setup(mpc.ToControllerData(), {}, &error))
    throw std::runtime_error("controller set-up failed: " + error);
  std::unique_ptr<QpBatchWriter> dump;
  if (!dump_qps_path.empty())
    dump = std::make_unique<QpBatchWriter>(dump_qps_path, controller.qp_H(), controller.qp_A());
  SimResult r = Simulate(s, Wrap(controller), duration, [&](const SimSample& smp) {
    if (dump && smp.control.status != online::ControlStatus::kBadInput)
      dump->Add(controller.qp_f(), controller.qp_lb(), controller.qp_ub());
  });
  if (dump) dump->Close();
  return r;
}

SampledController Wrap(online::ExplicitController& c) {
  SampledController s;
  s.step = [&c](const Vector6& x, const Eigen::Vector2d& r) { return c.Step(x, r); };
  s.sigma = [&c]() { return c.sigma(); };
  s.warm = [&c]() { c.Warm(); };
  return s;
}

SimResult SimulateExplicit(const Scenario& s, const regions::Table& table, double duration) {
  online::ExplicitController controller;
  std::string error;
  if (!controller.Setup(table, {}, &error))
    throw std::runtime_error("explicit controller set-up failed: " + error);
  if (std::abs(table.controller.sampling_time - s.mpc.Ts) > 1e-12)
    throw std::runtime_error("table sampling time differs from the scenario's");
  return Simulate(s, Wrap(controller), duration);
}

SampledController Wrap(bundle::ScheduledController& c) {
  SampledController s;
  s.step = [&c](const Vector6& x, const Eigen::Vector2d& r) { return c.Step(x, r); };
  s.sigma = [&c]() { return c.sigma(); };
  s.warm = [&c]() { c.Warm(); };
  return s;
}

SimResult SimulateScheduled(const Scenario& s, bundle::ScheduledController& controller, double duration) {
  if (controller.active() < 0) throw std::runtime_error("scheduled controller is not set up");
  controller.Reset(s.mpc.sigma0, s.x0(0));
  return Simulate(s, Wrap(controller), duration);
}

void WriteTrajectoryCsv(const SimResult& r, const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error("cannot write " + path);
  std::fprintf(f, "k,t,psi,phi,psidot,phidot,omega_m,omega_t,u_m,u_t,r_psi,r_phi,sigma_psi,"
                  "sigma_phi,status,region,qp_iterations,solve_us\n");
  long k = 0;
  for (const SimSample& s : r.samples) {
    std::fprintf(f, "%ld,%.4f", k++, s.t);
    for (int i = 0; i < 6; ++i) std::fprintf(f, ",%.10g", s.x(i));
    std::fprintf(f, ",%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%s,%d,%d,%.3f\n", s.u(0), s.u(1),
                 s.r(0), s.r(1), s.sigma(0), s.sigma(1), online::ToString(s.control.status),
                 s.control.region, s.control.iterations, s.control.solve_us);
  }
  if (std::fclose(f) != 0) throw std::runtime_error("failed writing " + path);
}

}  // namespace empc::offline
