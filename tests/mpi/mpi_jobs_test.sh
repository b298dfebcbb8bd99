#!/usr/bin/env bash
# Whole jobs of a job file over MPI ranks (docs/mpi.md): the bundle of
# `mpirun -np 2|3 empc-mpi build --jobs` equals `empc build --jobs --threads 1`
# byte for byte (tables and manifest carry no timings); a re-run skips every
# finished job; a bundle with one table removed rebuilds only that one.
set -u
MPIRUN="$1"; EMPC="$2"; EMPC_MPI="$3"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
fail=0
cat > "$W/jobs.json" <<'JSON'
{"name": "t", "scenario": "pitch-staircase",
 "grid": {"pitch": {"from": -0.4, "to": 0.4, "step": 0.2}, "horizon": 3},
 "budget": {"max_regions": 60}}
JSON
"$EMPC" build --jobs "$W/jobs.json" --out "$W/ref" --threads 1 --quiet >/dev/null || { echo "FAIL reference"; exit 1; }
same() { # dir
  local bad=0
  for f in "$W"/ref/*; do cmp -s "$f" "$1/$(basename "$f")" || { echo "FAIL $(basename "$f") differs in $1"; bad=1; fail=1; }; done
  [ "$(ls "$W/ref" | wc -l)" = "$(ls "$1" | grep -v '\.tmp\.' | wc -l)" ] || { echo "FAIL file count in $1"; bad=1; fail=1; }
  [ $bad = 0 ] && echo "ok   $1 equals the single-process bundle ($(ls "$1" | wc -l) files)"
}
built() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(d['built'], d['skipped'], d['failed'])" "$1"; }
for np in 2 3; do
  "$MPIRUN" --oversubscribe -np $np "$EMPC_MPI" build --jobs "$W/jobs.json" --out "$W/b$np" --quiet --json \
    >"$W/out" 2>"$W/err" || { echo "FAIL np $np: $(tail -3 "$W/err")"; fail=1; continue; }
  [ "$(built "$W/out")" = "5 0 0" ] || { echo "FAIL np $np: built/skipped/failed $(built "$W/out")"; fail=1; }
  same "$W/b$np"
done
# Resume: all skipped; then one table removed -> only it is rebuilt.
"$MPIRUN" --oversubscribe -np 2 "$EMPC_MPI" build --jobs "$W/jobs.json" --out "$W/b2" --quiet --json >"$W/out" 2>"$W/err"
[ "$(built "$W/out")" = "0 5 0" ] && echo "ok   re-run skipped all 5" || { echo "FAIL re-run: $(built "$W/out")"; fail=1; }
rm "$W/b2/$(ls "$W/b2" | grep -v manifest | head -1)"
"$MPIRUN" --oversubscribe -np 3 "$EMPC_MPI" build --jobs "$W/jobs.json" --out "$W/b2" --quiet --json >"$W/out" 2>"$W/err"
[ "$(built "$W/out")" = "1 4 0" ] && echo "ok   removed table rebuilt alone" || { echo "FAIL partial re-run: $(built "$W/out")"; fail=1; }
same "$W/b2"
exit $fail
