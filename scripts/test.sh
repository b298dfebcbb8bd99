#!/usr/bin/env bash
# The whole test suite: Release build + ctest, then the same suite built with
# AddressSanitizer + UndefinedBehaviorSanitizer. The sanitized pass is a
# quick subset (it exists for memory and UB errors; the Release pass runs
# everything and is the one that checks results in full):
#  - skipped: "install" (re-tests packaging, not memory safety), "exact_dump"
#    (CGAL's exact check of the experiments' dumped QPs: CGAL's rational
#    arithmetic is ~50x slower under ASan) and the full N = 5 partitions of
#    paper cases 2 and 3 with their 1e5-point oracles (~160 s CPU under
#    ASan), and the MPI equivalence runs on cases 2 and 3 and the resume
#    after a budget stop (2-3 sanitized ranks each, ~230 s), and the deep
#    tree test of a 2 000-region budgeted table (its tree build, ~65 s under
#    ASan, runs the same builder code as the smaller tables); case 1's full
#    partition, the mp-QP property tests, the MPI runs on case 1 and the
#    general mp-QP, the MPI jobs and the resume after kill -9 still run;
#  - reduced: the CGAL oracle tests check every third problem of each
#    family and one n = 40 MPC-like problem (qp_cgal_oracle_test.cc), the
#    random textbook mp-QPs use 25 000 oracle points instead of 1e5
#    (mpqp_textbook_test.cc); both via __SANITIZE_ADDRESS__.
set -euo pipefail
cd "$(dirname "$0")/.."
phase() { echo "== test.sh: $1 (at ${SECONDS} s)"; }
phase "setup + Release build"
bash scripts/setup.sh
phase "Release tests"
ctest --test-dir build --output-on-failure -j"$(nproc)"

# -O1 without debug info: the sanitizers need neither -O2 nor -g, and the
# template-heavy sources (Eigen, CGAL) compile several times faster so.
phase "sanitized build"
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE=-O1 \
      -DCMAKE_C_FLAGS_RELEASE=-O1 -DEMPC_SANITIZE=ON -DEMPC_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-asan -j"$(nproc)"
phase "sanitized tests"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j"$(nproc)" -LE "install|exact_dump" \
        -E 'MpqpPaperN5.FullPartitionMatchesTheOnlineQp/"paper-case[23]"|mpi_equivalence_case[23]|mpi_resume_budget|DeepTreeOfABudgetedTableHidesNoRegion'
phase "done"
