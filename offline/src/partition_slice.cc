// SPDX-License-Identifier: MIT
// GCC at -O1 (the sanitizer build) reports a false -Wmaybe-uninitialized in
// std::pair inlined from CGAL's static filter (Epic_converter); the state of
// the warning is taken where <utility> is first parsed, hence before every
// include.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "empc/offline/partition_slice.h"

#include <CGAL/Exact_predicates_exact_constructions_kernel.h>


#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace empc::offline {
namespace {

using K = CGAL::Exact_predicates_exact_constructions_kernel;
using FT = K::FT;
using Line = K::Line_2;
using Point = K::Point_2;

// Lines are a x + b y + c = 0 with the inside on the non-positive side.
// A vertex carries the line of the edge that leaves it (counter-clockwise).
struct Vertex {
  Point p;
  Line edge;
};

// Intersection of two non-parallel lines (Cramer's rule on the input
// coefficients: one level of exact construction, never a chain).
Point Meet(const Line& l1, const Line& l2) {
  const FT det = l1.a() * l2.b() - l2.a() * l1.b();
  return Point((l1.b() * l2.c() - l2.b() * l1.c()) / det, (l2.a() * l1.c() - l1.a() * l2.c()) / det);
}

// Clips the convex polygon `poly` by the halfplane h(p) <= 0 (Sutherland-
// Hodgman on a convex polygon; vertices on the line count as inside).
void Clip(std::vector<Vertex>& poly, const Line& h, std::vector<Vertex>& out) {
  const std::size_t n = poly.size();
  std::vector<CGAL::Oriented_side> side(n);
  bool any_out = false, any_in = false;
  for (std::size_t i = 0; i < n; ++i) {
    side[i] = h.oriented_side(poly[i].p);
    (side[i] == CGAL::ON_POSITIVE_SIDE ? any_out : any_in) = true;
  }
  if (!any_out) return;
  out.clear();
  if (!any_in) {
    poly.clear();
    return;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + 1) % n;
    const bool in_i = side[i] != CGAL::ON_POSITIVE_SIDE, in_j = side[j] != CGAL::ON_POSITIVE_SIDE;
    if (in_i) {
      out.push_back(poly[i]);
      if (!in_j) {
        // Leaving: the polygon continues along h from the exit point.
        if (side[i] == CGAL::ON_ORIENTED_BOUNDARY) out.back().edge = h;
        else out.push_back({Meet(poly[i].edge, h), h});
      }
    } else if (in_j && side[j] != CGAL::ON_ORIENTED_BOUNDARY) {
      // Entering strictly inside: the entry point continues along edge i.
      out.push_back({Meet(poly[i].edge, h), poly[i].edge});
    }
  }
  poly.swap(out);
}

}  // namespace

int ConstantLawRows(const regions::Table& t, int law) {
  const int p = t.parameter_dim;
  int rows = 0;
  for (int r = 0; r < t.law_dim; ++r) {
    const double* g = t.law_gain.data() + (static_cast<std::size_t>(law) * t.law_dim + r) * p;
    double m = 0;
    for (int k = 0; k < p; ++k) m = std::max(m, std::abs(g[k]));
    rows += m <= kConstantLawTolerance;
  }
  return rows;
}

std::vector<std::string> ParameterNames(const regions::Table& t) {
  if (t.is_mpc && t.parameter_dim == 10)
    return {"dpsi", "dphi", "dpsidot", "dphidot", "domega_m", "domega_t",
            "sigma_psi", "sigma_phi", "r_psi", "r_phi"};
  std::vector<std::string> names;
  for (int i = 0; i < t.parameter_dim; ++i) names.push_back("theta" + std::to_string(i));
  return names;
}

