#!/usr/bin/env bash
# Measures the C export of a table (docs/deploy.md "C export"): source
# sizes, C compile time (gcc -O2 -std=c99 -pedantic -Werror), and the
# accuracy checks of tests/deploy/c_export_test.cc run on this table
# (double: region ids + outputs vs the C++ evaluator; float: worst error and
# region disagreement). Needs a Release build in build/ (deploy_c_export_test
# built once, for its libraries).
#   scripts/measure_c_export.sh TABLE [WORKDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
TABLE=$(realpath "$1"); W=${2:-$(mktemp -d)}
mkdir -p "$W"
B=build
CFLAGS=(-std=c99 -Wall -Wextra -Werror -pedantic -O2)
build/bin/empc export "$TABLE" --c "$W" --prefix xd
build/bin/empc export "$TABLE" --c "$W" --prefix xf --float
build/bin/empc export tests/data/table_v1.empc --c "$W" --prefix xg 2>/dev/null
for p in xd xf; do
  t0=$(date +%s.%N)
  cc "${CFLAGS[@]}" -c "$W/$p.c" -o "$W/$p.o"
  t1=$(date +%s.%N)
  printf '%s: source %d bytes, header %d bytes, object text+data %s bytes, cc -O2 %.2f s\n' \
    "$p" "$(stat -c %s "$W/$p.c")" "$(stat -c %s "$W/$p.h")" \
    "$(size "$W/$p.o" | awk 'NR==2 {print $1 + $2}')" "$(awk "BEGIN {print $t1 - $t0}")"
done
cc "${CFLAGS[@]}" -c "$W/xg.c" -o "$W/xg.o"
c++ -std=c++17 -O2 -DEMPC_EXPORT_MPC_TABLE="\"$TABLE\"" \
  -DEMPC_EXPORT_GOLDEN_TABLE="\"$PWD/tests/data/table_v1.empc\"" \
  -I"$W" -Ionline/include -Iregions/include -isystem /usr/include/eigen3 \
  tests/deploy/c_export_test.cc "$W/xd.o" "$W/xf.o" "$W/xg.o" -o "$W/driver" \
  $B/online/libempc_online.a $B/regions/libempc_regions_io.a $B/regions/libempc_regions.a \
  -lboost_serialization -lgtest -lgtest_main -pthread
"$W/driver" --gtest_filter='-*Golden*'
