// SPDX-License-Identifier: MIT
// The explicit controller after Setup allocates nothing: Step, Evaluate,
// Warm and Reset on table hits, region changes, fallback QPs and bad input.
// This target compiles the online sources with EIGEN_RUNTIME_NO_MALLOC
// (Eigen asserts on a heap allocation while it is forbidden) and replaces
// the global operator new (support/malloc_counter.cc), so both kinds of
// allocation are caught. Warm must not change any output either.
//
// Its data are the C API test's fixtures (EMPC_ALLOC_TEST_TABLE and
// EMPC_ALLOC_TEST_TRAJECTORY: a paper-case2 N = 3 table and the online
// closed loop of that MPC).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "empc/online/explicit_controller.h"
#include "empc/regions/table_io.h"
#include "support/malloc_counter.h"

namespace empc::online {
namespace {

struct Row {
  Eigen::Matrix<double, 6, 1> x;
  Eigen::Vector2d r, sigma;
};

std::vector<Row> ReadTrajectory(const std::string& path) {
  std::vector<Row> rows;
  FILE* f = std::fopen(path.c_str(), "r");
  if (!f) return rows;
  char line[1024];
  if (!std::fgets(line, sizeof line, f)) {  // header
    std::fclose(f);
    return rows;
  }
  while (std::fgets(line, sizeof line, f)) {
    Row w;
    int k;
    double t, u0, u1;
    if (std::sscanf(line, "%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &k, &t, &w.x(0),
                    &w.x(1), &w.x(2), &w.x(3), &w.x(4), &w.x(5), &u0, &u1, &w.r(0), &w.r(1),
                    &w.sigma(0), &w.sigma(1)) != 14)
      break;
    rows.push_back(w);
  }
  std::fclose(f);
  return rows;
}

// One pass over the trajectory with the same sequence of calls, Warm before
// every sample or not: the trajectory's samples, each followed by a large
// disturbance of the state (which the table or the fallback QP serves), a
// NaN measurement every 50 samples, Evaluate and a Reset halfway.
struct Pass {
  std::vector<ControlOutput> out;
  int status_count[8] = {0};
};

void RunPass(ExplicitController& c, const std::vector<Row>& rows, bool warm, Pass* p) {
  c.Reset(rows.front().sigma);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Row& w = rows[k];
    if (warm) c.Warm();
    p->out.push_back(c.Step(w.x, w.r));
    Eigen::Matrix<double, 6, 1> xd = w.x;
    xd(0) += 0.6 * std::sin(0.7 * static_cast<double>(k));
    xd(2) -= 1.5 * std::cos(0.3 * static_cast<double>(k));
    if (warm) c.Warm();
    p->out.push_back(c.Evaluate(xd, c.sigma(), w.r));
    if (k % 50 == 0) {
      Eigen::Matrix<double, 6, 1> bad = w.x;
      bad(1) = std::numeric_limits<double>::quiet_NaN();
      if (warm) c.Warm();
      p->out.push_back(c.Step(bad, w.r));
    }
    if (k == rows.size() / 2) c.Reset(w.sigma);
  }
  for (const ControlOutput& o : p->out) ++p->status_count[static_cast<int>(o.status) & 7];
}

TEST(online_ExplicitController, StepEvaluateWarmAreAllocationFreeAndWarmChangesNothing) {
  const regions::Table table = regions::LoadTable(EMPC_ALLOC_TEST_TABLE);
  const std::vector<Row> rows = ReadTrajectory(EMPC_ALLOC_TEST_TRAJECTORY);
  ASSERT_GE(rows.size(), 100u);
  ExplicitController warmed, plain;
  std::string error;
  ASSERT_TRUE(warmed.Setup(table, {}, &error)) << error;
  ASSERT_TRUE(plain.Setup(table, {}, &error)) << error;
  Pass a, b;
  a.out.reserve(4 * rows.size());
  b.out.reserve(4 * rows.size());
  std::size_t count = 0;
  {
    Eigen::internal::set_is_malloc_allowed(false);
    test::MallocCounterGuard guard;
    RunPass(warmed, rows, true, &a);
    RunPass(plain, rows, false, &b);
    warmed.Warm();  // (also with no previous region: after a miss or at start)
    count = guard.count();
    Eigen::internal::set_is_malloc_allowed(true);
  }
  EXPECT_EQ(count, 0u);
  // Every kind of sample was exercised: table hits, the fallback QP (exact
  // or with softened output constraints) and bad input.
  const int region = a.status_count[static_cast<int>(ControlStatus::kRegion)];
  const int qp = a.status_count[static_cast<int>(ControlStatus::kOptimal)] +
                 a.status_count[static_cast<int>(ControlStatus::kSoftConstraints)];
  const int bad = a.status_count[static_cast<int>(ControlStatus::kBadInput)];
  std::printf("%zu calls: %d region, %d fallback QP, %d bad input\n", a.out.size(), region, qp, bad);
  EXPECT_GT(region, static_cast<int>(rows.size()) / 2);
  EXPECT_GT(qp, 0);
  EXPECT_GT(bad, 0);
  // Warm changes nothing: the same outputs, bit for bit.
  ASSERT_EQ(a.out.size(), b.out.size());
  int differ = 0;
  for (std::size_t i = 0; i < a.out.size(); ++i) {
    const ControlOutput &p = a.out[i], &q = b.out[i];
    const bool same_u = (p.u.array() == q.u.array()).all() ||
                        (p.u.array().isNaN().all() && q.u.array().isNaN().all());
    differ += !same_u || p.status != q.status || p.region != q.region;
  }
  EXPECT_EQ(differ, 0);
}

}  // namespace
}  // namespace empc::online
