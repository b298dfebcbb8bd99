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
// no allocation after the first solve of a given size. At a vertex (d
// working rows Aw) it keeps B = Aw^-1 instead: dropping working row t
// moves along -B e_t, and the row q that enters replaces it by a rank-one
// update of B (the revised simplex method's product form), O(d^2) per
// pivot; B is formed afresh (Gauss-Jordan) whenever an LP reaches or
// starts from a vertex, so its rounding grows over one LP's pivots only.

#include <vector>

#include <Eigen/Core>
#include <Eigen/QR>

namespace empc::offline::internal {

enum class ActiveSetLpStatus { kOptimal, kReached, kUnbounded, kIterationLimit };

// A vertex of an LP's rows: the point, its d working rows (indices into
// the rows) and the inverse B = Aw^-1 of their matrix (column t belongs to
// rows[t]), as an optimal LP left them.
struct LpVertex {
  Eigen::VectorXd x;
  Eigen::MatrixXd B;
  std::vector<int> rows;
};

class ActiveSetLp {
 public:
  // Rows of G are the constraints (m x d). enabled[i] == 0 skips row i.
  // x: start (feasible up to tolerance), overwritten with the last iterate.
  // Stops early with kReached once c'x >= stop_value. `start` (may be
  // null): a vertex of the same rows at x (a warm start from its d working
  // rows); when one of its rows is not an enabled row tight at x, or their
  // matrix is singular, the LP starts at x with no working row instead.
  ActiveSetLpStatus Maximize(const Eigen::Ref<const Eigen::MatrixXd>& G,
                             const Eigen::Ref<const Eigen::VectorXd>& h,
                    const std::vector<char>& enabled, const Eigen::VectorXd& c,
                    Eigen::VectorXd& x, double stop_value, int max_iterations = 0,
                    const LpVertex* start = nullptr);
  int iterations() const { return iterations_; }
  /// Working rows at return (for warm starts).
  const std::vector<int>& working_rows() const { return work_; }

 private:
  friend class VertexCache;  // reads B of an optimal vertex
  bool AddRow(const Eigen::Ref<const Eigen::MatrixXd>& G, int row);
  // B = Aw^-1 for the d working rows (Gauss-Jordan, partial pivoting);
  // false when a pivot is below 1e-13 (numerically dependent rows).
  bool FormInverse(const Eigen::Ref<const Eigen::MatrixXd>& G);
  // The working row at position t leaves, row q enters (its column last).
  bool Pivot(const Eigen::Ref<const Eigen::MatrixXd>& G, int t, int q);
  void RemoveRow(int pos);
  int RowToDrop(int zero_steps, double cnorm) const;  // position in work_, or -1
  // v -= U U'v over the k working columns; coef.head(k) = U'v.
  void ProjectOut(Eigen::VectorXd& v, Eigen::VectorXd& coef) const;
  void Reorthogonalise(double cnorm);  // p_ against the working rows once more, if |p_| << |c|

  std::vector<int> work_;
  std::vector<char> in_work_;
  Eigen::VectorXd slack_;
  Eigen::MatrixXd U_, R_;  // d x d, d x d (leading k columns used)
  Eigen::MatrixXd B_, aug_;  // Aw^-1 at a vertex (d x d); FormInverse's [Aw I]
  Eigen::VectorXd gp_, p_, mu_;
  Eigen::VectorXd ratio_;  // the ratio test's scratch (RatioTest)
  Eigen::VectorXd uc_, cu_, v_;  // AddRow's U'v; U'c; AddRow's new column
  int k_ = 0;
  int iterations_ = 0;
};

// Optimal vertices of earlier LPs over a set of rows that only grows, most
// recently used first (at most kSize), with their working rows (indices
// into those rows) and B = Aw^-1, to start later LPs from (Maximize's
// `start`). A vertex v with working rows Aw is optimal for another
// objective c too when mu = B'c >= 0 (the LP's own optimality
// tolerance): then max c'x = c'v, with no LP. Prune() when a
// row is added, Clear() when the rows are replaced.
class VertexCache {
 public:
  static constexpr std::size_t kSize = 8;
  void Clear() { n_ = 0; }
  /// The rows gained g'x <= h: forgets the vertices beyond it. A vertex
  /// that satisfies it stays a vertex, optimal for the same objectives
  /// (its polytope only shrank around it).
  void Prune(const Eigen::Ref<const Eigen::RowVectorXd>& g, double h);
  /// Remembers lp's last point x when it is a vertex (d working rows) at
  /// which lp stopped optimal.
  void Add(const ActiveSetLp& lp, const Eigen::VectorXd& x);
  /// A remembered vertex optimal for c (moved to the front), or null.
  const Eigen::VectorXd* Find(const Eigen::VectorXd& c);
  using Vertex = LpVertex;
  /// The remembered vertex with the largest c'v (the first on ties), that
  /// value in *value, or null (and -inf) when none is kept; valid until the
  /// cache changes (Find moves the vertex it returns to the front).
  const Vertex* Best(const Eigen::VectorXd& c, double* value) const;

 private:
  bool InCone(const Vertex& v, const Eigen::VectorXd& c, double tol);
  std::vector<Vertex> v_;  // the first n_ are kept; the others are spare storage
  std::size_t n_ = 0;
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
