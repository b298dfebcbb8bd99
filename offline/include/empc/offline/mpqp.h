// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Multi-parametric QP solver (issue 4): the explicit solution of
///
///   min_z 1/2 z'Hz + (f + F theta)'z   s.t.  A z <= b + B theta,
///   theta in Theta = {theta_lb <= theta <= theta_ub} ∩ {T theta <= t},
///
/// as a partition of the feasible part of Theta into critical regions
/// {theta : Ath theta <= bth} with affine optimisers z*(theta) = K theta + k.
///
/// Method (docs/mpqp.md): facet-to-facet exploration of the graph of optimal
/// active sets, breadth first from seed points, each neighbour found by an
/// exact QP (online::ActiveSetQp) at a point just beyond a facet's relative
/// interior; redundant halfspaces removed with a small dense LP; level-
/// synchronous parallelism so the output does not depend on the thread count.
/// Components with theta_lb == theta_ub are held fixed (the regions carry the
/// two domain rows theta_i <= v, -theta_i <= -v for them).

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "empc/offline/mpc_formulation.h"

namespace empc::offline {

struct Scenario;

/// min_z 1/2 z'Hz + (f + F theta)'z  s.t.  A z <= b + B theta,
/// theta_lb <= theta <= theta_ub,  T theta <= t  (T, t may be empty).
struct MpqpProblem {
  Eigen::MatrixXd H, F, A, B, T;
  Eigen::VectorXd f, b, theta_lb, theta_ub, t;

  int num_variables() const { return static_cast<int>(H.rows()); }
  int num_constraints() const { return static_cast<int>(A.rows()); }
  int num_parameters() const { return static_cast<int>(theta_lb.size()); }
  /// "" when valid, else a message naming the bad field (sizes, finiteness,
  /// H symmetric positive definite, theta_lb <= theta_ub).
  std::string Validate() const;
};

/// The condensed MPC as an mp-QP: H, F, f = 0, A = G, b = w, B = S.
MpqpProblem MpqpFromMpc(const CondensedMpc& mpc, const Eigen::VectorXd& theta_lb,
                        const Eigen::VectorXd& theta_ub);

/// Default parameter box of a scenario (issue 4): the per-component envelope
/// of its online closed-loop theta trajectory, widened by 20 % (each side by
/// 10 % of the width); components that are constant along the trajectory
/// are held fixed (lb == ub). A scenario's parameter_box overrides the box
/// (the trajectory is still returned).
struct ScenarioBox {
  Eigen::VectorXd theta_lb, theta_ub;
  std::vector<Eigen::VectorXd> trajectory;  ///< theta of every control sample
};
ScenarioBox ScenarioDefaultBox(const Scenario& scenario);

inline constexpr int kDomainFacet = -1000000000;

struct CriticalRegion {
  std::vector<int> active;   ///< optimal active set (rows of A), sorted, linearly independent
  /// Region {theta : Ath theta <= bth}: non-redundant, rows of unit norm,
  /// includes the domain facets that bound it.
  Eigen::MatrixXd Ath;
  Eigen::VectorXd bth;
  /// Per row: >= 0 the constraint that enters (primal facet), -1-i the
  /// multiplier of active[i] that leaves (dual facet), or kDomainFacet.
  std::vector<int> facet_kind;
  Eigen::MatrixXd K;  ///< z*(theta) = K theta + k (n rows)
  Eigen::VectorXd k;
  Eigen::MatrixXd KL;  ///< multipliers of the active rows: lambda = KL theta + kl
  Eigen::VectorXd kl;
  Eigen::VectorXd chebyshev_center;  ///< in theta
  /// Radius of the largest ball inside the region, measured in the solver's
  /// normalised coordinates s (theta_i = c_i + h_i s_i maps the box to
  /// [-1, 1]^p over the free components).
  double chebyshev_radius = 0;

