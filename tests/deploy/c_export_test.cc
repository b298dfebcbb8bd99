// SPDX-License-Identifier: MIT
// The C99 source written by `empc export` (compiled as C with -std=c99
// -pedantic -Werror into this binary) against the C++ evaluator
// (online::Locate + EvaluateLaw) on the same tables: a paper-case1 N = 3
// MPC table in double (xd_) and float (xf_), and the committed version-1
// golden table (xg_, an mp-QP table without controller data).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "empc/online/explicit_controller.h"
#include "empc/regions/table_io.h"
#include "xd.h"
#include "xf.h"
#include "xg.h"

namespace {

using empc::regions::Table;

// Test points: uniform in the domain box widened by 10 % (inside and
// outside), on and near region facets (offsets around the tolerance), on
// tree cutting planes, on the domain boundary.
std::vector<std::vector<double>> MakePoints(const Table& t, unsigned seed, int n_uniform,
                                            int n_facet, int n_tree, int n_box) {
  const int p = t.parameter_dim;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<std::vector<double>> pts;
  auto uniform = [&](double widen) {
    std::vector<double> x(p);
    for (int i = 0; i < p; ++i) {
      const double w = t.domain_ub[i] - t.domain_lb[i];
      x[i] = t.domain_lb[i] - widen * w + (1 + 2 * widen) * w * u01(rng);
    }
    return x;
  };
  for (int k = 0; k < n_uniform; ++k) pts.push_back(uniform(0.1));
  // Points inside regions (hits of uniform samples), pushed onto one of the
  // region's facets and moved off it by delta along the normal.
  std::vector<std::vector<double>> inside;
  std::vector<int> inside_region;
  for (int k = 0; k < 200000 && static_cast<int>(inside.size()) < 2000; ++k) {
    std::vector<double> x = uniform(0);
    const auto loc = empc::online::Locate(t, x.data());
    if (loc.region >= 0) {
      inside.push_back(x);
      inside_region.push_back(loc.region);
    }
  }
  const double tol = t.membership_tolerance;
  const double deltas[] = {0,          1e-15,       -1e-15,      1e-13,      -1e-13,
                           tol * 0.999, -tol * 0.999, tol * 1.001, -tol * 1.001, 1e-8,
                           -1e-8,      1e-6,        -1e-6,       1e-4,       -1e-4};
  const int nd = static_cast<int>(std::size(deltas));
  for (int k = 0; k < n_facet && !inside.empty(); ++k) {
    const std::size_t i = rng() % inside.size();
    const int r = inside_region[i];
    const int nf = t.region_begin[r + 1] - t.region_begin[r];
    const std::int32_t s = t.region_halfspace[t.region_begin[r] + static_cast<int>(rng() % nf)];
    const std::int32_t h = s >= 0 ? s : ~s;
    const double sign = s >= 0 ? 1 : -1;
    const double* a = &t.halfspace_normal[static_cast<std::size_t>(h) * p];
    std::vector<double> x = inside[i];
    double v = 0;
    for (int j = 0; j < p; ++j) v += a[j] * x[j];
    const double slack = sign * (v - t.halfspace_offset[h]);  // <= tol inside
    const double move = -slack + deltas[rng() % nd];            // along sign * a
    for (int j = 0; j < p; ++j) x[j] += move * sign * a[j];
    pts.push_back(x);
  }
  for (int k = 0; k < n_tree && t.num_nodes() > 0; ++k) {
    const int node = static_cast<int>(rng() % t.num_nodes());
    const double* a = &t.tree_normal[static_cast<std::size_t>(node) * p];
    std::vector<double> x = uniform(0);
    double v = 0, aa = 0;
    for (int j = 0; j < p; ++j) v += a[j] * x[j], aa += a[j] * a[j];
    const double move = (t.tree_offset[node] - v) / aa + deltas[rng() % nd];
    for (int j = 0; j < p; ++j) x[j] += move * a[j];
    pts.push_back(x);
  }
  for (int k = 0; k < n_box; ++k) {
    std::vector<double> x = uniform(0);
    const int i = static_cast<int>(rng() % p);
    x[i] = ((rng() & 1) ? t.domain_ub[i] : t.domain_lb[i]) + deltas[rng() % nd];
    pts.push_back(x);
  }
  return pts;
}

struct Reference {
  int region;
  std::vector<double> out;
};

Reference Cpp(const Table& t, const double* theta) {
  Reference r{-1, std::vector<double>(t.law_dim, 0)};
  const auto loc = empc::online::Locate(t, theta);
  r.region = loc.region;
  if (loc.region >= 0) empc::online::EvaluateLaw(t, loc.law, theta, r.out.data());
  return r;
}

template <typename Eval>
void ExpectIdentical(const Table& t, Eval eval, unsigned seed, long* hits_out) {
  const auto pts = MakePoints(t, seed, 40000, 40000, 15000, 5000);
  ASSERT_GE(pts.size(), 100000u);
  long mismatched_region = 0, hits = 0, misses = 0, exact = 0;
  double worst = 0;
  std::vector<double> out(t.law_dim);
  for (const auto& x : pts) {
    const Reference ref = Cpp(t, x.data());
    std::fill(out.begin(), out.end(), std::numeric_limits<double>::quiet_NaN());
    const int id = eval(x.data(), out.data());
    if (id != ref.region) {
      ++mismatched_region;
      continue;
    }
    if (id < 0) {
      ++misses;
      continue;
    }
    ++hits;
    bool same = true;
    for (int i = 0; i < t.law_dim; ++i) {
      worst = std::max(worst, std::abs(out[i] - ref.out[i]));
      same = same && out[i] == ref.out[i];
    }
    exact += same;
  }
  std::printf("%zu points: %ld hits, %ld misses, %ld region disagreements, %ld bit-identical "
              "outputs, worst |out - out_cpp| = %.3g\n",
              pts.size(), hits, misses, mismatched_region, exact, worst);
  EXPECT_EQ(mismatched_region, 0);
  EXPECT_LE(worst, 1e-12);
  EXPECT_GT(hits, 10000);   // the sample really exercises regions ...
  EXPECT_GT(misses, 1000);  // ... and the outside
  *hits_out = hits;
}

Table LoadOrDie(const char* path) { return empc::regions::LoadTable(path); }

TEST(CExport, DoubleMatchesCppEvaluatorOnMpcTable) {
  const Table t = LoadOrDie(EMPC_EXPORT_MPC_TABLE);
  ASSERT_EQ(XD_NUM_REGIONS, t.num_regions());
  ASSERT_EQ(XD_OUTPUT_DIM, t.law_dim);
  long hits = 0;
  ExpectIdentical(t, [](const double* th, double* o) { return xd_evaluate(th, o); }, 11, &hits);
}

TEST(CExport, DoubleMatchesCppEvaluatorOnGoldenTable) {
  const Table t = LoadOrDie(EMPC_EXPORT_GOLDEN_TABLE);
  ASSERT_EQ(XG_NUM_REGIONS, t.num_regions());
  long hits = 0;
  ExpectIdentical(t, [](const double* th, double* o) { return xg_evaluate(th, o); }, 12, &hits);
}

TEST(CExport, NonFiniteThetaIsAMiss) {
  double th[10] = {0}, out[XD_OUTPUT_DIM] = {0};
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                     -std::numeric_limits<double>::infinity()}) {
    for (int i = 0; i < 10; ++i) {
      std::fill(th, th + 10, 0.0);
      th[i] = bad;
      EXPECT_EQ(xd_evaluate(th, out), -1);
      float thf[10] = {0}, outf[XF_OUTPUT_DIM] = {0};
      thf[i] = static_cast<float>(bad);
      EXPECT_EQ(xf_evaluate(thf, outf), -1);
    }
  }
}

