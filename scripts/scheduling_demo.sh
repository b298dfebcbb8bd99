#!/usr/bin/env bash
# Issue 6 end to end: job file -> bundle -> verify -> closed loop with gain
# scheduling on the pitch staircase, against the single table linearised at
# pitch 0 (docs/jobs.md). A second run of the build shows the resume (every
# job skipped). Leaves the bundle, trajectories, metrics and plot in OUT
# (default out/scheduling).
set -euo pipefail
cd "$(dirname "$0")/.."
EMPC=build/bin/empc
OUT=${1:-out/scheduling}
THREADS=${THREADS:-2}
mkdir -p "$OUT"
echo "== build the bundle (12 tables, pitch -0.5 .. 0.6 rad, N = 10, 400 regions each)"
$EMPC build --jobs scenarios/jobs/pitch-schedule.json --out "$OUT/bundle" --threads "$THREADS"
echo "== again: every job is skipped (input hashes match)"
$EMPC build --jobs scenarios/jobs/pitch-schedule.json --out "$OUT/bundle" --threads "$THREADS" --quiet
echo "== verify the bundle"
$EMPC deploy verify "$OUT/bundle"
echo "== closed loop: scheduled vs the single table at pitch 0"
$EMPC sim --scenario pitch-staircase --controller scheduled --bundle "$OUT/bundle" --out "$OUT/sim"
python3 - "$OUT/sim/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
b = m["baseline"]
print("%-28s %12s %12s" % ("", "scheduled", "single@%+.1f" % b["linearization_pitch"]))
print("%-28s %12.4f %12.4f" % ("pitch IAE [rad s]", m["axes"]["pitch"]["iae"], b["axes"]["pitch"]["iae"]))
print("%-28s %12.4f %12.4f" % ("yaw IAE [rad s]", m["axes"]["yaw"]["iae"], b["axes"]["yaw"]["iae"]))
for i, (s, t) in enumerate(zip(m["axes"]["pitch"]["segments"], b["axes"]["pitch"]["segments"])):
    f = lambda v: "-" if v is None else "%.2f" % v
    print("step to %+.1f: overshoot %.4f / %.4f rad, settling %s / %s s" % (
        s["reference"], s["overshoot"], t["overshoot"], f(s["settling_time"]), f(t["settling_time"])))
print("switches: %d, max input jump %.2e V (without transfer %.2e V)" % (
    m["switch_count"], m["max_switch_jump"], m["max_naive_switch_jump"]))
for s in m["switches"]:
    print("  t = %6.2f s  pitch %+.3f  table %+.1f -> %+.1f  jump %.1e V (naive %.3f V)" % (
        s["t"], s["pitch"], s["from_pitch"], s["to_pitch"], s["jump"], s["naive_jump"]))
PY
echo "scheduling demo done: plot in $OUT/sim/plot.png"
