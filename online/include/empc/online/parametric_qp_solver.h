// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The parametric QP of a table or controller (regions::ParametricQp),
/// solved exactly at one parameter value theta:
///
///   min_z 1/2 z'Hz + (f + F theta)'z   s.t.  lb + L theta <= A z <= ub + U theta
///
/// Set-up copies the plain data to Eigen and sets up ActiveSetQp; Form() and
/// Solve() are noexcept and allocation-free. Absent bounds stay at +-1e20:
/// their L/U rows are zero by construction (regions::ParametricQp).

#include <Eigen/Core>
#include <string>

#include "empc/online/active_set_qp.h"
#include "empc/regions/qp_data.h"

namespace empc::online {

class ParametricQpSolver {
 public:
  /// soft = true keeps the QP's soft rows (exact-penalty path when the hard
  /// QP is infeasible); false treats every row as hard. Returns false and
  /// fills *error on invalid data.
  bool Setup(const regions::ParametricQp& qp, bool soft, const QpOptions& options = {},
             std::string* error = nullptr);

  /// f, lb, ub at theta (size num_parameters()), no solve.
  void Form(const Eigen::Ref<const Eigen::VectorXd>& theta) noexcept;

  /// Form(theta), then solve; warm-starts from the current working set when
  /// warm_start is true.
  QpStatus Solve(const Eigen::Ref<const Eigen::VectorXd>& theta, bool warm_start = true) noexcept;

  int num_parameters() const { return static_cast<int>(F_.cols()); }
  const Eigen::VectorXd& f() const { return f_; }
  const Eigen::VectorXd& lb() const { return lb_; }
  const Eigen::VectorXd& ub() const { return ub_; }
  const Eigen::MatrixXd& H() const { return H_; }
  const Eigen::MatrixXd& A() const { return A_; }
  const ActiveSetQp& qp() const { return qp_; }
  ActiveSetQp& mutable_qp() { return qp_; }

 private:
  Eigen::MatrixXd H_, F_, A_, L_, U_;
  Eigen::VectorXd f0_, lb0_, ub0_, f_, lb_, ub_;
  ActiveSetQp qp_;
};

}  // namespace empc::online
