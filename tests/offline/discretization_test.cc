// SPDX-License-Identifier: MIT
// ZOH discretisation, augmentation and DARE, each against an independent route.
#include <gtest/gtest.h>

#include <cmath>

#include "empc/offline/discretization.h"
#include "empc/offline/linearization.h"
#include "empc/offline/riccati.h"

namespace empc::offline {
namespace {

const TrmsParameters kP;

// Independent ZOH: integrate x' = A_c x + B_c u (u constant) with many RK4
// substeps from x = e_j (u = 0) and from x = 0 (u = e_j).
TEST(Discretization, ZohMatchesFineIntegration) {
  const ContinuousModel m = Linearize(kP, ComputeEquilibrium(kP, -0.3, 0.5));
  const double Ts = 0.02;
  const DiscreteModel d = DiscretizeZoh(m.Ac, m.Bc, Ts);
  const int steps = 2000;
  const double h = Ts / steps;
  auto integrate = [&](Vector6 x, const Vector2& u) {
    for (int k = 0; k < steps; ++k) {
      const Vector6 k1 = m.Ac * x + m.Bc * u;
      const Vector6 k2 = m.Ac * (x + 0.5 * h * k1) + m.Bc * u;
      const Vector6 k3 = m.Ac * (x + 0.5 * h * k2) + m.Bc * u;
      const Vector6 k4 = m.Ac * (x + h * k3) + m.Bc * u;
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    return x;
  };
  Eigen::MatrixXd A(6, 6), B(6, 2);
  for (int j = 0; j < 6; ++j) A.col(j) = integrate(Vector6::Unit(j), Vector2::Zero());
  for (int j = 0; j < 2; ++j) B.col(j) = integrate(Vector6::Zero(), Vector2::Unit(j));
  EXPECT_LT((A - d.A).norm() / d.A.norm(), 1e-11);
  EXPECT_LT((B - d.B).norm() / d.B.norm(), 1e-11);
}

TEST(Discretization, RejectsBadSamplingTime) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2, 2), B = Eigen::MatrixXd::Ones(2, 1);
  EXPECT_THROW(DiscretizeZoh(A, B, 0.0), std::invalid_argument);
  EXPECT_THROW(DiscretizeZoh(A, B, -1.0), std::invalid_argument);
  EXPECT_THROW(DiscretizeZoh(A, B, std::nan("")), std::invalid_argument);
}

TEST(Augment, MatchesIntegratorRecursion) {
  const ContinuousModel m = Linearize(kP, ComputeEquilibrium(kP, 0, 0));
  const DiscreteModel d = DiscretizeZoh(m.Ac, m.Bc, 0.02);
  const AugmentedModel a = Augment(d, m.C);
  Eigen::VectorXd xi(8), du(2), r(2);
  xi << 0.1, -0.2, 0.3, 0.01, 5, -3, 0.4, -0.1;
  du << 0.2, -0.7;
  r << 0.4, 1.0;  // r - y_e with y_e = 0
  const Eigen::VectorXd next = a.Aa * xi + a.Ba * du + a.Er * r;
  const Eigen::VectorXd dx = d.A * xi.head(6) + d.B * du;
  const Eigen::VectorXd sigma = xi.tail(2) + 0.02 * (r - m.C * xi.head(6));
  EXPECT_LT((next.head(6) - dx).norm(), 1e-15);
  EXPECT_LT((next.tail(2) - sigma).norm(), 1e-15);
}

Eigen::MatrixXd PaperQ(std::initializer_list<double> q) {
  Eigen::VectorXd v(8);
  int i = 0;
  for (double x : q) v(i++) = x;
  return v.asDiagonal();
}

// DARE of the paper's augmented systems: residual, symmetry, definiteness,
// and agreement with plain Riccati value iteration (an independent route).
TEST(Dare, PaperCasesSolveAndAgreeWithValueIteration) {
  struct Case { double pitch, yaw; Eigen::MatrixXd Q; };
  const Case cases[] = {
      {0, 0, PaperQ({6000, 3500, 2000, 1000, 0, 0, 5500, 5000})},
      {0, 0, PaperQ({5000, 500, 500, 6000, 0, 0, 5000, 6000})},
      {-0.5, 0, PaperQ({6000, 2000, 6000, 2000, 0, 0, 6000, 1500})}};
  const Eigen::MatrixXd R = 8 * Eigen::MatrixXd::Identity(2, 2);
  for (const Case& c : cases) {
    const ContinuousModel m = Linearize(kP, ComputeEquilibrium(kP, c.pitch, c.yaw));
    const AugmentedModel a = Augment(DiscretizeZoh(m.Ac, m.Bc, 0.02), m.C);
    const DareSummary s = SolveDare(a.Aa, a.Ba, c.Q, R);
    EXPECT_LE(s.relative_residual, 1e-9);
    EXPECT_LT((s.P - s.P.transpose()).norm(), 1e-12 * s.P.norm());
    EXPECT_GT(s.min_eigenvalue_P, 0.0);
    EXPECT_LT(s.closed_loop_spectral_radius, 1.0);
    Eigen::MatrixXd P = c.Q;
    for (int k = 0; k < 200000; ++k) {
      const Eigen::MatrixXd S = R + a.Ba.transpose() * P * a.Ba;
      const Eigen::MatrixXd BPA = a.Ba.transpose() * P * a.Aa;
      Eigen::MatrixXd Pn = a.Aa.transpose() * P * a.Aa -
                           BPA.transpose() * S.ldlt().solve(BPA) + c.Q;
      Pn = 0.5 * (Pn + Pn.transpose());
      const double change = (Pn - P).norm() / Pn.norm();
      P = Pn;
      if (change < 1e-15) break;
    }
    EXPECT_LT((P - s.P).norm() / s.P.norm(), 1e-8);
  }
}

TEST(Dare, ReportsUndetectableMode) {
  const ContinuousModel m = Linearize(kP, ComputeEquilibrium(kP, 0, 0));
  const AugmentedModel a = Augment(DiscretizeZoh(m.Ac, m.Bc, 0.02), m.C);
  Eigen::MatrixXd Q = PaperQ({6000, 3500, 2000, 1000, 0, 0, 5500, 0});
  // sigma_phi unweighted: its integrator mode (lambda = 1) is invisible.
  try {
    SolveDare(a.Aa, a.Ba, Q, Eigen::MatrixXd::Identity(2, 2));
    FAIL() << "expected a detectability error";
  } catch (const std::domain_error& e) {
    EXPECT_NE(std::string(e.what()).find("detectable"), std::string::npos) << e.what();
  }
}

TEST(Dare, ReportsUnstabilisableMode) {
  Eigen::MatrixXd A(2, 2), B(2, 1);
  A << 1.2, 0, 0, 0.5;
  B << 0, 1;
  EXPECT_THROW(SolveDare(A, B, Eigen::MatrixXd::Identity(2, 2),
                         Eigen::MatrixXd::Identity(1, 1)),
               std::domain_error);
}

// A complex pair outside the unit circle: the PBH test runs on
// lambda I - A with Im(lambda) != 0 (the rank goes through its real
// embedding). Unreachable from B -> error; reachable -> a solution.
TEST(Dare, ComplexUnstableModeNeedsToBeReachable) {
  const double r = 1.1, c = std::cos(0.7), s = std::sin(0.7);
  Eigen::MatrixXd A(3, 3);
  A << r * c, -r * s, 0, r * s, r * c, 0, 0, 0, 0.5;
  Eigen::MatrixXd unreachable(3, 1), reachable(3, 1);
  unreachable << 0, 0, 1;
  reachable << 1, 0, 1;
  const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(3, 3);
  const Eigen::MatrixXd R = Eigen::MatrixXd::Identity(1, 1);
  try {
    SolveDare(A, unreachable, Q, R);
    FAIL() << "expected a stabilisability error";
  } catch (const std::domain_error& e) {
    EXPECT_NE(std::string(e.what()).find("stabilisable"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("i (|lambda| = 1.1"), std::string::npos) << e.what();
  }
  const DareSummary d = SolveDare(A, reachable, Q, R);
  EXPECT_LT(d.relative_residual, 1e-12);
  EXPECT_LT(d.closed_loop_spectral_radius, 1.0);
}

// Eigenvalues of a block-diagonal matrix whose spectrum is known in closed
// form: r e^{+-i phi} from the rotation block and the diagonal entry.
TEST(Eigenvalues, KnownSpectrumAndBadShape) {
  const double r = 1.1, phi = 0.7;
  Eigen::MatrixXd A(3, 3);
  A << r * std::cos(phi), -r * std::sin(phi), 0, r * std::sin(phi), r * std::cos(phi), 0, 0, 0,
      -0.5;
  const Eigen::VectorXcd e = Eigenvalues(A);
  ASSERT_EQ(e.size(), 3);
  int complex_pairs = 0, real = 0;
  for (Eigen::Index i = 0; i < 3; ++i) {
    if (std::abs(e(i).imag()) > 1e-12) {
      ++complex_pairs;
      EXPECT_NEAR(std::abs(e(i)), r, 1e-13);
      EXPECT_NEAR(std::abs(std::arg(e(i))), phi, 1e-13);
    } else {
      ++real;
      EXPECT_NEAR(e(i).real(), -0.5, 1e-14);
    }
  }
  EXPECT_EQ(complex_pairs, 2);
  EXPECT_EQ(real, 1);
  EXPECT_EQ(Eigenvalues(Eigen::MatrixXd(0, 0)).size(), 0);
  EXPECT_THROW(Eigenvalues(Eigen::MatrixXd::Zero(2, 3)), std::invalid_argument);
}

}  // namespace
}  // namespace empc::offline
