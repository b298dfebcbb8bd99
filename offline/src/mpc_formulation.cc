// SPDX-License-Identifier: MIT
#include "empc/offline/mpc_formulation.h"

#include <cmath>
#include <stdexcept>

#include "empc/online/plain_data.h"

namespace empc::offline {
namespace {

bool Finite2(const Eigen::Vector2d& v) { return v.allFinite(); }
bool NoNan2(const Eigen::Vector2d& v) { return !v.hasNaN(); }
double Plain(double v) {  // +-inf -> +-regions::kInfinity for plain data
  if (std::isinf(v)) return v > 0 ? regions::kInfinity : -regions::kInfinity;
  return v;
}

}  // namespace

std::string MpcSpec::Validate() const {
  if (!std::isfinite(pitch_e) || pitch_e < EquilibriumRange::kPitchMin ||
      pitch_e > EquilibriumRange::kPitchMax)
    return "linearization.pitch must be finite and in [-1, 1]";
  if (!std::isfinite(yaw_e) || yaw_e < EquilibriumRange::kYawMin ||
      yaw_e > EquilibriumRange::kYawMax)
    return "linearization.yaw must be finite and in [-2, 2]";
  if (!(Ts > 0) || !std::isfinite(Ts) || Ts > 1) return "Ts must be in (0, 1] s";
  if (horizon < 1 || horizon > 500) return "horizon must be in [1, 500]";
  if (Q_diag.size() != 8) return "Q must have 8 diagonal entries";
  if (!Q_diag.allFinite() || (Q_diag.array() < 0).any())
    return "Q entries must be finite and >= 0";
  if (!R_diag.allFinite() || (R_diag.array() <= 0).any())
    return "R entries must be finite and > 0";
  if (!Finite2(u_min) || !Finite2(u_max) || (u_min.array() >= u_max.array()).any())
    return "input bounds must be finite with u_min < u_max";
  if (!NoNan2(y_min) || !NoNan2(y_max) || (y_min.array() >= y_max.array()).any())
    return "output bounds must satisfy y_min < y_max (use null for none)";
  if ((y_min.array() == kNoBound).any() || (y_max.array() == -kNoBound).any())
    return "output bounds: y_min = +inf or y_max = -inf excludes everything";
  if (!Finite2(sigma0)) return "sigma0 must be finite";
  return {};
}

Eigen::VectorXd CondensedMpc::Parameter(const Eigen::VectorXd& x,
                                        const Eigen::Vector2d& sigma,
                                        const Eigen::Vector2d& r) const {
  Eigen::VectorXd theta(kParameterDim);
  theta << x - model.eq.x_e, sigma, r - model.C * model.eq.x_e;
  return theta;
}

CondensedMpc BuildMpc(const TrmsParameters& p, const MpcSpec& spec) {
  if (auto why = spec.Validate(); !why.empty())
    throw std::invalid_argument("mpc: " + why);
  CondensedMpc m;
  m.spec = spec;
  const Equilibrium eq = ComputeEquilibrium(p, spec.pitch_e, spec.yaw_e);
  for (int j = 0; j < 2; ++j)
    if (!(spec.u_min(j) < eq.u_e(j) && eq.u_e(j) < spec.u_max(j)))
      throw std::domain_error("mpc: input bounds exclude the equilibrium input u_e = [" +
                              std::to_string(eq.u_e(0)) + ", " + std::to_string(eq.u_e(1)) +
                              "] V");
  m.model = Linearize(p, eq);
  m.discrete = DiscretizeZoh(m.model.Ac, m.model.Bc, spec.Ts);
  m.augmented = Augment(m.discrete, m.model.C);
  m.Q = spec.Q_diag.asDiagonal();
  m.R = spec.R_diag.asDiagonal();
  m.dare = SolveDare(m.augmented.Aa, m.augmented.Ba, m.Q, m.R);

  const int N = m.N = spec.horizon, nxi = 8, np = CondensedMpc::kParameterDim, nz = 2 * N;
  const Eigen::MatrixXd& Aa = m.augmented.Aa;
  const Eigen::MatrixXd& Ba = m.augmented.Ba;
  m.Phi = Eigen::MatrixXd::Zero((N + 1) * nxi, np);
  m.Gamma = Eigen::MatrixXd::Zero((N + 1) * nxi, nz);
  m.Phi.topLeftCorner(nxi, nxi).setIdentity();
  Eigen::MatrixXd Ed = Eigen::MatrixXd::Zero(nxi, np);  // theta -> E_r d
  Ed.rightCols(2) = m.augmented.Er;
  for (int i = 0; i < N; ++i) {
    m.Phi.middleRows((i + 1) * nxi, nxi) = Aa * m.Phi.middleRows(i * nxi, nxi) + Ed;
    m.Gamma.middleRows((i + 1) * nxi, nxi) = Aa * m.Gamma.middleRows(i * nxi, nxi);
    m.Gamma.block((i + 1) * nxi, 2 * i, nxi, 2) += Ba;
  }

  // Cost: sum of per-stage terms with Q (i < N) and P (i = N).
  m.H = Eigen::MatrixXd::Zero(nz, nz);
  m.F = Eigen::MatrixXd::Zero(nz, np);
  m.Y = Eigen::MatrixXd::Zero(np, np);
  for (int i = 0; i <= N; ++i) {
    const Eigen::MatrixXd& W = i < N ? m.Q : m.dare.P;
    const auto Gi = m.Gamma.middleRows(i * nxi, nxi);
    const auto Pi = m.Phi.middleRows(i * nxi, nxi);
    const Eigen::MatrixXd WG = W * Gi;
    m.H.noalias() += 2.0 * Gi.transpose() * WG;
    m.F.noalias() += 2.0 * WG.transpose() * Pi;
    m.Y.noalias() += 2.0 * Pi.transpose() * W * Pi;
  }
  for (int i = 0; i < N; ++i) m.H.block(2 * i, 2 * i, 2, 2) += 2.0 * m.R;
  m.H = 0.5 * (m.H + m.H.transpose());

  // Two-sided rows: input bounds, then output rows (i = 1..N, each bounded output).
  const Eigen::Vector2d y_e = m.model.C * eq.x_e;
  std::vector<int> bounded_outputs;
  for (int j = 0; j < 2; ++j)
    if (std::isfinite(spec.y_min(j)) || std::isfinite(spec.y_max(j))) bounded_outputs.push_back(j);
  m.num_input_rows = nz;
  m.num_output_rows = N * static_cast<int>(bounded_outputs.size());
  const int rows = m.num_input_rows + m.num_output_rows;
  m.A = Eigen::MatrixXd::Zero(rows, nz);
  m.L = Eigen::MatrixXd::Zero(rows, np);
  m.U = Eigen::MatrixXd::Zero(rows, np);
  m.lb.resize(rows);
  m.ub.resize(rows);
  m.soft.assign(rows, 0);
  m.A.topRows(nz).setIdentity();
  for (int i = 0; i < N; ++i) {
    m.lb.segment(2 * i, 2) = spec.u_min - eq.u_e;
    m.ub.segment(2 * i, 2) = spec.u_max - eq.u_e;
  }
  int r = nz;
  for (int i = 1; i <= N; ++i) {
    for (int j : bounded_outputs) {
      // y_j = y_e_j + Phi_i(j,:) theta + Gamma_i(j,:) z   (C picks state j)
      m.A.row(r) = m.Gamma.row(i * nxi + j);
      const auto phi = m.Phi.row(i * nxi + j);
      m.lb(r) = std::isfinite(spec.y_min(j)) ? spec.y_min(j) - y_e(j) : -kNoBound;
      m.ub(r) = std::isfinite(spec.y_max(j)) ? spec.y_max(j) - y_e(j) : kNoBound;
      if (std::isfinite(spec.y_min(j))) m.L.row(r) = -phi;
      if (std::isfinite(spec.y_max(j))) m.U.row(r) = -phi;
      m.soft[r] = 1;
      ++r;
    }
  }

  // One-sided G z <= w + S theta: every finite side of every row.
  std::vector<int> upper, lower;
  for (int k = 0; k < rows; ++k) {
    if (std::isfinite(m.ub(k))) upper.push_back(k);
    if (std::isfinite(m.lb(k))) lower.push_back(k);
  }
  const int g = static_cast<int>(upper.size() + lower.size());
  m.G.resize(g, nz);
  m.S.resize(g, np);
  m.w.resize(g);
  // Order: for each row, its upper side then its lower side (inputs first).
  int gi = 0;
  for (int k = 0; k < rows; ++k) {
    if (std::isfinite(m.ub(k))) {
      m.G.row(gi) = m.A.row(k);
      m.w(gi) = m.ub(k);
      m.S.row(gi) = m.U.row(k);
      m.g_source.push_back(2 * k);
      ++gi;
    }
    if (std::isfinite(m.lb(k))) {
      m.G.row(gi) = -m.A.row(k);
      m.w(gi) = -m.lb(k);
      m.S.row(gi) = -m.L.row(k);
      m.g_source.push_back(2 * k + 1);
      ++gi;
    }
  }
  return m;
}

regions::ControllerData CondensedMpc::ToControllerData() const {
  regions::ControllerData d;
  d.scenario = spec.name;
  d.horizon = N;
  d.sampling_time = spec.Ts;
  const Equilibrium& eq = model.eq;
  d.x_e.assign(eq.x_e.data(), eq.x_e.data() + 6);
  d.u_e.assign(eq.u_e.data(), eq.u_e.data() + 2);
  d.y_e = {eq.x_e(0), eq.x_e(1)};
  d.u_min = {spec.u_min(0), spec.u_min(1)};
  d.u_max = {spec.u_max(0), spec.u_max(1)};
  d.y_min = {Plain(spec.y_min(0)), Plain(spec.y_min(1))};
  d.y_max = {Plain(spec.y_max(0)), Plain(spec.y_max(1))};
  d.sigma0 = {spec.sigma0(0), spec.sigma0(1)};
  d.Q = online::ToRowMajor(Q);
  d.R = online::ToRowMajor(R);
  d.P = online::ToRowMajor(dare.P);
  regions::ParametricQp& q = d.qp;
  q.num_variables = num_variables();
  q.num_constraints = static_cast<int>(A.rows());
  q.num_parameters = kParameterDim;
  q.H = online::ToRowMajor(H);
  q.f.assign(q.num_variables, 0.0);
  q.F = online::ToRowMajor(F);
  q.A = online::ToRowMajor(A);
  q.lb.resize(lb.size());
  q.ub.resize(ub.size());
  for (Eigen::Index k = 0; k < lb.size(); ++k) {
    q.lb[k] = Plain(lb(k));
    q.ub[k] = Plain(ub(k));
  }
  q.L = online::ToRowMajor(L);
  q.U = online::ToRowMajor(U);
  q.soft = soft;
  return d;
}

}  // namespace empc::offline
