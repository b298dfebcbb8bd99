// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Dense dual active-set QP solver (Goldfarb–Idnani type) for the online layer.
///
///   min_z 1/2 z'Hz + f'z   s.t.  lb <= A z <= ub
///
/// H (n x n, SPD) and A (m x n) are fixed at Setup(); f, lb, ub change per
/// Solve(). A bound with magnitude >= 1e20 is absent; lb == ub is an equality.
///
/// Method. With H = R'R and v = R z + R^{-T} f the problem becomes
///   min 1/2 |v|^2  s.t.  bl <= M v <= bu,   M = Ahat R^{-1},
/// Ahat = diag(1/|a_i|) A (rows scaled by their Euclidean norm). The dual
/// active-set method (Goldfarb & Idnani 1983) keeps a linearly independent
/// working set W with dual-feasible signed multipliers lambda_W, adds the
/// most violated constraint and drops blocking ones. "Most violated" is the
/// distance of v to the row's hyperplane, violation / |m_i| (|m_i|^2 = K_ii):
/// on the N = 100 paper QPs this needs ~20 % fewer changes than the
/// row-scaled violation. A full pricing pass costs O(m k); it keeps the next
/// 8 violated rows, and the following additions re-price only those (O(k)
/// each) until none is violated, so most additions skip the O(m k) pass.
/// Optimality is declared by a full pass only.
/// Setup() forms H^{-1} Ahat' and the Gram matrix K = Ahat H^{-1} Ahat'
/// (= M M') once; Solve() works on K and keeps the Cholesky factor of
/// K(W, W), appending a row on addition and doing a rank-one update on
/// removal. A violated constraint that is linearly dependent on W gets a pure
/// dual step (drop the blocking row); with no blocking row the QP is
/// infeasible. Ties go to the smallest row index (Bland-like); the dual
/// objective increases along the path, so in exact arithmetic there is no
/// cycling, and max_iterations caps the work anyway. Two guards catch
/// what rounding does on nearly rank-deficient working sets
/// (docs/online-mpc.md, "Cycle guard" and "Accuracy check"): a working set
/// that recurs after a full step (a cycle) and active rows that still miss
/// their bounds after the z-space polish (below) end a warm-started solve,
/// which is then solved again cold; a cold solve's verdict stands (an
/// inaccurate hard solve goes on to the soft problem when there are soft
/// rows, else the status says kInaccurate). Simple-bound rows (+-e_j) are
/// evaluated by indexing. At the end z = -H^{-1}(f + Ahat_W' lambda_W) is
/// refined in z-space: the residual of the active rows is removed by the
/// minimum-H-norm correction (at most two passes), so active rows hold to
/// rounding level and stationarity is kept.
///
/// Outputs: solution() z, multipliers() y for the original (unscaled) rows
/// with Hz + f + A'y = 0, y_i > 0 upper side active, y_i < 0 lower side.
///
/// Soft rows. If the hard QP is infeasible and some rows are soft, a second
/// problem in (z, s), set up at Setup(), is solved:
///   min 1/2 z'Hz + f'z + rho s + 1/2 (q rho) s^2
///   s.t. hard rows as given,  lb_i/|a_i| - s <= a_i z/|a_i| <= ub_i/|a_i| + s
///        for soft rows,  s >= 0,
/// rho = QpOptions::soft_penalty, q = QpOptions::soft_quadratic (the small
/// quadratic term makes the problem strictly convex; it keeps the penalty
/// exact: its slope at s = 0 is rho).
///
/// Solve() is noexcept and does not allocate.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace empc::online {

enum class QpStatus : int {
  kOptimal = 0,        ///< hard-constrained QP solved
  kOptimalSoft = 1,    ///< hard QP infeasible; soft rows relaxed (exact penalty)
  kInfeasible = 2,     ///< even the non-soft rows are infeasible (or no soft rows)
  kMaxIterations = 3,  ///< iteration cap reached, or the search cycled from a cold start
  kBadInput = 4,       ///< NaN/Inf in f/lb/ub, wrong sizes, lb > ub
  kNotSetUp = 5,       ///< Solve() before a successful Setup()
  /// The active rows do not hold at the solution even from a cold start
  /// (a working set too ill-conditioned for its multipliers; no soft rows
  /// to fall back on, or the soft problem too)
  kInaccurate = 6
};

/// Name of a status ("optimal", "optimal_soft", ...).
const char* ToString(QpStatus s) noexcept;

