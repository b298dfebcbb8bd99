#!/usr/bin/env bash
# Installs every Debian package trms-empc uses and builds Release into build/.
# Usage: scripts/setup.sh            (install + build)
#        EMPC_SKIP_APT=1 scripts/setup.sh   (build only; packages present)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev            # linear algebra (all layers)
  libcgal-dev libgmp-dev libmpfr-dev   # exact QP / rational certification (offline, tests)
  libnlopt-cxx-dev         # generic trim study (offline)
  libboost-serialization-dev   # table files (regions_io)
  nlohmann-json3-dev       # JSON I/O of the CLI
  libgtest-dev libgmock-dev libbenchmark-dev   # tests and benchmarks
  gnuplot-nox              # plots (PNG via pngcairo)
  libglpk-dev coinor-libclp-dev   # bench/lp_solver_bench: the mp-QP's LPs with GLPK and Clp (measured, not used)
  clang libclang-rt-14-dev # libFuzzer target for the table loader
  openmpi-bin libopenmpi-dev libboost-mpi-dev   # empc-mpi: region building over MPI ranks (optional: EMPC_WITH_MPI)
)

if [ "${EMPC_SKIP_APT:-0}" != 1 ]; then
  missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  fi
fi

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)"
echo "setup: built build/bin/empc" >&2