// xd_step = theta from (x, sigma, r), table law, clamp, integrator update,
// against the same steps written with the C++ evaluator.
TEST(CExport, StepMatchesControllerWrapper) {
  const Table t = LoadOrDie(EMPC_EXPORT_MPC_TABLE);
  const auto& d = t.controller;
  ASSERT_TRUE(t.is_mpc);
  xd_state s;
  xd_reset(&s);
  double sigma[2] = {d.sigma0[0], d.sigma0[1]}, held[2] = {d.u_e[0], d.u_e[1]};
  EXPECT_EQ(s.sigma[0], sigma[0]);
  EXPECT_EQ(s.u[1], held[1]);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u01(0, 1);
  long hits = 0;
  for (int k = 0; k < 20000; ++k) {
    double x[6], r[2], theta[10];
    for (int i = 0; i < 10; ++i) {
      const double w = t.domain_ub[i] - t.domain_lb[i];
      theta[i] = t.domain_lb[i] - 0.05 * w + 1.1 * w * u01(rng);
    }
    for (int i = 0; i < 6; ++i) x[i] = d.x_e[i] + theta[i];
    for (int i = 0; i < 2; ++i) r[i] = d.y_e[i] + theta[8 + i];
    if (k % 50 == 0) {  // keep sigma inside the box now and then
      xd_reset(&s);
      sigma[0] = d.sigma0[0];
      sigma[1] = d.sigma0[1];
      held[0] = s.u[0];
      held[1] = s.u[1];
    }
    double u[2];
    const int id = xd_step(&s, x, r, u);
    double th[10];
    for (int i = 0; i < 6; ++i) th[i] = x[i] - d.x_e[i];
    for (int i = 0; i < 2; ++i) th[6 + i] = sigma[i], th[8 + i] = r[i] - d.y_e[i];
    const Reference ref = Cpp(t, th);
    ASSERT_EQ(id, ref.region) << "step " << k;
    for (int i = 0; i < 2; ++i) {
      double v = ref.region >= 0 ? d.u_e[i] + ref.out[i] : held[i];
      v = std::min(std::max(v, d.u_min[i]), d.u_max[i]);
      ASSERT_EQ(u[i], v) << "step " << k;
      held[i] = v;
      sigma[i] += d.sampling_time * (r[i] - x[i]);
      ASSERT_EQ(s.sigma[i], sigma[i]) << "step " << k;
    }
    hits += id >= 0;
  }
  EXPECT_GT(hits, 1000);
  // Non-finite measurement: -2, held input, integrator untouched.
  double x[6] = {0, 0, 0, 0, std::numeric_limits<double>::quiet_NaN(), 0}, r[2] = {0, 0}, u[2];
  const double s0 = s.sigma[0];
  EXPECT_EQ(xd_step(&s, x, r, u), -2);
  EXPECT_EQ(u[0], held[0]);
  EXPECT_EQ(s.sigma[0], s0);
}

