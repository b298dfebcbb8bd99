// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Conversions between the plain (std::vector, row-major) data of
/// empc::regions and Eigen. Tables and controller data store matrices as
/// row-major std::vector<double>; these are the only conversions used.

#include <Eigen/Core>
#include <vector>

namespace empc::online {

using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// rows x cols matrix from row-major storage (v.size() must be rows * cols).
inline Eigen::MatrixXd MatrixFromRowMajor(const std::vector<double>& v, int rows, int cols) {
  return Eigen::Map<const RowMajorMatrix>(v.data(), rows, cols);
}

inline Eigen::VectorXd VectorFromStd(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

/// Row-major storage of M.
inline std::vector<double> ToRowMajor(const Eigen::MatrixXd& M) {
  std::vector<double> v(static_cast<std::size_t>(M.size()));
  Eigen::Map<RowMajorMatrix>(v.data(), M.rows(), M.cols()) = M;
  return v;
}

inline std::vector<double> ToStdVector(const Eigen::VectorXd& v) {
  return {v.data(), v.data() + v.size()};
}

}  // namespace empc::online
