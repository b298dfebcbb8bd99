# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.22)
project(empc VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Explicit MPC toolchain for the Twin Rotor MIMO System")

option(EMPC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(EMPC_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(EMPC_BUILD_TOOLS "Build the empc command-line program" ON)
option(EMPC_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(EMPC_BUILD_FUZZERS "Build the libFuzzer targets (clang only; instruments every target)" OFF)
# The MPI-distributed region builder (empc::mpi, empc-mpi; docs/mpi.md).
# AUTO builds it when Open MPI (or another MPI) and Boost.MPI are found.
set(EMPC_WITH_MPI AUTO CACHE STRING "Build the MPI region builder: AUTO, ON or OFF")
set_property(CACHE EMPC_WITH_MPI PROPERTY STRINGS AUTO ON OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Project-wide compile settings live on an interface target that is linked
# PRIVATE, so nothing leaks to consumers of the installed package.
add_library(empc_build_flags INTERFACE)
target_compile_features(empc_build_flags INTERFACE cxx_std_17)
target_compile_options(empc_build_flags INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter>)
if(EMPC_SANITIZE)
  # UBSan without its "null" and "alignment" checks: those two instrument
  # every pointer dereference and more than double the compile time of the
  # Eigen-heavy sources (riccati.cc: 29 s at -O1, 84 s with them, 45 s
  # without); a null dereference still stops the run under ASan (SEGV
  # report). Overflow, shift, bounds, enum/bool, return, vla, pointer
  # overflow and the other default checks stay on.
  target_compile_options(empc_build_flags INTERFACE
    -fsanitize=address,undefined -fno-sanitize=null,alignment -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  target_link_options(empc_build_flags INTERFACE -fsanitize=address,undefined)
endif()
if(EMPC_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "EMPC_BUILD_FUZZERS needs clang (CC=clang CXX=clang++), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # Coverage feedback + ASan/UBSan in the libraries the fuzzer drives.
  target_compile_options(empc_build_flags INTERFACE
    -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(empc_build_flags INTERFACE -fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
include(cmake/precompiled_headers.cmake)

include(GNUInstallDirs)
add_subdirectory(regions)
add_subdirectory(online)
add_subdirectory(deploy)
add_subdirectory(bundle)
add_subdirectory(offline)

set(EMPC_HAVE_MPI OFF)
if(NOT EMPC_WITH_MPI STREQUAL "OFF")
  find_package(MPI COMPONENTS CXX QUIET)
  find_package(Boost 1.74 QUIET COMPONENTS mpi serialization)
  if(MPI_CXX_FOUND AND Boost_MPI_FOUND)
    set(EMPC_HAVE_MPI ON)
  elseif(EMPC_WITH_MPI STREQUAL "ON")
    message(FATAL_ERROR "EMPC_WITH_MPI=ON but MPI (C++) or Boost.MPI was not found "
                        "(Debian: openmpi-bin libopenmpi-dev libboost-mpi-dev)")
  endif()
endif()
message(STATUS "empc: MPI region builder (EMPC_WITH_MPI=${EMPC_WITH_MPI}): ${EMPC_HAVE_MPI}")
if(EMPC_HAVE_MPI)
  add_subdirectory(mpi)
endif()

if(EMPC_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(EMPC_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(EMPC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(EMPC_BUILD_FUZZERS)
  enable_testing()  # the fuzzer's smoke run is a ctest (label fuzz)
  add_subdirectory(fuzz)
endif()

# ---- install / package ----------------------------------------------------
include(CMakePackageConfigHelpers)
install(EXPORT empcTargets NAMESPACE empc:: FILE empcTargets.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/empc)
configure_package_config_file(cmake/empcConfig.cmake.in
  ${PROJECT_BINARY_DIR}/empcConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/empc)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/empcConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/empcConfig.cmake
              ${PROJECT_BINARY_DIR}/empcConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/empc)
