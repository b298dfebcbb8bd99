// SPDX-License-Identifier: MIT
#pragma once
// Private pieces of the mp-QP solver (mpqp.cc) shared with the distributed
// driver (mpi/): the scaled problem, the two kinds of work item of a BFS
// level and their pure evaluation functions, the explorer's state (for
// checkpoints) and the executor interface that runs a level's work items.
//
// A work item's result depends only on its inputs (QP: point and warm-start
// set; region: active set and start point), never on which thread or rank
// evaluates it, so any executor gives the same regions in the same order.

#include <chrono>
#include <cstdint>
#include <string>
#include <unordered_set>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Cholesky>

#include "empc/offline/mpqp.h"
#include "empc/online/active_set_qp.h"
#include "mpqp_lp.h"

namespace empc::offline::internal {

// The problem in normalised coordinates s: theta = theta0 + E s, s in [-1,1]^p
// over the free components.
struct Scaled {
  int n = 0, m = 0, p = 0, pf = 0;
  std::vector<int> free_idx;
  Eigen::VectorXd theta0, half;  // full size pf
  Eigen::MatrixXd H, A;
  Eigen::VectorXd f_s, b_s;
  Eigen::MatrixXd F_s, B_s;
  Eigen::MatrixXd Gdom;  // domain rows in s (unit norm)
  Eigen::VectorXd hdom;
  // Precomputed: H^{-1}A', A H^{-1} A', unconstrained optimiser and residuals.
  Eigen::MatrixXd HinvAt, AHA, P_s, P_o, Zu_o;
  Eigen::VectorXd q_s, q_o, zu_o;
  Eigen::VectorXd P_norm;  // |P_s row|
  // The problem's own data in theta and H's factor (the law's refinement).
  Eigen::MatrixXd F_o, B_o;
  Eigen::VectorXd f_o, b_o;
  Eigen::LLT<Eigen::MatrixXd> Hllt;

