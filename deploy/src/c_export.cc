// SPDX-License-Identifier: MIT
#include "empc/deploy/c_export.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace empc::deploy {
namespace {

// Shortest literal that the C compiler reads back as exactly this value:
// the fewest significant digits (up to 17 for a double, 9 for a float, which
// always round-trip) whose decimal parses back to the same bits. A float is
// rounded to float first and gets an 'f' suffix. A '.' is always present so
// that the literal is floating (keeps -0.0 and makes "1f" impossible).
std::string RealLiteral(double v, bool single) {
  char buf[64];
  if (single) {
    if (std::abs(v) > std::numeric_limits<float>::max())
      throw std::invalid_argument("value " + std::to_string(v) + " does not fit a float");
    const float f = static_cast<float>(v);
    for (int digits = 6; digits <= 9; ++digits) {
      std::snprintf(buf, sizeof buf, "%.*g", digits, static_cast<double>(f));
      if (std::strtof(buf, nullptr) == f) break;
    }
  } else {
    for (int digits = 15; digits <= 17; ++digits) {
      std::snprintf(buf, sizeof buf, "%.*g", digits, v);
      if (std::strtod(buf, nullptr) == v) break;
    }
  }
  std::string s = buf;
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  if (single) s += "f";
  return s;
}

// Smallest standard integer type that holds every value of `v`.
const char* IndexType(const std::vector<std::int32_t>& v) {
  if (v.empty()) return "int16_t";
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  if (*lo >= -32768 && *hi <= 32767) return "int16_t";
  return "int32_t";
}

class Writer {
 public:
  Writer(std::string prefix, bool single) : p_(std::move(prefix)), single_(single) {}

  void Reals(std::ostringstream& o, const std::string& name, const std::vector<double>& v,
             bool is_static = true) const {
    o << (is_static ? "static " : "") << "const " << p_ << "_real " << p_ << "_" << name << "["
      << std::max<std::size_t>(v.size(), 1) << "] = {";
    if (v.empty()) o << "0";  // C forbids empty arrays; the count says 0
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i) o << ",";
      o << (i % 6 == 0 ? "\n  " : " ") << RealLiteral(v[i], single_);
    }
    o << "\n};\n";
  }

  void Ints(std::ostringstream& o, const std::string& name, const std::vector<std::int32_t>& v) const {
    o << "static const " << IndexType(v) << " " << p_ << "_" << name << "["
      << std::max<std::size_t>(v.size(), 1) << "] = {";
    if (v.empty()) o << "0";
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i) o << ",";
      o << (i % 12 == 0 ? "\n  " : " ") << v[i];
    }
    o << "\n};\n";
  }

 private:
  std::string p_;
  bool single_;
};

std::string Upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// One-line, comment-safe description of a free-text field.
std::string CommentSafe(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r' || !std::isprint(static_cast<unsigned char>(c))) c = ' ';
  for (std::size_t i; (i = s.find("*/")) != std::string::npos;) s.replace(i, 2, "* /");
  if (s.size() > 200) s = s.substr(0, 200) + "...";
  return s;
}

bool HasController(const regions::Table& t) {
  const regions::ControllerData& d = t.controller;
  return t.is_mpc && d.num_states > 0 && d.num_outputs > 0 && d.num_inputs > 0 &&
         t.parameter_dim == d.parameter_dim() && t.law_dim >= d.num_inputs &&
         d.x_e.size() == static_cast<std::size_t>(d.num_states) &&
         d.u_e.size() == static_cast<std::size_t>(d.num_inputs) &&
         d.u_min.size() == d.u_e.size() && d.u_max.size() == d.u_e.size() &&
         d.y_e.size() == static_cast<std::size_t>(d.num_outputs) &&
         d.sigma0.size() == d.y_e.size() && std::isfinite(d.sampling_time) &&
         d.sampling_time > 0;
}

}  // namespace

