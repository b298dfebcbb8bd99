# empc — thin command-line front end; logic lives in the libraries.
find_package(nlohmann_json 3 REQUIRED)
# The subcommands, shared by empc and (with MPI) empc-mpi.
add_library(empc_cli STATIC
  empc/cli_args.cc
  empc/json_util.cc
  empc/solver_hook.cc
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
target_link_libraries(empc_cli PUBLIC empc::offline empc::online empc::deploy empc::regions_io empc::bundle
                                      nlohmann_json::nlohmann_json
                               PRIVATE empc_build_flags)
target_include_directories(empc_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
empc_precompile_headers(empc_cli <Eigen/Dense> <nlohmann/json.hpp>)

add_executable(empc empc/main.cc)
target_link_libraries(empc PRIVATE empc_cli empc_build_flags)
install(TARGETS empc)

# empc-mpi: `mpirun -np K empc-mpi build|mpqp solve ...` (docs/mpi.md). A
# separate program so that empc itself never links or initialises MPI.
if(EMPC_HAVE_MPI)
  add_executable(empc-mpi empc_mpi/main.cc)
  target_link_libraries(empc-mpi PRIVATE empc_cli empc::mpi empc_build_flags)
  install(TARGETS empc-mpi)
endif()
