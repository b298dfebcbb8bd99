# SPDX-License-Identifier: MIT
# Precompiled headers: most translation units parse Eigen (and the tests
# GoogleTest) for 2-3 s before compiling a line of their own, in both passes
# of scripts/test.sh. A precompiled header changes no code, only how fast
# the same headers are read. GCC only: it checks a header against the
# compile's options and quietly falls back to the text when they differ
# (-Winvalid-pch says so); clang refuses such a header outright, and the
# fuzz build is clang's. The hot path (online/, regions/) stays out: its
# sources are small and point_location.cc has its own flags.
option(EMPC_PRECOMPILED_HEADERS "Precompile the common headers (GCC)" ON)
set(EMPC_USE_PCH OFF)
if(EMPC_PRECOMPILED_HEADERS AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND NOT EMPC_BUILD_FUZZERS)
  set(EMPC_USE_PCH ON)
endif()
message(STATUS "empc: precompiled headers: ${EMPC_USE_PCH}")

# The standard headers nearly every source includes.
set(EMPC_PCH_STD <algorithm> <cmath> <cstdint> <cstdio> <fstream> <limits> <map>
                 <memory> <random> <sstream> <stdexcept> <string> <vector>)

# empc_precompile_headers(TARGET header...): TARGET's C++ sources start
# from a precompiled copy of the standard set plus the given headers.
function(empc_precompile_headers target)
  if(EMPC_USE_PCH)
    # (C++ headers: a TARGET with C sources marks them SKIP_PRECOMPILE_HEADERS)
    target_precompile_headers(${target} PRIVATE ${EMPC_PCH_STD} ${ARGN})
  endif()
endfunction()

# empc_reuse_precompiled_headers(TARGET DONOR): TARGET uses DONOR's header
# (they must share the compile options; the tests do).
function(empc_reuse_precompiled_headers target donor)
  if(EMPC_USE_PCH)
    target_precompile_headers(${target} REUSE_FROM ${donor})
  endif()
endfunction()
