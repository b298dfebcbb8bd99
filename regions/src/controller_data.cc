// SPDX-License-Identifier: MIT
#include "empc/regions/controller_data.h"

#include <cmath>
#include <cstdint>

namespace empc::regions {

std::string ControllerData::Validate() const {
  const std::size_t nx = num_states, m = num_inputs, p = num_outputs;
  if (num_states <= 0 || num_inputs <= 0 || num_outputs <= 0 || num_outputs > num_states)
    return "bad dimensions";
  if (horizon <= 0) return "horizon must be positive";
  if (!(sampling_time > 0) || !std::isfinite(sampling_time)) return "sampling time must be > 0";
  if (x_e.size() != nx) return "x_e size";
  if (u_e.size() != m || u_min.size() != m || u_max.size() != m) return "input vector sizes";
  if (y_e.size() != p || y_min.size() != p || y_max.size() != p || sigma0.size() != p)
    return "output vector sizes";
  for (std::size_t i = 0; i < m; ++i)
    if (!(u_min[i] <= u_e[i] && u_e[i] <= u_max[i]))
      return "equilibrium input outside the input bounds";
  // In 64 bits: the dimensions come from a file, and m N or n_x + 2p could
  // overflow 32 (found by fuzz/table_loader_fuzzer). Once these match the
  // QP's (32-bit) sizes, parameter_dim() cannot overflow.
  if (qp.num_variables != std::int64_t{num_inputs} * horizon) return "QP size is not m N";
  if (qp.num_parameters != std::int64_t{num_states} + 2 * std::int64_t{num_outputs})
    return "QP parameter dimension is not n_x + 2p";
  const std::string q = qp.Validate();
  return q.empty() ? q : "qp: " + q;
}

}  // namespace empc::regions
