#!/usr/bin/env bash
# Checkpoint and resume (docs/mpi.md): the table of an interrupted and
# resumed distributed build equals the one of an uninterrupted build.
#   budget: stop at --max-regions 400 (checkpoint rolled back to the start of
#           the stopped level), resume with -np 3 and the full budget;
#   kill:   kill -9 one worker rank of a running build once a checkpoint
#           exists (the job dies), resume with -np 2;
#   a truncated checkpoint or one of another problem is refused with a
#   one-line error.
set -u
MPIRUN="$1"; EMPC="$2"; EMPC_MPI="$3"; TABLE_EQUAL="$4"; PART="$5"  # budget|kill
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
fail=0
PROBLEM=(--scenario paper-case2 --horizon 4 --max-regions 900)
"$EMPC" build "${PROBLEM[@]}" --out "$W/ref.empc" --quiet --threads 1 >/dev/null || { echo "FAIL reference build"; exit 1; }
resume() { # np, extra empc-mpi options...
  local np="$1"; shift
  "$MPIRUN" --oversubscribe -np "$np" "$EMPC_MPI" --checkpoint "$W/c.ckpt" --mpi-stats "$W/stats.json" "$@" \
    build "${PROBLEM[@]}" --out "$W/resumed.empc" --quiet >/dev/null 2>"$W/err" \
    || { echo "FAIL resume: $(tail -3 "$W/err")"; fail=1; return; }
  if "$TABLE_EQUAL" "$W/ref.empc" "$W/resumed.empc" >"$W/eq"; then echo "ok   resumed build equals the reference: $(tail -1 "$W/eq")"
  else echo "FAIL resumed build differs:"; cat "$W/eq"; fail=1; fi
}

if [ "$PART" = budget ]; then
  "$MPIRUN" --oversubscribe -np 2 "$EMPC_MPI" --checkpoint "$W/c.ckpt" --checkpoint-seconds 0 \
    build --scenario paper-case2 --horizon 4 --max-regions 400 --out "$W/part.empc" --quiet >/dev/null 2>"$W/err" \
    || { echo "FAIL budgeted run: $(tail -3 "$W/err")"; exit 1; }
  [ -s "$W/c.ckpt" ] || { echo "FAIL no checkpoint written"; exit 1; }
  resume 3
  python3 - "$W/stats.json" <<'PY' || { echo "FAIL: did not resume"; fail=1; }
import json, sys
s = json.load(open(sys.argv[1]))
assert s["resumed"] and 0 < s["resumed_regions"] <= 400, s
print("ok   resumed from", s["resumed_regions"], "regions")
PY
  # A truncated checkpoint is a one-line error, not a crash.
  head -c $(( $(stat -c %s "$W/c.ckpt") / 2 )) "$W/c.ckpt" > "$W/t.ckpt"
  "$MPIRUN" --oversubscribe -np 2 "$EMPC_MPI" --checkpoint "$W/t.ckpt" build "${PROBLEM[@]}" \
    --out "$W/x.empc" --quiet >/dev/null 2>"$W/err"
  if [ $? = 1 ] && [ "$(grep -c '^empc-mpi' "$W/err")" = 1 ] && grep -q "corrupt" "$W/err"; then
    echo "ok   truncated checkpoint: $(grep '^empc-mpi' "$W/err")"
  else echo "FAIL truncated checkpoint"; cat "$W/err"; fail=1; fi
  # A checkpoint is tied to its problem.
  "$MPIRUN" --oversubscribe -np 2 "$EMPC_MPI" --checkpoint "$W/c.ckpt" build --scenario paper-case1 --horizon 3 \
    --out "$W/x.empc" --quiet >/dev/null 2>"$W/err"
  if [ $? != 0 ] && grep -q "different problem" "$W/err"; then echo "ok   foreign checkpoint refused"
  else echo "FAIL foreign checkpoint accepted"; cat "$W/err"; fail=1; fi
elif [ "$PART" = kill ]; then
  "$MPIRUN" --oversubscribe -np 2 "$EMPC_MPI" --checkpoint "$W/c.ckpt" --checkpoint-seconds 0 \
    build "${PROBLEM[@]}" --out "$W/killed.empc" --quiet >/dev/null 2>"$W/kill.err" &
  run=$!
  for _ in $(seq 1 400); do [ -s "$W/c.ckpt" ] && break; sleep 0.05; done
  sleep 0.3
  # Kill one rank (a child of this mpirun), by its pid.
  victim=$(pgrep -P "$run" | tail -1)
  if [ -n "$victim" ]; then kill -9 "$victim" 2>/dev/null && echo "ok   killed rank pid $victim"; fi
  wait "$run"; rc=$?
  if [ "$rc" = 0 ]; then echo "note: the run finished before the kill (rc 0); resuming its final checkpoint"
  else echo "ok   the killed job exited with $rc"; fi
  [ -s "$W/c.ckpt" ] || { echo "FAIL no checkpoint survived"; exit 1; }
  resume 2
  python3 - "$W/stats.json" <<'PY' || { echo "FAIL: did not resume"; fail=1; }
import json, sys
s = json.load(open(sys.argv[1]))
assert s["resumed"], s
print("ok   resumed from", s["resumed_regions"], "of", s["regions"], "regions")
PY
else
  echo "unknown part '$PART'"; exit 2
fi
exit $fail
