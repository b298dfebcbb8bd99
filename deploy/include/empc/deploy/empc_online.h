/* SPDX-License-Identifier: MIT */
#ifndef EMPC_DEPLOY_EMPC_ONLINE_H_
#define EMPC_DEPLOY_EMPC_ONLINE_H_
/**
 * \file
 * C API of the explicit MPC controller for a real-time loop or a Simulink
 * S-function (empc::deploy). Pure C; no exception crosses this boundary and
 * every function is total: NULL or bad arguments give an error status, a
 * NULL return or a neutral value, never a crash.
 *
 * Each sample, with the measured state x (6) and the reference r (2):
 *   theta = [x - x_e; sigma; r - y_e]
 *   hit:  du_0 = G_l theta + g_l           (explicit table region l)
 *   miss: du_0 = first move of the exact online QP at theta
 *   u     = clamp(u_e + du_0, u_min, u_max),  sigma <- sigma + Ts (r - y)
 * with y = x[0..1]. The handle owns the table and all workspace:
 * empc_load() allocates, empc_step() and empc_reset() never do.
 *
 *   char err[256];
 *   empc_controller* c = empc_load("trms.empc", err, sizeof err);
 *   if (!c) { fprintf(stderr, "%s\n", err); return 1; }
 *   empc_step_info info;
 *   int s = empc_step(c, x, r, u, &info);   // every 20 ms
 *   if (s < 0 || s == EMPC_STATUS_BAD_INPUT || s == EMPC_STATUS_SOLVER_FAILURE) alarm();
 *   empc_free(c);
 *
 * A handle may be used by one thread at a time; distinct handles are
 * independent.
 */

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Opaque controller: the loaded table plus the controller's state. */
typedef struct empc_controller empc_controller;

/**
 * Outcome of empc_step(). Values 0..5 mirror empc::online::ControlStatus;
 * negative values are API misuse (no control step was taken).
 */
typedef enum empc_status {
  EMPC_STATUS_OPTIMAL = 0,          /**< theta outside the table: fallback QP solved exactly */
  EMPC_STATUS_SOFT_CONSTRAINTS = 1, /**< fallback QP: output constraints relaxed (exact penalty) */
  EMPC_STATUS_BAD_INPUT = 2,        /**< NaN/Inf in x or r: last input held, integrator untouched */
  EMPC_STATUS_SOLVER_FAILURE = 3,   /**< fallback QP failed: last input held */
  EMPC_STATUS_REGION = 4,           /**< served from an explicit table region */
  EMPC_STATUS_NOT_READY = 5,        /**< the controller is not set up */
  EMPC_STATUS_INVALID_ARGUMENT = -1 /**< NULL handle, x, r or u */
} empc_status;

/** Diagnostics of one empc_step(). */
typedef struct empc_step_info {
  int status;         /**< an empc_status (same as the return value) */
  int region;         /**< table region used, -1 when none */
  double time_us;     /**< wall time of the lookup or fallback solve [us] */
  int qp_iterations;  /**< active-set iterations of the fallback QP (0 on a hit) */
} empc_step_info;

/**
 * Loads a table file (any archive kind) that carries controller data
 * (an MPC table, built by `empc build`) and sets the controller up with the
 * integrator at the table's sigma0. On failure returns NULL and writes a
 * one-line reason into error (truncated to error_size - 1 characters; error
 * may be NULL). Corrupted, truncated, foreign or newer-format files fail.
 */
empc_controller* empc_load(const char* table_path, char* error, size_t error_size);

/** Frees the controller; NULL is a no-op. */
void empc_free(empc_controller* controller);

/**
 * One sample: x[6] measured state, r[2] reference, u[2] receives the input
 * [V] to apply, info (may be NULL) the diagnostics. Returns the status.
 * u is always finite and within the input bounds when the handle is valid
 * and u is not NULL, also when x or r is NULL (EMPC_STATUS_INVALID_ARGUMENT,
 * last input held). With a NULL handle u is left untouched.
 */
int empc_step(empc_controller* controller, const double x[6], const double r[2], double u[2],
              empc_step_info* info);

/**
 * Reads into the caches the table memory that the next empc_step most
 * likely needs (the previous sample's region and law, the tree's path of
 * the previous parameter), changing nothing else. Where other work evicts
 * the caches between samples, calling it while the measurement is awaited
 * takes those first touches off the step's latency. NULL: a no-op.
 */
void empc_warm(empc_controller* controller);

/**
 * Sets the integrator state and forgets the held input and the warm start.
 * sigma NULL or not finite: the table's sigma0.
 */
void empc_reset(empc_controller* controller, const double sigma[2]);

/** Name of a status ("region", "optimal", ...); "unknown" for other values. */
const char* empc_status_string(int status);

/* ---- getters: 0 / -1 / NaN-free neutral values on a NULL handle ---------- */

/** Parameter dimension of the table (10: x - x_e, sigma, r - y_e); 0 on NULL. */
int empc_parameter_dim(const empc_controller* controller);
/** Prediction horizon N; 0 on NULL. */
int empc_horizon(const empc_controller* controller);
/** Sampling time Ts [s]; 0 on NULL. */
double empc_sampling_time(const empc_controller* controller);
/** Number of stored regions; 0 on NULL. */
int empc_num_regions(const empc_controller* controller);
/** Writes the equilibrium input u_e[2]; returns 0, or -1 on NULL arguments. */
int empc_u_e(const empc_controller* controller, double u_e[2]);
/** Writes the linearisation state x_e[6]; returns 0, or -1 on NULL arguments. */
int empc_x_e(const empc_controller* controller, double x_e[6]);
/** Writes the equilibrium output y_e[2]; returns 0, or -1 on NULL arguments. */
int empc_y_e(const empc_controller* controller, double y_e[2]);
/** Writes the input bounds u_min[2], u_max[2]; returns 0, or -1 on NULL arguments. */
int empc_input_bounds(const empc_controller* controller, double u_min[2], double u_max[2]);
/** Writes the current integrator state sigma[2]; returns 0, or -1 on NULL arguments. */
int empc_sigma(const empc_controller* controller, double sigma[2]);
/** Steps served from the table and all steps since load or reset; -1 on NULL. */
long empc_hits(const empc_controller* controller);
long empc_steps(const empc_controller* controller);

#ifdef __cplusplus
}  /* extern "C" */
#endif

#endif  /* EMPC_DEPLOY_EMPC_ONLINE_H_ */
