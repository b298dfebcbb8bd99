#!/usr/bin/env bash
# CLI contract of the seeing-and-tuning commands (issue 7): inspect --slice,
# bench --plot, tune. Usage: cli_see_test.sh EMPC DATA_DIR
set -u
EMPC="$1"; DATA="$2"
source "$(dirname "$0")/lib.sh"

# Known 2D table: z = clip(-theta, -1, 1), 9 rectangles covering [-2, 2]^2.
run 0 "$EMPC" mpqp solve "$DATA/mpqp_box_clip.json" --out "$W/clip.empc" --quiet
run 0 "$EMPC" inspect "$W/clip.empc" --slice 0,1 --out "$W/clip.png" --json
nonempty "$W/clip.png"
head -c 8 "$W/clip.png" | od -An -c | grep -q 'P   N   G' || { echo "FAIL: clip.png is not a PNG"; fail=1; }
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["regions_on_slice"] == 9 and abs(d["covered_area"] - 16) < 1e-12 and abs(d["box_area"] - 16) < 1e-12, d
assert abs(sum(p["area"] for p in d["polygons"]) - 16) < 1e-12
assert (d["affine"], d["partly_saturated"], d["saturated"]) == (1, 4, 4), d
PY
run 0 "$EMPC" inspect "$W/clip.empc" --slice theta1,theta0 --out "$W/clip.svg"
nonempty "$W/clip.svg"
grep -q '<svg' "$W/clip.svg" || { echo "FAIL: clip.svg is not SVG"; fail=1; }
# Plain inspect is unchanged.
run 0 "$EMPC" inspect "$W/clip.empc" --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["regions"] == 9 and "polygons" not in d
PY
# Bad dimensions / section points / outputs: one-line usage errors.
run 2 "$EMPC" inspect "$W/clip.empc" --slice 0,0 --out "$W/x.png"
run 2 "$EMPC" inspect "$W/clip.empc" --slice 0,2 --out "$W/x.png"
run 2 "$EMPC" inspect "$W/clip.empc" --slice 0 --out "$W/x.png"
run 2 "$EMPC" inspect "$W/clip.empc" --slice 0,yaw --out "$W/x.png"
run 2 "$EMPC" inspect "$W/clip.empc" --slice 0,1 --out "$W/x.pdf"
run 2 "$EMPC" inspect "$W/clip.empc" --slice 0,1 --at 1 --out "$W/x.png"
run 2 "$EMPC" inspect "$W/clip.empc" --at 1,1
run 2 "$EMPC" inspect "$W/clip.empc" --slice 0,1
run 1 "$EMPC" inspect "$W/clip.empc" --slice 0,1 --trajectory "$W/none.csv" --out "$W/x.png"

# MPC table with a closed-loop trajectory overlay, and bench --plot.
run 0 "$EMPC" build --scenario paper-case2 --horizon 3 --out "$W/c2.empc" --quiet
run 0 "$EMPC" sim --scenario paper-case2 --horizon 3 --duration 10 --controller online --out "$W/on" --no-plot --no-unconstrained
run 0 "$EMPC" inspect "$W/c2.empc" --slice dpsi,dphi --trajectory "$W/on/trajectory.csv" --out "$W/c2.png" --json
nonempty "$W/c2.png"
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["regions_on_slice"] > 0 and d["trajectory_points"] == 500, d["trajectory_points"]
assert 0 < d["covered_area"] <= d["box_area"] * (1 + 1e-12)
PY
run 0 "$EMPC" inspect "$W/c2.empc" --slice 0,1 --trajectory "$W/on/trajectory.csv" --at-sample 250 --out "$W/c2k.svg" --json
nonempty "$W/c2k.svg"
python3 - "$W/out" "$W/on/trajectory.csv" <<'PY' || { echo "FAIL at-sample check"; fail=1; }
import csv, json, sys
d = json.load(open(sys.argv[1]))
row = list(csv.DictReader(open(sys.argv[2])))[250]
assert d["at_sample"] == 250, d["at_sample"]
assert abs(d["at"][6] - float(row["sigma_psi"])) < 1e-12 and abs(d["at"][3] - float(row["phidot"])) < 1e-12, d["at"]
PY
run 2 "$EMPC" inspect "$W/c2.empc" --slice 0,1 --at-sample 5 --out "$W/x.png"
run 2 "$EMPC" inspect "$W/c2.empc" --slice 0,1 --trajectory "$W/on/trajectory.csv" --at-sample 500 --out "$W/x.png"
printf 'k,t\n0,0\n' > "$W/bad.csv"
run 1 "$EMPC" inspect "$W/c2.empc" --slice 0,1 --trajectory "$W/bad.csv" --out "$W/x.png"
run 0 "$EMPC" bench --table "$W/c2.empc" --random 100 --repeat 1 --plot "$W/bench.png" --json
nonempty "$W/bench.png"
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["plot"].endswith("bench.png") and d["points"] > 100
PY
run 2 "$EMPC" bench --table "$W/c2.empc" --plot "$W/bench.jpg"

# A tiny tuning run; the result loads as a scenario.
run 0 "$EMPC" tune paper-case2 --horizon 5 --duration 4 --max-evals 4 --out "$W/tuned.json" --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["evaluations"] >= 2 and d["best"]["terms"]["objective"] <= d["start"]["terms"]["objective"], d
PY
grep -q 'eval   1' "$W/err" || { echo "FAIL: tune printed no progress"; fail=1; }
run 0 "$EMPC" sim --scenario "$W/tuned.json" --horizon 5 --duration 2 --out "$W/tuned_sim" --no-plot --no-unconstrained
# Hard requirement: pitch >= -0.45 is violated from the rest state (-0.537)
# whatever the weights: exit 1 with a one-line reason, file still written.
python3 - "$DATA/../../scenarios/paper-case2.json" "$W/tight.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); s["name"] = "tight"
s["output_constraints"] = [{"output": "pitch", "min": -0.45}]
json.dump(s, open(sys.argv[2], "w"))
PY
run 1 "$EMPC" tune "$W/tight.json" --horizon 5 --duration 4 --max-evals 3 --quiet --out "$W/tight_tuned.json"
grep -q "output-constraint" "$W/err" || { echo "FAIL: infeasible tune not explained"; fail=1; }
nonempty "$W/tight_tuned.json"
run 2 "$EMPC" tune paper-case2 --algorithm simplex
run 1 "$EMPC" tune "$W/none.json"
for c in inspect bench tune; do run 0 "$EMPC" $c --help; done
exit $fail