  Eigen::VectorXd ToS(const Eigen::VectorXd& theta) const;
  Eigen::VectorXd ToTheta(const Eigen::VectorXd& s) const;
};
Scaled MakeScaled(const MpqpProblem& pr);

// Active set as a bitmask (64-bit words) in a string: the visited-set key.
using Key = std::string;
Key MakeKey(const std::vector<int>& W, int m);

// A region's LPs as the solver meets them (for bench/lp_solver_bench.cc):
// candidate rows G s <= h (unit norm, before redundancy removal) and the
// point the Chebyshev LP starts from.
struct LpInstance {
  Eigen::MatrixXd G;
  Eigen::VectorXd h, start;
};

struct Workspace {
  std::vector<LpInstance>* lp_record = nullptr;  // when set, ComputeRegion appends its LPs
  online::ActiveSetQp qp;
  ActiveSetLp lp;
  Eigen::VectorXd fq, lb, ub;
  Eigen::MatrixXd Gext;
  Eigen::VectorXd hext;
  std::vector<char> en_ext;
  Eigen::MatrixXd gram;  // ComputeRegion's row Gram matrix (top-left r x r)
  Eigen::VectorXd row_scratch;  // ComputeRegion: one row of G, contiguous
  Eigen::VectorXd ratio_scratch;  // ComputeRegion: FirstHit's ratios
  Eigen::MatrixXd Gf;  // Clarkson's facet rows (ComputeRegion)
  Eigen::VectorXd hf;
  std::vector<char> enf;
  VertexCache vertices;  // optimal vertices of the LPs over F
  Eigen::RowVectorXd candidate_row;  // ComputeRegion: one candidate row, contiguous
  Eigen::MatrixXd facet_points;  // ComputeRegion: a point of each facet found (columns)
  std::vector<char> facet_point_known;
  long qp_solves = 0, lp_solves = 0, lp_redundant = 0, ray_facets = 0;
  long inconsistent = 0;  // active sets whose law fails at the centre (ComputeRegion)
};
// Sets up the QP of ws for S (throws std::invalid_argument on failure).
void SetupWorkspace(const Scaled& S, Workspace& ws);

enum class QpOutcome { kOptimal, kInfeasible, kFailure };

// The QP at s (warm-started from *warm when given); W = sorted optimal set.
QpOutcome SolveAt(const Scaled& S, Workspace& ws, const Eigen::VectorXd& s,
                  const std::vector<int>* warm, std::vector<int>* W);

// A facet to step across: its interior point, unit normal, step and room.
struct Step {
  Eigen::VectorXd point, normal;
  double eps = 0, room = 0;
  int row = -1;  // the facet's row in its region
};

struct RegionS {  // a region in s coordinates
  std::vector<int> W;
  Eigen::MatrixXd G;
  Eigen::VectorXd h;
  std::vector<int> kind;
  Eigen::VectorXd xc;
  double radius = 0;
  std::vector<Step> steps;
  Eigen::MatrixXd K, KL;  // theta-space laws
  Eigen::VectorXd k, kl;
};
std::size_t RegionSBytes(const RegionS& R);

// Phase C work item: the region of W, started at s; when W gives a lower-
// dimensional region, W minus its weakly active rows is tried (final_W).
struct RegionResult {
  bool done = false, ok = false;
  bool reduced = false;      // region is of final_W, not of the item's W
  std::vector<int> final_W;  // valid when reduced
  RegionS region;
};
void ComputeRegionItem(const Scaled& S, const MpqpOptions& o, Workspace& ws,
                       const std::vector<int>& W, const Eigen::VectorXd& s, RegionResult* out);

// A point to solve the QP at: a seed (parent < 0) or a step across a facet of
// region `parent` (attempt = retries so far).
struct Task {
  Eigen::VectorXd s;
  int parent = -1;
  int attempt = 0;
  Step step;  // valid when parent >= 0
};

// Everything the explorer knows at the start of a BFS level: the level's
// tasks (the frontier), the accepted regions (steps cleared), the claimed
// and the lower-dimensional active sets, and the counters. Resuming from
// such a state continues exactly as the uninterrupted run would.
struct MpqpState {
  std::vector<Task> tasks;
  std::vector<RegionS> regions;
  std::unordered_set<Key> visited, lowdim;
  std::size_t region_bytes = 0;
  MpqpSummary summary;  // counters so far (levels, facets, qp/lp solves, ...)
  bool started = false; // false: the seeds have not been made yet
};

using Clock = std::chrono::steady_clock;

// Runs the work items of one level (phases A and C of docs/mpqp.md).
class MpqpExecutor {
 public:
  virtual ~MpqpExecutor() = default;
  virtual void Start(const Scaled& S, const MpqpOptions& o) = 0;
  virtual int Parallelism() const = 0;
  // out[i] = SolveAt(S, *s[i], warm[i]) (warm[i] may be null), W[i] its set.
  virtual void SolveQps(const std::vector<const Eigen::VectorXd*>& s,
                        const std::vector<const std::vector<int>*>& warm,
                        std::vector<QpOutcome>* out, std::vector<std::vector<int>>* W) = 0;
  // out[i] = ComputeRegionItem(W[i], s[i]); items not started before
  // `deadline` stay done = false.
  virtual void ComputeRegions(const std::vector<const std::vector<int>*>& W,
                              const std::vector<const Eigen::VectorXd*>& s, Clock::time_point deadline,
                              std::vector<RegionResult>* out) = 0;
  // Adds the evaluation counters (qp/lp solves, redundant LPs, ray facets).
  virtual void AddCounters(MpqpSummary* sum) = 0;
};

// Called with the state at the start of every level and, when a budget
// stops the run, once more with `final` = true and the state rolled back to
// the start of the stopped level (a resume redoes that level whole); also
// with final = true and an empty frontier when the exploration ends.
class MpqpCheckpointSink {
 public:
  virtual ~MpqpCheckpointSink() = default;
  virtual void Save(const MpqpState& state, bool final) = 0;
};

// The exploration with a given executor; resumes from *state when
// state->started (else fills it from the seeds); the state's regions are
// moved into the solution. checkpoint may be null.
MpqpSolution SolveMpqpWith(const MpqpProblem& problem, const MpqpOptions& options,
                           MpqpExecutor& executor, MpqpState* state,
                           MpqpCheckpointSink* checkpoint);

}  // namespace empc::offline::internal