  /// Every row holds within tol; row by row, up to the first that fails
  /// (a wrong region usually fails at once: scans over many regions).
  bool Contains(const Eigen::VectorXd& theta, double tol = 1e-9) const {
    for (Eigen::Index i = 0; i < Ath.rows(); ++i)
      if (!(Ath.row(i).dot(theta) - bth(i) <= tol)) return false;
    return true;
  }
  std::size_t bytes() const;  ///< heap bytes of this region
};

struct MpqpOptions {
  int max_regions = 1000000;
  double max_seconds = 1e9;
  std::size_t max_memory_bytes = 8ull << 30;
  int threads = 0;  ///< 0 = hardware concurrency
  /// Explore outward from the regions containing these thetas first (in
  /// order); the domain's Chebyshev centre is always appended.
  std::vector<Eigen::VectorXd> seeds;
  bool progress = false;  ///< progress lines on stderr

  // Tolerances (all in the normalised coordinates s, box = [-1, 1]^p).
  /// Regions whose Chebyshev radius is below this are lower dimensional and
  /// dropped.
  double min_radius = 1e-8;
  /// A halfspace is redundant when max over the other rows of its left side
  /// exceeds its right side by at most this.
  double redundancy_tolerance = 1e-9;
  /// Step beyond a facet's interior point to find the neighbour (capped at
  /// half the room the other halfspaces leave).
  double step_size = 1e-6;
  /// A row of the region with |a| below this (relative to its terms) is a
  /// constant; a multiplier below this is weakly active (degeneracy).
  double zero_tolerance = 1e-9;
  /// Retries (larger / perturbed step) when the neighbour across a facet is
  /// lower dimensional.
  int max_step_retries = 3;

  /// "" when valid, else a message naming the bad field.
  std::string Validate() const;
};

struct MpqpSummary {
  long regions = 0;
  double seconds = 0;
  bool complete = false;    ///< every feasible theta of the domain is covered
  std::string stop_reason;  ///< "complete", "max_regions", "max_seconds", "max_memory"
  long frontier_left = 0;   ///< unexplored steps when stopped
  long qp_solves = 0, lp_solves = 0;
  std::size_t peak_bytes = 0;  ///< peak estimated bytes of regions + frontier + visited set
  int threads_used = 1;
  // Extras.
  std::size_t region_bytes = 0;      ///< bytes of the returned regions
  std::size_t peak_rss_bytes = 0;    ///< process peak RSS (VmHWM) at the end
  long levels = 0;                   ///< BFS levels processed
  long lower_dimensional = 0;        ///< candidate active sets dropped (zero radius)
  long infeasible_steps = 0;         ///< steps that left the feasible set
  long unresolved_steps = 0;         ///< facets whose neighbour was never found (holes possible)
  /// The frontier ran empty (no budget stopped the run). complete also needs
  /// unresolved_steps == 0. An exhausted run with unresolved steps misses
  /// slivers thinner than min_radius. Neither is a proof of coverage: a
  /// region reachable only across facets shared with other regions is found
  /// through the facets' natural neighbour sets, which covers the cases seen
  /// so far (docs/mpqp.md, "Known weaknesses").
  bool exhausted = false;
  long facets = 0;                   ///< non-domain facets stepped across
  long lp_redundant = 0;             ///< rows proved redundant (by an LP, or an earlier LP's optimal vertex)
  long ray_facets = 0;               ///< facets found by ray shooting (normal rays; Clarkson shots)
  long facet_centres = 0;            ///< facets re-centred (facet Chebyshev LP) after a failed step
  long thin_facets = 0;              ///< facets with (p-1)-radius below min_radius (not stepped)
  /// Regions found by building a facet's natural neighbour set (parent set
  /// plus the entering row / minus the leaving one) where the step's QP
  /// returned another set (degenerate facets shared by several regions).
  long natural_neighbours = 0;
  /// Candidate active sets dropped because their law, evaluated at the
  /// region's Chebyshev centre from the problem's data, breaks a constraint
  /// or has a negative multiplier (beyond 1e-8 relative): nearly dependent
  /// sets whose rounded region is not where the set is optimal.
  long inconsistent_regions = 0;
};

struct MpqpSolution {
  std::vector<CriticalRegion> regions;  ///< sorted canonically by active set
  MpqpSummary summary;
};

/// Solves the mp-QP. Throws std::invalid_argument (message naming the field)
/// on an invalid problem or options.
MpqpSolution SolveMpqp(const MpqpProblem& problem, const MpqpOptions& options = {});

}  // namespace empc::offline
