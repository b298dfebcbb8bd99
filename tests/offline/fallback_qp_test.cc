// SPDX-License-Identifier: MIT
// The online QP of the paper's MPCs, warm-started as the controllers start
// it (the explicit controller's fallback from a table region's active set,
// the online controller from the previous sample's working set), must reach
// the cold solve's status and input.
#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "empc/offline/mpc_formulation.h"
#include "empc/offline/scenario.h"
#include "empc/online/mpc_controller.h"

namespace empc::offline {
namespace {

struct Fallback {
  regions::ControllerData data;
  online::OnlineMpcController warm, cold, chain;
};

void SetUpCase(const char* scenario, Fallback* f) {
  const Scenario s = LoadScenario(scenario);
  f->data = BuildMpc(TrmsParameters{}, s.mpc).ToControllerData();
  std::string error;
  ASSERT_TRUE(f->warm.Setup(f->data, {}, &error)) << error;
  ASSERT_TRUE(f->cold.Setup(f->data, {}, &error)) << error;
  ASSERT_TRUE(f->chain.Setup(f->data, {}, &error)) << error;
}

// c's QP at theta = (x - x_e, sigma, r - y_e).
online::ControlOutput SolveAt(online::OnlineMpcController& c, const regions::ControllerData& d,
                              const std::vector<double>& theta) {
  Eigen::VectorXd x(6), r(2);
  for (int i = 0; i < 6; ++i) x(i) = theta[i] + d.x_e[i];
  for (int i = 0; i < 2; ++i) r(i) = theta[8 + i] + d.y_e[i];
  return c.Solve(x, Eigen::Vector2d(theta[6], theta[7]), r);
}

// The QP at theta warm-started from the stored row codes (2 k: upper side
// of QP row k, 2 k + 1: lower side), as ExplicitController does on a miss;
// no codes: from the previous solve's working set, as OnlineMpcController
// does from sample to sample.
online::ControlOutput SolveWarm(Fallback* f, const std::vector<double>& theta,
                                const std::vector<int>& codes) {
  std::vector<int> rows;
  std::vector<signed char> sides;
  for (int c : codes) {
    rows.push_back(c / 2);
    sides.push_back((c & 1) ? -1 : 1);
  }
  if (!codes.empty())  // (else the previous solve's working set stays)
    f->warm.mutable_qp().SetWorkingSet(rows.data(), sides.data(), static_cast<int>(rows.size()));
  return SolveAt(f->warm, f->data, theta);
}

online::ControlOutput SolveCold(Fallback* f, const std::vector<double>& theta) {
  f->cold.mutable_qp().ClearWorkingSet();
  return SolveAt(f->cold, f->data, theta);
}

// o ends as the cold solve c: the same status, both inputs within tol.
void ExpectAsCold(const online::ControlOutput& o, const online::ControlOutput& c, double tol,
                  const std::string& what) {
  EXPECT_STREQ(online::ToString(o.qp_status), online::ToString(c.qp_status)) << what;
  EXPECT_NEAR(o.u(0), c.u(0), tol) << what;
  EXPECT_NEAR(o.u(1), c.u(1), tol) << what;
}

// Found by a scan of 20 000 random theta of the default paper-case3 N = 20
// table (session 21): the nearest candidate's active set (below) as the warm
// start, hard rows infeasible at theta. The working set grew to 38 rows of
// 40 variables, and two nearly dependent rows (QP rows 45 and 47, lower
// sides) were swapped in and out until the 2 000-iteration cap: the
// controller held its last input where the MPC has a solution.
TEST(FallbackQp, WarmStartThatCycledReachesTheColdSolution) {
  Fallback f;
  SetUpCase("paper-case3", &f);
  const std::vector<double> theta = {
      -0.1276433603510059, -0.15410659654946324, -0.17335618399180822, -0.63230707283205423,
      53.247637183305443,  -71.627930551669465,  -0.345548430236232,   1.0795906918701812,
      -0.036900000000000044, -0.20126990206710982};
  const std::vector<int> codes = {3, 5, 7, 9, 13, 17, 21, 25, 29, 33, 37, 41, 45, 49, 53, 57, 83};
  const online::ControlOutput c = SolveCold(&f, theta);
  ASSERT_EQ(c.qp_status, online::QpStatus::kOptimalSoft);
  const online::ControlOutput w = SolveWarm(&f, theta, codes);
  ExpectAsCold(w, c, 1e-9, "warm");
  EXPECT_LT(w.iterations, 1000);
}

// Found by a scan of 2 x 10^5 random theta of the default paper-case2
// N = 20 table, each QP warm-started from the previous one's solution
// (session 21). In both pairs the hard rows are infeasible at the second
// theta; a row whose component orthogonal to the working set was 1e-12 of
// its norm entered with multipliers of 1e16, and the solve ended "optimal"
// with an input bound missed by 0.19-0.26 V: warm-started in the first
// pair, cold in the second. Both solves must now give the soft solution,
// with the input bounds held.
TEST(FallbackQp, IllConditionedStepsEndInTheSoftSolution) {
  Fallback f;
  SetUpCase("paper-case2", &f);
  const std::vector<std::vector<double>> pairs[] = {
      {{-0.57084491026900852, 0.27395985879078188, -0.05659668294398712, -0.036234117423764964,
        -18.384829562016108, -12.385801578789597, 0.041161870853756444, 0.22846289105335582,
        0.033139480847584168, 0.25},
       {-0.15588633063380697, 0.20587461903307103, 0.98432239230330532, -0.095265108609284804,
        -50.009687294801097, -57.577472352226309, -0.33903920261510534, 0.29905444383020369,
        0.060705282215760714, 0.25}},
      {{0.39326686572789271, 0.22834312396878223, 0.61250216919155553, 0.0022678866608372983,
        -35.458707796133467, 108.42499687896645, -0.87600416977681983, 0.21240688789584267,
        -0.29719274128427736, 0.25},
       {-0.61237277453012218, 0.20671020915336666, 0.47558530064711224, -0.10961897552578651,
        69.354065935602279, -2.9803642170242313, 0.0051938880546540389, 0.35291819033598348,
        0.21091794295018723, 0.25}},
  };
  for (const auto& pair : pairs) {
    f.warm.mutable_qp().ClearWorkingSet();
    SolveWarm(&f, pair[0], {});
    const online::ControlOutput w = SolveWarm(&f, pair[1], {});
    const online::ControlOutput c = SolveCold(&f, pair[1]);
    for (const online::ControlOutput* o : {&w, &c}) {
      EXPECT_STREQ(online::ToString(o->qp_status), "optimal_soft");
      for (int i = 0; i < 2; ++i) {
        EXPECT_GE(o->u(i), f.data.u_min[i] - 1e-9);
        EXPECT_LE(o->u(i), f.data.u_max[i] + 1e-9);
      }
    }
    ExpectAsCold(w, c, 1e-7, "warm");
  }
}

// Random warm starts (random sets of rows and sides, up to the number of
// variables), and a chain of solves each warm-started from the previous
// one's working set, at uniform theta of the default N = 20 tables'
// domains (rounded out): every solve ends with the cold solve's status
// and input.
TEST(FallbackQp, RandomWarmStartsReachTheColdSolution) {
  struct Case {
    const char* name;
    double lb[10], ub[10];
  };
  const Case cases[] = {
      {"paper-case2",
       {-0.67, 0.19, -0.82, -0.12, -226, -161, -1.05, 0.2, -0.48, 0.25},
       {0.51, 0.3, 1.04, 0.13, 77, 187, 0.61, 0.39, 0.48, 0.25}},
      {"paper-case3",
       {-0.17, -1.25, -0.26, -0.73, -226, -352, -0.53, -3.03, -0.0369, -1.2},
       {0.21, 1.31, 0.31, 0.78, 89, 341, 0.12, 2.76, -0.0369, 1.2}},
  };
  for (const Case& k : cases) {
    Fallback f;
    SetUpCase(k.name, &f);
    const int m = f.warm.qp().num_constraints(), n = f.warm.qp().num_variables();
    std::mt19937_64 rng(21);
    int soft = 0;
    for (int trial = 0; trial < 5000; ++trial) {
      std::vector<double> theta(10);
      for (int i = 0; i < 10; ++i)
        theta[i] = std::uniform_real_distribution<double>(k.lb[i], k.ub[i])(rng);
      std::vector<int> codes;
      const int count = static_cast<int>(rng() % (n + 1));
      for (int c = 0; c < count; ++c) codes.push_back(static_cast<int>(rng() % (2 * m)));
      const online::ControlOutput c = SolveCold(&f, theta);
      const online::ControlOutput w = SolveWarm(&f, theta, codes);
      const online::ControlOutput h = SolveAt(f.chain, f.data, theta);
      const std::string what = std::string(k.name) + " trial " + std::to_string(trial);
      ExpectAsCold(h, c, 1e-7, what + " (chain)");
      ASSERT_TRUE(c.qp_status == online::QpStatus::kOptimal ||
                  c.qp_status == online::QpStatus::kOptimalSoft)
          << what;
      ExpectAsCold(w, c, 1e-7, what);
      soft += c.qp_status == online::QpStatus::kOptimalSoft;
    }
    EXPECT_GT(soft, 0) << k.name << ": the sample should reach infeasible hard rows too";
  }
}

}  // namespace
}  // namespace empc::offline
