# empc::online — the code that runs inside the 20 ms loop. Links only Eigen
# and empc::regions: never CGAL, NLopt or Boost (STYLE.md layering).
set(empc_online_sources src/active_set_qp.cc src/parametric_qp_solver.cc src/mpc_controller.cc
                        src/explicit_controller.cc src/point_location.cc)
add_library(empc_online ${empc_online_sources})
# Row sums rounded as in the scalar Locate (no fused multiply-add), see
# point_location.h: the packed lookup gives the same region bit for bit.
# (A source property: it holds for every target of this directory.)
set_source_files_properties(src/point_location.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
add_library(empc::online ALIAS empc_online)
set_target_properties(empc_online PROPERTIES EXPORT_NAME online OUTPUT_NAME empc_online)
target_include_directories(empc_online PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(empc_online PUBLIC empc::regions Eigen3::Eigen
                                  PRIVATE $<BUILD_INTERFACE:empc_build_flags>)
install(TARGETS empc_online EXPORT empcTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# The same sources once more for the allocation tests (test-only, not
# installed): with EIGEN_RUNTIME_NO_MALLOC, Eigen asserts when it allocates
# while Eigen::internal::set_is_malloc_allowed(false). The define is
# PUBLIC, so the tests that link it parse Eigen the same way (they do not
# use the shared precompiled header, which was parsed without it).
if(EMPC_BUILD_TESTS)
  add_library(empc_online_nomalloc STATIC ${empc_online_sources})
  target_include_directories(empc_online_nomalloc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(empc_online_nomalloc PUBLIC empc::regions Eigen3::Eigen
                                             PRIVATE empc_build_flags)
  target_compile_definitions(empc_online_nomalloc PUBLIC EIGEN_RUNTIME_NO_MALLOC)
endif()
