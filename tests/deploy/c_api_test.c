/* SPDX-License-Identifier: MIT */
/* The C API (empc_online.h) from a C program, as a real-time loop would use
 * it. Usage: deploy_c_api_test TABLE TRAJECTORY SCRATCH_DIR
 *   TABLE        paper-case2 N = 3 table built by `empc build` (ctest fixture)
 *   TRAJECTORY   trajectory.csv of `empc sim --controller online` with the
 *                same scenario and horizon (ctest fixture): replayed sample
 *                by sample, the C API must give the online MPC's inputs
 *   SCRATCH_DIR  where corrupted copies of TABLE are written
 * Exits non-zero when a check failed. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "empc/deploy/empc_online.h"

static int g_failures = 0;

#define CHECK(cond)                                                     \
  do {                                                                  \
    if (!(cond)) {                                                      \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++g_failures;                                                     \
    }                                                                   \
  } while (0)

/* Seeded LCG: uniform in [-1, 1). */
static unsigned long long g_rng = 20240501ull;
static double Uniform(void) {
  g_rng = g_rng * 6364136223846793005ull + 1442695040888963407ull;
  return (double)(g_rng >> 11) / 9007199254740992.0 * 2.0 - 1.0;
}

static int ValidOutcome(int s) {
  return s == EMPC_STATUS_REGION || s == EMPC_STATUS_OPTIMAL || s == EMPC_STATUS_SOFT_CONSTRAINTS;
}

static int InBounds(const double u[2]) {
  return isfinite(u[0]) && isfinite(u[1]) && fabs(u[0]) <= 2.5 && fabs(u[1]) <= 2.5;
}

static char* ReadFile(const char* path, long* size) {
  FILE* f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  *size = ftell(f);
  fseek(f, 0, SEEK_SET);
  char* buf = (char*)malloc((size_t)*size);
  if (buf && fread(buf, 1, (size_t)*size, f) != (size_t)*size) {
    free(buf);
    buf = NULL;
  }
  fclose(f);
  return buf;
}

static void WriteFile(const char* path, const char* data, long size) {
  FILE* f = fopen(path, "wb");
  if (!f) {
    fprintf(stderr, "cannot write %s\n", path);
    exit(2);
  }
  fwrite(data, 1, (size_t)size, f);
  fclose(f);
}

/* Loading `path` must fail with a one-line message containing `expect`. */
static void ExpectLoadFails(const char* path, const char* expect) {
  char err[512];
  memset(err, 'x', sizeof err);
  empc_controller* c = empc_load(path, err, sizeof err);
  CHECK(c == NULL);
  CHECK(strlen(err) > 0 && strlen(err) < sizeof err);
  CHECK(strchr(err, '\n') == NULL);
  if (strstr(err, expect) == NULL) {
    fprintf(stderr, "load of %s: message '%s' lacks '%s'\n", path, err, expect);
    ++g_failures;
  }
  empc_free(c);
}

static void TestLoadFailures(const char* table, const char* dir) {
  char path[1024];
  long size = 0;
  char* bytes = ReadFile(table, &size);
  CHECK(bytes != NULL && size > 64);
  if (!bytes) return;

  ExpectLoadFails("/nonexistent/dir/table.empc", "cannot open");
  CHECK(empc_load(NULL, NULL, 0) == NULL);
  /* A NULL or tiny error buffer is fine. */
  CHECK(empc_load("/nonexistent/table.empc", NULL, 0) == NULL);
  {
    char tiny[4];
    CHECK(empc_load("/nonexistent/table.empc", tiny, sizeof tiny) == NULL);
    CHECK(strlen(tiny) == 3);
  }

  /* One flipped payload byte: checksum mismatch. */
  snprintf(path, sizeof path, "%s/c_api_corrupt.empc", dir);
  bytes[size / 2] ^= 0x5a;
  WriteFile(path, bytes, size);
  ExpectLoadFails(path, "checksum");
  bytes[size / 2] ^= 0x5a;

  /* Truncated. */
  snprintf(path, sizeof path, "%s/c_api_truncated.empc", dir);
  WriteFile(path, bytes, size - 10);
  ExpectLoadFails(path, "truncated");

  /* A foreign file (this test's C source would do; use plain text). */
  snprintf(path, sizeof path, "%s/c_api_foreign.empc", dir);
  WriteFile(path, "not a table at all\n", 19);
  ExpectLoadFails(path, "not an empc table");

  /* A newer format version than this build reads. */
  snprintf(path, sizeof path, "%s/c_api_version.empc", dir);
  bytes[8] = 99;
  WriteFile(path, bytes, size);
  ExpectLoadFails(path, "version");
  free(bytes);
}

