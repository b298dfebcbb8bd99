// SPDX-License-Identifier: MIT
#include "empc/offline/huge_page_heaps.h"

#include <cstdlib>
#include <fstream>
#include <string>

#if defined(__linux__) && defined(__GLIBC__)
#include <unistd.h>
#endif

namespace empc::offline {

void ReexecWithHugePageHeaps(char** argv) {
#if defined(__linux__) && defined(__GLIBC__)
  if (argv == nullptr || argv[0] == nullptr) return;
  if (std::getenv("GLIBC_TUNABLES") != nullptr) return;
  if (const char* opt = std::getenv("EMPC_HUGE_PAGES"); opt != nullptr && std::string(opt) == "0")
    return;
  std::ifstream thp("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string mode;
  if (!std::getline(thp, mode) || mode.find('[') == std::string::npos ||
      mode.find("[never]") != std::string::npos)
    return;
  if (setenv("GLIBC_TUNABLES", "glibc.malloc.hugetlb=1", 1) != 0) return;
  execv("/proc/self/exe", argv);
  unsetenv("GLIBC_TUNABLES");  // the exec failed: on as we are
#else
  (void)argv;
#endif
}

}  // namespace empc::offline
