// SPDX-License-Identifier: MIT
#include "empc/offline/table_builder.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <queue>
#include <random>
#include <thread>
#include <stdexcept>
#include <unordered_map>

#include "mpqp_lp.h"
#include "parallel_for.h"
#include "empc/online/explicit_controller.h"

namespace empc::offline {
namespace {

// Quantised key for de-duplication of nearly identical rows (1e-10 grid).
std::vector<long long> Key(const double* v, int n) {
  std::vector<long long> key(n);
  for (int i = 0; i < n; ++i) key[i] = std::llround(v[i] * 1e10);
  return key;
}

struct KeyHash {
  std::size_t operator()(const std::vector<long long>& k) const {
    std::size_t h = 1469598103934665603ull;
    for (long long x : k) h = (h ^ static_cast<std::size_t>(x)) * 1099511628211ull;
    return h;
  }
};

// Worker threads of a build (0 in the options: the hardware's).
int Threads(const TableBuildOptions& o) {
  return o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// A halfspace a'theta <= b.
struct Cut {
  std::vector<double> a;
  double b = 0;
};

// The halfspace of one side of the plane a'theta = b: a'theta <= b (sign
// -1) or -a'theta <= -b (sign +1).
Cut SideCut(const std::vector<double>& a, double b, int sign) {
  Cut c{a, b};
  if (sign > 0) {
    for (double& v : c.a) v = -v;
    c.b = -c.b;
  }
  return c;
}

// a'x - b, summed in index order.
double Value(const double* a, double b, const Eigen::VectorXd& x) {
  double d = -b;
  for (Eigen::Index i = 0; i < x.size(); ++i) d += a[i] * x(i);
  return d;
}

// Region r ∩ domain box ∩ cell as {z : G z <= h} over the free components
// theta_f (lb < ub; a fixed component, lb = ub, is substituted, as the
// mp-QP does with Scaled::free_idx: its box rows and the region's rows on it
// alone would pin the LP between two opposite rows, a degenerate vertex our
// LP cannot leave), scaled to the box, theta_f = S z with S = diag((ub -
// lb) / 2), every row normalised; and LPs over it started from a feasible
// point (our dense active-set LP, the one the mp-QP solver uses;
// thread-safe per object). Points in and out are full (all p components,
// unscaled); an LP's value c'theta = (S c)'z is the same in both.
// The scaling matters: the paper's parameters span 0.5 (angles) to 640
// (rotor speeds). Building the default paper-case3 table unscaled, 3 448 of
// the first 500 000 side LPs did not finish (at the iteration limit,
// stepping back and forth between two nearly dependent rows of a sliver
// region, or on a numerically dependent row), and 1 210 of the first 2 000
// Chebyshev LPs; scaled, 37 of 600 000 side LPs, and fewer than 2 000
// Chebyshev LPs were needed at all (docs/explicit.md).
struct RegionLp {
  internal::ActiveSetLp lp;
  Eigen::MatrixXd G;
  Eigen::VectorXd h;
  Eigen::VectorXd x;  ///< the last LP point (p components)
  std::vector<char> enabled;

  RegionLp(const Eigen::VectorXd& lb, const Eigen::VectorXd& ub)
      : lb_(lb), ub_(ub), fixed_(Eigen::VectorXd::Zero(lb.size())) {
    for (Eigen::Index j = 0; j < lb.size(); ++j)
      if (ub(j) > lb(j)) {
        free_.push_back(static_cast<int>(j));
        scale_.push_back((ub(j) - lb(j)) / 2);
        zmax_.push_back(std::max(std::abs(lb(j)), std::abs(ub(j))) / scale_.back());
      } else {
        fixed_(j) = lb(j);
      }
  }

  /// R ∩ domain box ∩ {cell rows}.
  void Load(const RegionInput& r, const std::vector<Cut>& cell = {}) {
    const Eigen::Index m = r.Ath.rows(), p = lb_.size(), c = static_cast<Eigen::Index>(cell.size());
    const Eigen::Index f = static_cast<Eigen::Index>(free_.size());
    G.resize(m + 2 * f + c, f);
    h.resize(m + 2 * f + c);
    Eigen::Index k = 0;
    auto add = [&](const double* a, double b) {  // a'theta <= b over all p
      double norm2 = 0, scaled2 = 0;
      for (Eigen::Index j = 0; j < f; ++j) {
        norm2 += a[free_[j]] * a[free_[j]];
        G(k, j) = a[free_[j]] * scale_[j];
        scaled2 += G(k, j) * G(k, j);
      }
      for (Eigen::Index j = 0; j < p; ++j) b -= a[j] * fixed_(j);
      if (!(norm2 > 1e-28)) return;  // a row on fixed components only
      const double n = std::sqrt(scaled2);
      G.row(k) /= n;
      h(k++) = b / n;
    };
    std::vector<double> row(p);
    for (Eigen::Index i = 0; i < m; ++i) {
      for (Eigen::Index j = 0; j < p; ++j) row[j] = r.Ath(i, j);
      add(row.data(), r.bth(i));
    }
    for (Eigen::Index j = 0; j < f; ++j, k += 2) {  // the box on the free components
      G.row(k).setZero();
      G.row(k + 1).setZero();
      G(k, j) = 1.0;
      h(k) = ub_(free_[j]) / scale_[j];
      G(k + 1, j) = -1.0;
      h(k + 1) = -lb_(free_[j]) / scale_[j];
    }
    for (Eigen::Index i = 0; i < c; ++i) add(cell[i].a.data(), cell[i].b);
    G.conservativeResize(k, f);
    h.conservativeResize(k);
    enabled.assign(k, 1);
  }
  /// max c'theta from a point of the polytope, as an upper bound: stops
  /// early once the value exceeds `stop` (returns +inf then); NaN on
  /// failure. At the LP's optimum the value returned is the larger of c'x
  /// and the weak-duality bound mu'h_W + sum_j |r_j| M_j, with mu >= 0 the
  /// least-squares multipliers of the working rows W (clamped), r = S c -
  /// G_W' mu and M_j = max |z_j| over the box: every feasible z has (S c)'z
  /// = mu'G_W z + r'z <= that bound. On nearly degenerate sliver LPs our LP
  /// can stop up to ~3e-6 below the true maximum (200 replayed LPs against
  /// CGAL's exact LP); the bound was never below it and at most 4e-8 above,
  /// so a side it confirms is certain and a bounding box it gives is outer.
  double Max(const Eigen::VectorXd& c, const Eigen::VectorXd& start, double stop) {
    Reduce(start, &xr_);
    const Eigen::Index f = static_cast<Eigen::Index>(free_.size());
    cr_.resize(f);
    for (Eigen::Index j = 0; j < f; ++j) cr_(j) = c(free_[j]) * scale_[j];  // S c
    const double offset = c.dot(fixed_);
    const auto st = lp.Maximize(G, h, enabled, cr_, xr_, stop - offset);
    Expand(xr_, &x);
    if (st == internal::ActiveSetLpStatus::kReached) return std::numeric_limits<double>::infinity();
    if (st != internal::ActiveSetLpStatus::kOptimal) return std::numeric_limits<double>::quiet_NaN();
    const std::vector<int>& w = lp.working_rows();
    const Eigen::Index k = static_cast<Eigen::Index>(w.size());
    Gw_.resize(f, k);
    double bound = offset;
    for (Eigen::Index i = 0; i < k; ++i) Gw_.col(i) = G.row(w[i]).transpose();
    if (k > 0) {
      mu_ = Gw_.colPivHouseholderQr().solve(cr_);
      for (Eigen::Index i = 0; i < k; ++i) {
        mu_(i) = std::max(mu_(i), 0.0);
        bound += mu_(i) * h(w[i]);
      }
      cr_.noalias() -= Gw_ * mu_;  // the residual r
    }
    for (Eigen::Index j = 0; j < f; ++j) bound += std::abs(cr_(j)) * zmax_[j];
    return std::max(c.dot(x), bound);
  }
  /// Chebyshev radius of the polytope within the domain's affine hull
  /// (radius cap 1), started from any point; the centre in *centre. NaN
  /// when the LP did not finish (then the radius is not known).
  double Chebyshev(const Eigen::VectorXd& start, Eigen::VectorXd* centre) {
    Reduce(start, &xr_);
    w_ = G.rowwise().norm();
    internal::ActiveSetLpStatus st = internal::ActiveSetLpStatus::kOptimal;
    const double r = internal::ChebyshevBall(lp, G, h, enabled, xr_, 1.0, &cr_, &Gext_, &hext_, &en_ext_,
                                             &w_, &st);
    Expand(cr_, centre);
    if (st != internal::ActiveSetLpStatus::kOptimal) return std::numeric_limits<double>::quiet_NaN();
    return r;
  }

 private:
  // A point theta -> z = S^-1 theta_f, and back.
  void Reduce(const Eigen::VectorXd& full, Eigen::VectorXd* out) const {
    out->resize(static_cast<Eigen::Index>(free_.size()));
    for (std::size_t j = 0; j < free_.size(); ++j) (*out)(static_cast<Eigen::Index>(j)) = full(free_[j]) / scale_[j];
  }
  void Expand(const Eigen::VectorXd& reduced, Eigen::VectorXd* out) const {
    *out = fixed_;
    for (std::size_t j = 0; j < free_.size(); ++j) (*out)(free_[j]) = reduced(static_cast<Eigen::Index>(j)) * scale_[j];
  }
  Eigen::VectorXd lb_, ub_;
  std::vector<int> free_;  // components with lb < ub
  std::vector<double> scale_;  // their (ub - lb) / 2
  std::vector<double> zmax_;   // max |z_j| over the box
  Eigen::VectorXd fixed_;  // the fixed components' values (0 at free ones)
  Eigen::VectorXd xr_, cr_, w_, hext_, mu_;
  Eigen::MatrixXd Gw_;
  Eigen::MatrixXd Gext_;
  std::vector<char> en_ext_;
};

struct Box {
  Eigen::VectorXd lo, hi;
  std::vector<Eigen::VectorXd> vertices;  ///< points of the region (LP optima of the box)
  Eigen::VectorXd interior;               ///< a point of the region (LP start)
};

// The point-location tree (Tøndel, Johansen & Bemporad 2003), built
// top-down. A node owns a cell C (the domain box cut by the hyperplanes on
// its path) and the regions R with R ∩ C non-empty. A region is sent to the
// side(s) of a node's hyperplane that R ∩ C reaches, so a region that is cut
// by the hyperplane only outside the cell (a long sliver) goes to one side
// only, and leaves list the regions that meet the leaf's own cell. The
// tree grows best-first (the cell with the most regions is split next)
// within a budget on the leaf entries.
class TreeBuilder {
 public:
  TreeBuilder(const regions::Table& t, const std::vector<RegionInput>& regions,
              const std::vector<Box>& boxes, const TableBuildOptions& o)
      : t_(t), regions_(regions), boxes_(boxes), o_(o), p_(t.parameter_dim),
        lb_(Eigen::Map<const Eigen::VectorXd>(t.domain_lb.data(), t.parameter_dim)),
        ub_(Eigen::Map<const Eigen::VectorXd>(t.domain_ub.data(), t.parameter_dim)) {
    for (int i = 0; i < Threads(o); ++i) lps_.push_back(std::make_unique<RegionLp>(lb_, ub_));
    const int H = t.num_halfspaces();
    halfspace_stamp_.assign(H, 0);
    plane_of_h_.assign(H, -1);
  }

  void Build(regions::Table& out) {
    std::vector<Member> all(t_.num_regions());
    for (int i = 0; i < t_.num_regions(); ++i) {
      all[i].region = i;
      all[i].point = boxes_[i].interior;
      all[i].vertices.resize(boxes_[i].vertices.size());
      for (std::size_t v = 0; v < all[i].vertices.size(); ++v) all[i].vertices[v] = static_cast<int>(v);
    }
    out.tree_normal.clear();
    out.tree_offset.clear();
    out.tree_left.clear();
    out.tree_right.clear();
    out.leaf_begin.assign(1, 0);
    out.leaf_region.clear();
    node_parent_.clear();
    depth_ = 0;
    // Best-first growth: the pending cell with the most candidates is split
    // next, as long as the leaf entries (candidates summed over all cells)
    // stay within the budget; so the budget goes to the largest leaves,
    // which set the worst-case lookup, wherever they are in the tree.
    const std::size_t budget =
        static_cast<std::size_t>(o_.max_leaf_entries_per_region) * std::max<std::size_t>(1, all.size());
    std::size_t entries = all.size();
    std::priority_queue<Pending*, std::vector<Pending*>, PendingOrder> queue;
    std::vector<std::unique_ptr<Pending>> store;
    auto push = [&](std::vector<Member>&& members, int parent, int side, int depth) {
      store.push_back(std::make_unique<Pending>());
      Pending& q = *store.back();
      q.members = std::move(members);
      q.parent = parent;
      q.side = side;
      q.depth = depth;
      q.order = static_cast<long>(store.size());
      depth_ = std::max(depth_, depth);
      queue.push(&q);
    };
    push(std::move(all), -1, 0, 0);
    const auto t0 = std::chrono::steady_clock::now();
    double last_progress = 0;
    while (!queue.empty()) {
      Pending& q = *queue.top();
      if (o_.progress) {
        const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (el - last_progress > 2.0) {
          last_progress = el;
          std::fprintf(stderr, "table: tree nodes %d, leaf entries %zu of %zu, largest open cell %zu, elapsed %.1fs\n",
                       out.num_nodes(), entries, budget, q.members.size(), el);
        }
      }
      queue.pop();
      Split best;
      if (q.members.size() > 1 && q.depth < o_.max_depth) {
        PathOf(q.parent, q.side, out);
        best = BestSplit(q.members);
      }
      const std::size_t n = q.members.size();
      const std::size_t grown = best.valid ? best.left.size() + best.right.size() : 0;
      if (!best.valid || entries + grown > budget + n) {
        q.leaf = true;
        continue;  // a leaf; its members stay in the store
      }
      entries += grown - n;
      const int node = out.num_nodes();
      out.tree_normal.insert(out.tree_normal.end(), best.plane.a.begin(), best.plane.a.end());
      out.tree_offset.push_back(best.plane.b);
      out.tree_left.push_back(0);
      out.tree_right.push_back(0);
      node_parent_.push_back({q.parent, q.side});
      Link(q, node, out);
      q.members = {};
      push(std::move(best.left), node, -1, q.depth + 1);
      push(std::move(best.right), node, +1, q.depth + 1);
    }
    // Leaves in creation order (deterministic), each linked to its parent.
    for (const auto& q : store) {
      if (!q->leaf) continue;
      Link(*q, MakeLeaf(q->members, out), out);
    }
    out.tree_depth = depth_;
    cell_.clear();
  }

  long lp_solves() const { return lp_solves_; }
  long parallel_score_cells() const { return parallel_score_cells_; }

 private:
  // A candidate hyperplane a'theta <= b: stored halfspace h (h >= 0) or an
  // axis-aligned cut theta_j <= b (h = -1 - j).
  struct Plane {
    int h = -1;
    std::vector<double> a;
    double b = 0;
  };
  // A region of a node: `point` lies in R ∩ C (up to 1e-9; the LP start)
  // unless an LP failed on the way (`point_ok` false: no more LPs, the region
  // goes to both sides), `vertices` index the region's box vertices in C.
  struct Member {
    int region = -1;
    Eigen::VectorXd point;
    bool point_ok = true;
    std::vector<int> vertices;
  };
  // Side of R ∩ C w.r.t. a'theta <= b: -1 left, +1 right, 0 both. `certain`
  // when the hyperplane is one of R's facets, when R's bounding box lies on
  // one side, or when points of R ∩ C lie strictly on both sides; otherwise
  // an estimate from those points. `left` / `right`: such points, if any.
  struct Side {
    int side = 0;
    bool certain = true;
    const Eigen::VectorXd* left = nullptr;
    const Eigen::VectorXd* right = nullptr;
  };
  struct Split {
    Plane plane;
    bool valid = false;
    std::vector<Member> left, right;
  };
  // A cell waiting to be split: the child `side` of internal node `parent`
  // (-1: the root), or a leaf once no split is accepted.
  struct Pending {
    std::vector<Member> members;
    int parent = -1, side = 0, depth = 0;
    long order = 0;
    bool leaf = false;
  };
  struct PendingOrder {  // the largest cell first, then the oldest
    bool operator()(const Pending* x, const Pending* y) const {
      if (x->members.size() != y->members.size()) return x->members.size() < y->members.size();
      return x->order > y->order;
    }
  };

  // The side of stored halfspace h (h < 0: an axis-aligned cut) on which
  // it is a facet of region r (the first of r's rows on h), 0: not a facet.
  int FacetSide(int r, int h) const {
    if (h < 0) return 0;
    for (int j = t_.region_begin[r]; j < t_.region_begin[r + 1]; ++j) {
      const int s = t_.region_halfspace[j];
      if (s == h) return -1;
      if (s == ~h) return +1;
    }
    return 0;
  }

  // facet: FacetSide(R, the plane).
  Side QuickSide(const Member& m, int facet, const double* a, double b) const {
    const int r = m.region;
    if (facet != 0) return {facet, true};
    double mx = 0, mn = 0;
    for (int i = 0; i < p_; ++i) {
      const double lo = a[i] * boxes_[r].lo(i), hi = a[i] * boxes_[r].hi(i);
      mx += std::max(lo, hi);
      mn += std::min(lo, hi);
    }
    if (mx <= b + 1e-12) return {-1, true};
    if (mn >= b - 1e-12) return {+1, true};
    Side s;
    auto see = [&](const Eigen::VectorXd& v) {  // true once both sides are seen
      const double d = Value(a, b, v);
      if (d < -1e-9 && !s.left) s.left = &v;
      if (d > 1e-9 && !s.right) s.right = &v;
      return s.left && s.right;
    };
    if (see(m.point)) return s;  // certain: both
    for (int v : m.vertices)
      if (see(boxes_[r].vertices[v])) return s;
    s.certain = false;
    s.side = s.right ? +1 : -1;
    return s;
  }

  // Confirms an estimated side by one LP over R ∩ C: -1 (max a'theta <= b),
  // +1 (min a'theta >= b), or 0 when the hyperplane cuts R ∩ C (or the LP
  // fails: "both" is always safe); then `*far` is a point of R ∩ C beyond it
  // (or m.point when the LP failed, which Child then re-centres in the far
  // child's cell). A wrong side could only drop a region from a leaf where
  // it belongs, i.e. turn a hit into an exact fallback: leaves are always
  // checked region by region.
  int ExactSide(RegionLp& lp, const Member& m, const double* a, double b, int estimate,
                Eigen::VectorXd* far) const {
    if (!m.point_ok) {
      *far = m.point;
      return 0;
    }
    const Eigen::Map<const Eigen::VectorXd> c(a, p_);
    lp.Load(regions_[m.region], cell_);
    const double v = estimate < 0 ? lp.Max(c, m.point, b + 1e-10) : lp.Max(-c, m.point, -b + 1e-10);
    if (v <= (estimate < 0 ? b : -b) + 1e-10) return estimate;
    *far = std::isnan(v) ? m.point : lp.x;  // the LP's last point lies beyond the plane
    return 0;
  }

  int MakeLeaf(const std::vector<Member>& members, regions::Table& out) {
    const int leaf = out.num_leaves();
    for (const Member& m : members) out.leaf_region.push_back(m.region);
    out.leaf_begin.push_back(static_cast<std::int32_t>(out.leaf_region.size()));
    return ~leaf;
  }

  Plane StoredPlane(int h) const {
    const double* a = &t_.halfspace_normal[static_cast<std::size_t>(h) * p_];
    return {h, std::vector<double>(a, a + p_), t_.halfspace_offset[h]};
  }

  // The part of member m on one side (sign -1: a'theta <= b, +1: >=),
  // starting its LPs from `point`. When `point` is not on that side (an LP
  // failed), a Chebyshev LP over R ∩ C ∩ side (feasible from any start)
  // re-centres it; false when that part has no interior (R only touches
  // the child's cell). If that LP fails too, the member keeps the point
  // with point_ok false: no more LPs for it, it goes to both sides.
  bool Child(const Member& m, const Plane& plane, int sign, const Eigen::VectorXd& point,
             Member* c) {
    c->region = m.region;
    c->point = point;
    c->point_ok = m.point_ok;
    if (m.point_ok && !(sign * Value(plane.a.data(), plane.b, point) >= -1e-9)) {
      cell_.push_back(SideCut(plane.a, plane.b, sign));  // the child's cell, for this LP
      RegionLp& lp = *lps_[0];
      lp.Load(regions_[m.region], cell_);
      cell_.pop_back();
      Eigen::VectorXd centre;
      const double radius = lp.Chebyshev(point, &centre);
      ++lp_solves_;
      if (std::isnan(radius)) {
        c->point_ok = false;  // the LP did not finish: keep the point, no more LPs
      } else if (radius <= 1e-12) {
        return false;  // a finished LP: that part has no interior
      } else {
        c->point = centre;
      }
    }
    c->vertices.clear();
    for (int v : m.vertices)
      if (sign * Value(plane.a.data(), plane.b, boxes_[m.region].vertices[v]) >= -1e-9) c->vertices.push_back(v);
    return true;
  }

  // Sizes of the two children of every plane by the cheap tests alone
  // (estimates taken as they are): the planes' scores. Member-major, so a
  // member's box and vertices are read once for all planes; in parallel
  // over chunks of members when the cell is large (integer counts summed:
  // the same result on any number of threads).
  std::vector<std::pair<std::size_t, std::size_t>> QuickCounts(const std::vector<Member>& members,
                                                               const std::vector<Plane>& planes) {
    const int P = static_cast<int>(planes.size());
    for (int i = 0; i < P; ++i)
      if (planes[i].h >= 0) plane_of_h_[planes[i].h] = i;
    const bool share = static_cast<long>(members.size() * planes.size()) >= o_.parallel_score_pairs;
    const int workers = share ? static_cast<int>(lps_.size()) : 1;
    parallel_score_cells_ += share && workers > 1;
    std::vector<std::vector<std::size_t>> nl(workers, std::vector<std::size_t>(P, 0)), nr = nl;
    std::vector<std::vector<signed char>> facet(workers, std::vector<signed char>(P, 0));
    std::vector<std::vector<int>> touched(workers);
    internal::ParallelForChunks(workers, static_cast<int>(members.size()), 64, [&](int k, int tid) {
      const Member& m = members[k];
      std::vector<signed char>& f = facet[tid];
      // f[i] = FacetSide(m.region, plane i), from one pass over its rows.
      for (int j = t_.region_begin[m.region]; j < t_.region_begin[m.region + 1]; ++j) {
        const int s = t_.region_halfspace[j], i = plane_of_h_[s >= 0 ? s : ~s];
        if (i >= 0 && f[i] == 0) {
          f[i] = static_cast<signed char>(s >= 0 ? -1 : +1);
          touched[tid].push_back(i);
        }
      }
      for (int i = 0; i < P; ++i) {
        const int side = QuickSide(m, f[i], planes[i].a.data(), planes[i].b).side;
        nl[tid][i] += side <= 0;
        nr[tid][i] += side >= 0;
      }
      for (int i : touched[tid]) f[i] = 0;
      touched[tid].clear();
    });
    for (const Plane& pl : planes)
      if (pl.h >= 0) plane_of_h_[pl.h] = -1;
    const std::vector<std::size_t> left = internal::SumPerThread(nl), right = internal::SumPerThread(nr);
    std::vector<std::pair<std::size_t, std::size_t>> counts(P);
    for (int i = 0; i < P; ++i) counts[i] = {left[i], right[i]};
    return counts;
  }

  // Classifies the members against a plane: the cheap tests, estimates
  // confirmed by LP, and the children's members built.
  Split Classify(const std::vector<Member>& members, const Plane& plane) {
    Split s;
    s.plane = plane;
    s.valid = true;
    const double* a = plane.a.data();
    const double b = plane.b;
    std::vector<Side> side(members.size());
    std::vector<std::size_t> uncertain;
    for (std::size_t i = 0; i < members.size(); ++i) {
      side[i] = QuickSide(members[i], FacetSide(members[i].region, plane.h), a, b);
      if (!side[i].certain) uncertain.push_back(i);
    }
    // Estimates are confirmed by LP (in parallel); unconfirmed ones go to
    // both sides.
    std::vector<Eigen::VectorXd> far(members.size());
    if (!uncertain.empty()) {
      const int workers = static_cast<int>(std::min<std::size_t>(lps_.size(), 1 + uncertain.size() / 64));
      internal::ParallelFor(workers, static_cast<int>(uncertain.size()), [&](int k, int tid) {
        const std::size_t i = uncertain[k];
        const int est = side[i].side;
        side[i].side = ExactSide(*lps_[tid], members[i], a, b, est, &far[i]);
        if (side[i].side == 0) (est < 0 ? side[i].right : side[i].left) = &far[i];
      });
      lp_solves_ += static_cast<long>(uncertain.size());
    }
    for (std::size_t i = 0; i < members.size(); ++i) {
      const Member& m = members[i];
      const Side& d = side[i];
      Member c;
      if (d.side <= 0 && Child(m, plane, -1, d.side == 0 && d.left ? *d.left : m.point, &c))
        s.left.push_back(std::move(c));
      if (d.side >= 0 && Child(m, plane, +1, d.side == 0 && d.right ? *d.right : m.point, &c))
        s.right.push_back(std::move(c));
    }
    return s;
  }

  static std::size_t Score(std::size_t left, std::size_t right) {  // smaller is better
    return 4 * std::max(left, right) + left + right;
  }

  // The best accepted split of a cell's members (valid false: none makes
  // progress). cell_ must hold the cell's path.
  Split BestSplit(const std::vector<Member>& members) {
    // Candidate hyperplanes: facets of the node's regions, evenly sampled;
    // the best few by the cheap classification are re-scored exactly.
    std::vector<int> cand;  // the members' distinct facets, sorted
    ++stamp_;
    for (const Member& m : members)
      for (int j = t_.region_begin[m.region]; j < t_.region_begin[m.region + 1]; ++j) {
        const int s = t_.region_halfspace[j], h = s >= 0 ? s : ~s;
        if (halfspace_stamp_[h] == stamp_) continue;
        halfspace_stamp_[h] = stamp_;
        cand.push_back(h);
      }
    std::sort(cand.begin(), cand.end());
    const int K = std::min<int>(o_.candidate_hyperplanes, static_cast<int>(cand.size()));
    std::vector<Plane> planes;
    for (int i = 0; i < K; ++i) planes.push_back(StoredPlane(cand[(static_cast<long>(i) * cand.size()) / K]));
    // Axis-aligned cuts at the median of the members' points in the cell
    // (kd-tree style): balanced where slanted facets cut many slivers.
    std::vector<double> centre(members.size());
    for (int j = 0; j < p_; ++j) {
      if (!(ub_(j) > lb_(j))) continue;
      for (std::size_t i = 0; i < members.size(); ++i) centre[i] = members[i].point(j);
      std::nth_element(centre.begin(), centre.begin() + centre.size() / 2, centre.end());
      Plane pl{-1 - j, std::vector<double>(p_, 0.0), centre[centre.size() / 2]};
      pl.a[j] = 1.0;
      planes.push_back(pl);
    }
    const std::vector<std::pair<std::size_t, std::size_t>> counts = QuickCounts(members, planes);
    std::vector<std::pair<std::size_t, int>> quick;
    for (std::size_t i = 0; i < planes.size(); ++i) {
      const auto [nl, nr] = counts[i];
      if (nl == members.size() || nr == members.size()) continue;  // no split
      quick.emplace_back(Score(nl, nr), static_cast<int>(i));
    }
    std::sort(quick.begin(), quick.end());
    Split best;
    std::size_t best_score = static_cast<std::size_t>(-1);
    for (int i = 0; i < std::min<int>(o_.exact_candidates, static_cast<int>(quick.size())); ++i) {
      Split s = Classify(members, planes[quick[i].second]);
      const std::size_t sc = Score(s.left.size(), s.right.size());
      if (sc < best_score) {
        best_score = sc;
        best = std::move(s);
      }
    }
    // Accept only splits that make real progress; otherwise the candidate
    // lists would be duplicated down the tree.
    const std::size_t n = members.size(), mx = std::max(best.left.size(), best.right.size());
    const bool progress = best.valid && mx < n && (mx <= o_.max_split_share * n || n <= 8) &&
                          best.left.size() + best.right.size() <= o_.max_split_growth * n + 1;
    if (!progress) best.valid = false;
    return best;
  }

  // Makes `code` (node index or ~leaf) the child of q's parent (none: q is
  // the root).
  static void Link(const Pending& q, int code, regions::Table& out) {
    if (q.parent >= 0) (q.side < 0 ? out.tree_left : out.tree_right)[q.parent] = code;
  }

  // cell_ := the halfspaces on the path from the root to the child `side`
  // of internal node `node` (none for the root).
  void PathOf(int node, int side, const regions::Table& out) {
    cell_.clear();
    for (; node >= 0; side = node_parent_[node].second, node = node_parent_[node].first) {
      Plane pl{-1, std::vector<double>(&out.tree_normal[static_cast<std::size_t>(node) * p_],
                                       &out.tree_normal[static_cast<std::size_t>(node + 1) * p_]),
               out.tree_offset[node]};
      cell_.push_back(SideCut(pl.a, pl.b, side));
    }
  }

  const regions::Table& t_;
  const std::vector<RegionInput>& regions_;
  const std::vector<Box>& boxes_;
  const TableBuildOptions& o_;
  const int p_;
  const Eigen::VectorXd lb_, ub_;
  std::vector<std::unique_ptr<RegionLp>> lps_;  // one per worker thread
  std::vector<int> halfspace_stamp_;              // BestSplit's distinct facets
  std::vector<int> plane_of_h_;                   // QuickCounts: halfspace -> its plane (-1: none)
  int stamp_ = 0;
  std::vector<Cut> cell_;                       // the current node's path
  long lp_solves_ = 0;
  long parallel_score_cells_ = 0;
  std::vector<std::pair<int, int>> node_parent_;  // (parent node, side) per internal node
  int depth_ = 0;
};

// Orders the table for early exit in online::Locate, using the weight points
// (the closed-loop thetas and random_weight_points seeded uniform points):
//  1. each leaf's candidates by descending hit count (stable: ties keep
//     region order), so the likeliest region is checked first;
//  2. each region's halfspaces by descending rejection count: over the
//     candidates a weight point visits before its hit (all of them on a
//     miss), how often a halfspace is violated, so that a wrong candidate is
//     rejected at its first test. Membership (all halfspaces hold) does not
//     depend on this order; only the work does.
// Returns the weight points.
std::vector<Eigen::VectorXd> OrderForEarlyExit(const TableBuildOptions& o, regions::Table& t) {
  const int p = t.parameter_dim;
  std::vector<Eigen::VectorXd> points;
  for (const Eigen::VectorXd& th : o.weight_points)
    if (th.size() == p) points.push_back(th);
  std::mt19937_64 rng(12345);
  Eigen::VectorXd th(p);
  for (int k = 0; k < o.random_weight_points; ++k) {
    for (int i = 0; i < p; ++i)
      th(i) = std::uniform_real_distribution<double>(t.domain_lb[i], t.domain_ub[i])(rng);
    points.push_back(th);
  }
  // The counts below are integers, kept per thread and summed (the same on
  // any number of threads).
  const int threads = Threads(o), n = static_cast<int>(points.size());
  std::vector<std::vector<double>> hit_count(threads, std::vector<double>(t.num_regions(), 0.0));
  internal::ParallelForChunks(threads, n, 256, [&](int k, int tid) {
    const online::LocateResult loc = online::Locate(t, points[k].data());
    if (loc.region >= 0) hit_count[tid][loc.region] += 1.0;
  });
  const std::vector<double> hits = internal::SumPerThread(hit_count);
  for (int l = 0; l < t.num_leaves(); ++l)
    std::stable_sort(t.leaf_region.begin() + t.leaf_begin[l], t.leaf_region.begin() + t.leaf_begin[l + 1],
                     [&](int a, int b) { return hits[a] > hits[b]; });

  std::vector<std::vector<double>> reject_count(threads, std::vector<double>(t.region_halfspace.size(), 0.0));
  // online::Locate's membership pass with every row of a wrong candidate
  // tested: the candidates before the hit (all on a miss) count their
  // violated rows; the first candidate with none is the hit.
  internal::ParallelForChunks(threads, n, 256, [&](int k, int tid) {
    const double* x = points[k].data();
    const std::int32_t leaf = online::LocateLeaf(t, x);
    if (leaf < 0) return;  // outside the domain
    for (std::int32_t c = t.leaf_begin[leaf]; c < t.leaf_begin[leaf + 1]; ++c) {
      const std::int32_t r = t.leaf_region[c];
      bool inside = true;
      for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j)
        if (online::SignedViolation(t, t.region_halfspace[j], x) > t.membership_tolerance) {
          reject_count[tid][j] += 1.0;
          inside = false;
        }
      if (inside) break;
    }
  });
  const std::vector<double> rejections = internal::SumPerThread(reject_count);
  std::vector<std::pair<double, std::int32_t>> entries;
  for (std::int32_t r = 0; r < t.num_regions(); ++r) {
    const std::int32_t b = t.region_begin[r], e = t.region_begin[r + 1];
    entries.clear();
    for (std::int32_t j = b; j < e; ++j) entries.emplace_back(rejections[j], t.region_halfspace[j]);
    std::stable_sort(entries.begin(), entries.end(),
                     [](const auto& x, const auto& y) { return x.first > y.first; });
    for (std::int32_t j = b; j < e; ++j) t.region_halfspace[j] = entries[j - b].second;
  }
  return points;
}

// Lead rows of every leaf entry (regions::Table::lead_halfspace). Each leaf
// gets sample points of its cell: the weight points and, for every region,
// its interior point c and c + s (v - c), s = 1/2 and 19/20, for each of its
// bounding-box vertices v (points of the region, so samples also reach the
// small cells where many regions meet, which uniform points rarely hit),
// at most kLeadSamples per leaf. For entry (leaf, region r) the rows of r
// are picked greedily: the row violated (beyond the tolerance) at most of
// the leaf's samples outside r, then the row violated at most of those not
// yet rejected, and so on, up to kMaxLeadRows rows or until no row rejects
// another sample. The first row counts only the weight points (uniform
// points also fall outside every region, where a miss screens every
// candidate), when the leaf has any outside r. A region of a sliver-filled
// leaf has tens of rows, but within the leaf's cell a few of them do the
// rejecting. Measured on the default N = 20 tables and on the test tables:
// region points alone (a first attempt) cut the worst case but made the
// mean work on uniform points worse than without lead rows; this mix does
// both.
// One leaf's samples and an entry's work arrays (one per thread).
struct LeadScratch {
  std::vector<double> x;       // the samples, component-major: x[i * n + k]
  std::vector<double> v;       // [sample] one row's value
  std::vector<std::uint64_t> violated;  // [row of r][word]: the samples the row rejects
  std::vector<std::uint64_t> rejected;  // [word]: samples in r, or rejected by a lead row
  std::vector<std::uint64_t> weights;   // [word]: the weight points
  std::vector<std::uint64_t> outside;   // [word]: samples some row of r rejects
  int n = 0, words = 0;

