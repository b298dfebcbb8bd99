# empc::mpi — the mp-QP explorer's work items over MPI (Boost.MPI), master
# checkpoints. Built only when EMPC_HAVE_MPI (top-level EMPC_WITH_MPI).
# It uses the solver's private header (offline/src/mpqp_internal.h): it is
# the same algorithm with another executor, not a second implementation.
add_library(empc_mpi src/distributed_mpqp.cc src/distributed_jobs.cc)
add_library(empc::mpi ALIAS empc_mpi)
set_target_properties(empc_mpi PROPERTIES EXPORT_NAME mpi OUTPUT_NAME empc_mpi)
target_include_directories(empc_mpi PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(empc_mpi PRIVATE ${PROJECT_SOURCE_DIR}/offline/src)
target_link_libraries(empc_mpi
  PUBLIC empc::offline empc::bundle Boost::mpi MPI::MPI_CXX
  PRIVATE Boost::serialization $<BUILD_INTERFACE:empc_build_flags>)
