#!/usr/bin/env bash
# Scaling of the distributed mp-QP build (docs/mpi.md): regions/s of
# `empc build --threads 1`, and of `mpirun -np K empc-mpi build` for each K,
# plus empc-mpi's communication statistics (bytes and master-side time per
# region). Usage:
#   scripts/mpi_scaling.sh [RANKS...] -- [empc build options]
#   scripts/mpi_scaling.sh 1 2 4 -- --scenario paper-case2 --horizon 5 --max-regions 12000
# K beyond the core count runs oversubscribed (a correctness check only).
set -euo pipefail
cd "$(dirname "$0")/.."
ranks=()
while [ $# -gt 0 ] && [ "$1" != -- ]; do ranks+=("$1"); shift; done
[ "${1:-}" = -- ] && shift
[ ${#ranks[@]} -gt 0 ] || ranks=(1 2 4)
[ $# -gt 0 ] || set -- --scenario paper-case2 --horizon 5 --max-regions 12000
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
echo "| run | regions | seconds | regions/s | bytes/region | master comm us/region | table vs empc |"
echo "|---|---|---|---|---|---|---|"
build/bin/empc build "$@" --out "$W/ref.empc" --quiet --threads 1 --json > "$W/ref.json"
python3 - "$W/ref.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
print(f"| empc --threads 1 | {d['regions']} | {d['seconds']:.2f} | {d['regions']/d['seconds']:.0f} | - | - | - |")
PY
for k in "${ranks[@]}"; do
  mpirun --oversubscribe -np "$k" build/bin/empc-mpi --mpi-stats "$W/s$k.json" build "$@" --out "$W/m$k.empc" \
    --quiet >/dev/null 2>&1
  same=$(build/bin/table_equal "$W/ref.empc" "$W/m$k.empc" >/dev/null 2>&1 && echo equal || echo DIFFERENT)
  python3 - "$W/s$k.json" "$k" "$same" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"| empc-mpi -np {sys.argv[2]} | {s['regions']} | {s['seconds']:.2f} | {s['regions_per_second']:.0f} | "
      f"{s['bytes_per_new_region']:.0f} | {s['comm_us_per_new_region']:.0f} | {sys.argv[3]} |")
PY
done