  // Loads the leaf's samples (indices into points; below num_weight: weight points).
  void Load(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& samples, int num_weight,
            int p) {
    n = static_cast<int>(samples.size());
    words = (n + 63) / 64;
    x.resize(static_cast<std::size_t>(p) * n);
    v.resize(n);
    weights.assign(words, 0);
    for (int k = 0; k < n; ++k) {
      for (int i = 0; i < p; ++i) x[static_cast<std::size_t>(i) * n + k] = points[samples[k]](i);
      if (samples[k] < num_weight) weights[k / 64] |= std::uint64_t{1} << (k % 64);
    }
  }
};

// The lead rows of region r among the leaf's samples in w, greedily (see
// ChooseLeadRows). A row's values a'theta_k are summed over the components
// in index order for all samples at once, the arithmetic of
// online::SignedViolation per sample.
std::vector<std::int32_t> GreedyLeadRows(const regions::Table& t, std::int32_t r, LeadScratch* w) {
  const int p = t.parameter_dim, n = w->n, W = w->words;
  const std::int32_t b = t.region_begin[r], e = t.region_begin[r + 1];
  w->violated.assign(static_cast<std::size_t>(e - b) * W, 0);
  w->rejected.assign(W, 0);
  w->outside.assign(W, 0);
  std::uint64_t* outside = w->outside.data();
  double* v = w->v.data();
  for (std::int32_t j = b; j < e; ++j) {
    const std::int32_t s = t.region_halfspace[j], h = s >= 0 ? s : ~s;
    const double* a = &t.halfspace_normal[static_cast<std::size_t>(h) * p];
    const double off = t.halfspace_offset[h];
    std::fill(v, v + n, 0.0);
    for (int i = 0; i < p; ++i) {
      const double ai = a[i];
      const double* xi = &w->x[static_cast<std::size_t>(i) * n];
      for (int k = 0; k < n; ++k) v[k] += ai * xi[k];
    }
    std::uint64_t* row = &w->violated[static_cast<std::size_t>(j - b) * W];
    for (int k = 0; k < n; ++k)
      if ((s >= 0 ? v[k] - off : off - v[k]) > t.membership_tolerance) row[k / 64] |= std::uint64_t{1} << (k % 64);
    for (int q = 0; q < W; ++q) outside[q] |= row[q];
  }
  bool weight_outside = false;
  for (int q = 0; q < W; ++q) {
    w->rejected[q] = ~outside[q];  // samples in r: nothing to reject
    weight_outside |= (outside[q] & w->weights[q]) != 0;
  }
  std::vector<std::int32_t> lead;
  while (static_cast<int>(lead.size()) < regions::kMaxLeadRows) {
    // The first row (the screen's) counts weight points only, when any is
    // outside r: it screens every candidate on a miss.
    const bool weight_only = lead.empty() && weight_outside;
    int best = -1;
    long best_count = 0;
    for (std::int32_t j = b; j < e; ++j) {
      const std::uint64_t* row = &w->violated[static_cast<std::size_t>(j - b) * W];
      long count = 0;
      for (int q = 0; q < W; ++q)
        count += __builtin_popcountll(row[q] & ~w->rejected[q] & (weight_only ? w->weights[q] : ~std::uint64_t{0}));
      if (count > best_count) best_count = count, best = j;  // first of ties: stored order
    }
    if (best < 0) break;
    lead.push_back(t.region_halfspace[best]);
    const std::uint64_t* row = &w->violated[static_cast<std::size_t>(best - b) * W];
    for (int q = 0; q < W; ++q) w->rejected[q] |= row[q];
  }
  return lead;
}

void ChooseLeadRows(const TableBuildOptions& o, const std::vector<Eigen::VectorXd>& weight_points,
                    const std::vector<Box>& boxes, regions::Table& t) {
  constexpr int kLeadSamples = 128;
  const int p = t.parameter_dim;
  std::vector<Eigen::VectorXd> points = weight_points;
  const int num_weight = static_cast<int>(points.size());
  for (std::int32_t r = 0; r < t.num_regions() && r < static_cast<std::int32_t>(boxes.size()); ++r) {
    const Box& b = boxes[r];
    if (b.interior.size() != p) continue;
    points.push_back(b.interior);
    for (const Eigen::VectorXd& v : b.vertices)
      for (double step : {0.5, 0.95}) points.push_back(b.interior + step * (v - b.interior));
  }
  // Per leaf: weight points (they also fall outside every region, where a
  // miss tests every candidate) and region points, half each when both
  // have enough, each pool evenly strided.
  std::vector<std::vector<int>> weight_in(t.num_leaves()), region_in(t.num_leaves()), in_leaf(t.num_leaves());
  std::vector<std::int32_t> leaf_of(points.size());  // in parallel, then listed in point order
  internal::ParallelForChunks(Threads(o), static_cast<int>(points.size()), 256, [&](int k, int) {
    leaf_of[k] = online::LocateLeaf(t, points[k].data());
  });
  for (int k = 0; k < static_cast<int>(points.size()); ++k)
    if (leaf_of[k] >= 0) (k < num_weight ? weight_in : region_in)[leaf_of[k]].push_back(k);
  auto take = [](const std::vector<int>& from, int n, std::vector<int>* to) {
    n = std::min<int>(n, static_cast<int>(from.size()));
    for (int i = 0; i < n; ++i) to->push_back(from[static_cast<std::size_t>(i) * from.size() / n]);
  };
  for (int f = 0; f < t.num_leaves(); ++f) {
    const int w = std::min<int>(static_cast<int>(weight_in[f].size()),
                                std::max<int>(kLeadSamples / 2, kLeadSamples - static_cast<int>(region_in[f].size())));
    take(weight_in[f], w, &in_leaf[f]);
    take(region_in[f], kLeadSamples - w, &in_leaf[f]);
  }
  // Per entry, in parallel over leaves (each leaf's entries are its own).
  std::vector<std::vector<std::int32_t>> lead(t.leaf_region.size());
  std::vector<LeadScratch> scratch(Threads(o));
  internal::ParallelFor(Threads(o), t.num_leaves(), [&](int f, int tid) {
    if (in_leaf[f].empty()) return;
    scratch[tid].Load(points, in_leaf[f], num_weight, p);
    for (std::int32_t c = t.leaf_begin[f]; c < t.leaf_begin[f + 1]; ++c)
      lead[c] = GreedyLeadRows(t, t.leaf_region[c], &scratch[tid]);
  });
  t.lead_begin.assign(1, 0);
  t.lead_halfspace.clear();
  for (const std::vector<std::int32_t>& l : lead) {
    t.lead_halfspace.insert(t.lead_halfspace.end(), l.begin(), l.end());
    t.lead_begin.push_back(static_cast<std::int32_t>(t.lead_halfspace.size()));
  }
}

// The lead rows' lower ends (regions::Table::lead_lower). Every theta
// that region r's membership test accepts and the tree sends to leaf f
// lies in
//   P' = { s_j a_j' theta <= s_j b_j + tol + e_j  (the rows j of r),
//          n_i' theta <= o_i + e_i  (f's cell: the path's cuts, sides
//          taken as n_i' theta <= o_i),
//          lb - tol <= theta <= ub + tol }
// (e_j, e_i cover the rounding of the test's and of the tree's double
// sums), so L = min c' theta over P', c = s a_h, is the lower end of lead
// row s in entry (f, r). RegionLp::Max(-c) returns a weak-duality bound,
// above the true maximum whatever the LP's rounding, so -Max is below the
// minimum. A fixed component (lb = ub) stays fixed in the LP: the accepted
// theta may leave it by tol, which moves row j by at most tol sum_fixed
// |a_ji| (added to its offset) and c' theta by at most tol sum_fixed |c_i|
// (taken off L). The result is lowered once more by a margin for the
// bound's own double arithmetic. (The bound holds for any multipliers
// mu >= 0, so an LP that started a hair outside P' still gives a valid
// end.) Each entry's LPs start from r's interior point when the cell
// holds it, else from the Chebyshev centre of P' (an LP feasible from any
// start); where that or a Max fails, the end over r alone (P' without the
// cell) stands, and kNoLowerEnd where that fails too. On the slowest
// misses of the default N = 20 tables the cell leaves a third or fewer of
// the wrong candidates that pass the screens with the ends over r alone.
class LeadEnds {
 public:
  LeadEnds(const regions::Table& t) : t_(t), p_(t.parameter_dim), tol_(t.membership_tolerance),
                                       lb_(p_), ub_(p_), M_(p_) {
    for (int i = 0; i < p_; ++i) {
      const bool free = t.domain_ub[i] > t.domain_lb[i];
      lb_(i) = t.domain_lb[i] - (free ? tol_ : 0.0);
      ub_(i) = t.domain_ub[i] + (free ? tol_ : 0.0);
      M_(i) = std::max(std::abs(t.domain_lb[i]), std::abs(t.domain_ub[i])) + tol_;
      if (!free) fixed_.push_back(i);
    }
  }
  const Eigen::VectorXd& lb() const { return lb_; }
  const Eigen::VectorXd& ub() const { return ub_; }
  // The rows of region r, as P' has them.
  void Region(std::int32_t r, RegionInput* in) const {
    const std::int32_t b0 = t_.region_begin[r], rows = t_.region_begin[r + 1] - b0;
    in->Ath.resize(rows, p_);
    in->bth.resize(rows);
    for (std::int32_t j = 0; j < rows; ++j) {
      const std::int32_t s = t_.region_halfspace[b0 + j];
      double S = 0, F = 0;
      for (int i = 0; i < p_; ++i) {
        in->Ath(j, i) = Coef(s, i);
        S += std::abs(in->Ath(j, i)) * M_(i);
      }
      for (const int i : fixed_) F += std::abs(in->Ath(j, i));
      const double b = Offset(s);
      in->bth(j) = b + tol_ + 1e-13 * (1 + std::abs(b) + S) + tol_ * F;
    }
  }
  // Leaf cells: the cuts on each leaf's path (tree_left: n' theta <= o).
  std::vector<std::vector<Cut>> Cells() const {
    std::vector<std::vector<Cut>> cells(t_.num_leaves());
    if (t_.num_nodes() == 0) return cells;
    std::vector<std::pair<std::int32_t, std::vector<Cut>>> stack{{0, {}}};
    while (!stack.empty()) {
      auto [node, path] = std::move(stack.back());
      stack.pop_back();
      const std::vector<double> a(t_.tree_normal.begin() + static_cast<std::ptrdiff_t>(node) * p_,
                                  t_.tree_normal.begin() + static_cast<std::ptrdiff_t>(node + 1) * p_);
      double S = 0;
      for (int i = 0; i < p_; ++i) S += std::abs(a[i]) * M_(i);
      const double o = t_.tree_offset[node], e = 1e-13 * (1 + std::abs(o) + S);
      const Cut left = SideCut(a, o + e, -1), right = SideCut(a, o - e, +1);
      for (const auto& [child, cut] : {std::pair{t_.tree_left[node], left}, std::pair{t_.tree_right[node], right}}) {
        std::vector<Cut> next = path;
        next.push_back(cut);
        if (child >= 0) stack.emplace_back(child, std::move(next));
        else cells[~child] = std::move(next);
      }
    }
    return cells;
  }
  // L for signed row s over the LP's loaded polytope, from start; kNoLowerEnd on failure.
  double End(RegionLp& lp, std::int32_t s, const Eigen::VectorXd& start) const {
    Eigen::VectorXd c(p_);
    double cM = 0, cF = 0;
    for (int i = 0; i < p_; ++i) {
      c(i) = Coef(s, i);
      cM += std::abs(c(i)) * M_(i);
    }
    for (const int i : fixed_) cF += std::abs(c(i));
    const double hi = lp.Max(-c, start, std::numeric_limits<double>::infinity());
    if (!std::isfinite(hi)) return regions::kNoLowerEnd;
    const double end = -hi - tol_ * cF - 1e-12 * (1 + std::abs(hi) + cM);
    return end <= Offset(s) + tol_ ? end : regions::kNoLowerEnd;  // (Table::Validate)
  }

