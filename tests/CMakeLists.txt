find_package(GTest REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
include(GoogleTest)

# empc_add_gtest(NAME SOURCES src... LIBS lib... [LABELS l...] [NO_PCH])
# The first test precompiles GoogleTest and Eigen; the others reuse its
# header, except NO_PCH ones (their own Eigen configuration, e.g.
# EIGEN_RUNTIME_NO_MALLOC, must be what Eigen is parsed with).
function(empc_add_gtest name)
  cmake_parse_arguments(T "NO_PCH" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main
                                        empc_build_flags)
  if(NOT T_NO_PCH)
    get_property(donor GLOBAL PROPERTY EMPC_GTEST_PCH_DONOR)
    if(donor)
      empc_reuse_precompiled_headers(${name} ${donor})
    else()
      target_link_libraries(${name} PRIVATE Eigen3::Eigen)
      empc_precompile_headers(${name} <gtest/gtest.h> <Eigen/Dense>)
      set_property(GLOBAL PROPERTY EMPC_GTEST_PCH_DONOR ${name})
    endif()
  endif()
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS "${T_LABELS}")
endfunction()

# ---- regions ---------------------------------------------------------------
empc_add_gtest(regions_qp_data_test SOURCES regions/qp_data_test.cc
               LIBS empc::regions)
empc_add_gtest(regions_table_io_test SOURCES regions/table_io_test.cc
               LIBS empc::regions_io empc::offline)