struct QpOptions {
  /// Cap on active-set changes per solve (all phases together).
  int max_iterations = 2000;
  /// Exact-penalty weight rho on the row-scaled slack of the soft problem.
  double soft_penalty = 1e6;
  /// The slack's quadratic weight is soft_quadratic * soft_penalty.
  double soft_quadratic = 1e-3;
  /// A constraint counts as violated when, in row-scaled units,
  /// (a_i z - ub_i) / |a_i| > primal_tolerance * (1 + |ub_i|/|a_i| + |a_i z_u|/|a_i|)
  /// with z_u = -H^{-1} f (likewise for lb). Rows in the final working set
  /// hold to rounding level (z-space polish).
  double primal_tolerance = 1e-11;
  /// A constraint is linearly dependent on the working set when the squared
  /// norm of its component orthogonal to the set is below this fraction of its
  /// squared norm (in the transformed space).
  double dependency_tolerance = 1e-11;
  /// Relative threshold below which a dual step direction counts as zero.
  double dual_tolerance = 1e-12;

  /// "" when valid, else a message naming the bad field.
  std::string Validate() const;
};

namespace internal {
class DualActiveSetCore;
}

class ActiveSetQp {
 public:
  ActiveSetQp();
  ~ActiveSetQp();
  ActiveSetQp(ActiveSetQp&&) noexcept;
  ActiveSetQp& operator=(ActiveSetQp&&) noexcept;
  ActiveSetQp(const ActiveSetQp&) = delete;
  ActiveSetQp& operator=(const ActiveSetQp&) = delete;

  /// Allocates everything and factorises H. soft_rows[i] != 0 marks rows that
  /// may be relaxed (soft_rows may be empty: no soft rows). Returns false and
  /// fills *error on bad dims / H not SPD / non-finite data / bad options.
  bool Setup(const Eigen::MatrixXd& H, const Eigen::MatrixXd& A,
             const std::vector<std::uint8_t>& soft_rows, const QpOptions& options = {},
             std::string* error = nullptr);

  /// Solves with the current f, lb, ub. Warm-starts from the working set of
  /// the previous solve (or the one set by SetWorkingSet) when warm_start is
  /// true. noexcept, allocation-free.
  QpStatus Solve(const Eigen::Ref<const Eigen::VectorXd>& f,
                 const Eigen::Ref<const Eigen::VectorXd>& lb,
                 const Eigen::Ref<const Eigen::VectorXd>& ub, bool warm_start = true) noexcept;

  /// z (size n). Finite for every status; meaningful for kOptimal/kOptimalSoft.
  const Eigen::VectorXd& solution() const;
  /// Size m, signed: > 0 upper side active, < 0 lower side; Hz + f + A'y = 0.
  const Eigen::VectorXd& multipliers() const;
  /// Active-set changes of the last solve (all phases).
  int iterations() const;
  /// Row-scaled slack value (> 0 when kOptimalSoft, else 0).
  double slack() const;
  /// Status of the last solve.
  QpStatus status() const { return status_; }

  /// Working set of the last solve: rows with side +1 (upper) / -1 (lower).
  int working_set_size() const;
  int working_set_row(int k) const;
  int working_set_side(int k) const;
  /// Primes the next warm start (invalid or duplicate entries are ignored).
  void SetWorkingSet(const int* rows, const signed char* sides, int count) noexcept;
  void ClearWorkingSet() noexcept;

  int num_variables() const { return n_; }
  int num_constraints() const { return m_; }
  const QpOptions& options() const { return options_; }

 private:
  void MapOutputs(bool soft) noexcept;

  int n_ = 0;
  int m_ = 0;
  int num_soft_ = 0;
  bool setup_ = false;
  QpOptions options_;
  QpStatus status_ = QpStatus::kNotSetUp;
  int iterations_ = 0;
  double slack_ = 0.0;
  std::unique_ptr<internal::DualActiveSetCore> hard_;
  std::unique_ptr<internal::DualActiveSetCore> soft_;
  std::vector<int> soft_index_;    // soft row number -> original row
  Eigen::VectorXd row_norm_;       // |a_i| (1 for zero rows)
  Eigen::VectorXd f_soft_, lb_soft_, ub_soft_;
  Eigen::VectorXd z_, y_;
  std::vector<int> ws_rows_;
  std::vector<signed char> ws_sides_;
  int ws_count_ = 0;
};

}  // namespace empc::online
