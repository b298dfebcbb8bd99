# empc::offline — modelling, linearisation, MPC formulation, mp-QP solver.
# CGAL and NLopt live only here.
find_package(NLopt REQUIRED)
find_package(CGAL REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# The shipped scenario files, embedded as string literals.
file(GLOB EMPC_SCENARIO_FILES ${PROJECT_SOURCE_DIR}/scenarios/*.json)
set(EMPC_EMBEDDED_SCENARIOS ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_scenarios.h)
add_custom_command(OUTPUT ${EMPC_EMBEDDED_SCENARIOS}
  COMMAND ${CMAKE_COMMAND} -DSCENARIO_DIR=${PROJECT_SOURCE_DIR}/scenarios
          -DOUTPUT=${EMPC_EMBEDDED_SCENARIOS} -P ${PROJECT_SOURCE_DIR}/cmake/embed_scenarios.cmake
  DEPENDS ${EMPC_SCENARIO_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_scenarios.cmake
  COMMENT "Embedding scenario files")
add_library(empc_offline
  src/trms_model.cc
  src/equilibrium.cc
  src/linearization.cc
  src/discretization.cc
  src/riccati.cc
  src/nlopt_wrapper.cc
  src/trim.cc
  src/mpc_formulation.cc
  src/scenario.cc
  src/simulation.cc
  src/metrics.cc
  src/qp_batch.cc
  src/mpqp.cc
  src/mpqp_lp.cc
  src/mpqp_kernels.cc
  src/mpqp_problem.cc
  src/mpqp_certify.cc
  src/table_builder.cc
  src/explicit_builder.cc
  src/partition_slice.cc
  src/tuning.cc
  src/build_jobs.cc
  src/huge_page_heaps.cc
  ${EMPC_EMBEDDED_SCENARIOS}
)
add_library(empc::offline ALIAS empc_offline)
set_target_properties(empc_offline PROPERTIES EXPORT_NAME offline OUTPUT_NAME empc_offline)
target_include_directories(empc_offline PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(empc_offline
  PUBLIC empc::regions empc::online empc::bundle Eigen3::Eigen
  PRIVATE NLopt::nlopt CGAL::CGAL nlohmann_json::nlohmann_json
          $<BUILD_INTERFACE:empc_build_flags>)
target_include_directories(empc_offline PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
empc_precompile_headers(empc_offline <Eigen/Dense> <nlohmann/json.hpp>)
install(TARGETS empc_offline EXPORT empcTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