target_compile_definitions(regions_table_io_test PRIVATE
                           EMPC_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")

# ---- offline: model ----------------------------------------------------------
# The model layer's formula checks (closed form vs autodiff, finite
# differences, fine RK4, NLopt) are arithmetic on small Eigen objects; the
# code they check runs sanitized in every MPC build and closed loop of the
# other tests. The sanitized pass of scripts/test.sh skips compiling them
# (~1 min of CPU under ASan), the Release pass runs them.
option(EMPC_SKIP_MODEL_FORMULA_TESTS "Do not build the model layer's formula tests" OFF)
if(NOT EMPC_SKIP_MODEL_FORMULA_TESTS)
  empc_add_gtest(offline_model_test SOURCES offline/trms_model_test.cc
                 LIBS empc::offline)
  empc_add_gtest(offline_linearization_test SOURCES offline/linearization_test.cc
                 LIBS empc::offline)
  empc_add_gtest(offline_discretization_test SOURCES offline/discretization_test.cc
                 LIBS empc::offline)
  empc_add_gtest(offline_trim_test SOURCES offline/trim_test.cc
                 LIBS empc::offline LABELS trim)
endif()

# ---- offline: MPC formulation --------------------------------------------------
empc_add_gtest(offline_mpc_formulation_test SOURCES offline/mpc_formulation_test.cc
               LIBS empc::offline)
empc_add_gtest(offline_scenario_test SOURCES offline/scenario_test.cc
               LIBS empc::offline nlohmann_json::nlohmann_json)
target_compile_definitions(offline_scenario_test PRIVATE EMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
empc_add_gtest(offline_table_builder_test SOURCES offline/table_builder_test.cc
               LIBS empc::offline)
empc_add_gtest(offline_qp_batch_test SOURCES offline/qp_batch_test.cc LIBS empc::offline)
empc_add_gtest(offline_closed_loop_test SOURCES offline/closed_loop_test.cc
               LIBS empc::offline LABELS closed_loop)
empc_add_gtest(offline_fallback_qp_test SOURCES offline/fallback_qp_test.cc
               LIBS empc::offline)

# ---- offline: mp-QP ----------------------------------------------------------
empc_add_gtest(offline_mpqp_textbook_test SOURCES offline/mpqp_textbook_test.cc
               LIBS empc::offline)
empc_add_gtest(offline_mpqp_paper_test SOURCES offline/mpqp_paper_test.cc
               LIBS empc::offline LABELS slow)
empc_add_gtest(offline_mpqp_certify_test SOURCES offline/mpqp_certify_test.cc
               LIBS empc::offline)
# The solver's private LP (offline/src/mpqp_lp.h), checked by LP duality, and its
# kernels (mpqp_kernels.h) against plain references.
empc_add_gtest(offline_mpqp_lp_test SOURCES offline/mpqp_lp_test.cc LIBS empc::offline)
target_include_directories(offline_mpqp_lp_test PRIVATE ${PROJECT_SOURCE_DIR}/offline/src)
target_compile_definitions(offline_mpqp_lp_test PRIVATE
                           EMPC_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")

# The region builders' heap in transparent huge pages: the re-exec, through
# a probe program run with controlled environments.
add_executable(huge_page_probe offline/huge_page_probe.cc)
target_link_libraries(huge_page_probe PRIVATE empc::offline empc_build_flags)
empc_add_gtest(offline_huge_page_heaps_test SOURCES offline/huge_page_heaps_test.cc LIBS empc::offline)
target_compile_definitions(offline_huge_page_heaps_test PRIVATE
                           EMPC_PROBE_PATH="$<TARGET_FILE:huge_page_probe>")
add_dependencies(offline_huge_page_heaps_test huge_page_probe)

# ---- explicit controller (tables built by offline/, evaluated by online/) -----
empc_add_gtest(offline_explicit_equivalence_test SOURCES offline/explicit_equivalence_test.cc
               LIBS empc::offline LABELS explicit)

# ---- seeing and tuning (issue 7) ----------------------------------------------
empc_add_gtest(offline_partition_slice_test SOURCES offline/partition_slice_test.cc
               LIBS empc::offline LABELS explicit)
empc_add_gtest(offline_tuning_test SOURCES offline/tuning_test.cc LIBS empc::offline)
# ---- build jobs, bundles, gain scheduling (issue 6) ---------------------------
empc_add_gtest(offline_build_jobs_test SOURCES offline/build_jobs_test.cc
               LIBS empc::offline empc::bundle LABELS deploy)
empc_add_gtest(offline_scheduling_test SOURCES offline/scheduling_test.cc
               LIBS empc::offline empc::bundle LABELS deploy)

# ---- online -----------------------------------------------------------------
# Unit tests + allocation proof: the solver from empc_online_nomalloc (the
# online sources with EIGEN_RUNTIME_NO_MALLOC, online/CMakeLists.txt;
# NO_PCH: the shared precompiled header was parsed without it), and
# support/malloc_counter.cc replaces the global operator new/delete in this
# executable only.
empc_add_gtest(online_active_set_qp_test
               SOURCES online/active_set_qp_test.cc support/malloc_counter.cc
               LIBS empc_online_nomalloc LABELS online NO_PCH)
# Oracle: random and degenerate QPs against CGAL's exact QP solver (Gmpzf).
# It checks the QP's accuracy, which the Release pass does in full; the
# sanitized pass of scripts/test.sh skips it (EMPC_SKIP_QP_ORACLE_TESTS: its
# compile and its exact arithmetic cost ~2 min of CPU under ASan, and the
# solver code runs sanitized in online_active_set_qp_test and every MPC
# test).
option(EMPC_SKIP_QP_ORACLE_TESTS "Do not build the QP's exact (CGAL) oracle tests" OFF)
find_package(CGAL REQUIRED)
if(NOT EMPC_SKIP_QP_ORACLE_TESTS)
  empc_add_gtest(online_qp_cgal_oracle_test SOURCES online/qp_cgal_oracle_test.cc
                 LIBS empc::online CGAL::CGAL LABELS online)
endif()
# The same oracle on QPs dumped from the closed-loop experiments (every 10th).
if(EMPC_BUILD_TOOLS AND NOT EMPC_SKIP_QP_ORACLE_TESTS)
  foreach(case 1 2 3)
    add_test(NAME qp_dump_paper_case${case}
             COMMAND $<TARGET_FILE:empc> sim --scenario paper-case${case} --controller online
                     --out ${CMAKE_CURRENT_BINARY_DIR}/qp_dump_case${case} --no-plot --no-unconstrained
                     --dump-qps ${CMAKE_CURRENT_BINARY_DIR}/qp_dump_case${case}.txt)
    set_tests_properties(qp_dump_paper_case${case} PROPERTIES FIXTURES_SETUP qp_dump_case${case})
    add_test(NAME online_qp_oracle_experiment_dump_case${case}
             COMMAND online_qp_cgal_oracle_test --gtest_filter=*BatchFile*)
    set_tests_properties(online_qp_oracle_experiment_dump_case${case} PROPERTIES
      FIXTURES_REQUIRED qp_dump_case${case} LABELS "online;exact_dump"
      ENVIRONMENT "EMPC_QP_BATCH=${CMAKE_CURRENT_BINARY_DIR}/qp_dump_case${case}.txt;EMPC_QP_BATCH_STRIDE=30")
  endforeach()
endif()


# ---- deploy (C API, fuzzing) -------------------------------------------------
# The C API from a C program, against a table and an online closed loop
# built at test time (fixture).
# The loader fuzzer's ctests (20 s smoke run, replay of fuzz/regressions/) live
# in fuzz/CMakeLists.txt and exist only with EMPC_BUILD_FUZZERS=ON.
# A tree built without tools (the sanitized pass of scripts/test.sh) builds
# these fixtures with the empc named by EMPC_FIXTURE_EMPC, so that the C API
# itself still runs under the sanitizers.
set(EMPC_FIXTURE_EMPC "" CACHE FILEPATH
    "empc program that builds the C API test's fixtures when EMPC_BUILD_TOOLS is OFF")
set(fixture_empc "")
if(EMPC_BUILD_TOOLS)
  set(fixture_empc $<TARGET_FILE:empc>)
elseif(EMPC_FIXTURE_EMPC)
  set(fixture_empc ${EMPC_FIXTURE_EMPC})
endif()
if(fixture_empc)
  add_test(NAME deploy_c_api_table
           COMMAND ${fixture_empc} build --scenario paper-case2 --horizon 3 --max-seconds 60
                   --out ${CMAKE_CURRENT_BINARY_DIR}/c_api_table.empc --quiet)
  add_test(NAME deploy_c_api_trajectory
           COMMAND ${fixture_empc} sim --scenario paper-case2 --controller online --horizon 3
                   --duration 10 --out ${CMAKE_CURRENT_BINARY_DIR}/c_api_sim --no-plot
                   --no-unconstrained)
  set_tests_properties(deploy_c_api_table deploy_c_api_trajectory PROPERTIES
                       FIXTURES_SETUP deploy_c_api_table LABELS deploy TIMEOUT 180)
  add_executable(deploy_c_api_test deploy/c_api_test.c)
  target_link_libraries(deploy_c_api_test PRIVATE empc::deploy empc_build_flags m)
  add_test(NAME deploy_c_api_test
           COMMAND deploy_c_api_test ${CMAKE_CURRENT_BINARY_DIR}/c_api_table.empc
                   ${CMAKE_CURRENT_BINARY_DIR}/c_api_sim/trajectory.csv ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(deploy_c_api_test PROPERTIES
                       FIXTURES_REQUIRED deploy_c_api_table LABELS deploy)
  # The explicit controller allocates nothing after Setup (and Warm changes
  # no output), on the same fixtures: the online sources of
  # empc_online_nomalloc, operator new counted.
  add_executable(online_explicit_controller_alloc_test
                 online/explicit_controller_alloc_test.cc support/malloc_counter.cc)
  target_include_directories(online_explicit_controller_alloc_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(online_explicit_controller_alloc_test PRIVATE empc_online_nomalloc
                        empc::regions_io GTest::gtest GTest::gtest_main empc_build_flags)
  target_compile_definitions(online_explicit_controller_alloc_test PRIVATE
      EMPC_ALLOC_TEST_TABLE="${CMAKE_CURRENT_BINARY_DIR}/c_api_table.empc"
      EMPC_ALLOC_TEST_TRAJECTORY="${CMAKE_CURRENT_BINARY_DIR}/c_api_sim/trajectory.csv")
  add_test(NAME online_explicit_controller_alloc_test COMMAND online_explicit_controller_alloc_test)
  set_tests_properties(online_explicit_controller_alloc_test PROPERTIES
                       FIXTURES_REQUIRED deploy_c_api_table LABELS online)
endif()

# C export: `empc export` writes C99 sources at build time (a paper-case1
# N = 3 table built here, and the committed golden table); they compile as C
# with -std=c99 -pedantic -Werror into a C++ driver that checks them against
# online::Locate / EvaluateLaw.
if(EMPC_BUILD_TOOLS)
  set(gen ${CMAKE_CURRENT_BINARY_DIR}/c_export)
  set(mpc_table ${gen}/case1_n3.empc)
  set(golden_table ${CMAKE_CURRENT_SOURCE_DIR}/data/table_v1.empc)
  add_custom_command(OUTPUT ${mpc_table}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${gen}
    COMMAND $<TARGET_FILE:empc> build --scenario paper-case1 --horizon 3 --max-seconds 60
            --threads 1 --out ${mpc_table} --quiet
    DEPENDS empc COMMENT "Building the paper-case1 N = 3 table for the C export test")
  set(export_sources)
  foreach(spec "xd;${mpc_table};" "xf;${mpc_table};--float" "xg;${golden_table};")
    list(GET spec 0 prefix)
    list(GET spec 1 table)
    list(GET spec 2 precision)
    add_custom_command(OUTPUT ${gen}/${prefix}.c ${gen}/${prefix}.h
      COMMAND $<TARGET_FILE:empc> export ${table} --c ${gen} --prefix ${prefix} ${precision}
      DEPENDS empc ${table} COMMENT "empc export ${prefix}")
    list(APPEND export_sources ${gen}/${prefix}.c)
  endforeach()
  set_source_files_properties(${export_sources} PROPERTIES
    COMPILE_OPTIONS "-std=c99;-Wall;-Wextra;-Werror;-pedantic" SKIP_PRECOMPILE_HEADERS ON)
  empc_add_gtest(deploy_c_export_test SOURCES deploy/c_export_test.cc ${export_sources}
                 LIBS empc::online empc::regions_io LABELS deploy)
  target_include_directories(deploy_c_export_test PRIVATE ${gen})
  target_compile_definitions(deploy_c_export_test PRIVATE
    EMPC_EXPORT_MPC_TABLE="${mpc_table}" EMPC_EXPORT_GOLDEN_TABLE="${golden_table}")
  # The rt wire format from C99 (the header a rig I/O driver includes).
  add_executable(deploy_rt_wire_test deploy/rt_wire_test.c)
  target_link_libraries(deploy_rt_wire_test PRIVATE empc::deploy empc_build_flags)
  set_source_files_properties(deploy/rt_wire_test.c PROPERTIES
    COMPILE_OPTIONS "-std=c99;-Wall;-Wextra;-Werror;-pedantic")
  add_test(NAME deploy_rt_wire_test COMMAND deploy_rt_wire_test)
  set_tests_properties(deploy_rt_wire_test PROPERTIES LABELS deploy)
  add_test(NAME cli_export_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_export_test.sh $<TARGET_FILE:empc>
                   ${CMAKE_CURRENT_SOURCE_DIR}/data ${CMAKE_C_COMPILER})
  set_tests_properties(cli_export_test PROPERTIES LABELS deploy)
endif()

# ---- tools / CLI ------------------------------------------------------------
if(EMPC_BUILD_TOOLS)
  add_test(NAME cli_model_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_model_test.sh $<TARGET_FILE:empc>)
  add_test(NAME cli_sim_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_sim_test.sh $<TARGET_FILE:empc>)
  add_test(NAME cli_explicit_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_explicit_test.sh $<TARGET_FILE:empc>
                   ${CMAKE_CURRENT_SOURCE_DIR}/data)
  set_tests_properties(cli_explicit_test PROPERTIES LABELS explicit TIMEOUT 900)
  add_test(NAME cli_certify_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_certify_test.sh $<TARGET_FILE:empc>)
  set_tests_properties(cli_certify_test PROPERTIES LABELS explicit TIMEOUT 900)
  add_test(NAME cli_see_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_see_test.sh $<TARGET_FILE:empc>
                   ${CMAKE_CURRENT_SOURCE_DIR}/data)
  set_tests_properties(cli_see_test PROPERTIES LABELS explicit TIMEOUT 600)
  # docs/cli.md against every command's --help (data: cli_reference_commands.txt).
  add_test(NAME cli_reference_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_reference_test.sh $<TARGET_FILE:empc>
                   ${PROJECT_SOURCE_DIR}/docs/cli.md
                   ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_reference_commands.txt)
  add_test(NAME cli_rt_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_rt_test.sh $<TARGET_FILE:empc>)
  set_tests_properties(cli_rt_test PROPERTIES LABELS deploy TIMEOUT 120)
  add_test(NAME cli_bundle_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_bundle_test.sh $<TARGET_FILE:empc>)
  set_tests_properties(cli_bundle_test PROPERTIES LABELS deploy TIMEOUT 300)
endif()

# ---- install + find_package consumer ----------------------------------------
add_test(NAME install_consumer_test
         COMMAND ${CMAKE_COMMAND}
           -DBUILD_DIR=${PROJECT_BINARY_DIR}
           -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/install_consumer
           -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer_work
           -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.cmake)
set_tests_properties(install_consumer_test PROPERTIES LABELS "install" TIMEOUT 600)

# ---- MPI region builder (only when configured with MPI; docs/mpi.md) --------
if(EMPC_HAVE_MPI AND EMPC_BUILD_TOOLS)
  add_executable(table_equal mpi/table_equal.cc)
  target_link_libraries(table_equal PRIVATE empc::regions_io empc_build_flags)
  # Open MPI's own allocations at exit are not ours to fix: no leak check
  # under the sanitizers for these runs.
  set(EMPC_MPI_TEST_ENV "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;ASAN_OPTIONS=detect_leaks=0")
  foreach(part case1 case2 case3 mpqp)
    add_test(NAME mpi_equivalence_${part}
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_equivalence_test.sh ${MPIEXEC_EXECUTABLE}
                     $<TARGET_FILE:empc> $<TARGET_FILE:empc-mpi> $<TARGET_FILE:table_equal>
                     ${CMAKE_CURRENT_SOURCE_DIR}/data ${part})
    set_tests_properties(mpi_equivalence_${part} PROPERTIES LABELS mpi TIMEOUT 600
                         ENVIRONMENT "${EMPC_MPI_TEST_ENV}")
  endforeach()
  add_test(NAME mpi_jobs
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_jobs_test.sh ${MPIEXEC_EXECUTABLE}
                   $<TARGET_FILE:empc> $<TARGET_FILE:empc-mpi>)
  set_tests_properties(mpi_jobs PROPERTIES LABELS mpi TIMEOUT 600 ENVIRONMENT "${EMPC_MPI_TEST_ENV}")
  foreach(part budget kill)
    add_test(NAME mpi_resume_${part}
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_resume_test.sh ${MPIEXEC_EXECUTABLE}
                     $<TARGET_FILE:empc> $<TARGET_FILE:empc-mpi> $<TARGET_FILE:table_equal> ${part})
    set_tests_properties(mpi_resume_${part} PROPERTIES LABELS mpi TIMEOUT 600
                         ENVIRONMENT "${EMPC_MPI_TEST_ENV}")
  endforeach()
endif()
