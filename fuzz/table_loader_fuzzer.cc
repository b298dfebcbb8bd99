// SPDX-License-Identifier: MIT
// libFuzzer target for the table loader (issue 5): corrupted, truncated,
// wrong-version or foreign bytes must give a regions::TableFileError, never
// a crash, a sanitizer report or another exception; a table that loads must
// be safe to evaluate (point location, law evaluation, controller set-up),
// and the packed lookup (float filter on and off), the nearest candidate
// on a miss and the interior balls must agree with the reference on it
// (the packed lookup with the filter wherever the table's lower ends hold,
// LowerEndsHold below).
//
// Each input is fed
//   1. whole to DeserializeTable (header, version, checksum, payload), and
//   2. as a bare payload to DeserializePayload for every archive kind, so
//      that mutations reach the Boost archives past the checksum. An input
//      that starts with a table header contributes the bytes after it.
// Build: scripts/fuzz.sh (clang, -fsanitize=fuzzer,address,undefined).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "empc/online/explicit_controller.h"
#include "empc/regions/table_io.h"

namespace {

namespace regions = empc::regions;
namespace online = empc::online;

constexpr std::size_t kHeaderSize = 32;
constexpr char kMagic[8] = {'E', 'M', 'P', 'C', 'T', 'B', 'L', '\0'};

[[noreturn]] void Bug(const char* stage, const char* what) {
  std::fprintf(stderr, "table_loader_fuzzer: %s threw a non-TableFileError: %s\n", stage, what);
  std::abort();
}

// The lead rows' lower ends are a claim that Validate cannot check (the
// builder proves them by LP): every theta a region accepts in a leaf is at
// or above the ends of its entry there. The packed lookup rejects below an
// end, the reference does not look at them, so the two must agree wherever
// the claim holds at theta; where a mutated file breaks it, the packed
// lookup may pass over the region that holds theta (a miss, and the exact
// fallback QP), which is the documented consequence, not a bug. True when
// every entry of leaf whose region accepts theta has theta above each of
// its ends, with a margin for the double sum's rounding.
bool LowerEndsHold(const regions::Table& t, std::int32_t leaf, const double* theta) {
  if (leaf < 0 || t.lead_lower.empty()) return true;
  const std::size_t p = static_cast<std::size_t>(t.parameter_dim);
  for (std::int32_t c = t.leaf_begin[leaf]; c < t.leaf_begin[leaf + 1]; ++c) {
    if (!online::InRegion(t, t.leaf_region[c], theta)) continue;
    for (std::int32_t k = t.lead_begin[c]; k < t.lead_begin[c + 1]; ++k) {
      const std::int32_t s = t.lead_halfspace[k], h = s >= 0 ? s : ~s;
      double v = 0, mag = 0;
      for (std::size_t i = 0; i < p; ++i) {
        const double a = (s >= 0 ? 1 : -1) * t.halfspace_normal[static_cast<std::size_t>(h) * p + i];
        v += a * theta[i];
        mag += std::abs(a * theta[i]);
      }
      if (!(v >= t.lead_lower[k] + 1e-12 * (1 + mag))) return false;
    }
  }
  return true;
}

// A loaded table has passed Validate(): everything below must be safe.
void Exercise(const regions::Table& t) {
  const std::size_t p = static_cast<std::size_t>(t.parameter_dim);
  std::vector<double> theta(p), law(static_cast<std::size_t>(t.law_dim));
  // The packed locator (with its float filter where the magnitudes allow
  // it, and without) must find what the reference finds.
  online::RegionLocator packed, exact;
  packed.Setup(t);
  exact.Setup(t, false);
  // Centre, both corners, just outside the box, and a few points mixing the
  // bounds per coordinate (deterministic).
  for (int k = 0; k < 8; ++k) {
    for (std::size_t i = 0; i < p; ++i) {
      const double lb = t.domain_lb[i], ub = t.domain_ub[i], mid = 0.5 * lb + 0.5 * ub;
      switch (k) {
        case 0: theta[i] = mid; break;
        case 1: theta[i] = lb; break;
        case 2: theta[i] = ub; break;
        case 3: theta[i] = ub + 1.0; break;
        default: theta[i] = ((i * 2654435761u + k) >> 3) & 1 ? 0.75 * lb + 0.25 * ub
                                                               : 0.25 * lb + 0.75 * ub;
      }
    }
    const online::LocateResult loc = online::Locate(t, theta.data());
    if (loc.region >= t.num_regions() || loc.law >= t.num_laws() || loc.leaf >= t.num_leaves())
      std::abort();
    if (loc.law >= 0) online::EvaluateLaw(t, loc.law, theta.data(), law.data());
    const online::LocateResult a = packed.Locate(theta.data()), b = exact.Locate(theta.data());
    // (and as after a region change: the first group screened by all lead rows)
    const online::LocateResult c = packed.Locate(theta.data(), true), d = exact.Locate(theta.data(), true);
    // (warming reads around theta and the region found: must stay in bounds)
    packed.Warm(theta.data(), loc.region);
    exact.Warm(theta.data(), loc.region);
    // (the double blocks use no lower ends: always the reference's)
    const bool packed_agrees = (a.region == loc.region && c.region == loc.region) ||
                               !LowerEndsHold(t, loc.leaf, theta.data());
    if (!packed_agrees || a.leaf != loc.leaf || b.region != loc.region || b.leaf != loc.leaf ||
        c.leaf != loc.leaf || d.region != loc.region || d.leaf != loc.leaf) {
      std::fprintf(stderr, "table_loader_fuzzer: packed lookup disagrees with the reference\n");
      std::abort();
    }
    // On a miss, the fallback's warm start (the float screens' lower bounds
    // with the filter, the double screens without, every candidate outside
    // the box) must be the reference's nearest candidate.
    if (loc.region < 0 && loc.leaf >= 0) {
      const std::int32_t near = online::NearestCandidate(t, loc.leaf, theta.data(), nullptr);
      if (packed.Nearest(loc.leaf, theta.data(), nullptr) != near ||
          exact.Nearest(loc.leaf, theta.data(), nullptr) != near) {
        std::fprintf(stderr, "table_loader_fuzzer: Nearest disagrees with the reference\n");
        std::abort();
      }
    }
    // The interior ball of the region found (or of the leaf's first
    // candidate): the same answer as Contains, and the points at 0.999 of
    // its radius along each free axis (metric: the domain's half-widths)
    // in the region by the reference test.
    std::int32_t r = loc.region;
    if (r < 0 && loc.leaf >= 0 && t.leaf_begin[loc.leaf + 1] > t.leaf_begin[loc.leaf])
      r = t.leaf_region[t.leaf_begin[loc.leaf]];
    if (r < 0) continue;
    online::RegionLocator::InteriorBall ball;
    const bool in = packed.ContainsWithBall(r, theta.data(), &ball);
    if (in != packed.Contains(r, theta.data()) || in != online::InRegion(t, r, theta.data())) {
      std::fprintf(stderr, "table_loader_fuzzer: ContainsWithBall disagrees with Contains\n");
      std::abort();
    }
    if (!(ball.radius2 > 0)) continue;
    std::vector<double> q = theta;
    for (std::size_t i = 0; i < p; ++i) {
      const double w = (t.domain_ub[i] - t.domain_lb[i]) / 2;
      if (!(w > 0)) continue;
      for (const double sg : {-1.0, 1.0}) {
        q[i] = theta[i] + sg * 0.999 * std::sqrt(ball.radius2) * w;
        if (packed.InBall(ball, q.data()) && !online::InRegion(t, r, q.data())) {
          std::fprintf(stderr, "table_loader_fuzzer: a point of an interior ball is outside it\n");
          std::abort();
        }
      }
      q[i] = theta[i];
    }
  }
  online::ExplicitController controller;
  std::string why;
  if (controller.Setup(t, {}, &why)) controller.Warm();  // (no previous region yet)
}

void TryTable(const std::string& bytes) {
  try {
    const regions::Table t = regions::DeserializeTable(bytes, "fuzz");
    Exercise(t);
  } catch (const regions::TableFileError&) {
  } catch (const std::exception& e) {
    Bug("DeserializeTable", e.what());
  } catch (...) {
    Bug("DeserializeTable", "(not a std::exception)");
  }
}

void TryPayload(const std::string& payload, regions::ArchiveKind kind, std::uint32_t version) {
  try {
    const regions::Table t = regions::DeserializePayload(payload, kind, version);
    Exercise(t);
  } catch (const regions::TableFileError&) {
  } catch (const std::exception& e) {
    Bug("DeserializePayload", e.what());
  } catch (...) {
    Bug("DeserializePayload", "(not a std::exception)");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  TryTable(bytes);
  std::string payload = bytes;
  std::uint32_t version = regions::kTableFormatVersion;
  if (size >= kHeaderSize && std::memcmp(data, kMagic, sizeof kMagic) == 0) {
    payload = bytes.substr(kHeaderSize);
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(data[8 + i]) << (8 * i);
    if (v >= 1 && v <= regions::kTableFormatVersion) version = v;
  }
  for (auto kind : {regions::ArchiveKind::kBinary, regions::ArchiveKind::kXml,
                    regions::ArchiveKind::kText})
    TryPayload(payload, kind, version);
  return 0;
}
