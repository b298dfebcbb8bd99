#!/usr/bin/env bash
# Writes the golden file of the current format version,
# tests/data/table_v<version>.empc, with empc's own writer: run it once when
# the format version is bumped, and commit the new file. The files of older
# versions stay as committed (their writers are gone); every later version
# must keep loading them.
set -euo pipefail
cd "$(dirname "$0")/../.."
EMPC_WRITE_GOLDEN=1 build/bin/regions_table_io_test --gtest_filter='TableIo.GoldenVersion3FileStillLoads'
