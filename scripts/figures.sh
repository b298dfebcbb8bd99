#!/usr/bin/env bash
# Regenerates every figure in docs/figures (after scripts/setup.sh).
# Usage: scripts/figures.sh [WORK_DIR]   (default out/figures; a few minutes:
# three default-budget table builds of ~2 min each dominate)
#   model:     fig3_equilibrium_speeds, fig4_tail_speed_contour, trim_study_map (docs/model.md)
#   online:    paper-case{1,2,3} (docs/online-mpc.md, README)
#   explicit:  slice-case{1,2,3}-*.png, slice-case1-sample800.png partition sections with the closed loop,
#              bench-case1.png timing histogram/CDF (docs/guide.md)
#   tuning:    tuned-case{1,2,3}.png closed loops of scenarios/tuned/*.json (docs/tuning.md)
# Tuning itself is not rerun here (tens of minutes); see docs/tuning.md.
set -euo pipefail
cd "$(dirname "$0")/.."
EMPC=build/bin/empc
W=${1:-out/figures}
F=docs/figures
mkdir -p "$W" "$F"

$EMPC model figures --out "$F"

for k in 1 2 3; do
  $EMPC sim --scenario paper-case$k --controller online --out "$W/case$k"
  cp "$W/case$k/plot.png" "$F/paper-case$k.png"
done

# Sections of the default tables (N = 20, default budget) in the pitch/yaw
# error plane (the output constraints of cases 2 and 3 are visible as the
# edge of the feasible set), with the closed loop projected on them.
slices=("1 dpsi,dphi" "2 dpsi,dphi" "3 dpsi,dphi")
for entry in "${slices[@]}"; do
  set -- $entry
  k=$1; dims=$2
  [ -f "$W/paper-case$k.empc" ] || $EMPC build --scenario paper-case$k --out "$W/paper-case$k.empc" --quiet
  $EMPC inspect "$W/paper-case$k.empc" --slice "$dims" --trajectory "$W/case$k/trajectory.csv" \
        --out "$F/slice-case$k-${dims/,/-}.png"
done
# The section the closed loop crosses at t = 16 s (sample 800, just after a step).
$EMPC inspect "$W/paper-case1.empc" --slice dpsi,dphi --trajectory "$W/case1/trajectory.csv" \
      --at-sample 800 --out "$F/slice-case1-sample800.png"
$EMPC bench --table "$W/paper-case1.empc" --plot "$F/bench-case1.png"

for k in 1 2 3; do
  $EMPC sim --scenario scenarios/tuned/paper-case$k-tuned.json --controller online --out "$W/tuned$k"
  cp "$W/tuned$k/plot.png" "$F/tuned-case$k.png"
done
echo "figures.sh: figures in $F" >&2
