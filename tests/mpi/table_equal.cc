// SPDX-License-Identifier: MIT
// table_equal A B: exit 0 when the two table files are byte-identical after
// blanking build_info (free text holding the build's wall time), else 1
// with the first differing field. Used by the MPI equivalence tests.
#include <cstdio>
#include <exception>
#include <string>

#include "empc/regions/table_io.h"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: table_equal A.empc B.empc\n");
    return 2;
  }
  try {
    empc::regions::Table a = empc::regions::LoadTable(argv[1]);
    empc::regions::Table b = empc::regions::LoadTable(argv[2]);
    std::printf("A: %d regions, build_info: %s\nB: %d regions, build_info: %s\n", a.num_regions(),
                a.build_info.c_str(), b.num_regions(), b.build_info.c_str());
    a.build_info.clear();
    b.build_info.clear();
    const std::string sa = empc::regions::SerializeTable(a), sb = empc::regions::SerializeTable(b);
    if (sa == sb) {
      std::printf("equal: %zu bytes\n", sa.size());
      return 0;
    }
    const char* what = a.num_regions() != b.num_regions()         ? "region count"
                       : a.region_halfspace != b.region_halfspace ? "region halfspaces"
                       : a.halfspace_normal != b.halfspace_normal ? "halfspace normals"
                       : a.halfspace_offset != b.halfspace_offset ? "halfspace offsets"
                       : a.law_gain != b.law_gain                 ? "law gains"
                       : a.law_offset != b.law_offset             ? "law offsets"
                       : a.active_row != b.active_row             ? "active sets"
                       : a.tree_normal != b.tree_normal           ? "tree"
                       : a.complete != b.complete                 ? "complete flag"
                                                                  : "other fields";
    std::printf("DIFFERENT (%zu vs %zu bytes): first difference in %s\n", sa.size(), sb.size(), what);
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "table_equal: error: %s\n", e.what());
    return 2;
  }
}
