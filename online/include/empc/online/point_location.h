// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Point location in an explicit-MPC table: the reference functions on the
/// table as stored (Locate, NearestCandidate, InRegion, EvaluateLaw), and
/// RegionLocator, the packed copy the explicit controller uses every sample.
///
/// online::Locate reads the table as stored: a region is a list of signed
/// indices into one shared halfspace matrix, so each test is an indirection
/// and a scattered load. RegionLocator copies, once at load, every region's
/// rows (s a_h, s b_h) contiguously, four rows per block, transposed within
/// the block (coefficient i of the four rows side by side), so that the
/// membership test of a region is a short run of 4-wide multiply-adds (in
/// double as below without the single-precision filter; with it, in float,
/// eight rows per block, see below):
///
///   block b: v = sum_i A_b[:, i] theta_i - c_b   (4 rows at once),
///   region r holds theta  <=>  every v <= membership_tolerance.
///
/// Per leaf it also keeps a screen: the first row of every candidate, four
/// candidates per block, contiguous (in double only without the
/// single-precision filter below, which has its own). Locate streams
/// through it and gives the full test only to the candidates whose first
/// row holds, with their rows prefetched a few candidates ahead: a leaf of
/// thousands of candidates costs one sequential pass plus the survivors,
/// instead of thousands of scattered region visits (the reference rejects the screened-out
/// candidates at that same row, so the answer does not change).
///
/// A candidate's screen row is its first lead row when the table has lead
/// rows (regions::Table::lead_halfspace: the rows that within this leaf's
/// cell reject most), else its first stored row (the builder puts the row
/// that rejects most often over the whole domain first). Past the leaf's
/// first four candidates (where a hit usually is), a candidate that passes
/// the screen has its other lead rows tested, from the table's halfspace
/// matrix, before its region's rows. (A packed copy of the lead rows, a
/// block per leaf entry, was as fast and tripled the locator's memory: the
/// leaves hold up to 32 entries per region.)
///
/// Same answer as online::Locate, bit for bit: the same tree, the same leaf
/// order, and the same arithmetic per row: the sum over i in index order,
/// products and sums rounded separately (the kernel is compiled with
/// -ffp-contract=off); a screen or lead row is a row of the region packed
/// like the others, so it rejects exactly where the region's own copy
/// would. A region's row count is padded to a multiple of four with rows
/// 0' theta <= inf that always hold. halfspace_tests counts rows of the
/// blocks tested (padding included) and lead rows tested.
///
/// Single-precision filter (on unless the table's magnitudes are too large
/// for floats). Locate and Contains run on a float copy of the rows, eight
/// rows per 256-bit block (twice the rows per instruction), with two
/// thresholds per row from a rigorous bound E on the float sum's error
/// (point_location.cc, FilterRow): a row whose float value is below b + tol
/// - E holds for the double test too, one above b + tol + E fails for it
/// too, and a row in between (theta within E, ~1e-6 relative, of the row's
/// boundary) is re-tested in double exactly as above (exact_rechecks
/// counts them). The float sums run in coordinates centred on the domain
/// box, so E scales with the box's half-widths, and a fixed component (lb
/// = ub) adds nothing: its two domain rows, in every region of a table
/// with a held reference, are decided in float. So the filter changes the
/// work, never the answer. The
/// screens hold every lead row of a candidate, a block per lead row and
/// group of eight candidates, read while a lane still passes; the first
/// group is screened by its first row only.
///
/// With the filter, no double copy of the rows or screens is kept (they
/// were 40 % of the locator's memory). Nearest (the fallback's warm start)
/// must still find the reference's candidate: the smallest largest double
/// violation. It works on bounds from the float rows, d~ - rho + tol <= v
/// <= d~ - alpha + tol (FilterRow's thresholds). A candidate is skipped
/// when its screen row's lower bound already reaches the best so far
/// (ScreenLowerF), and dropped once one of its rows' does (MaxLowerF);
/// otherwise its maximum lies among the rows whose upper bound reaches the
/// largest lower bound, which are evaluated in double from the table
/// (UpperReachesF). Skipping or dropping on a lower bound is as safe as on
/// the value, so the answer is the reference's. Outside the domain box,
/// where the float bound does not hold, and for MaxViolation (a
/// diagnostic), the table's rows are read as the reference reads them.
///
/// Setup allocates; everything else is noexcept and allocation-free.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "empc/regions/table.h"

