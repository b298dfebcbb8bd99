// SPDX-License-Identifier: MIT
#include "empc/offline/explicit_builder.h"

#include <sstream>
#include <stdexcept>

#include "empc/online/explicit_controller.h"
#include "empc/online/plain_data.h"

namespace empc::offline {
using online::ToRowMajor;
using online::ToStdVector;

const char* ToolVersion() { return "empc 0.1.0"; }

std::vector<RegionInput> ToRegionInputs(const std::vector<CriticalRegion>& regions) {
  std::vector<RegionInput> out;
  out.reserve(regions.size());
  for (const CriticalRegion& r : regions)
    out.push_back({r.Ath, r.bth, r.K, r.k, r.active, r.chebyshev_center});
  return out;
}

regions::Table BuildScenarioTable(const Scenario& scenario, const ScenarioTableOptions& o,
                                  TableBuildReport* report) {
  Scenario s = scenario;
  if (o.horizon) s.mpc.horizon = *o.horizon;
  const CondensedMpc mpc = BuildMpc(TrmsParameters{}, s.mpc);
  ScenarioBox box = ScenarioDefaultBox(s);
  if (o.theta_lb) box.theta_lb = *o.theta_lb;
  if (o.theta_ub) box.theta_ub = *o.theta_ub;
  const MpqpProblem problem = MpqpFromMpc(mpc, box.theta_lb, box.theta_ub);
  MpqpOptions mo = o.mpqp;
  if (o.seed_with_trajectory)
    for (const Eigen::VectorXd& th : box.trajectory) {
      bool inside = ((th.array() >= box.theta_lb.array()) && (th.array() <= box.theta_ub.array())).all();
      if (inside) mo.seeds.push_back(th);
    }
  const MpqpSolution sol = o.solver ? o.solver(problem, mo) : SolveMpqp(problem, mo);

  regions::Table t;
  t.scenario = s.name;
  t.tool_version = ToolVersion();
  t.is_mpc = true;
  t.controller = mpc.ToControllerData();
  t.parameter_dim = CondensedMpc::kParameterDim;
  t.domain_lb = ToStdVector(box.theta_lb);
  t.domain_ub = ToStdVector(box.theta_ub);
  TableBuildReport rep;
  rep.mpqp = sol.summary;
  TableBuildOptions to = o.table;
  to.progress = to.progress || o.mpqp.progress;
  to.weight_points.insert(to.weight_points.end(), box.trajectory.begin(), box.trajectory.end());
  rep.table = FillTable(ToRegionInputs(sol.regions), mpc.g_source, sol.summary.complete, to, t);
  for (const Eigen::VectorXd& th : box.trajectory) {
    ++rep.trajectory_points;
    rep.trajectory_covered += online::Locate(t, th.data()).region >= 0;
  }
  std::ostringstream info;
  info << "scenario " << s.name << ", N " << s.mpc.horizon << ", " << sol.summary.regions
       << " regions in " << sol.summary.seconds << " s (" << sol.summary.stop_reason
       << "), trajectory coverage " << rep.trajectory_covered << "/" << rep.trajectory_points;
  t.build_info = info.str();
  if (report) *report = rep;
  return t;
}

regions::Table BuildMpqpTable(const MpqpProblem& problem, const MpqpOptions& options,
                              const std::string& name, TableBuildReport* report,
                              const MpqpSolverFn& solver) {
  if (auto why = problem.Validate(); !why.empty()) throw std::invalid_argument("mp-QP: " + why);
  const MpqpSolution sol = solver ? solver(problem, options) : SolveMpqp(problem, options);
  const int n = problem.num_variables(), m = problem.num_constraints(), p = problem.num_parameters();
  regions::Table t;
  t.scenario = name;
  t.tool_version = ToolVersion();
  t.is_mpc = false;
  regions::ParametricQp& q = t.controller.qp;
  q.num_variables = n;
  q.num_constraints = m;
  q.num_parameters = p;
  q.H = ToRowMajor(problem.H);
  q.f = ToStdVector(problem.f);
  q.F = ToRowMajor(problem.F);
  q.A = ToRowMajor(problem.A);
  q.lb.assign(m, -regions::kInfinity);
  q.ub = ToStdVector(problem.b);
  q.L.assign(static_cast<std::size_t>(m) * p, 0.0);
  q.U = ToRowMajor(problem.B);
  q.soft.assign(m, 0);
  t.parameter_dim = p;
  t.domain_lb = ToStdVector(problem.theta_lb);
  t.domain_ub = ToStdVector(problem.theta_ub);
  TableBuildOptions to;
  to.full_optimiser = true;
  to.progress = options.progress;
  TableBuildReport rep;
  rep.mpqp = sol.summary;
  rep.table = FillTable(ToRegionInputs(sol.regions), {}, sol.summary.complete, to, t);
  std::ostringstream info;
  info << "mp-QP " << name << ": " << sol.summary.regions << " regions in " << sol.summary.seconds
       << " s (" << sol.summary.stop_reason << ")";
  t.build_info = info.str();
  if (report) *report = rep;
  return t;
}

}  // namespace empc::offline
