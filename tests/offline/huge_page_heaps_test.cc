// SPDX-License-Identifier: MIT
// ReexecWithHugePageHeaps (empc/offline/huge_page_heaps.h), through a
// probe program run with controlled environments: it re-executes itself
// once with glibc.malloc.hugetlb=1, keeps its arguments, and leaves
// GLIBC_TUNABLES alone when the caller set it or EMPC_HUGE_PAGES=0.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

namespace {

std::string RunProbe(const std::string& env) {
  const std::string cmd = "env -u GLIBC_TUNABLES -u EMPC_HUGE_PAGES " + env + " " +
                          EMPC_PROBE_PATH + " 'two words' x 2>&1";
  std::string out;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    EXPECT_EQ(pclose(p), 0) << out;
  } else {
    ADD_FAILURE() << "popen failed";
  }
  return out;
}

bool ThpAvailable() {
  std::ifstream f("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string mode;
  return std::getline(f, mode) && mode.find('[') != std::string::npos &&
         mode.find("[never]") == std::string::npos;
}

TEST(HugePageHeaps, ReexecutesOnceWithTheTunableAndTheSameArguments) {
  const std::string out = RunProbe("");
  EXPECT_NE(out.find("arg two words\narg x\n"), std::string::npos) << out;
  EXPECT_NE(out.find(ThpAvailable() ? "tunables glibc.malloc.hugetlb=1\n" : "tunables (unset)\n"),
            std::string::npos)
      << out;
}

TEST(HugePageHeaps, LeavesTheCallersTunablesAndTheOptOutAlone) {
  std::string out = RunProbe("GLIBC_TUNABLES=glibc.malloc.check=0");
  EXPECT_NE(out.find("tunables glibc.malloc.check=0\n"), std::string::npos) << out;
  out = RunProbe("EMPC_HUGE_PAGES=0");
  EXPECT_NE(out.find("tunables (unset)\n"), std::string::npos) << out;
  EXPECT_NE(out.find("arg two words\narg x\n"), std::string::npos) << out;
}

}  // namespace
