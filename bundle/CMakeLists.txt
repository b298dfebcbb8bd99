# empc::bundle — table bundles (manifest.json + tables) on the controller PC:
# load, verify, select by constraint set and linearisation point, and the
# gain-scheduled explicit controller. Links empc::online (Eigen only),
# empc::regions_io (table files) and nlohmann-json (the manifest); never the
# offline toolchain.
find_package(nlohmann_json 3 REQUIRED)
add_library(empc_bundle src/bundle.cc src/scheduled_controller.cc)
add_library(empc::bundle ALIAS empc_bundle)
set_target_properties(empc_bundle PROPERTIES EXPORT_NAME bundle OUTPUT_NAME empc_bundle)
target_include_directories(empc_bundle PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(empc_bundle PUBLIC empc::online empc::regions_io
                                  PRIVATE nlohmann_json::nlohmann_json $<BUILD_INTERFACE:empc_build_flags>)
install(TARGETS empc_bundle EXPORT empcTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
