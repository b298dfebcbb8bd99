/* SPDX-License-Identifier: MIT */
/* rt_wire.h from C99: byte layout of every packet type (the documented wire
 * format), round trips, and rejection of malformed datagrams. */
#include <stdio.h>
#include <string.h>

#include "empc/deploy/rt_wire.h"

static int failures = 0;
#define CHECK(c)                                                   \
  do {                                                             \
    if (!(c)) {                                                    \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #c); \
      ++failures;                                                  \
    }                                                              \
  } while (0)

int main(void) {
  unsigned char buf[EMPC_RT_MAX_BYTES + 8];
  empc_rt_packet p, q;
  int n, i;
  const double one = 1.0;
  unsigned char one_le[8];

  /* 1.0 as little-endian IEEE-754 binary64: 00 00 00 00 00 00 f0 3f */
  memset(one_le, 0, sizeof one_le);
  one_le[6] = 0xf0;
  one_le[7] = 0x3f;

  memset(&p, 0, sizeof p);
  p.type = EMPC_RT_READ;
  p.seq = 0x01020304u;
  n = empc_rt_encode(&p, buf);
  CHECK(n == 16);
  CHECK(memcmp(buf, "EMRT", 4) == 0);                 /* magic in byte order */
  CHECK(buf[4] == 1 && buf[5] == 0);                  /* version 1 */
  CHECK(buf[6] == 1 && buf[7] == 0);                  /* type READ */
  CHECK(buf[8] == 4 && buf[9] == 3 && buf[10] == 2 && buf[11] == 1);  /* seq LE */
  CHECK(empc_rt_decode(buf, n, &q) == 1 && q.type == EMPC_RT_READ && q.seq == p.seq);

  memset(&p, 0, sizeof p);
  p.type = EMPC_RT_WRITE;
  p.seq = 7;
  p.flags = EMPC_RT_FLAG_HELD;
  p.u[0] = one;
  p.u[1] = -2.5;
  n = empc_rt_encode(&p, buf);
  CHECK(n == 32);
  CHECK(buf[12] == 1);
  CHECK(memcmp(buf + 16, one_le, 8) == 0);
  CHECK(empc_rt_decode(buf, n, &q) == 1 && q.flags == EMPC_RT_FLAG_HELD && q.u[0] == 1.0 &&
        q.u[1] == -2.5);

  memset(&p, 0, sizeof p);
  p.type = EMPC_RT_STATE;
  p.seq = 4000000000u;
  p.t = 12.34;
  for (i = 0; i < 6; ++i) p.x[i] = 0.125 * i - 1e-300;
  n = empc_rt_encode(&p, buf);
  CHECK(n == 72);
  CHECK(buf[6] == 0x81 && buf[7] == 0);
  CHECK(empc_rt_decode(buf, n, &q) == 1 && q.seq == p.seq && q.t == p.t);
  for (i = 0; i < 6; ++i) CHECK(q.x[i] == p.x[i]);

  /* malformed: wrong size for the type, bad magic, version, unknown type */
  CHECK(empc_rt_decode(buf, n - 1, &q) == 0);
  CHECK(empc_rt_decode(buf, 16, &q) == 0);
  CHECK(empc_rt_decode(buf, 3, &q) == 0);
  buf[0] ^= 1;
  CHECK(empc_rt_decode(buf, n, &q) == 0);
  buf[0] ^= 1;
  buf[4] = 2;
  CHECK(empc_rt_decode(buf, n, &q) == 0);
  buf[4] = 1;
  buf[6] = 0x55;
  CHECK(empc_rt_decode(buf, n, &q) == 0);
  p.type = 0x55;
  CHECK(empc_rt_encode(&p, buf) == 0);

  memset(&p, 0, sizeof p);
  p.type = EMPC_RT_STOP;
  CHECK(empc_rt_encode(&p, buf) == 16 && empc_rt_decode(buf, 16, &q) == 1 && q.type == EMPC_RT_STOP);

  if (failures == 0) printf("rt wire format: all checks passed\n");
  return failures == 0 ? 0 : 1;
}