bool IsCIdentifier(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  if (!(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
}

CExport ExportC(const regions::Table& t, const CExportOptions& opt) {
  if (!IsCIdentifier(opt.prefix))
    throw std::invalid_argument("prefix '" + opt.prefix + "' is not a C identifier");
  if (auto why = t.Validate(); !why.empty()) throw std::invalid_argument("table: " + why);
  const bool single = opt.single_precision;
  const double tol = single && opt.float_tolerance > 0 ? opt.float_tolerance : t.membership_tolerance;
  const std::string& P = opt.prefix;
  const std::string U = Upper(P);
  const std::string real = single ? "float" : "double";
  const bool ctl = HasController(t);
  const regions::ControllerData& d = t.controller;
  Writer w(P, single);

  CExport out;
  out.header_name = P + ".h";
  out.source_name = P + ".c";

  // ---- header ------------------------------------------------------------------
  std::ostringstream h;
  h << "/* " << out.header_name << ": explicit MPC table exported by empc export (C99, no dependencies).\n"
    << " * Table: scenario '" << CommentSafe(t.scenario) << "', built by " << CommentSafe(t.tool_version)
    << ", " << t.num_regions() << " regions, " << t.num_laws() << " laws, "
    << t.num_halfspaces() << " halfspaces, " << t.num_nodes() << " tree nodes.\n"
    << " * Generated file: do not edit. */\n"
    << "#ifndef " << U << "_H\n#define " << U << "_H\n\n"
    << "#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n"
    << "typedef " << real << " " << P << "_real;\n\n"
    << "#define " << U << "_PARAMETER_DIM " << t.parameter_dim << "  /* theta */\n"
    << "#define " << U << "_OUTPUT_DIM " << t.law_dim << "  /* law rows: "
    << (t.full_optimiser ? "full optimiser z" : "first move du_0") << " */\n"
    << "#define " << U << "_NUM_REGIONS " << t.num_regions() << "\n"
    << "#define " << U << "_COMPLETE " << (t.complete ? 1 : 0)
    << "  /* 1: every feasible theta of the domain lies in a region */\n\n"
    << "/* Region id containing theta (out = G theta + g, that region's affine law),\n"
    << " * or -1 when theta is outside every stored region or not finite (out untouched):\n"
    << " * the caller then applies its own fallback. Same point location as the C++\n"
    << " * evaluator (tree descent, first leaf candidate within tolerance "
    << RealLiteral(tol, single) << "). */\n"
    << "int " << P << "_evaluate(const " << P << "_real theta[" << U << "_PARAMETER_DIM], " << P
    << "_real out[" << U << "_OUTPUT_DIM]);\n";
  if (ctl) {
    h << "\n/* Controller of the table (theta = [x - x_e; sigma; r - y_e]). */\n"
      << "#define " << U << "_HAS_CONTROLLER 1\n"
      << "#define " << U << "_NUM_STATES " << d.num_states << "\n"
      << "#define " << U << "_NUM_INPUTS " << d.num_inputs << "\n"
      << "#define " << U << "_NUM_OUTPUTS " << d.num_outputs << "  /* y = x[0.." << d.num_outputs - 1 << "] */\n"
      << "#define " << U << "_SAMPLING_TIME " << RealLiteral(d.sampling_time, false) << "\n"
      << "#define " << U << "_HORIZON " << d.horizon << "\n\n"
      << "extern const " << P << "_real " << P << "_x_e[" << d.num_states << "];\n"
      << "extern const " << P << "_real " << P << "_u_e[" << d.num_inputs << "];\n"
      << "extern const " << P << "_real " << P << "_y_e[" << d.num_outputs << "];\n"
      << "extern const " << P << "_real " << P << "_u_min[" << d.num_inputs << "];\n"
      << "extern const " << P << "_real " << P << "_u_max[" << d.num_inputs << "];\n"
      << "extern const " << P << "_real " << P << "_sigma0[" << d.num_outputs << "];\n\n"
      << "typedef struct {\n"
      << "  " << P << "_real sigma[" << d.num_outputs << "];  /* integrator of r - y */\n"
      << "  " << P << "_real u[" << d.num_inputs << "];      /* input of the last step (held on a miss) */\n"
      << "} " << P << "_state;\n\n"
      << "/* sigma = sigma0, held input = u_e. */\n"
      << "void " << P << "_reset(" << P << "_state* s);\n"
      << "/* One sample: u = clamp(u_e + du_0, u_min, u_max) from the table; on a miss\n"
      << " * (returns -1) u = the held input -- overwrite u and s->u with your fallback.\n"
      << " * Then sigma += Ts (r - y). Non-finite x or r: returns -2, holds u and\n"
      << " * leaves sigma untouched. Otherwise returns the region id. */\n"
      << "int " << P << "_step(" << P << "_state* s, const " << P << "_real x[" << d.num_states
      << "], const " << P << "_real r[" << d.num_outputs << "], " << P << "_real u["
      << d.num_inputs << "]);\n";
  }
  h << "\n#ifdef __cplusplus\n}\n#endif\n\n#endif /* " << U << "_H */\n";
  out.header = h.str();

  // ---- source -----------------------------------------------------------------
  std::ostringstream c;
  c << "/* " << out.source_name << ": generated by empc export; see " << out.header_name
    << ". Do not edit. */\n"
    << "#include \"" << out.header_name << "\"\n\n#include <stdint.h>\n\n"
    << "#define " << U << "_P " << t.parameter_dim << "\n"
    << "#define " << U << "_D " << t.law_dim << "\n"
    << "#define " << U << "_NUM_NODES " << t.num_nodes() << "\n"
    << "#define " << U << "_NUM_LEAVES " << t.num_leaves() << "\n\n"
    << "static const " << P << "_real " << P << "_tolerance = " << RealLiteral(tol, single) << ";\n";
  w.Reals(c, "domain_lb", t.domain_lb);
  w.Reals(c, "domain_ub", t.domain_ub);
  c << "/* shared halfspaces a_h' theta <= b_h (H x P, row-major); region CSR with\n"
       " * signed indices: s >= 0 uses +h = s, s < 0 uses -h with h = -1 - s */\n";
  w.Reals(c, "halfspace_normal", t.halfspace_normal);
  w.Reals(c, "halfspace_offset", t.halfspace_offset);
  w.Ints(c, "region_begin", t.region_begin);
  w.Ints(c, "region_halfspace", t.region_halfspace);
  w.Ints(c, "region_law", t.region_law);
  c << "/* laws: out = G_l theta + g_l (L x D x P, L x D) */\n";
  w.Reals(c, "law_gain", t.law_gain);
  w.Reals(c, "law_offset", t.law_offset);
  c << "/* tree: node i sends theta left when n_i' theta <= o_i; child >= 0 node,\n"
       " * child < 0 leaf -1 - child; leaves list candidate regions (CSR) */\n";
  w.Reals(c, "tree_normal", t.tree_normal);
  w.Reals(c, "tree_offset", t.tree_offset);
  w.Ints(c, "tree_left", t.tree_left);
  w.Ints(c, "tree_right", t.tree_right);
  w.Ints(c, "leaf_begin", t.leaf_begin);
  w.Ints(c, "leaf_region", t.leaf_region);

  const std::string R = P + "_real";
  c << "\nint " << P << "_evaluate(const " << R << " theta[" << U << "_PARAMETER_DIM], " << R
    << " out[" << U << "_OUTPUT_DIM]) {\n"
    << "  long i, j, code, leaf, cand;\n"
    << "  /* outside the domain box nothing is stored (NaN fails too) */\n"
    << "  for (i = 0; i < " << U << "_P; ++i)\n"
    << "    if (!(theta[i] >= " << P << "_domain_lb[i] - " << P << "_tolerance &&\n"
    << "          theta[i] <= " << P << "_domain_ub[i] + " << P << "_tolerance))\n"
    << "      return -1;\n"
    << "  if (" << U << "_NUM_LEAVES == 0) return -1;\n"
    << "  code = " << U << "_NUM_NODES > 0 ? 0 : -1;\n"
    << "  while (code >= 0) {\n"
    << "    const " << R << "* a = &" << P << "_tree_normal[code * " << U << "_P];\n"
    << "    " << R << " s[4] = {0, 0, 0, 0}, v;\n"
    << "    /* the table's sum order: four partial sums, then pairs */\n"
    << "    for (i = 0; i < " << U << "_P; ++i) s[i % 4] += a[i] * theta[i];\n"
    << "    v = (s[0] + s[1]) + (s[2] + s[3]);\n"
    << "    code = v <= " << P << "_tree_offset[code] ? " << P << "_tree_left[code] : " << P
    << "_tree_right[code];\n"
    << "  }\n"
    << "  leaf = -1 - code;\n"
    << "  /* first candidate whose signed halfspaces all hold within the tolerance */\n"
    << "  for (cand = " << P << "_leaf_begin[leaf]; cand < " << P << "_leaf_begin[leaf + 1]; ++cand) {\n"
    << "    const long r = " << P << "_leaf_region[cand];\n"
    << "    long k;\n"
    << "    int inside = 1;\n"
    << "    for (k = " << P << "_region_begin[r]; k < " << P << "_region_begin[r + 1]; ++k) {\n"
    << "      const long s = " << P << "_region_halfspace[k];\n"
    << "      const long hs = s >= 0 ? s : -1 - s;\n"
    << "      const " << R << "* a = &" << P << "_halfspace_normal[hs * " << U << "_P];\n"
    << "      " << R << " v = 0, slack;\n"
    << "      for (i = 0; i < " << U << "_P; ++i) v += a[i] * theta[i];\n"
    << "      slack = s >= 0 ? v - " << P << "_halfspace_offset[hs] : " << P
    << "_halfspace_offset[hs] - v;\n"
    << "      if (slack > " << P << "_tolerance) {\n"
    << "        inside = 0;\n"
    << "        break;\n"
    << "      }\n"
    << "    }\n"
    << "    if (inside) {\n"
    << "      const long law = " << P << "_region_law[r];\n"
    << "      const " << R << "* G = &" << P << "_law_gain[law * " << U << "_D * " << U << "_P];\n"
    << "      const " << R << "* g = &" << P << "_law_offset[law * " << U << "_D];\n"
    << "      for (i = 0; i < " << U << "_D; ++i) {\n"
    << "        " << R << " v = g[i];\n"
    << "        for (j = 0; j < " << U << "_P; ++j) v += G[i * " << U << "_P + j] * theta[j];\n"
    << "        out[i] = v;\n"
    << "      }\n"
    << "      return (int)r;\n"
    << "    }\n"
    << "  }\n"
    << "  return -1;\n"
    << "}\n";

  if (ctl) {
    const int nx = d.num_states, nu = d.num_inputs, ny = d.num_outputs;
    c << "\n/* ---- controller wrapper ---- */\n";
    w.Reals(c, "x_e", d.x_e, false);
    w.Reals(c, "u_e", d.u_e, false);
    w.Reals(c, "y_e", d.y_e, false);
    w.Reals(c, "u_min", d.u_min, false);
    w.Reals(c, "u_max", d.u_max, false);
    w.Reals(c, "sigma0", d.sigma0, false);
    c << "static const " << R << " " << P << "_Ts = " << RealLiteral(d.sampling_time, single) << ";\n\n"
      << "/* finite test without math.h: v - v is 0 unless v is Inf or NaN */\n"
      << "static int " << P << "_finite(" << R << " v) { return v - v == 0; }\n\n"
      << "void " << P << "_reset(" << P << "_state* s) {\n"
      << "  int i;\n"
      << "  for (i = 0; i < " << ny << "; ++i) s->sigma[i] = " << P << "_sigma0[i];\n"
      << "  for (i = 0; i < " << nu << "; ++i) s->u[i] = " << P << "_u_e[i];\n"
      << "}\n\n"
      << "int " << P << "_step(" << P << "_state* s, const " << R << " x[" << nx << "], const " << R
      << " r[" << ny << "], " << R << " u[" << nu << "]) {\n"
      << "  " << R << " theta[" << U << "_P], du[" << U << "_D];\n"
      << "  int i, region, finite = 1;\n"
      << "  for (i = 0; i < " << nx << "; ++i) finite = finite && " << P << "_finite(x[i]);\n"
      << "  for (i = 0; i < " << ny << "; ++i) finite = finite && " << P << "_finite(r[i]);\n"
      << "  if (!finite) {\n"
      << "    for (i = 0; i < " << nu << "; ++i) u[i] = s->u[i];\n"
      << "    return -2;\n"
      << "  }\n"
      << "  for (i = 0; i < " << nx << "; ++i) theta[i] = x[i] - " << P << "_x_e[i];\n"
      << "  for (i = 0; i < " << ny << "; ++i) {\n"
      << "    theta[" << nx << " + i] = s->sigma[i];\n"
      << "    theta[" << nx + ny << " + i] = r[i] - " << P << "_y_e[i];\n"
      << "  }\n"
      << "  region = " << P << "_evaluate(theta, du);\n"
      << "  for (i = 0; i < " << nu << "; ++i) {\n"
      << "    " << R << " v = region >= 0 ? " << P << "_u_e[i] + du[i] : s->u[i];\n"
      << "    v = v < " << P << "_u_min[i] ? " << P << "_u_min[i] : v;\n"
      << "    v = v > " << P << "_u_max[i] ? " << P << "_u_max[i] : v;\n"
      << "    u[i] = s->u[i] = v;\n"
      << "  }\n"
      << "  for (i = 0; i < " << ny << "; ++i) s->sigma[i] += " << P << "_Ts * (r[i] - x[i]);\n"
      << "  return region;\n"
      << "}\n";
  }
  out.source = c.str();
  return out;
}

}  // namespace empc::deploy