namespace empc::online {

/// Work counted by one point location (stable on a noisy machine).
struct LocateResult {
  std::int32_t region = -1;   ///< region containing theta, -1: none
  std::int32_t law = -1;      ///< its law
  std::int32_t leaf = -1;     ///< leaf reached
  std::int32_t nearest = -1;  ///< on a miss: NearestCandidate (set by ExplicitController)
  int nodes_visited = 0;
  int halfspace_tests = 0;
  /// Rows the single-precision filter could not decide, re-tested in double
  /// (RegionLocator only).
  int exact_rechecks = 0;
};

/// Descends the tree and checks the leaf's candidates exactly, in leaf order:
/// the first candidate whose halfspaces all hold (within the table's
/// membership tolerance) is the region; none (or theta outside the domain)
/// is a miss. Does not fill `nearest`.
LocateResult Locate(const regions::Table& table, const double* theta) noexcept;

/// The leaf Locate(table, theta) reaches (the tree alone, no candidate
/// tested); -1 when theta is outside the domain.
std::int32_t LocateLeaf(const regions::Table& table, const double* theta) noexcept;

/// On a miss: the candidate of `leaf` with the smallest largest violation at
/// theta (-1 for an invalid or empty leaf), the fallback QP's warm start.
/// Adds the halfspaces it tested to *tests when tests is not null.
std::int32_t NearestCandidate(const regions::Table& table, std::int32_t leaf,
                              const double* theta, int* tests) noexcept;

/// s (a_h' theta - b_h) for the signed halfspace index s of the table
/// (s >= 0: +h, s < 0: -h with h = ~s); > 0 means violated.
double SignedViolation(const regions::Table& table, std::int32_t s, const double* theta) noexcept;

/// theta lies in the table's domain box (within the membership tolerance).
bool InDomain(const regions::Table& table, const double* theta) noexcept;

/// True when theta satisfies every halfspace of region r (and the domain).
bool InRegion(const regions::Table& table, std::int32_t r, const double* theta) noexcept;

/// out (law_dim) = G_law theta + g_law.
void EvaluateLaw(const regions::Table& table, std::int32_t law, const double* theta,
                 double* out) noexcept;

/// The packed copy of a table's regions (see the file comment): what the
/// explicit controller locates theta with.
class RegionLocator {
 public:
  /// Packs the regions of t, which must be valid (Table::Validate() == "")
  /// and outlive the locator. `filter` false: no single-precision filter
  /// (the double blocks and one-row double screens instead of the float
  /// ones with all lead rows: slower lookups, 73-87 % of the memory on the
  /// default tables; the answers are the same either way).
  void Setup(const regions::Table& t, bool filter = true);
  bool ready() const { return table_ != nullptr; }

  /// As online::Locate(table, theta) (nearest is not filled): the same
  /// region whatever `region_change` says, which only sets the work. A
  /// stateless lookup's region is usually the leaf's first candidate (the
  /// leaf order is by hit frequency), so that candidate is tested first,
  /// before any screen (with the float filter), and the first group of
  /// candidates is screened by its first row only. The controller's lookups after theta
  /// left its region (region_change = true) land further down the leaf
  /// (position ~24 on average in paper-case2/3's large leaves), so there
  /// the first group is screened by all its lead rows too, as the later
  /// batches are: fewer wrong candidates get a full test of rows that are
  /// not in cache.
  LocateResult Locate(const double* theta, bool region_change = false) const noexcept;

  /// As online::NearestCandidate(table, leaf, theta, tests) (same region;
  /// *tests counts the packed rows read, padding included).
  std::int32_t Nearest(std::int32_t leaf, const double* theta, int* tests) const noexcept;

  /// All rows of region r hold at theta, and theta is in the domain.
  bool Contains(std::int32_t r, const double* theta) const noexcept;

  /// A ball around a point of region r in which every point is in r by
  /// the same test as Contains (the rows within the tolerance, the domain
  /// box, fixed components lb = ub held equal): the closed loop's
  /// certificate that the next sample is still in the previous region.
  struct InteriorBall {
    std::int32_t region = -1;  // -1: no ball
    double radius2 = -1;       // squared radius (0: theta itself only)
    static constexpr int kMaxDim = 64;
    double center[kMaxDim];    // theta where it was made (p values)
  };

  /// Contains(r, theta); when true, also makes *ball (center theta) from
  /// the row values and the domain box, in the metric |W^-1 d|_2 with
  /// W = diag(domain half-widths) over the free components:
  ///   rho = min(min_h q_h / |W a_h|,  distance to the box)
  /// with q_h a row's certified room: alpha_h - d_h for a row the float
  /// filter accepts for sure (float value d_h, threshold alpha_h), else
  /// tol - v_h - 2 delta (double value v_h, delta its rounding bound over
  /// the box; see .cc). Every theta' with |W^-1 (theta' - theta)| < rho
  /// passes Contains(r, .). No ball (radius2 = -1) when the locator has
  /// none (p > kMaxDim, or a domain too large for the rounding bound).
  bool ContainsWithBall(std::int32_t r, const double* theta, InteriorBall* ball) const noexcept;

  /// theta is inside ball, one this locator made (and so in ball.region
  /// by Contains).
  bool InBall(const InteriorBall& ball, const double* theta) const noexcept;

  /// max over the rows of r of s (a_h' theta - b_h); *argmax = the signed
  /// halfspace index of the first row attaining it (stored order).
  double MaxViolation(std::int32_t r, const double* theta, std::int32_t* argmax) const noexcept;

