#!/usr/bin/env bash
# CLI contract of the explicit commands (SPEC §6): mpqp solve, eval, inspect,
# build, bench, sim --controller explicit, compare.
set -u
EMPC="$1"; DATA="$2"
source "$(dirname "$0")/lib.sh"

# General mp-QP with a known answer: z = clip(-theta, -1, 1), 9 regions.
run 0 "$EMPC" mpqp solve "$DATA/mpqp_box_clip.json" --out "$W/clip.empc" --json --quiet
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["regions"] == 9 and d["complete"] is True and "seconds" in d, d
PY
printf '0.5 -0.25\n1.5 0.3\n-3 0\n' > "$W/pts.txt"
run 0 "$EMPC" eval "$W/clip.empc" --points "$W/pts.txt" --json
py "$W/out" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))["points"]
assert p[0]["status"] == "region" and abs(p[0]["z"][0] + 0.5) < 1e-12 and abs(p[0]["z"][1] - 0.25) < 1e-12, p[0]
assert p[1]["status"] == "region" and abs(p[1]["z"][0] + 1) < 1e-12, p[1]
assert p[2]["status"] == "fallback" and p[2]["region"] is None and abs(p[2]["z"][0] - 1) < 1e-9, p[2]  # outside the box
PY
run 0 "$EMPC" inspect "$W/clip.empc" --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
for k in ["regions", "laws", "tree_depth", "bytes", "parameter_dim"]: assert k in d, k
assert d["regions"] == 9 and d["laws"] == 9 and d["parameter_dim"] == 2
PY
run 0 "$EMPC" certify "$W/clip.empc" --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["ok"] is True and d["regions_checked"] == 9 and d["facets_checked"] > 0, d
PY
# Scenario table (small horizon), closed loop explicit vs online, bench.
run 0 "$EMPC" build --scenario paper-case2 --horizon 3 --out "$W/c2.empc" --quiet --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["regions"] > 0 and d["trajectory_covered"] > 0, d
PY
# A budgeted table certifies: the facets at the edge of what it stores are
# counted (the fallback QP serves beyond them), not failures.
run 0 "$EMPC" build --scenario paper-case2 --horizon 3 --max-regions 100 --out "$W/c2b.empc" --quiet
run 0 "$EMPC" certify "$W/c2b.empc" --max-regions 20 --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["ok"] is True and d["complete"] is False and d["failures"] == [], d
assert 0 < d["facets_uncovered"] <= d["facets_checked"], d
PY
run 0 "$EMPC" sim --scenario paper-case2 --horizon 3 --duration 10 --controller explicit --table "$W/c2.empc" --out "$W/ex" --no-plot
run 0 "$EMPC" sim --scenario paper-case2 --horizon 3 --duration 10 --controller online --out "$W/on" --no-plot
py "$W/ex/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
assert 0 < m["hit_rate"] <= 1, m["hit_rate"]
PY
run 0 "$EMPC" compare "$W/on/trajectory.csv" "$W/ex/trajectory.csv" --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["max_state_difference"] <= 1e-7 and d["max_input_difference"] <= 1e-7, d
PY
run 0 "$EMPC" bench --table "$W/c2.empc" --random 200 --repeat 1 --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
for k in ["points", "hit_rate", "explicit_us", "online_us"]: assert k in d, k
for k in ["median", "p99", "max"]: assert k in d["explicit_us"] and k in d["online_us"]
assert d["max_abs_du0_difference"] <= 1e-7
# The controller's closed-loop samples split by step, every sample once.
steps = d["controller_sequential_by_step"]
assert sum(steps[k]["points"] for k in ["ball", "previous_region", "tree"]) == \
    d["controller_sequential_us"]["points"] == d["trajectory_points"], steps
assert steps["ball"]["points"] == d["controller_sequential_ball_hits"], steps
# Cold caches: every 10th trajectory sample (0, 10, ...), controller and QP
# alike; the region changes among them are a subset.
cold = d["controller_cold_caches"]
n = (d["trajectory_points"] + 9) // 10
assert cold["every"] == 10 and cold["controller_us"]["points"] == cold["online_us"]["points"] == n, cold
assert cold["controller_tree_steps_us"]["points"] <= n, cold
assert 0 < cold["controller_us"]["median"] <= cold["controller_us"]["max"], cold
PY
run 0 "$EMPC" bench --table "$W/c2.empc" --random 0 --repeat 1 --cold-every 0 --json
py "$W/out" <<'PY'
import json, sys
assert json.load(open(sys.argv[1]))["controller_cold_caches"] == {}
PY
run 2 "$EMPC" bench --table "$W/c2.empc" --cold-every -1
# Bad input: typed one-line errors.
printf 'not a table' > "$W/foreign.empc"
run 1 "$EMPC" inspect "$W/foreign.empc"
head -c 100 "$W/c2.empc" > "$W/truncated.empc"
run 1 "$EMPC" eval "$W/truncated.empc" --points "$W/pts.txt"
cp "$W/c2.empc" "$W/flipped.empc"; printf '\x55' | dd of="$W/flipped.empc" bs=1 seek=200 conv=notrunc status=none
run 1 "$EMPC" inspect "$W/flipped.empc"
grep -q checksum "$W/err" || { echo "FAIL flipped byte not reported as checksum"; fail=1; }
printf '1 2 3\n' > "$W/badpts.txt"
run 1 "$EMPC" eval "$W/clip.empc" --points "$W/badpts.txt"
printf '{"H": [[1]], "f": [0]}' > "$W/badprob.json"
run 1 "$EMPC" mpqp solve "$W/badprob.json" --out "$W/x.empc"
run 2 "$EMPC" build --scenario paper-case1 --out "$W/x.empc" --max-regions 0
run 1 "$EMPC" sim --scenario paper-case1 --controller explicit --table "$W/clip.empc" --out "$W/x"
for c in build mpqp eval inspect bench compare certify; do run 0 "$EMPC" $c --help; done
exit $fail
