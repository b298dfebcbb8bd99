# empc — thin command-line front end; logic lives in the libraries.
find_package(nlohmann_json 3 REQUIRED)
add_executable(empc
  empc/main.cc
  empc/cli_args.cc
  empc/json_util.cc
  empc/cmd_model.cc
  empc/cmd_sim.cc
  empc/sim_output.cc
  empc/cmd_qp_bench.cc
  empc/cmd_explicit.cc
  empc/cmd_inspect_slice.cc
  empc/timing_plot.cc
  empc/cmd_tune.cc
  empc/cmd_compare.cc
  empc/cmd_certify.cc
  empc/cmd_export.cc
  empc/cmd_rt.cc
  empc/cmd_plant.cc
  empc/rt_io.cc
  empc/cmd_bundle.cc
  empc/cmd_model_study.cc
  empc/gnuplot_plot.cc
)
target_link_libraries(empc PRIVATE empc::offline empc::online empc::deploy empc::regions_io empc::bundle nlohmann_json::nlohmann_json
                                    empc_build_flags)
target_include_directories(empc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
install(TARGETS empc)
