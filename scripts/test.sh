#!/usr/bin/env bash
# The whole test suite: Release build + ctest, then the library suites built
# with AddressSanitizer + UndefinedBehaviorSanitizer. The Release pass runs
# everything and is the one that checks results in full. The sanitized pass
# is a quick subset (it exists for memory and UB errors, and has to keep the
# whole script well under 20 min on 2 cores):
#  - not built: the command-line tools and the MPI builder (EMPC_BUILD_TOOLS
#    and EMPC_WITH_MPI off), so no cli_*, mpi_* or qp_dump tests: they drive
#    the same library code that the unit tests run sanitized, through shell
#    scripts that take ~4 min of CPU under ASan, and their compile is another
#    ~4 min (the C API test still runs: its fixture table and trajectory are
#    built by the Release empc, EMPC_FIXTURE_EMPC); and the model layer's
#    formula tests (EMPC_SKIP_MODEL_FORMULA_TESTS: closed form vs autodiff,
#    finite differences, RK4, NLopt trims; the code they check runs
#    sanitized in every MPC build and closed loop of the other tests), and
#    the QP's CGAL oracle (EMPC_SKIP_QP_ORACLE_TESTS: an accuracy check, run
#    in full by the Release pass; ~2 min of CPU under ASan for compile and
#    exact arithmetic; the solver runs sanitized in its unit tests and in
#    every MPC test);
#  - skipped: "install" (re-tests packaging, not memory safety), the full
#    N = 5 partitions of paper cases 2 and 3 with their 1e5-point oracles
#    (~160 s CPU under ASan) and the deep tree test of a 2 000-region
#    budgeted table (its tree build, ~65 s under ASan, runs the same builder
#    code as the smaller tables); case 1's full partition and the mp-QP
#    property tests still run;
#  - reduced: the random textbook mp-QPs use 25 000 oracle points instead of 1e5
#    (mpqp_textbook_test.cc), the complete-table oracles of the explicit
#    controller too (explicit_equivalence_test.cc), the partition
#    sections sample 5 000 points instead of 20 000 (partition_slice_test.cc),
#    the budgeted N = 10 table's oracle 5 000 instead of 20 000
#    (mpqp_paper_test.cc), and the tables of the equivalence and section
#    tests score 60 tree planes per cell instead of 300
#    (tests/support/sanitized.h); all via its kSanitized
#    (__SANITIZE_ADDRESS__).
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
      -DCMAKE_C_FLAGS_RELEASE=-O1 -DEMPC_SANITIZE=ON -DEMPC_BUILD_BENCHMARKS=OFF \
      -DEMPC_BUILD_TOOLS=OFF -DEMPC_WITH_MPI=OFF -DEMPC_FIXTURE_EMPC="$PWD/build/bin/empc" \
      -DEMPC_SKIP_MODEL_FORMULA_TESTS=ON -DEMPC_SKIP_QP_ORACLE_TESTS=ON >/dev/null
cmake --build build-asan -j"$(nproc)"
phase "sanitized tests"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j"$(nproc)" -LE "install" \
        -E 'MpqpPaperN5.FullPartitionMatchesTheOnlineQp/"paper-case[23]"|DeepTreeOfABudgetedTableHidesNoRegion'
phase "done"
