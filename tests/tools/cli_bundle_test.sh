#!/usr/bin/env bash
# CLI contract of build jobs and bundles (issue 6): empc build --jobs (dry
# run, build, resume, thread-count determinism), empc deploy verify (sound,
# corrupted, missing, malformed), empc sim --controller scheduled.
set -u
EMPC="$1"
source "$(dirname "$0")/lib.sh"

cat > "$W/jobs.json" <<'JSON'
{"name": "t", "scenario": "pitch-staircase",
 "grid": {"pitch": {"from": -0.4, "to": 0.4, "step": 0.4}, "horizon": 3},
 "budget": {"max_regions": 40}}
JSON
run 0 "$EMPC" build --jobs X --help
run 0 "$EMPC" deploy --help
run 0 "$EMPC" build --jobs "$W/jobs.json" --dry-run --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert [j["name"] for j in d["jobs"]] == ["t-p-0.400-y+0.000-scenario-base-N3", "t-p+0.000-y+0.000-scenario-base-N3",
                                          "t-p+0.400-y+0.000-scenario-base-N3"], d
assert all(len(j["input_hash"]) == 16 for j in d["jobs"])
PY
run 0 "$EMPC" build --jobs "$W/jobs.json" --out "$W/b1" --threads 1 --quiet --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["built"] == 3 and d["skipped"] == 0 and d["failed"] == 0, d
PY
run 0 "$EMPC" build --jobs "$W/jobs.json" --out "$W/b2" --threads 2 --quiet
for f in "$W"/b1/*; do
  cmp -s "$f" "$W/b2/$(basename "$f")" || { echo "FAIL: $(basename "$f") differs between 1 and 2 threads"; fail=1; }
done
run 0 "$EMPC" build --jobs "$W/jobs.json" --out "$W/b1" --threads 2 --quiet --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["built"] == 0 and d["skipped"] == 3, d
PY
run 0 "$EMPC" deploy verify "$W/b1" --json
py "$W/out" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["ok"] is True and d["tables"] == 3 and d["problems"] == [], d
PY
# Single-archive form.
run 0 "$EMPC" deploy pack "$W/b1" --out "$W/b1.tar"
run 0 "$EMPC" deploy verify "$W/b1.tar"
head -c 3000 "$W/b1.tar" > "$W/cut.tar"
run 1 "$EMPC" deploy verify "$W/cut.tar"
printf 'not a tar archive at all' > "$W/junk.tar"
run 1 "$EMPC" deploy verify "$W/junk.tar"
mkdir "$W/ln" && cp "$W/b1/manifest.json" "$W/ln/" && ln -s /dev/zero "$W/ln/$(ls "$W/b1" | grep -m1 empc)"
tar -cf "$W/ln.tar" -C "$W/ln" .
run 1 "$EMPC" deploy verify "$W/ln.tar"
grep -q "not a plain file" "$W/err" || { echo "FAIL: symlink member not rejected: $(cat "$W/err")"; fail=1; }
run 1 "$EMPC" deploy verify "$W/ln"
grep -q "missing or unreadable" "$W/out" || { echo "FAIL: symlink to a device not reported: $(cat "$W/out")"; fail=1; }
# Damaged copies: each gives a non-zero exit and names the file.
cp -r "$W/b1" "$W/bad"
T=t-p+0.000-y+0.000-scenario-base-N3.empc
python3 -c "import sys; p=sys.argv[1]; b=bytearray(open(p,'rb').read()); b[len(b)//2]^=0x5a; open(p,'wb').write(b)" "$W/bad/$T"
run 1 "$EMPC" deploy verify "$W/bad"
grep -q "^$T: checksum" "$W/out" || { echo "FAIL: corrupted table not reported: $(cat "$W/out")"; fail=1; }
rm "$W/bad/$T"
run 1 "$EMPC" deploy verify "$W/bad"
grep -q "^$T: missing" "$W/out" || { echo "FAIL: missing table not reported: $(cat "$W/out")"; fail=1; }
echo '{"format": "empc-bundle", "version": 1, ' > "$W/bad/manifest.json"
run 1 "$EMPC" deploy verify "$W/bad"
[ "$(grep -c . "$W/out")" = 1 ] && grep -q "not valid JSON" "$W/out" || { echo "FAIL: malformed manifest: $(cat "$W/out")"; fail=1; }
run 1 "$EMPC" deploy verify "$W/nonexistent"
run 1 "$EMPC" deploy pack "$W/bad" --out "$W/bad.tar"
[ ! -e "$W/bad.tar" ] || { echo "FAIL: a damaged bundle was packed"; fail=1; }
run 2 "$EMPC" deploy frobnicate "$W/b1"
# Bad job files: one-line errors.
echo '{"name": "t", "scenario": "pitch-staircase", "grid": {"pitch": {"from": 0, "to": 0.3, "step": 0.2}}}' > "$W/bad.json"
run 1 "$EMPC" build --jobs "$W/bad.json" --out "$W/b3"
grep -q "jobs.grid.pitch" "$W/err" || { echo "FAIL: bad range not named: $(cat "$W/err")"; fail=1; }
run 1 "$EMPC" build --jobs "$W/missing.json" --out "$W/b3"
# Scheduled closed loop with the single-table baseline.
run 0 "$EMPC" sim --scenario pitch-staircase --controller scheduled --bundle "$W/b1" --out "$W/sim" --no-plot --duration 45
py "$W/sim/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
assert m["controller"] == "scheduled" and m["inputs_within_bounds"], m["inputs_within_bounds"]
assert m["switch_count"] >= 1 and m["max_switch_jump"] < 1e-6, (m["switch_count"], m["max_switch_jump"])
assert m["max_naive_switch_jump"] > 1e-3, m["max_naive_switch_jump"]
assert m["baseline"]["linearization_pitch"] == 0.0, m["baseline"]["linearization_pitch"]
assert "pitch_iae" in m["comparison"]
PY
[ -s "$W/sim/trajectory.csv" ] && [ -s "$W/sim/trajectory_baseline.csv" ] || { echo "FAIL: trajectories missing"; fail=1; }
# The scheduled controller in the real-time loop (empc rt --bundle) against a
# lockstep plant process: the same trajectory as empc sim, switches included.
run 0 "$EMPC" sim --scenario pitch-staircase --controller scheduled --bundle "$W/b1" --out "$W/sim20" --no-plot --duration 24
run 0 "$EMPC" rt --scenario pitch-staircase --bundle "$W/b1" --duration 24 --lockstep --time-scale 2 \
  --rx-timeout-ms 9 --no-rt --no-plot --out "$W/rt"
run 0 "$EMPC" compare "$W/rt/trajectory.csv" "$W/sim20/trajectory.csv" --json
py "$W/rt" "$W/sim20" "$W/out" <<'PY'
import csv, json, sys
m = json.load(open(sys.argv[1] + "/metrics.json")); c = json.load(open(sys.argv[3]))
sw = m["scheduling"]["switches"]
assert len(sw) >= 1 and m["scheduling"]["max_jump"] < 1e-6, m["scheduling"]
rt = m["rt"]
if rt["held_samples"] == 0:
    assert c["max_state_difference"] == 0 and c["max_input_difference"] == 0, c
else:  # a loaded machine may miss a receive window: identical up to it
    a = list(csv.DictReader(open(sys.argv[1] + "/trajectory.csv")))
    b = list(csv.DictReader(open(sys.argv[2] + "/trajectory.csv")))
    cols = ["psi", "phi", "psidot", "phidot", "omega_m", "omega_t", "u_m", "u_t", "sigma_psi", "sigma_phi"]
    for k in range(rt["first_held_sample"]):
        assert all(a[k][x] == b[k][x] for x in cols), (k, a[k], b[k])
    print("note: %d samples held" % rt["held_samples"])
PY
run 2 "$EMPC" rt --bundle "$W/b1" --table "$W/b1/x.empc" --out "$W/rt2"
run 2 "$EMPC" sim --scenario pitch-staircase --controller scheduled --out "$W/sim2"
run 1 "$EMPC" sim --scenario pitch-staircase --controller scheduled --bundle "$W/bad" --out "$W/sim2"
exit $fail