PartitionSlice SlicePartition(const regions::Table& t, int dx, int dy, const std::vector<double>& at) {
  const int p = t.parameter_dim;
  if (dx < 0 || dx >= p || dy < 0 || dy >= p)
    throw std::invalid_argument("slice dimensions must be in [0, " + std::to_string(p - 1) + "]");
  if (dx == dy) throw std::invalid_argument("slice dimensions must differ");
  for (int d : {dx, dy})
    if (!(t.domain_lb[d] < t.domain_ub[d]))
      throw std::invalid_argument("component " + std::to_string(d) +
                                  " is held fixed in the table's domain (lower = upper)");
  if (static_cast<int>(at.size()) != p)
    throw std::invalid_argument("section point needs " + std::to_string(p) + " components, got " +
                                std::to_string(at.size()));
  for (int k = 0; k < p; ++k) {
    if (!std::isfinite(at[k])) throw std::invalid_argument("section point is not finite");
    if (k != dx && k != dy && (at[k] < t.domain_lb[k] || at[k] > t.domain_ub[k]))
      throw std::invalid_argument("section point component " + std::to_string(k) + " = " +
                                  std::to_string(at[k]) + " lies outside the domain [" +
                                  std::to_string(t.domain_lb[k]) + ", " +
                                  std::to_string(t.domain_ub[k]) + "]");
  }
  PartitionSlice s;
  s.dim_x = dx;
  s.dim_y = dy;
  s.at = at;
  s.x_min = t.domain_lb[dx];
  s.x_max = t.domain_ub[dx];
  s.y_min = t.domain_lb[dy];
  s.y_max = t.domain_ub[dy];
  s.law_rows = t.law_dim;

  // Every stored halfspace a'theta <= b restricted to the section, in exact
  // arithmetic: a_dx x + a_dy y - (b - sum_k a_k at_k) <= 0. flat[h] marks a
  // halfspace that does not depend on (x, y); its sign is then constant.
  const int H = t.num_halfspaces();
  std::vector<Line> line(H);
  std::vector<int> flat_sign(H, 0);  // sign of c
  std::vector<char> flat(H, 0);
  for (int h = 0; h < H; ++h) {
    const double* a = t.halfspace_normal.data() + static_cast<std::size_t>(h) * p;
    FT c = -FT(t.halfspace_offset[h]);
    for (int k = 0; k < p; ++k)
      if (k != dx && k != dy && a[k] != 0) c += FT(a[k]) * FT(at[k]);
    if (a[dx] == 0 && a[dy] == 0) {
      flat[h] = 1;
      flat_sign[h] = static_cast<int>(CGAL::sign(c));  // the halfspace holds on the section iff c <= 0
    } else {
      line[h] = Line(FT(a[dx]), FT(a[dy]), c);
    }
  }

  const Line box[4] = {Line(FT(0), FT(-1), FT(s.y_min)), Line(FT(1), FT(0), FT(-s.x_max)),
                       Line(FT(0), FT(1), FT(-s.y_max)), Line(FT(-1), FT(0), FT(s.x_min))};
  const Point corner[4] = {Point(s.x_min, s.y_min), Point(s.x_max, s.y_min),
                           Point(s.x_max, s.y_max), Point(s.x_min, s.y_max)};
  std::vector<Vertex> poly, scratch;
  for (int r = 0; r < t.num_regions(); ++r) {
    poly.clear();
    for (int i = 0; i < 4; ++i) poly.push_back({corner[i], box[i]});
    for (int j = t.region_begin[r]; j < t.region_begin[r + 1] && !poly.empty(); ++j) {
      const int code = t.region_halfspace[j];
      const bool negate = code < 0;
      const int h = negate ? ~code : code;
      if (flat[h]) {
        // s c <= 0 must hold (s = -1 flips the halfspace).
        if ((negate ? -flat_sign[h] : flat_sign[h]) > 0) poly.clear();
        continue;
      }
      Clip(poly, negate ? line[h].opposite() : line[h], scratch);
    }
    if (poly.size() < 3) continue;
    FT twice_area = 0;
    for (std::size_t i = 0; i < poly.size(); ++i) {
      const Point& a = poly[i].p;
      const Point& b = poly[(i + 1) % poly.size()].p;
      twice_area += a.x() * b.y() - b.x() * a.y();
    }
    if (CGAL::sign(twice_area) != CGAL::POSITIVE) continue;  // a segment or a point
    SlicePolygon sp;
    sp.region = r;
    sp.law = t.region_law[r];
    sp.constant_rows = ConstantLawRows(t, sp.law);
    sp.area = CGAL::to_double(twice_area) / 2;
    for (const Vertex& v : poly) sp.vertices.push_back({CGAL::to_double(v.p.x()), CGAL::to_double(v.p.y())});
    s.covered_area += sp.area;
    s.polygons.push_back(std::move(sp));
  }
  return s;
}

}  // namespace empc::offline
