# empc::deploy — C API (empc_online.h) for a real-time loop or a Simulink
# S-function: loads a table file (empc::regions_io) and runs the explicit
# controller (empc::online). C++ inside, a pure C interface outside (a C program linking the
# static library is linked by CMake with the C++ driver).
add_library(empc_deploy src/empc_online.cc src/c_export.cc)
add_library(empc::deploy ALIAS empc_deploy)
set_target_properties(empc_deploy PROPERTIES EXPORT_NAME deploy OUTPUT_NAME empc_deploy)
target_include_directories(empc_deploy PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(empc_deploy PUBLIC empc::online empc::regions_io
                                  PRIVATE $<BUILD_INTERFACE:empc_build_flags>)
install(TARGETS empc_deploy EXPORT empcTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
