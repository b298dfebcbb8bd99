/* SPDX-License-Identifier: MIT */
/* Wire format between `empc rt` (the controller) and the plant process
 * (`empc plant`, or a user's rig I/O driver) over UDP. C99 and C++, header
 * only, no dependencies beyond the C library. docs/deploy.md describes the
 * exchange; this header is the reference.
 *
 * Every packet is one datagram of fixed size, little-endian, no padding:
 *
 *   offset size  field
 *        0    4  magic   0x54524D45 ("EMRT" in byte order E M R T)
 *        4    2  version 1
 *        6    2  type    EMPC_RT_READ | EMPC_RT_WRITE | EMPC_RT_STOP | EMPC_RT_STATE
 *        8    4  seq     sample number k (a STATE echoes the seq of its READ)
 *       12    4  flags   WRITE: EMPC_RT_FLAG_HELD when u is the held input
 *       16 ...   payload (IEEE-754 binary64 values)
 *
 *   READ  (controller -> plant, 16 bytes): measure now and answer with STATE.
 *   WRITE (controller -> plant, 32 bytes): u[2] [V], apply now and hold.
 *   STOP  (controller -> plant, 16 bytes): end of the run.
 *   STATE (plant -> controller, 72 bytes): t [s] (plant time), x[6]
 *         = psi, phi, psidot, phidot, omega_m, omega_t.
 *
 * A datagram of another size, magic, version or type is ignored by both
 * sides. The plant answers to the address the READ came from. */
#ifndef EMPC_DEPLOY_RT_WIRE_H
#define EMPC_DEPLOY_RT_WIRE_H

#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

#define EMPC_RT_MAGIC 0x54524D45u
#define EMPC_RT_VERSION 1u
#define EMPC_RT_READ 1u
#define EMPC_RT_WRITE 2u
#define EMPC_RT_STOP 3u
#define EMPC_RT_STATE 0x81u
#define EMPC_RT_FLAG_HELD 1u
#define EMPC_RT_HEADER_BYTES 16
#define EMPC_RT_WRITE_BYTES 32
#define EMPC_RT_STATE_BYTES 72
#define EMPC_RT_MAX_BYTES 72

typedef struct {
  uint32_t type, seq, flags;
  double t;     /* STATE */
  double x[6];  /* STATE */
  double u[2];  /* WRITE */
} empc_rt_packet;

static inline void empc_rt_put32(unsigned char* p, uint32_t v) {
  p[0] = (unsigned char)v;
  p[1] = (unsigned char)(v >> 8);
  p[2] = (unsigned char)(v >> 16);
  p[3] = (unsigned char)(v >> 24);
}
static inline uint32_t empc_rt_get32(const unsigned char* p) {
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static inline void empc_rt_put_f64(unsigned char* p, double d) {
  uint64_t v;
  memcpy(&v, &d, sizeof v);
  empc_rt_put32(p, (uint32_t)v);
  empc_rt_put32(p + 4, (uint32_t)(v >> 32));
}
static inline double empc_rt_get_f64(const unsigned char* p) {
  const uint64_t v = (uint64_t)empc_rt_get32(p) | (uint64_t)empc_rt_get32(p + 4) << 32;
  double d;
  memcpy(&d, &v, sizeof d);
  return d;
}

/* Size of a packet of this type (0: unknown type). */
static inline int empc_rt_size(uint32_t type) {
  switch (type) {
    case EMPC_RT_READ:
    case EMPC_RT_STOP: return EMPC_RT_HEADER_BYTES;
    case EMPC_RT_WRITE: return EMPC_RT_WRITE_BYTES;
    case EMPC_RT_STATE: return EMPC_RT_STATE_BYTES;
    default: return 0;
  }
}

/* Writes the packet into buf (>= EMPC_RT_MAX_BYTES); returns its size, 0 for an unknown type. */
static inline int empc_rt_encode(const empc_rt_packet* pk, unsigned char* buf) {
  const int n = empc_rt_size(pk->type);
  int i;
  if (n == 0) return 0;
  empc_rt_put32(buf, EMPC_RT_MAGIC);
  buf[4] = (unsigned char)EMPC_RT_VERSION;
  buf[5] = 0;
  buf[6] = (unsigned char)pk->type;
  buf[7] = (unsigned char)(pk->type >> 8);
  empc_rt_put32(buf + 8, pk->seq);
  empc_rt_put32(buf + 12, pk->flags);
  if (pk->type == EMPC_RT_WRITE)
    for (i = 0; i < 2; ++i) empc_rt_put_f64(buf + 16 + 8 * i, pk->u[i]);
  if (pk->type == EMPC_RT_STATE) {
    empc_rt_put_f64(buf + 16, pk->t);
    for (i = 0; i < 6; ++i) empc_rt_put_f64(buf + 24 + 8 * i, pk->x[i]);
  }
  return n;
}

/* Parses a datagram of n bytes; returns 1 on a valid packet, 0 otherwise. */
static inline int empc_rt_decode(const unsigned char* buf, int n, empc_rt_packet* pk) {
  int i;
  uint32_t type;
  if (n < EMPC_RT_HEADER_BYTES || empc_rt_get32(buf) != EMPC_RT_MAGIC) return 0;
  if ((uint32_t)(buf[4] | buf[5] << 8) != EMPC_RT_VERSION) return 0;
  type = (uint32_t)(buf[6] | buf[7] << 8);
  if (empc_rt_size(type) != n) return 0;
  memset(pk, 0, sizeof *pk);
  pk->type = type;
  pk->seq = empc_rt_get32(buf + 8);
  pk->flags = empc_rt_get32(buf + 12);
  if (type == EMPC_RT_WRITE)
    for (i = 0; i < 2; ++i) pk->u[i] = empc_rt_get_f64(buf + 16 + 8 * i);
  if (type == EMPC_RT_STATE) {
    pk->t = empc_rt_get_f64(buf + 16);
    for (i = 0; i < 6; ++i) pk->x[i] = empc_rt_get_f64(buf + 24 + 8 * i);
  }
  return 1;
}

#ifdef __cplusplus
}
#endif

#endif /* EMPC_DEPLOY_RT_WIRE_H */