  /// Runs, into scratch, the lookups the next sample near theta may need
  /// (ContainsWithBall on `region`, the controller's previous one, -1:
  /// none; Locate as after a region change), then reads the screens and
  /// first blocks of the leaf's first kWarmCandidates candidates: their
  /// code and memory into the caches and the TLB. Changes nothing. For a
  /// real-time loop whose caches other work evicts between samples:
  /// called while the sample is awaited, it takes those first touches off
  /// the sample's latency.
  void Warm(const double* theta, std::int32_t region) const noexcept;
  static constexpr int kWarmCandidates = 64;

  /// Bytes of the packed copy.
  std::size_t bytes() const;

  /// Whether Locate and Contains use the single-precision filter (off when
  /// the table's magnitudes are too large for floats, or p > kMaxFilterDim).
  bool filtered() const { return filter_; }
  static constexpr int kMaxFilterDim = 64;

 private:
  // Region r's packed blocks and their count.
  const double* RegionRows(std::int32_t r) const {
    return blocks_.data() + static_cast<std::size_t>(block_begin_[r]) * stride_;
  }
  int RegionBlocks(std::int32_t r) const { return block_begin_[r + 1] - block_begin_[r]; }
  // Writes the signed halfspace s of t into lane `lane` of the block at blk.
  void PackRow(const regions::Table& t, std::int32_t s, double* blk, int lane) const;
  // Prefetches the first `blocks` blocks of region r (read by a test next).
  void PrefetchRegion(std::int32_t r, int blocks) const noexcept;
  // The single-precision filter: its blocks, one row's lane, the lookup.
  void SetupFilter(const regions::Table& t, bool wanted);
  void SetupDoubleBlocks(const regions::Table& t);   // (without the filter only)
  void SetupDoubleScreens(const regions::Table& t);  // (without the filter only)
  void SetupBalls(const regions::Table& t);
  // (With lam: also the float threshold below which the row's float sum
  // shows theta under the row's lower end `lower`, Table::lead_lower; -inf
  // when there is none.)
  bool FilterRow(const regions::Table& t, std::int32_t s, float* blk, int lane,
                 double lower = regions::kNoLowerEnd, float* lam = nullptr) const;
  bool HoldsFiltered(std::int32_t r, const double* theta, const float* thf,
                     LocateResult* res) const noexcept;
  bool HoldsBall(std::int32_t r, const double* theta, const float* thf, double* rho) const noexcept;
  LocateResult LocateFiltered(const double* theta, LocateResult res, bool region_change) const noexcept;
  void PrefetchFiltered(std::int32_t r) const noexcept;
  double MaxViolationBelowF(std::int32_t r, const double* theta, const float* thf, double bound,
                            int* tests) const noexcept;
  bool InBox(const double* theta) const noexcept;  // InDomain, branch-free
  // The largest |theta_i| InBox lets through (the float bound's M_i).
  double BoxMagnitude(int i) const { return std::max(std::abs(box_lo_[i]), std::abs(box_hi_[i])); }
  void ToFloat(const double* theta, float* thf) const noexcept;  // p floats

  const regions::Table* table_ = nullptr;
  int p_ = 0;
  // The interior balls (SetupBalls): whether there are any; 1 / |W a_h| per
  // row, as the float blocks' lanes (filter) or the double blocks' (else);
  // the metric's 1 / w_i (0 on fixed components, lb = ub); the rounding
  // bound 2 delta; the fixed components.
  bool balls_ = false;
  std::vector<float> fball_inv_norm_;
  std::vector<double> ball_inv_norm_;
  std::vector<double> ball_scale_;
  double ball_rounding_ = 0;
  std::vector<int> fixed_;
  std::vector<double> box_lo_, box_hi_;  // domain bounds -/+ the tolerance (InBox)
  int stride_ = 0;  // doubles per block: 4 p coefficients + 4 offsets
  std::vector<std::int32_t> block_begin_;  // R + 1, in blocks
  std::vector<double> blocks_;             // blocks x stride_
  std::vector<std::int32_t> row_index_;    // blocks x 4 signed indices (padding: kPadRow)
  // Without the filter only (with it, the float screens serve Locate and
  // Nearest):
  std::vector<std::int32_t> screen_begin_;  // leaves + 1, in blocks
  std::vector<double> screens_;             // per leaf: its candidates' first rows, 4 per block
  // The filter: 8 rows per block (p coefficients, alpha, rho), see the .cc.
  bool filter_ = false;
  int fstride_ = 0;                          // floats per block: 8 (p + 2)
  std::vector<double> fcentre_, fhalf_;      // the float coordinates' origin c, |theta - c| <= fhalf_
  std::vector<std::int32_t> fblock_begin_;   // R + 1, in 8-row blocks
  std::vector<float> fblocks_;
  std::vector<std::int32_t> fscreen_begin_;  // leaves + 1
  int screen_depth_ = 1;                     // screen blocks per group of 8 (lead rows per entry)
  // Per leaf and group of 8 candidates: screen_depth_ blocks, laid out as
  // the region blocks but with alpha's slot holding the lanes' lower-end
  // thresholds (FilterRow's lam, -inf: none): a lane whose float sum is
  // below its own fails too.
  std::vector<float> fscreens_;
};

}  // namespace empc::online
