// SPDX-License-Identifier: MIT
#pragma once
// Transparent huge pages for the heap of a region-building process.
//
// A long mp-QP build holds gigabytes in millions of small allocations
// (~12 GB for 10^6 regions at N = 20). On the shared VMs this project is
// measured on, faulting that memory in 4 KiB pages cost ~15 % of the run
// (paper-case3 N = 20, 300 000 regions, 2 threads: 9.3-9.5k regions/s,
// 10.9k with huge pages). glibc backs its heaps with transparent huge pages
// (madvise mode) only when told so at start-up, by the tunable
// glibc.malloc.hugetlb=1 in GLIBC_TUNABLES; a running process cannot set it.

namespace empc::offline {

/// Re-executes this program (/proc/self/exe, same argv and environment)
/// with GLIBC_TUNABLES=glibc.malloc.hugetlb=1, once. Does nothing (returns)
/// when GLIBC_TUNABLES is already set (the caller chose its tunables, or
/// this is the re-executed process), when EMPC_HUGE_PAGES=0, when the
/// kernel's transparent huge pages are off ("[never]") or unknown, off
/// Linux/glibc, or when the exec fails (then GLIBC_TUNABLES is unset
/// again and the program runs on as it is). Call it first in main(),
/// before threads or MPI start.
void ReexecWithHugePageHeaps(char** argv);

}  // namespace empc::offline
