// SPDX-License-Identifier: MIT
// Helper of huge_page_heaps_test: calls ReexecWithHugePageHeaps first, as
// empc's main does, then prints its arguments and GLIBC_TUNABLES as the
// (possibly re-executed) process sees them.
#include <cstdio>
#include <cstdlib>

#include "empc/offline/huge_page_heaps.h"

int main(int argc, char** argv) {
  empc::offline::ReexecWithHugePageHeaps(argv);
  for (int i = 1; i < argc; ++i) std::printf("arg %s\n", argv[i]);
  const char* t = std::getenv("GLIBC_TUNABLES");
  std::printf("tunables %s\n", t ? t : "(unset)");
  return 0;
}
