// SPDX-License-Identifier: MIT
#pragma once
// Small dense LP for the mp-QP solver (private):
//   max c'x  s.t.  g_i'x <= h_i  (enabled rows),  x in R^d, d small (<= ~20),
// by a primal active-set method started from a feasible point (no phase 1):
// move along the projection of c onto the null space of the working rows,
// add the blocking row (ratio test, ties to the smallest index), at a
// stationary point drop the most negative multiplier. The working-row Gram
// rows (at most d) are kept as Aw' = U R (U orthonormal, re-orthogonalised
// Gram-Schmidt on insertion, Givens rotations on removal): O(d k) per step,
// no allocation after the first solve of a given size.

#include <vector>

#include <Eigen/Core>
#include <Eigen/QR>

namespace empc::offline::internal {

enum class ActiveSetLpStatus { kOptimal, kReached, kUnbounded, kIterationLimit };

class ActiveSetLp {
 public:
  // Rows of G are the constraints (m x d). enabled[i] == 0 skips row i.
  // x: start (feasible up to tolerance), overwritten with the last iterate.
  // Stops early with kReached once c'x >= stop_value. `start_rows` (may be
  // null) are rows tight at x to start the working set with (a warm start
  // from a vertex); disabled ones are skipped.
  ActiveSetLpStatus Maximize(const Eigen::Ref<const Eigen::MatrixXd>& G,
                             const Eigen::Ref<const Eigen::VectorXd>& h,
                    const std::vector<char>& enabled, const Eigen::VectorXd& c,
                    Eigen::VectorXd& x, double stop_value, int max_iterations = 0,
                    const std::vector<int>* start_rows = nullptr);
  int iterations() const { return iterations_; }
  /// Working rows at return (for warm starts).
  const std::vector<int>& working_rows() const { return work_; }
  /// The working rows' factor Aw' = U R at return (leading k x k of R used):
  /// with k = d at an optimal vertex, c' = U R mu gives the multipliers of
  /// any other objective c' at that vertex (mu >= 0: the vertex is optimal
  /// for c' too).
  int working_size() const { return k_; }
  const Eigen::MatrixXd& factor_u() const { return U_; }
  const Eigen::MatrixXd& factor_r() const { return R_; }

 private:
  bool AddRow(const Eigen::Ref<const Eigen::MatrixXd>& G, int row);
  void RemoveRow(int pos);

  std::vector<int> work_;
  std::vector<char> in_work_;
  Eigen::VectorXd slack_;
  Eigen::MatrixXd U_, R_;  // d x d, d x d (leading k columns used)
  Eigen::VectorXd gp_, p_, mu_, uc_, cu_, v_;
  int k_ = 0;
  int iterations_ = 0;
};

// Chebyshev ball of {x : g_i'x <= h_i} (rows assumed unit norm) restricted to
// the enabled rows, started from x0 with r0 = min slack (always feasible):
// max r  s.t.  g_i'x + w_i r <= h_i,  r <= r_cap.  Returns r (may be <= 0).
// w_i = 1 (unit rows) unless `weight` gives the rows' norms (all > 0).
// `status` (optional): the LP's status; unless kOptimal the returned radius
// is only that of the last iterate (a lower bound, not the maximum).
double ChebyshevBall(ActiveSetLp& lp, const Eigen::MatrixXd& G, const Eigen::VectorXd& h,
                     const std::vector<char>& enabled, const Eigen::VectorXd& x0,
                     double r_cap, Eigen::VectorXd* center, Eigen::MatrixXd* Gext,
                     Eigen::VectorXd* hext, std::vector<char>* en_ext,
                     const Eigen::VectorXd* weight = nullptr,
                     ActiveSetLpStatus* status = nullptr);

}  // namespace empc::offline::internal