// Float: neighbouring regions may be picked at boundaries (the law is
// continuous there), and points within float rounding (~1e-6 here) outside
// the partition's outer boundary may be served by a region instead of the
// caller's fallback. Measured, and bounded loosely.
double MaxViolation(const Table& t, int r, const double* theta) {
  double worst = -1e300;
  for (std::int32_t j = t.region_begin[r]; j < t.region_begin[r + 1]; ++j) {
    const std::int32_t s = t.region_halfspace[j];
    const std::int32_t h = s >= 0 ? s : ~s;
    double v = 0;
    for (int i = 0; i < t.parameter_dim; ++i)
      v += t.halfspace_normal[static_cast<std::size_t>(h) * t.parameter_dim + i] * theta[i];
    worst = std::max(worst, s >= 0 ? v - t.halfspace_offset[h] : t.halfspace_offset[h] - v);
  }
  return worst;
}

TEST(CExport, FloatAccuracyMeasured) {
  const Table t = LoadOrDie(EMPC_EXPORT_MPC_TABLE);
  const int n_uniform = 40000;
  const auto pts = MakePoints(t, 13, n_uniform, 40000, 15000, 5000);
  long both_hit = 0, other_region = 0, float_only_miss = 0, float_only_hit = 0;
  long uniform_disagree = 0;
  double worst = 0, worst_rel = 0, worst_other = 0, worst_outside = 0;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const auto& x = pts[k];
    const Reference ref = Cpp(t, x.data());
    float xf[10], of[XF_OUTPUT_DIM];
    for (int i = 0; i < 10; ++i) xf[i] = static_cast<float>(x[i]);
    const int id = xf_evaluate(xf, of);
    if (id != ref.region && static_cast<int>(k) < n_uniform) ++uniform_disagree;
    if (id < 0 || ref.region < 0) {
      float_only_miss += id < 0 && ref.region >= 0;
      if (id >= 0) {  // served by float, fallback in double: how far outside?
        ++float_only_hit;
        worst_outside = std::max(worst_outside, MaxViolation(t, id, x.data()));
      }
      continue;
    }
    ++both_hit;
    other_region += id != ref.region;
    double scale = 1;
    for (int i = 0; i < t.law_dim; ++i) scale = std::max(scale, std::abs(ref.out[i]));
    for (int i = 0; i < t.law_dim; ++i) {
      const double e = std::abs(static_cast<double>(of[i]) - ref.out[i]);
      worst = std::max(worst, e);
      worst_rel = std::max(worst_rel, e / scale);
      if (id != ref.region) worst_other = std::max(worst_other, e);
    }
  }
  std::printf("float: %zu points (%d uniform), %ld hit in both, of which %ld (%.3f %%) in another "
              "region; float-only miss %ld, float-only hit %ld (<= %.2g outside the region); "
              "uniform points with another answer %ld (%.3f %%); worst |du_f - du| = %.3g "
              "(relative %.3g), worst in another region %.3g\n",
              pts.size(), n_uniform, both_hit, other_region,
              100.0 * other_region / std::max(1L, both_hit), float_only_miss, float_only_hit,
              worst_outside, uniform_disagree, 100.0 * uniform_disagree / n_uniform, worst,
              worst_rel, worst_other);
  RecordProperty("float_worst_error", std::to_string(worst));
  RecordProperty("float_other_region", std::to_string(other_region));
  EXPECT_GT(both_hit, 10000);
  EXPECT_LE(worst_rel, 1e-3);         // float rounding of theta and of the law (~1e-6 relative)
  EXPECT_LE(worst_outside, 1e-5);     // only points within float tolerance of a region
  EXPECT_LE(uniform_disagree, n_uniform / 1000);
}

}  // namespace