 private:
  double Coef(std::int32_t s, int i) const {
    const std::int32_t h = s >= 0 ? s : ~s;
    return (s >= 0 ? 1.0 : -1.0) * t_.halfspace_normal[static_cast<std::size_t>(h) * p_ + i];
  }
  double Offset(std::int32_t s) const {
    return s >= 0 ? t_.halfspace_offset[s] : -t_.halfspace_offset[~s];
  }
  const regions::Table& t_;
  int p_;
  double tol_;
  Eigen::VectorXd lb_, ub_, M_;
  std::vector<int> fixed_;
};

void LeadLowerEnds(const TableBuildOptions& o, const std::vector<Box>& boxes, regions::Table& t) {
  const int p = t.parameter_dim;
  t.lead_lower.assign(t.lead_halfspace.size(), regions::kNoLowerEnd);
  if (t.lead_begin.empty()) return;
  const LeadEnds ends(t);
  std::vector<RegionLp> lps(Threads(o), RegionLp(ends.lb(), ends.ub()));
  std::vector<RegionInput> inputs(Threads(o));
  const std::vector<std::vector<Cut>> cells = ends.Cells();
  internal::ParallelFor(Threads(o), t.num_leaves(), [&](int f, int tid) {
    RegionLp& lp = lps[tid];
    Eigen::VectorXd centre;
    for (std::int32_t c = t.leaf_begin[f]; c < t.leaf_begin[f + 1]; ++c) {
      const std::int32_t k0 = t.lead_begin[c], k1 = t.lead_begin[c + 1];
      if (k0 == k1) continue;
      const std::int32_t r = t.leaf_region[c];
      ends.Region(r, &inputs[tid]);
      lp.Load(inputs[tid], cells[f]);
      const Eigen::VectorXd from =
          boxes[r].interior.size() == p ? boxes[r].interior : Eigen::VectorXd(0.5 * (ends.lb() + ends.ub()));
      // A start in P': r's interior point when the cell holds it, else the
      // Chebyshev centre.
      bool inside = boxes[r].interior.size() == p;
      for (std::size_t i = 0; i < cells[f].size() && inside; ++i)
        inside = Value(cells[f][i].a.data(), cells[f][i].b, from) <= 0;
      if (inside) centre = from;
      const bool started = inside || lp.Chebyshev(from, &centre) >= 0;  // (NaN: not finished)
      bool missing = false;
      for (std::int32_t k = k0; k < k1; ++k) {
        if (started) t.lead_lower[k] = ends.End(lp, t.lead_halfspace[k], centre);
        missing |= !(t.lead_lower[k] > regions::kNoLowerEnd);
      }
      if (!missing) continue;
      lp.Load(inputs[tid]);  // the rows left without an end: over r alone
      for (std::int32_t k = k0; k < k1; ++k)
        if (!(t.lead_lower[k] > regions::kNoLowerEnd)) t.lead_lower[k] = ends.End(lp, t.lead_halfspace[k], from);
    }
  });
}

}  // namespace

std::string TableBuildOptions::Validate() const {
  if (law_rows <= 0) return "law_rows must be positive";
  if (max_depth < 1 || max_depth > 200) return "max_depth must be in [1, 200]";
  if (candidate_hyperplanes < 1) return "candidate_hyperplanes must be positive";
  if (exact_candidates < 1) return "exact_candidates must be positive";
  if (max_leaf_entries_per_region < 1) return "max_leaf_entries_per_region must be positive";
  if (!(max_split_share > 0 && max_split_share < 1)) return "max_split_share must be in (0, 1)";
  if (!(max_split_growth >= 1 && max_split_growth <= 2)) return "max_split_growth must be in [1, 2]";
  if (random_weight_points < 0) return "random_weight_points must be >= 0";
  if (parallel_score_pairs < 1) return "parallel_score_pairs must be positive";
  if (!(membership_tolerance >= 0) || membership_tolerance > 1e-3)
    return "membership_tolerance must be in [0, 1e-3]";
  return {};
}

TableBuildSummary FillTable(const std::vector<RegionInput>& regions,
                            const std::vector<int>& g_source, bool complete,
                            const TableBuildOptions& o, regions::Table& t) {
  const auto t0 = std::chrono::steady_clock::now();
  if (auto why = o.Validate(); !why.empty()) throw std::invalid_argument("table: " + why);
  const int p = t.parameter_dim;
  const int n = t.controller.qp.num_variables;
  const int law_dim = o.full_optimiser ? n : o.law_rows;
  if (p <= 0 || law_dim > n) throw std::invalid_argument("table: bad dimensions");
  t.complete = complete;
  t.law_dim = law_dim;
  t.full_optimiser = law_dim == n;
  t.membership_tolerance = o.membership_tolerance;
  t.halfspace_normal.clear();
  t.halfspace_offset.clear();
  t.region_begin.assign(1, 0);
  t.region_halfspace.clear();
  t.region_law.clear();
  t.active_begin.assign(1, 0);
  t.active_row.clear();
  t.law_gain.clear();
  t.law_offset.clear();

  std::unordered_map<std::vector<long long>, int, KeyHash> halfspace_index, law_index;
  std::vector<double> row(p + 1), law(law_dim * (p + 1));
  for (const RegionInput& r : regions) {
    if (r.Ath.cols() != p || r.K.cols() != p || r.K.rows() < law_dim || r.k.size() != r.K.rows())
      throw std::invalid_argument("table: region dimensions do not match the table");
    for (Eigen::Index i = 0; i < r.Ath.rows(); ++i) {
      const double norm = r.Ath.row(i).norm();
      if (!(norm > 0)) continue;  // 0 <= b rows carry no information
      int sign = 1;
      for (int j = 0; j < p; ++j)
        if (std::abs(r.Ath(i, j)) > 1e-14 * norm) {
          sign = r.Ath(i, j) > 0 ? 1 : -1;
          break;
        }
      for (int j = 0; j < p; ++j) row[j] = sign * r.Ath(i, j) / norm;
      row[p] = sign * r.bth(i) / norm;
      auto key = Key(row.data(), p + 1);
      auto it = halfspace_index.find(key);
      int h;
      if (it == halfspace_index.end()) {
        h = t.num_halfspaces();
        halfspace_index.emplace(std::move(key), h);
        t.halfspace_normal.insert(t.halfspace_normal.end(), row.begin(), row.begin() + p);
        t.halfspace_offset.push_back(row[p]);
      } else {
        h = it->second;
      }
      t.region_halfspace.push_back(sign > 0 ? h : ~h);
    }
    t.region_begin.push_back(static_cast<std::int32_t>(t.region_halfspace.size()));
    // Law: rows 0..law_dim-1 of [K k].
    for (int i = 0; i < law_dim; ++i) {
      for (int j = 0; j < p; ++j) law[i * p + j] = r.K(i, j);
      law[law_dim * p + i] = r.k(i);
    }
    auto key = Key(law.data(), static_cast<int>(law.size()));
    auto it = law_index.find(key);
    int l;
    if (it == law_index.end()) {
      l = t.num_laws();
      law_index.emplace(std::move(key), l);
      t.law_gain.insert(t.law_gain.end(), law.begin(), law.begin() + law_dim * p);
      t.law_offset.insert(t.law_offset.end(), law.begin() + law_dim * p, law.end());
    } else {
      l = it->second;
    }
    t.region_law.push_back(l);
    for (int a : r.active) {
      const int code = g_source.empty() ? 2 * a : g_source.at(a);
      t.active_row.push_back(code);
    }
    t.active_begin.push_back(static_cast<std::int32_t>(t.active_row.size()));
  }

  // Tight bounding boxes of the regions (2p LPs each) for the tree.
  auto since = [](std::chrono::steady_clock::time_point a) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
  };
  TableBuildSummary s;
  const auto t_box = std::chrono::steady_clock::now();
  std::vector<Box> boxes(regions.size());
  {
    const Eigen::VectorXd lb = Eigen::Map<const Eigen::VectorXd>(t.domain_lb.data(), p);
    const Eigen::VectorXd ub = Eigen::Map<const Eigen::VectorXd>(t.domain_ub.data(), p);
    std::vector<RegionLp> lps(Threads(o), RegionLp(lb, ub));
    internal::ParallelFor(Threads(o), static_cast<int>(regions.size()), [&](int r, int tid) {
      RegionLp& lp = lps[tid];
      Box& box = boxes[r];
      box.lo = lb;
      box.hi = ub;
      box.interior = regions[r].interior.size() == p ? regions[r].interior : Eigen::VectorXd(0.5 * (lb + ub));
      lp.Load(regions[r]);
      for (int j = 0; j < p; ++j) {
        if (!(ub(j) > lb(j))) continue;  // fixed component
        const Eigen::VectorXd c = Eigen::VectorXd::Unit(p, j);
        const double hi = lp.Max(c, box.interior, std::numeric_limits<double>::infinity());
        if (std::isfinite(hi)) {
          box.hi(j) = std::min(ub(j), hi + 1e-9);  // a hair wider: conservative
          box.vertices.push_back(lp.x);
        }
        const double lo = -lp.Max(-c, box.interior, std::numeric_limits<double>::infinity());
        if (std::isfinite(lo)) {
          box.lo(j) = std::max(lb(j), lo - 1e-9);
          box.vertices.push_back(lp.x);
        }
      }
    });
  }
  s.box_seconds = since(t_box);
  if (o.progress) std::fprintf(stderr, "table: bounding boxes of %zu regions in %.1fs\n", regions.size(), s.box_seconds);
  s.lp_solves = 2L * p * static_cast<long>(regions.size());
  const auto t_tree = std::chrono::steady_clock::now();
  TreeBuilder tree(t, regions, boxes, o);
  tree.Build(t);
  s.lp_solves += tree.lp_solves();
  s.parallel_score_cells = tree.parallel_score_cells();
  s.tree_seconds = since(t_tree);
  if (o.progress)
    std::fprintf(stderr, "table: tree of %d nodes, depth %d, in %.1fs\n", t.num_nodes(), t.tree_depth, s.tree_seconds);
  const auto t_order = std::chrono::steady_clock::now();
  const std::vector<Eigen::VectorXd> weight_points = OrderForEarlyExit(o, t);
  ChooseLeadRows(o, weight_points, boxes, t);
  LeadLowerEnds(o, boxes, t);
  s.order_seconds = since(t_order);
  if (o.progress) std::fprintf(stderr, "table: candidate order and lead rows in %.1fs\n", s.order_seconds);

  s.regions = t.num_regions();
  s.laws = t.num_laws();
  s.halfspaces = t.num_halfspaces();
  s.nodes = t.num_nodes();
  s.leaves = t.num_leaves();
  s.depth = t.tree_depth;
  for (int l = 0; l < s.leaves; ++l)
    s.max_leaf_candidates = std::max(s.max_leaf_candidates, t.leaf_begin[l + 1] - t.leaf_begin[l]);
  s.mean_leaf_candidates = s.leaves ? static_cast<double>(t.leaf_region.size()) / s.leaves : 0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (auto why = t.Validate(); !why.empty())
    throw std::logic_error("table builder produced an invalid table: " + why);
  return s;
}

}  // namespace empc::offline
