find_package(benchmark REQUIRED)
# empc_add_benchmark(NAME SOURCES src... LIBS lib...)
function(empc_add_benchmark name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark empc_build_flags)
endfunction()

# The online QP on the paper experiments' QPs, N = 20, 50, 100.
empc_add_benchmark(mpc_qp_bench SOURCES mpc_qp_bench.cc LIBS empc::offline empc::online)

# The online dual active-set QP on synthetic slowly varying MPC-like sequences
# (n = 40, 100, 200), warm and cold.
empc_add_benchmark(qp_solver_bench SOURCES qp_solver_bench.cc LIBS empc::online)

# The packed point location on a saved table, in throughput (hits at the
# leaf's first candidate, their region test, random points, Nearest on
# misses; docs/explicit.md "Session 16"): locator_bench TABLE.empc.
empc_add_benchmark(locator_bench SOURCES locator_bench.cc LIBS empc::online empc::regions_io)

# The offline mp-QP solver: textbook problems, paper cases N = 5 (full) and
# N = 10, 20 (budgeted), 1 vs 2 threads (docs/mpqp.md).
empc_add_benchmark(mpqp_bench SOURCES mpqp_bench.cc LIBS empc::offline empc::online)

# The mp-QP solver's LP sub-solves with our dense LP, GLPK and Clp, on the
# LPs of real regions (docs/mpqp.md). Built when GLPK and Clp are installed
# (scripts/setup.sh installs them).
find_path(EMPC_GLPK_INCLUDE glpk.h)
find_library(EMPC_GLPK_LIB glpk)
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(EMPC_CLP QUIET IMPORTED_TARGET clp)
endif()
if(EMPC_GLPK_INCLUDE AND EMPC_GLPK_LIB AND EMPC_CLP_FOUND)
  empc_add_benchmark(lp_solver_bench SOURCES lp_solver_bench.cc
                     LIBS empc::offline empc::online ${EMPC_GLPK_LIB} PkgConfig::EMPC_CLP)
  target_include_directories(lp_solver_bench PRIVATE ${EMPC_GLPK_INCLUDE} ${PROJECT_SOURCE_DIR}/offline/src)
else()
  message(STATUS "lp_solver_bench: GLPK or Clp not found, not built")
endif()
