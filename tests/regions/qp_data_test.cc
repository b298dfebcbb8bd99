// SPDX-License-Identifier: MIT
#include "empc/regions/qp_data.h"

#include "empc/regions/controller_data.h"

#include <gtest/gtest.h>

#include <limits>

namespace empc::regions {
namespace {

ParametricQp SmallQp() {
  ParametricQp q;
  q.num_variables = 2;
  q.num_constraints = 1;
  q.num_parameters = 1;
  q.H = {2, 0, 0, 2};
  q.f = {0, 0};
  q.F = {1, 1};
  q.A = {1, 1};
  q.lb = {-kInfinity};
  q.ub = {1};
  q.L = {0};
  q.U = {0.5};
  q.soft = {0};
  return q;
}

TEST(ParametricQp, ValidAcceptsConsistentData) { EXPECT_EQ(SmallQp().Validate(), ""); }

TEST(ParametricQp, RejectsWrongSizesAndNonFinite) {
  auto q = SmallQp();
  q.H.pop_back();
  EXPECT_NE(q.Validate(), "");
  q = SmallQp();
  q.F[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(q.Validate(), "");
  q = SmallQp();
  q.lb[0] = 2;  // lb > ub
  EXPECT_NE(q.Validate(), "");
  q = SmallQp();
  q.H[1] = 1;  // asymmetric
  EXPECT_NE(q.Validate(), "");
}

// Dimensions read from a file: m N must not overflow 32 bits (the table
// loader's fuzzer found a file where it did: undefined behaviour, and a
// wrapped product that matched the QP's size). 65 537^2 wraps to 131 073.
TEST(ControllerData, HugeDimensionsAreRejectedWithoutOverflow) {
  ControllerData d;
  d.num_states = 6;
  d.num_outputs = 2;
  d.num_inputs = 65537;
  d.horizon = 65537;
  d.sampling_time = 0.02;
  d.x_e.assign(6, 0.0);
  d.u_e.assign(d.num_inputs, 0.0);
  d.u_min.assign(d.num_inputs, -1.0);
  d.u_max.assign(d.num_inputs, 1.0);
  d.y_e.assign(2, 0.0);
  d.y_min.assign(2, -1.0);
  d.y_max.assign(2, 1.0);
  d.sigma0.assign(2, 0.0);
  d.qp = SmallQp();
  d.qp.num_variables = 131073;  // the wrapped 32-bit product
  d.qp.num_parameters = 10;
  EXPECT_EQ(d.Validate(), "QP size is not m N");
}

}  // namespace
}  // namespace empc::regions
