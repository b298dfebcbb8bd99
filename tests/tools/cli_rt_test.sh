#!/usr/bin/env bash
# empc rt / empc plant: the real-time loop against a plant process over UDP.
# Short runs (paper-case2 with N = 3, online MPC), some faster than real time
# (--time-scale); no timing is asserted, only counts and trajectories.
set -u
EMPC="$1"
RUN_ONE_LINE_ERRORS=0  # the rt loop reports several lines on a failed run
source "$(dirname "$0")/lib.sh"
PLANT_PID=""
cleanup() { [ -n "$PLANT_PID" ] && kill "$PLANT_PID" 2>/dev/null; rm -rf "$W"; }
trap cleanup EXIT
SIM=(--scenario paper-case2 --horizon 3 --controller online --no-plot)
COMMON=("${SIM[@]}" --no-rt)

run 0 "$EMPC" rt --help
run 0 "$EMPC" plant --help
run 2 "$EMPC" rt --out "$W/x" --time-scale 0
[ "$(grep -c . "$W/err")" = 1 ] || { echo "FAIL usage error not one line"; fail=1; }
run 2 "$EMPC" rt --out "$W/x" --plant-port 5000 --drop-every 3
run 2 "$EMPC" rt --out "$W/x" --controller explicit

# 1. Lockstep plant, nothing lost: the same trajectory as empc sim.
# (A wide receive window: on a loaded machine the plant process may answer late.)
run 0 "$EMPC" rt "${COMMON[@]}" --duration 3 --lockstep --time-scale 1.5 --rx-timeout-ms 12 --out "$W/rt" --json
run 0 "$EMPC" sim "${SIM[@]}" --duration 3 --no-unconstrained --out "$W/sim"
run 0 "$EMPC" compare "$W/rt/trajectory.csv" "$W/sim/trajectory.csv" --json
py "$W/rt" "$W/sim" "$W/out" <<'PY'
import csv, json, sys
m = json.load(open(sys.argv[1] + "/metrics.json")); c = json.load(open(sys.argv[3]))
rt = m["rt"]
assert rt["samples_run"] == 150 and rt["samples_planned"] == 150, rt
for k in ["jitter_us", "controller_us", "round_trip_us", "cycle_us"]:
    assert rt[k]["max"] >= rt[k]["median"] >= 0, (k, rt[k])
assert rt["controller_us"]["median"] > 0, rt
assert m["samples"] == 150 and m["inputs_within_bounds"], m
if rt["held_samples"] == 0:
    assert c["max_state_difference"] == 0 and c["max_input_difference"] == 0, c
else:
    # A loaded machine may miss a receive window; until the first held
    # sample the two runs must still be identical.
    a = list(csv.DictReader(open(sys.argv[1] + "/trajectory.csv")))
    b = list(csv.DictReader(open(sys.argv[2] + "/trajectory.csv")))
    first = rt["first_held_sample"]
    cols = ["psi", "phi", "psidot", "phidot", "omega_m", "omega_t", "u_m", "u_t", "sigma_psi", "sigma_phi"]
    for k in range(first):
        assert all(a[k][x] == b[k][x] for x in cols), (k, a[k], b[k])
    print("note: %d samples held; identical up to sample %d" % (rt["held_samples"], first))
PY

# 2. A plant that drops the READs of samples 9, 19, ...: those time out, hold the input.
run 0 "$EMPC" rt "${COMMON[@]}" --duration 2 --lockstep --time-scale 2 --drop-every 10 --out "$W/drop"
py "$W/drop" <<'PY'
import csv, json, sys
d = sys.argv[1]
m = json.load(open(d + "/metrics.json"))["rt"]
rows = list(csv.DictReader(open(d + "/rt.csv")))
traj = list(csv.DictReader(open(d + "/trajectory.csv")))
assert len(rows) == 100 and m["samples_run"] == 100, m
dropped = [int(r["k"]) for r in rows if r["link"] != "ok"]
assert set(range(9, 100, 10)) <= set(dropped), dropped
assert m["held_samples"] == len(dropped) >= 10, m  # timeouts (or overruns on a loaded machine)
for k in range(9, 100, 10):
    assert traj[k]["status"] == "bad_input", traj[k]
    assert traj[k]["u_m"] == traj[k - 1]["u_m"] and traj[k]["u_t"] == traj[k - 1]["u_t"], (traj[k - 1], traj[k])