static unsigned long long Fnv1a64(const unsigned char* p, long n) {
  unsigned long long h = 1469598103934665603ull;
  for (long i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

static unsigned long long GetLe(const unsigned char* p, int bytes) {
  unsigned long long v = 0;
  for (int i = 0; i < bytes; ++i) v |= (unsigned long long)p[i] << (8 * i);
  return v;
}

/* Regression (fuzz/regressions/bug_binary_bool_byte): a binary payload whose
 * bool byte is neither 0 nor 1, with a valid checksum, was read through
 * Boost's bool load (undefined behaviour) and loaded as a table. It must be
 * rejected as corrupt. The flag is is_mpc, right after three strings. */
static void TestBugBinaryBoolByte(const char* table, const char* dir) {
  long size = 0;
  unsigned char* bytes = (unsigned char*)ReadFile(table, &size);
  CHECK(bytes != NULL && GetLe(bytes + 12, 4) == 0); /* a binary archive */
  if (!bytes) return;
  long at = 32;
  for (int i = 0; i < 3 && at + 8 <= size; ++i) at += 8 + (long)GetLe(bytes + at, 8);
  CHECK(at < size && bytes[at] == 1); /* is_mpc */
  if (at < size) {
    bytes[at] = 2;
    const unsigned long long h = Fnv1a64(bytes + 32, size - 32);
    for (int i = 0; i < 8; ++i) bytes[24 + i] = (unsigned char)(h >> (8 * i));
    char path[1024];
    snprintf(path, sizeof path, "%s/c_api_bool_byte.empc", dir);
    WriteFile(path, (const char*)bytes, size);
    ExpectLoadFails(path, "corrupt");
  }
  free(bytes);
}

static void TestNullAndStrings(void) {
  double x[6] = {0}, r[2] = {0}, u[2] = {7, 7}, v[2];
  empc_step_info info;
  CHECK(empc_step(NULL, x, r, u, &info) == EMPC_STATUS_INVALID_ARGUMENT);
  CHECK(info.status == EMPC_STATUS_INVALID_ARGUMENT && info.region == -1);
  CHECK(u[0] == 7 && u[1] == 7); /* untouched without a handle */
  CHECK(empc_step(NULL, NULL, NULL, NULL, NULL) == EMPC_STATUS_INVALID_ARGUMENT);
  empc_warm(NULL); /* a no-op */
  empc_reset(NULL, NULL);
  empc_free(NULL);
  CHECK(empc_parameter_dim(NULL) == 0 && empc_horizon(NULL) == 0);
  CHECK(empc_sampling_time(NULL) == 0 && empc_num_regions(NULL) == 0);
  CHECK(empc_u_e(NULL, v) == -1 && empc_x_e(NULL, x) == -1 && empc_y_e(NULL, v) == -1);
  CHECK(empc_input_bounds(NULL, v, v) == -1 && empc_sigma(NULL, v) == -1);
  CHECK(empc_hits(NULL) == -1 && empc_steps(NULL) == -1);

  CHECK(strcmp(empc_status_string(EMPC_STATUS_REGION), "region") == 0);
  CHECK(strcmp(empc_status_string(EMPC_STATUS_OPTIMAL), "optimal") == 0);
  CHECK(strcmp(empc_status_string(EMPC_STATUS_SOFT_CONSTRAINTS), "soft_constraints") == 0);
  CHECK(strcmp(empc_status_string(EMPC_STATUS_BAD_INPUT), "bad_input") == 0);
  CHECK(strcmp(empc_status_string(EMPC_STATUS_SOLVER_FAILURE), "solver_failure") == 0);
  CHECK(strcmp(empc_status_string(EMPC_STATUS_NOT_READY), "not_ready") == 0);
  CHECK(strcmp(empc_status_string(EMPC_STATUS_INVALID_ARGUMENT), "invalid_argument") == 0);
  CHECK(strcmp(empc_status_string(42), "unknown") == 0);
  CHECK(strcmp(empc_status_string(-7), "unknown") == 0);
}

static void TestController(const char* table, const char* trajectory) {
  char err[512];
  empc_controller* c = empc_load(table, err, sizeof err);
  if (!c) {
    fprintf(stderr, "empc_load(%s) failed: %s\n", table, err);
    ++g_failures;
    return;
  }
  CHECK(err[0] == '\0');
  CHECK(empc_parameter_dim(c) == 10);
  CHECK(empc_horizon(c) == 3);
  CHECK(empc_sampling_time(c) > 0);
  CHECK(empc_num_regions(c) > 0);
  double x_e[6], y_e[2], u_e[2], u_min[2], u_max[2], sigma[2];
  CHECK(empc_x_e(c, x_e) == 0 && empc_y_e(c, y_e) == 0 && empc_u_e(c, u_e) == 0);
  CHECK(empc_input_bounds(c, u_min, u_max) == 0);
  CHECK(u_min[0] <= u_e[0] && u_e[0] <= u_max[0] && u_min[1] <= u_e[1] && u_e[1] <= u_max[1]);
  CHECK(empc_u_e(c, NULL) == -1 && empc_input_bounds(c, NULL, u_max) == -1);
  CHECK(x_e[0] == 0 && y_e[0] == 0 && isfinite(x_e[4])); /* paper-case2: linearised at 0 */

  /* Replay the online MPC's closed loop: same x and r each sample, so the
   * same sigma and theta; the explicit input must equal the online one
   * (CSV written with 10 significant digits). */
  FILE* f = fopen(trajectory, "r");
  CHECK(f != NULL);
  if (!f) {
    empc_free(c);
    return;
  }
  char line[1024];
  CHECK(fgets(line, sizeof line, f) != NULL); /* header */
  int counts[6] = {0}, rows = 0;
  double x[6], r[2], u[2], held[2], sim_u[2], sim_sigma[2], worst = 0;
  empc_step_info info;
  int s = 0;
  while (fgets(line, sizeof line, f)) {
    int k;
    double t;
    if (sscanf(line, "%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &k, &t, &x[0],
               &x[1], &x[2], &x[3], &x[4], &x[5], &sim_u[0], &sim_u[1], &r[0], &r[1],
               &sim_sigma[0], &sim_sigma[1]) != 14) {
      fprintf(stderr, "bad trajectory line: %s", line);
      ++g_failures;
      break;
    }
    if (rows == 0) empc_reset(c, sim_sigma);
    CHECK(empc_sigma(c, sigma) == 0);
    CHECK(fabs(sigma[0] - sim_sigma[0]) < 1e-7 && fabs(sigma[1] - sim_sigma[1]) < 1e-7);
    if (rows % 2) empc_warm(c); /* (changes nothing: the replay still matches) */
    s = empc_step(c, x, r, u, &info);
    CHECK(ValidOutcome(s));
    CHECK(info.status == s);
    CHECK((s == EMPC_STATUS_REGION) == (info.region >= 0));
    CHECK(s != EMPC_STATUS_REGION || info.qp_iterations == 0);
    CHECK(InBounds(u));
    CHECK(u[0] >= u_min[0] && u[0] <= u_max[0] && u[1] >= u_min[1] && u[1] <= u_max[1]);
    CHECK(info.time_us >= 0 && info.qp_iterations >= 0);
    for (int i = 0; i < 2; ++i) {
      const double d = fabs(u[i] - sim_u[i]);
      if (d > worst) worst = d;
    }
    if (s >= 0 && s < 6) ++counts[s];
    ++rows;
  }
  fclose(f);
  printf("replay of %d samples: %d region, %d fallback QP, %d soft; |u - u_online| <= %.2e\n",
         rows, counts[EMPC_STATUS_REGION], counts[EMPC_STATUS_OPTIMAL],
         counts[EMPC_STATUS_SOFT_CONSTRAINTS], worst);
  CHECK(rows >= 400);
  CHECK(worst < 1e-6);
  CHECK(counts[EMPC_STATUS_REGION] > rows / 2);
  CHECK(empc_steps(c) == rows && empc_hits(c) == counts[EMPC_STATUS_REGION]);

  /* Large seeded disturbances around the last sample: statuses stay valid
   * and the input within the bounds (table or fallback). */
  const double x_last[6] = {x[0], x[1], x[2], x[3], x[4], x[5]};
  for (int k = 0; k < 100; ++k) {
    double xd[6];
    for (int i = 0; i < 6; ++i) xd[i] = x_last[i] + (i < 4 ? 0.5 : 50.0) * Uniform();
    s = empc_step(c, xd, r, u, &info);
    CHECK(ValidOutcome(s) || s == EMPC_STATUS_SOLVER_FAILURE);
    CHECK(InBounds(u));
  }

  /* NaN / Inf measurement or reference: held input, integrator untouched. */
  double before[2], after[2];
  CHECK(empc_sigma(c, before) == 0);
  held[0] = u[0];
  held[1] = u[1];
  x[3] = NAN;
  s = empc_step(c, x, r, u, &info);
  CHECK(s == EMPC_STATUS_BAD_INPUT && info.status == s && info.region == -1);
  CHECK(InBounds(u) && u[0] == held[0] && u[1] == held[1]);
  x[3] = x_e[3];
  r[1] = INFINITY;
  s = empc_step(c, x, r, u, &info);
  CHECK(s == EMPC_STATUS_BAD_INPUT);
  CHECK(InBounds(u) && u[0] == held[0] && u[1] == held[1]);
  CHECK(empc_sigma(c, after) == 0 && after[0] == before[0] && after[1] == before[1]);
  r[1] = y_e[1];

  /* NULL arrays with a valid handle: misuse, the held input is still given. */
  u[0] = u[1] = 99;
  CHECK(empc_step(c, NULL, r, u, &info) == EMPC_STATUS_INVALID_ARGUMENT);
  CHECK(u[0] == held[0] && u[1] == held[1]);
  CHECK(empc_step(c, x, NULL, u, NULL) == EMPC_STATUS_INVALID_ARGUMENT);
  CHECK(empc_step(c, x, r, NULL, &info) == EMPC_STATUS_INVALID_ARGUMENT);
  CHECK(empc_sigma(c, after) == 0 && after[0] == before[0] && after[1] == before[1]);

  /* Reset with a non-finite sigma falls back to sigma0 (finite). */
  const double bad_sigma[2] = {NAN, 0};
  empc_reset(c, bad_sigma);
  CHECK(empc_sigma(c, sigma) == 0 && isfinite(sigma[0]) && isfinite(sigma[1]));
  CHECK(empc_steps(c) == 0);
  empc_reset(c, NULL);
  s = empc_step(c, x_e, y_e, u, &info);
  CHECK(ValidOutcome(s) && InBounds(u));
  empc_free(c);
}

int main(int argc, char** argv) {
  if (argc != 4) {
    fprintf(stderr, "usage: %s TABLE TRAJECTORY SCRATCH_DIR\n", argv[0]);
    return 2;
  }
  TestNullAndStrings();
  TestLoadFailures(argv[1], argv[3]);
  TestBugBinaryBoolByte(argv[1], argv[3]);
  TestController(argv[1], argv[2]);
  if (g_failures) {
    fprintf(stderr, "%d check(s) failed\n", g_failures);
    return 1;
  }
  printf("c_api_test: all checks passed\n");
  return 0;
}
