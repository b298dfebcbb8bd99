// SPDX-License-Identifier: MIT
#include "empc/deploy/empc_online.h"

#include <cmath>
#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include "empc/online/explicit_controller.h"
#include "empc/regions/table_io.h"

namespace {

using empc::online::ControlStatus;

static_assert(EMPC_STATUS_OPTIMAL == static_cast<int>(ControlStatus::kOptimal));
static_assert(EMPC_STATUS_SOFT_CONSTRAINTS == static_cast<int>(ControlStatus::kSoftConstraints));
static_assert(EMPC_STATUS_BAD_INPUT == static_cast<int>(ControlStatus::kBadInput));
static_assert(EMPC_STATUS_SOLVER_FAILURE == static_cast<int>(ControlStatus::kSolverFailure));
static_assert(EMPC_STATUS_REGION == static_cast<int>(ControlStatus::kRegion));
static_assert(EMPC_STATUS_NOT_READY == static_cast<int>(ControlStatus::kNotReady));

// Copies msg into error as one line (newlines become spaces), truncated.
void SetError(char* error, std::size_t size, const std::string& msg) {
  if (!error || size == 0) return;
  std::size_t n = 0;
  for (; n + 1 < size && n < msg.size(); ++n) {
    const char c = msg[n];
    error[n] = (c == '\n' || c == '\r') ? ' ' : c;
  }
  error[n] = '\0';
}

bool Finite2(const double* v) { return v && std::isfinite(v[0]) && std::isfinite(v[1]); }

}  // namespace

// The table must not move: the controller borrows it. The handle is created
// once with new and never copied.
struct empc_controller {
  empc::regions::Table table;
  empc::online::ExplicitController controller;
  Eigen::Vector2d held_u = Eigen::Vector2d::Zero();  // input applied last (u_e after reset)
};

namespace {

// Copies a controller-data vector (its size is fixed by Setup: 6 or 2).
int Copy(const empc_controller* c, const std::vector<double> empc::regions::ControllerData::*field,
         double* out) {
  if (!c || !out) return -1;
  const std::vector<double>& v = c->table.controller.*field;
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = v[i];
  return 0;
}

}  // namespace

extern "C" {

empc_controller* empc_load(const char* table_path, char* error, size_t error_size) {
  SetError(error, error_size, "");
  if (!table_path) {
    SetError(error, error_size, "empc_load: table path is NULL");
    return nullptr;
  }
  empc_controller* c = nullptr;
  try {
    c = new empc_controller;
    c->table = empc::regions::LoadTable(table_path);
    if (!c->table.is_mpc) {
      SetError(error, error_size,
               std::string(table_path) + ": not an MPC table (no controller data; build it with "
                                         "`empc build --scenario ...`)");
      delete c;
      return nullptr;
    }
    std::string why;
    if (!c->controller.Setup(c->table, {}, &why)) {
      SetError(error, error_size, std::string(table_path) + ": controller set-up failed: " + why);
      delete c;
      return nullptr;
    }
    c->held_u = Eigen::Map<const Eigen::Vector2d>(c->table.controller.u_e.data());
    return c;
  } catch (const empc::regions::TableFileError& e) {
    SetError(error, error_size,
             std::string("table error (") + empc::regions::ToString(e.kind) + "): " + e.what());
  } catch (const std::bad_alloc&) {
    SetError(error, error_size, std::string(table_path) + ": out of memory");
  } catch (const std::exception& e) {
    SetError(error, error_size, std::string(table_path) + ": " + e.what());
  } catch (...) {
    SetError(error, error_size, "empc_load: unknown error");
  }
  delete c;
  return nullptr;
}

void empc_free(empc_controller* controller) { delete controller; }

void empc_warm(empc_controller* c) {
  if (c) c->controller.Warm();
}

int empc_step(empc_controller* c, const double x[6], const double r[2], double u[2],
              empc_step_info* info) {
  empc_step_info local{EMPC_STATUS_INVALID_ARGUMENT, -1, 0.0, 0};
  if (!c || !u || !x || !r) {
    // Misuse: no step. With a handle the held input is still a safe output.
    if (c && u) {
      u[0] = c->held_u[0];
      u[1] = c->held_u[1];
    }
    if (info) *info = local;
    return EMPC_STATUS_INVALID_ARGUMENT;
  }
  const Eigen::Map<const Eigen::VectorXd> xm(x, 6), rm(r, 2);
  const empc::online::ControlOutput out = c->controller.Step(xm, rm);
  u[0] = out.u[0];
  u[1] = out.u[1];
  c->held_u = out.u;
  local.status = static_cast<int>(out.status);
  local.region = out.region;
  local.time_us = out.solve_us;
  local.qp_iterations = out.status == ControlStatus::kRegion ? 0 : out.iterations;
  if (info) *info = local;
  return local.status;
}

void empc_reset(empc_controller* c, const double sigma[2]) {
  if (!c) return;
  const double* s = Finite2(sigma) ? sigma : c->table.controller.sigma0.data();
  c->controller.Reset(Eigen::Vector2d(s[0], s[1]));
  c->held_u = Eigen::Map<const Eigen::Vector2d>(c->table.controller.u_e.data());
}

const char* empc_status_string(int status) {
  if (status == EMPC_STATUS_INVALID_ARGUMENT) return "invalid_argument";
  if (status < EMPC_STATUS_OPTIMAL || status > EMPC_STATUS_NOT_READY) return "unknown";
  return empc::online::ToString(static_cast<ControlStatus>(status));
}

int empc_parameter_dim(const empc_controller* c) { return c ? c->table.parameter_dim : 0; }
int empc_horizon(const empc_controller* c) { return c ? c->table.controller.horizon : 0; }
double empc_sampling_time(const empc_controller* c) {
  return c ? c->table.controller.sampling_time : 0.0;
}
int empc_num_regions(const empc_controller* c) { return c ? c->table.num_regions() : 0; }

int empc_u_e(const empc_controller* c, double u_e[2]) {
  return Copy(c, &empc::regions::ControllerData::u_e, u_e);
}
int empc_x_e(const empc_controller* c, double x_e[6]) {
  return Copy(c, &empc::regions::ControllerData::x_e, x_e);
}
int empc_y_e(const empc_controller* c, double y_e[2]) {
  return Copy(c, &empc::regions::ControllerData::y_e, y_e);
}
int empc_input_bounds(const empc_controller* c, double u_min[2], double u_max[2]) {
  if (!u_min || !u_max) return -1;
  if (Copy(c, &empc::regions::ControllerData::u_min, u_min) != 0) return -1;
  return Copy(c, &empc::regions::ControllerData::u_max, u_max);
}
int empc_sigma(const empc_controller* c, double sigma[2]) {
  if (!c || !sigma) return -1;
  sigma[0] = c->controller.sigma()[0];
  sigma[1] = c->controller.sigma()[1];
  return 0;
}
long empc_hits(const empc_controller* c) { return c ? c->controller.hits() : -1; }
long empc_steps(const empc_controller* c) { return c ? c->controller.steps() : -1; }

}  // extern "C"