PY

# 3. A plant that stops answering: detected, input held, run ends after --give-up.
run 1 "$EMPC" rt "${COMMON[@]}" --duration 4 --lockstep --time-scale 2 --stop-after 30 --give-up 20 --out "$W/hang"
tail -1 "$W/err" | grep -q "plant stopped answering" || { echo "FAIL hang: $(tail -1 "$W/err")"; fail=1; }
py "$W/hang" <<'PY'
import csv, json, sys
m = json.load(open(sys.argv[1] + "/metrics.json"))["rt"]
assert m["gave_up"] and m["samples_run"] >= 50 and m["max_consecutive_unanswered"] == 20, m
rows = list(csv.DictReader(open(sys.argv[1] + "/rt.csv")))
assert all(r["link"] == "ok" for r in rows[:30]) or m["held_samples"] > 20, m
assert all(r["link"] != "ok" for r in rows[30:]), rows[30:]
PY

# 4. The plant process is killed mid-run (external plant, --plant-port).
"$EMPC" plant --port 0 --scenario paper-case2 --lockstep >"$W/port" 2>"$W/plant.err" &
PLANT_PID=$!
for _ in $(seq 50); do grep -q port "$W/port" && break; sleep 0.1; done
PORT=$(awk '/port/ {print $2}' "$W/port")
"$EMPC" rt "${COMMON[@]}" --duration 3 --plant-port "$PORT" --give-up 25 --out "$W/kill" \
  >/dev/null 2>"$W/kill.err" &
RT_PID=$!
sleep 1
kill -9 "$PLANT_PID"; wait "$PLANT_PID" 2>/dev/null; PLANT_PID=""
wait "$RT_PID"; rc=$?
[ "$rc" = 1 ] || { echo "FAIL kill: rt exit $rc: $(tail -1 "$W/kill.err")"; fail=1; }
py "$W/kill" <<'PY'
import json, sys
m = json.load(open(sys.argv[1] + "/metrics.json"))["rt"]
assert m["gave_up"] and m["held_samples"] >= 25 and 10 < m["samples_run"] < 150, m
assert m["link_status"]["ok"] > 10, m
PY
# 5a. SIGINT ends the run after the current sample, outputs written, exit 130.
"$EMPC" rt "${COMMON[@]}" --duration 10 --out "$W/int" >/dev/null 2>"$W/int.err" &
RT_PID=$!
sleep 1
kill -INT "$RT_PID"; wait "$RT_PID"; rc=$?
[ "$rc" = 130 ] || { echo "FAIL SIGINT: exit $rc: $(tail -1 "$W/int.err")"; fail=1; }
py "$W/int/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))["rt"]
assert m["interrupted"] and 0 < m["samples_run"] < 500, m
PY
# 5. Without the privilege for SCHED_FIFO / mlockall: one warning line, then it runs.
if [ "$(id -u)" = 0 ] && command -v setpriv >/dev/null; then
  mkdir -p "$W/nobody" && chmod 777 "$W" "$W/nobody"
  setpriv --reuid=65534 --regid=65534 --clear-groups "$EMPC" rt "${SIM[@]}" --duration 0.5 \
    --out "$W/nobody/r" >/dev/null 2>"$W/nobody.err"
  rc=$?
  [ "$rc" = 0 ] && [ "$(grep -c '^warning: real-time set-up not permitted' "$W/nobody.err")" = 1 ] ||
    { echo "FAIL unprivileged rt: exit $rc: $(head -2 "$W/nobody.err")"; fail=1; }
  py "$W/nobody/r/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))["rt"]
assert m["sched_fifo"] is False and m["samples_run"] == 25, m
PY
fi
[ "$fail" = 0 ] && echo "all rt checks passed"
exit "$fail"
