#!/usr/bin/env bash
# Distributed builds (mpirun -np 2 and 3, oversubscribed) give the table of
# the single-process build: byte-identical after blanking build_info (which
# holds the wall time). Scenarios at N = 3..5 (complete or budget-stopped)
# and a general mp-QP; plus the one-line errors of empc-mpi.
set -u
MPIRUN="$1"; EMPC="$2"; EMPC_MPI="$3"; TABLE_EQUAL="$4"; DATA="$5"; PART="$6"  # case1|case2|case3|mpqp
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1  # CI containers run as root
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
fail=0
mpi() { "$MPIRUN" --oversubscribe -np "$@"; }
check() { # name, reference table, candidate table
  if "$TABLE_EQUAL" "$2" "$3" >"$W/eq" 2>&1; then echo "ok   $1: $(tail -1 "$W/eq")"
  else echo "FAIL $1:"; cat "$W/eq"; fail=1; fi
}
case_build() { # name, empc build options...
  local name="$1"; shift
  "$EMPC" build "$@" --out "$W/$name-1.empc" --quiet --threads 1 >/dev/null || { echo "FAIL $name: empc build"; fail=1; return; }
  for np in 2 3; do
    mpi "$np" "$EMPC_MPI" --mpi-stats "$W/$name-$np.json" build "$@" --out "$W/$name-$np.empc" --quiet \
      >/dev/null 2>"$W/err" || { echo "FAIL $name np $np: $(tail -3 "$W/err")"; fail=1; continue; }
    check "$name np $np" "$W/$name-1.empc" "$W/$name-$np.empc"
    # The workers really computed part of it.
    python3 - "$W/$name-$np.json" <<'PY' || { echo "FAIL $name np $np: workers idle"; fail=1; }
import json, sys
s = json.load(open(sys.argv[1]))
assert s["items_remote"] > 0 and s["bytes_received"] > 0, s
PY
  done
}

case "$PART" in
  case1) case_build case1-n3 --scenario paper-case1 --horizon 3; exit $fail ;;
  case2) case_build case2-n4 --scenario paper-case2 --horizon 4 --max-regions 600; exit $fail ;;
  case3) case_build case3-n5 --scenario paper-case3 --horizon 5 --max-regions 500; exit $fail ;;
  mpqp) ;;
  *) echo "unknown part '$PART'"; exit 2 ;;
esac

# General mp-QP (full optimiser stored).
"$EMPC" mpqp solve "$DATA/mpqp_box_clip.json" --out "$W/clip-1.empc" --quiet >/dev/null
mpi 2 "$EMPC_MPI" mpqp solve "$DATA/mpqp_box_clip.json" --out "$W/clip-2.empc" --quiet >/dev/null 2>"$W/err" \
  || { echo "FAIL clip np 2: $(tail -3 "$W/err")"; fail=1; }
check "mpqp solve np 2" "$W/clip-1.empc" "$W/clip-2.empc"

# One-line errors, non-zero exit, all ranks return.
expect_error() { # want-rc, args...
  local want="$1"; shift
  timeout 60 "$MPIRUN" --oversubscribe -np 2 "$EMPC_MPI" "$@" >/dev/null 2>"$W/err"; local rc=$?
  local lines; lines=$(grep -c '^empc-mpi' "$W/err")
  if [ "$rc" = 0 ] || [ "$rc" = 124 ] || [ "$lines" != 1 ]; then
    echo "FAIL error case ($*): exit $rc, $lines error lines"; cat "$W/err"; fail=1
  else echo "ok   error ($*): $(grep '^empc-mpi' "$W/err")"; fi
}
expect_error 2 frobnicate
expect_error 2 --checkpoint
expect_error 1 build --scenario no-such-scenario --out "$W/x.empc"
echo garbage > "$W/bad.ckpt"
expect_error 1 --checkpoint "$W/bad.ckpt" build --scenario paper-case1 --horizon 3 --out "$W/x.empc" --quiet
"$EMPC_MPI" --help >/dev/null || { echo "FAIL --help"; fail=1; }
exit $fail
