// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Discrete algebraic Riccati equation for the terminal cost (eq. 28):
///   P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q,
/// solved by the structure-preserving doubling algorithm (quadratically
/// convergent) after PBH checks of stabilisability of (A, B) and
/// detectability of (A, Q^{1/2}); Q may be singular (SPEC §3).

#include <Eigen/Dense>
#include <string>

namespace empc::offline {

struct DareSummary {
  Eigen::MatrixXd P;       ///< stabilising solution, symmetric positive definite
  Eigen::MatrixXd K;       ///< LQR gain, du = -K xi
  double relative_residual = 0;  ///< ||res||_F / ||P||_F
  int iterations = 0;
  double min_eigenvalue_P = 0;
  double closed_loop_spectral_radius = 0;  ///< rho(A - B K)
};

/// PBH test: for every eigenvalue lambda of A with |lambda| >= 1 - margin,
/// rank [lambda I - A, B] = n. Returns an empty string when stabilisable, else
/// a description of the first uncontrollable mode.
std::string CheckStabilizable(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                              double margin = 1e-9);
/// PBH test of detectability of (A, Q^{1/2}); empty string when detectable.
std::string CheckDetectable(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q,
                            double margin = 1e-9);

/// Solves the DARE. Throws std::invalid_argument (bad dimensions, Q not
/// symmetric PSD, R not PD) or std::domain_error (not stabilisable, not
/// detectable, no convergence) with a message naming the failed check.
DareSummary SolveDare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                      const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R);

/// Eigenvalues of the square matrix A (real Schur form; the solver the PBH
/// tests use). One compiled copy for every caller: Eigen's EigenSolver
/// costs ~20 s of compile time per translation unit.
Eigen::VectorXcd Eigenvalues(const Eigen::MatrixXd& A);

/// Residual matrix of the DARE at P (for independent checks).
Eigen::MatrixXd DareResidual(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                             const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                             const Eigen::MatrixXd& P);

}  // namespace empc::offline
