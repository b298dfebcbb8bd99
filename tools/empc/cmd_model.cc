// SPDX-License-Identifier: MIT
// empc model equilibrium | linearize | report
#include <cstdio>
#include <iostream>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/json_util.h"
#include "empc/offline/discretization.h"
#include "empc/offline/linearization.h"
#include "empc/offline/riccati.h"

namespace empc::cli {
namespace {

using offline::EquilibriumRange;
using nlohmann::json;

const char* kModelHelp =
    "usage: empc model equilibrium --pitch P --yaw Y [--json]\n"
    "       empc model linearize   --pitch P --yaw Y [--ts 0.02] [--json]\n"
    "       empc model report      [--json]\n"
    "       empc model trim-study  [--grid NxM] [--json] ...  (see trim-study --help)\n"
    "       empc model figures     --out DIR [--grid NxM]\n\n"
    "  equilibrium  closed-form equilibrium (paper eqs 8-9, 14-15) at pitch P,\n"
    "               yaw Y [rad]; P in [-1, 1], Y in [-2, 2]\n"
    "  linearize    exact linearisation A_c, B_c, ZOH discretisation A, B\n"
    "               (sampling time --ts seconds), augmented A_a, B_a and C\n"
    "  report       model summary at the paper's linearisation points\n"
    "               (equilibria, open-loop poles, DARE terminal cost checks)\n"
    "  trim-study   generic NLopt trim vs the closed form over a pitch x yaw grid\n"
    "  figures      paper Figs 3-4 and a trim-study map as PNGs (gnuplot)\n";

offline::Equilibrium EquilibriumFromArgs(const Args& a) {
  const double pitch =
      a.DoubleInRange("pitch", EquilibriumRange::kPitchMin, EquilibriumRange::kPitchMax);
  const double yaw =
      a.DoubleInRange("yaw", EquilibriumRange::kYawMin, EquilibriumRange::kYawMax);
  return offline::ComputeEquilibrium(offline::TrmsParameters{}, pitch, yaw);
}

json EquilibriumJson(const offline::Equilibrium& eq) {
  return json{{"pitch", eq.pitch},
              {"yaw", eq.yaw},
              {"x_e", VectorToJson(eq.x_e)},
              {"u_e", VectorToJson(eq.u_e)},
              {"y_e", {eq.pitch, eq.yaw}},
              {"omega_m", eq.omega_m},
              {"omega_t", eq.omega_t},
              {"input_feasible", eq.input_feasible},
              {"input_limit", eq.input_limit},
              {"sign_case", {eq.main_positive ? "+" : "-", eq.tail_positive ? "+" : "-"}}};
}

int Equilibrium(const Argv& argv) {
  Args a(argv, {"pitch", "yaw"}, {"json"});
  if (a.Has("help")) return std::fputs(kModelHelp, stdout), 0;
  const offline::Equilibrium eq = EquilibriumFromArgs(a);
  if (a.Flag("json")) {
    std::cout << EquilibriumJson(eq).dump(2) << "\n";
  } else {
    std::printf("equilibrium at pitch %.6g rad, yaw %.6g rad\n", eq.pitch, eq.yaw);
    std::printf("  omega_m = %.6f rad/s, omega_t = %.6f rad/s\n", eq.omega_m, eq.omega_t);
    std::printf("  u_e = [%.6f, %.6f] V  (%s +-%.2g V)\n", eq.u_e(0), eq.u_e(1),
                eq.input_feasible ? "within" : "NOT within", eq.input_limit);
  }
  if (!eq.input_feasible)
    std::fprintf(stderr, "warning: equilibrium input exceeds +-%.2g V (input-infeasible)\n",
                 eq.input_limit);
  return 0;
}

int Linearize(const Argv& argv) {
  Args a(argv, {"pitch", "yaw", "ts"}, {"json"});
  if (a.Has("help")) return std::fputs(kModelHelp, stdout), 0;
  const offline::Equilibrium eq = EquilibriumFromArgs(a);
  const double ts = a.Double("ts", 0.02);
  if (!(ts > 0) || ts > 1.0) throw UsageError("--ts must be in (0, 1] seconds");
  const offline::ContinuousModel m = offline::Linearize(offline::TrmsParameters{}, eq);
  const offline::DiscreteModel d = offline::DiscretizeZoh(m.Ac, m.Bc, ts);
  const offline::AugmentedModel aug = offline::Augment(d, m.C);
  json j = EquilibriumJson(eq);
  j["Ts"] = ts;
  j["Ac"] = ToJson(m.Ac);
  j["Bc"] = ToJson(m.Bc);
  j["A"] = ToJson(d.A);
  j["B"] = ToJson(d.B);
  j["Aa"] = ToJson(aug.Aa);
  j["Ba"] = ToJson(aug.Ba);
  j["C"] = ToJson(m.C);
  if (a.Flag("json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    Eigen::IOFormat fmt(6, 0, " ", "\n", "  [", "]");
    std::cout << "linearisation at pitch " << eq.pitch << ", yaw " << eq.yaw << ", Ts " << ts
              << "\nAc =\n" << m.Ac.format(fmt) << "\nBc =\n" << m.Bc.format(fmt)
              << "\nA =\n" << d.A.format(fmt) << "\nB =\n" << d.B.format(fmt) << "\n";
  }
  return 0;
}

// The paper's three linearisation points and weights (SPEC §5): pole
// locations and DARE terminal-cost checks. The main job until the explicit
// controller lands.
int Report(const Argv& argv) {
  Args a(argv, {}, {"json"});
  if (a.Has("help")) return std::fputs(kModelHelp, stdout), 0;
  struct Case { const char* name; double pitch, yaw; double q[8]; };
  const Case cases[] = {
      {"paper-case1", 0, 0, {6000, 3500, 2000, 1000, 0, 0, 5500, 5000}},
      {"paper-case2", 0, 0, {5000, 500, 500, 6000, 0, 0, 5000, 6000}},
      {"paper-case3", -0.5, 0, {6000, 2000, 6000, 2000, 0, 0, 6000, 1500}}};
  const offline::TrmsParameters p;
  json out = json::array();
  for (const Case& c : cases) {
    const offline::Equilibrium eq = offline::ComputeEquilibrium(p, c.pitch, c.yaw);
    const offline::ContinuousModel m = offline::Linearize(p, eq);
    const offline::DiscreteModel d = offline::DiscretizeZoh(m.Ac, m.Bc, 0.02);
    const offline::AugmentedModel aug = offline::Augment(d, m.C);
    const Eigen::MatrixXd Q = Eigen::Map<const Eigen::VectorXd>(c.q, 8).asDiagonal();
    const Eigen::MatrixXd R = 8 * Eigen::MatrixXd::Identity(2, 2);
    const offline::DareSummary s = offline::SolveDare(aug.Aa, aug.Ba, Q, R);
    const Eigen::VectorXcd poles = offline::Eigenvalues(m.Ac);
    const double rho_A = offline::Eigenvalues(d.A).cwiseAbs().maxCoeff();
    json pj = json::array();
    for (Eigen::Index i = 0; i < poles.size(); ++i) pj.push_back({poles(i).real(), poles(i).imag()});
    out.push_back({{"scenario", c.name}, {"equilibrium", EquilibriumJson(eq)},
                   {"continuous_poles", pj}, {"spectral_radius_A", rho_A},
                   {"dare", {{"relative_residual", s.relative_residual},
                             {"iterations", s.iterations},
                             {"min_eigenvalue_P", s.min_eigenvalue_P},
                             {"closed_loop_spectral_radius", s.closed_loop_spectral_radius}}}});
    if (!a.Flag("json")) {
      std::printf("%s: linearised at pitch %.4g, yaw %.4g\n", c.name, c.pitch, c.yaw);
      std::printf("  omega_e = [%.3f, %.3f] rad/s, u_e = [%.4f, %.4f] V (%s)\n", eq.omega_m,
                  eq.omega_t, eq.u_e(0), eq.u_e(1),
                  eq.input_feasible ? "input-feasible" : "INPUT-INFEASIBLE");
      std::printf("  continuous poles:");
      for (Eigen::Index i = 0; i < poles.size(); ++i)
        std::printf(" %.4g%+.4gi", poles(i).real(), poles(i).imag());
      std::printf("\n  spectral radius of A (Ts = 20 ms): %.6f\n", rho_A);
      std::printf("  DARE: residual %.2e, %d doubling steps, min eig P %.3e, rho(A_a - B_a K) %.6f\n",
                  s.relative_residual, s.iterations, s.min_eigenvalue_P,
                  s.closed_loop_spectral_radius);
    }
  }
  if (a.Flag("json")) std::cout << out.dump(2) << "\n";
  return 0;
}

}  // namespace

int RunModel(const Argv& args) {
  if (args.empty() || args[0] == "--help") {
    std::fputs(kModelHelp, args.empty() ? stderr : stdout);
    return args.empty() ? 2 : 0;
  }
  const Argv rest(args.begin() + 1, args.end());
  if (args[0] == "equilibrium") return Equilibrium(rest);
  if (args[0] == "linearize") return Linearize(rest);
  if (args[0] == "report") return Report(rest);
  if (args[0] == "trim-study") return RunModelTrimStudy(rest);
  if (args[0] == "figures") return RunModelFigures(rest);
  throw UsageError("unknown model subcommand '" + args[0] + "'");
}

}  // namespace empc::cli
