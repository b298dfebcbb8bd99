// SPDX-License-Identifier: MIT
#include "empc/offline/riccati.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace empc::offline {
namespace {

// Rank of the complex n x k matrix M = Mr + i Mi through its real embedding
//   E = [Mr  -Mi]
//       [Mi   Mr]   (2n x 2k),  rank E = 2 rank M,
// by SVD with a relative tolerance. (The real SVD of E gives the same ranks
// as a complex JacobiSVD of M, which cost ~20 s more compile time here.)
Eigen::Index ComplexRank(const Eigen::MatrixXd& Mr, const Eigen::MatrixXd& Mi) {
  const Eigen::Index n = Mr.rows(), k = Mr.cols();
  if (n == 0 || k == 0) return 0;
  Eigen::MatrixXd E(2 * n, 2 * k);
  E << Mr, -Mi, Mi, Mr;
  const Eigen::VectorXd s = Eigen::JacobiSVD<Eigen::MatrixXd>(E).singularValues();
  const double tol = 1e-10 * std::max(1.0, s(0));
  return (s.array() > tol).count() / 2;
}

// PBH test: every mode |lambda| >= 1 - margin of A must keep
// [lambda I - A, W] (columns) or [lambda I - A; W] (rows) at rank n.
std::string PbhCheck(const Eigen::MatrixXd& A, const Eigen::MatrixXd& W,
                     bool columns, double margin, const char* what) {
  const Eigen::Index n = A.rows();
  const Eigen::VectorXcd eig = Eigenvalues(A);
  for (Eigen::Index i = 0; i < n; ++i) {
    const std::complex<double> lambda = eig(i);
    if (std::abs(lambda) < 1.0 - margin) continue;
    // M = Mr + i Mi = [lambda I - A, W] or [lambda I - A; W]: only its
    // leading n x n block has an imaginary part, Im(lambda) I.
    const Eigen::Index rows = columns ? n : n + W.rows(), cols = columns ? n + W.cols() : n;
    Eigen::MatrixXd Mr(rows, cols), Mi = Eigen::MatrixXd::Zero(rows, cols);
    Mr << lambda.real() * Eigen::MatrixXd::Identity(n, n) - A, W;  // (fills right or below)
    Mi.topLeftCorner(n, n).diagonal().setConstant(lambda.imag());
    if (ComplexRank(Mr, Mi) < n) {
      std::ostringstream os;
      os << "not " << what << ": mode lambda = " << lambda.real()
         << (lambda.imag() >= 0 ? "+" : "") << lambda.imag() << "i (|lambda| = "
         << std::abs(lambda) << ") fails the PBH rank test";
      return os.str();
    }
  }
  return {};
}

}  // namespace

Eigen::VectorXcd Eigenvalues(const Eigen::MatrixXd& A) {
  if (A.rows() != A.cols()) throw std::invalid_argument("eigenvalues: matrix is not square");
  if (A.size() == 0) return {};
  return Eigen::EigenSolver<Eigen::MatrixXd>(A, /*computeEigenvectors=*/false).eigenvalues();
}

std::string CheckStabilizable(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                              double margin) {
  return PbhCheck(A, B, true, margin, "stabilisable");
}

std::string CheckDetectable(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q,
                            double margin) {
  // Q = V D V' (PSD) -> Q^{1/2}' = D^{1/2} V'; rows of Q^{1/2} span what Q sees.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Q);
  const Eigen::MatrixXd root =
      es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
      es.eigenvectors().transpose();
  return PbhCheck(A, root, false, margin, "detectable");
}

Eigen::MatrixXd DareResidual(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                             const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                             const Eigen::MatrixXd& P) {
  const Eigen::MatrixXd S = R + B.transpose() * P * B;
  const Eigen::MatrixXd BPA = B.transpose() * P * A;
  return A.transpose() * P * A - BPA.transpose() * S.ldlt().solve(BPA) + Q - P;
}

DareSummary SolveDare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                      const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R) {
  const Eigen::Index n = A.rows(), m = B.cols();
  if (A.cols() != n || B.rows() != n || Q.rows() != n || Q.cols() != n ||
      R.rows() != m || R.cols() != m)
    throw std::invalid_argument("dare: dimension mismatch between A, B, Q, R");
  if (!A.allFinite() || !B.allFinite() || !Q.allFinite() || !R.allFinite())
    throw std::invalid_argument("dare: non-finite matrices");
  if ((Q - Q.transpose()).norm() > 1e-12 * (1 + Q.norm()))
    throw std::invalid_argument("dare: Q is not symmetric");
  if (Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Q).eigenvalues().minCoeff() <
      -1e-12 * (1 + Q.norm()))
    throw std::invalid_argument("dare: Q is not positive semidefinite");
  Eigen::LLT<Eigen::MatrixXd> rllt(R);
  if (rllt.info() != Eigen::Success)
    throw std::invalid_argument("dare: R is not positive definite");
  if (auto why = CheckStabilizable(A, B); !why.empty())
    throw std::domain_error("dare: (A, B) " + why);
  if (auto why = CheckDetectable(A, Q); !why.empty())
    throw std::domain_error("dare: (A, Q) " + why);

  // SDA: A_k, G_k = B R^-1 B', H_k = Q;  W = I + G_k H_k
  //   A+ = A_k W^-1 A_k,  G+ = G_k + A_k W^-1 G_k A_k',  H+ = H_k + A_k' H_k W^-1 A_k
  // H_k -> P quadratically.
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd Ak = A, Gk = B * rllt.solve(B.transpose()), Hk = Q;
  DareSummary s;
  for (s.iterations = 1; s.iterations <= 100; ++s.iterations) {
    const Eigen::PartialPivLU<Eigen::MatrixXd> W(I + Gk * Hk);
    const Eigen::MatrixXd WiA = W.solve(Ak);
    const Eigen::MatrixXd WiG = W.solve(Gk);
    const Eigen::MatrixXd Hn = Hk + Ak.transpose() * Hk * WiA;
    const Eigen::MatrixXd Gn = Gk + Ak * WiG * Ak.transpose();
    Ak = Ak * WiA;
    const double change = (Hn - Hk).norm() / std::max(1.0, Hn.norm());
    Hk = 0.5 * (Hn + Hn.transpose());
    Gk = 0.5 * (Gn + Gn.transpose());
    if (!Hk.allFinite()) break;
    if (change < 1e-15) break;
  }
  if (!Hk.allFinite()) throw std::domain_error("dare: doubling diverged");
  s.P = Hk;
  s.relative_residual =
      DareResidual(A, B, Q, R, s.P).norm() / std::max(1e-300, s.P.norm());
  const Eigen::MatrixXd S = R + B.transpose() * s.P * B;
  s.K = S.ldlt().solve(B.transpose() * s.P * A);
  s.min_eigenvalue_P =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(s.P).eigenvalues().minCoeff();
  s.closed_loop_spectral_radius = Eigenvalues(A - B * s.K).cwiseAbs().maxCoeff();
  if (s.relative_residual > 1e-9 || !(s.closed_loop_spectral_radius < 1.0))
    throw std::domain_error("dare: no stabilising solution found (residual " +
                            std::to_string(s.relative_residual) + ")");
  return s;
}

}  // namespace empc::offline
