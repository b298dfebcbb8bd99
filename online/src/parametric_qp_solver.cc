// SPDX-License-Identifier: MIT
#include "empc/online/parametric_qp_solver.h"

#include <cstdint>
#include <vector>

#include "empc/online/plain_data.h"

namespace empc::online {

bool ParametricQpSolver::Setup(const regions::ParametricQp& q, bool soft,
                               const QpOptions& options, std::string* error) {
  if (auto why = q.Validate(); !why.empty()) {
    if (error) *error = "parametric qp: " + why;
    return false;
  }
  const int n = q.num_variables, m = q.num_constraints, p = q.num_parameters;
  H_ = MatrixFromRowMajor(q.H, n, n);
  F_ = MatrixFromRowMajor(q.F, n, p);
  A_ = MatrixFromRowMajor(q.A, m, n);
  L_ = MatrixFromRowMajor(q.L, m, p);
  U_ = MatrixFromRowMajor(q.U, m, p);
  f0_ = VectorFromStd(q.f);
  lb0_ = VectorFromStd(q.lb);
  ub0_ = VectorFromStd(q.ub);
  f_ = f0_;
  lb_ = lb0_;
  ub_ = ub0_;
  const std::vector<std::uint8_t> rows =
      soft ? q.soft : std::vector<std::uint8_t>(static_cast<std::size_t>(m), 0);
  return qp_.Setup(H_, A_, rows, options, error);
}

void ParametricQpSolver::Form(const Eigen::Ref<const Eigen::VectorXd>& theta) noexcept {
  f_ = f0_;
  f_.noalias() += F_ * theta;
  lb_ = lb0_;
  lb_.noalias() += L_ * theta;
  ub_ = ub0_;
  ub_.noalias() += U_ * theta;
}

QpStatus ParametricQpSolver::Solve(const Eigen::Ref<const Eigen::VectorXd>& theta,
                                   bool warm_start) noexcept {
  if (theta.size() != F_.cols()) return QpStatus::kBadInput;
  Form(theta);
  return qp_.Solve(f_, lb_, ub_, warm_start);
}

}  // namespace empc::online
