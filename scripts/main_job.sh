#!/usr/bin/env bash
# The main job on the embedded default (the paper's first experiment):
# build the explicit table of paper-case1 with the default budget, run the
# closed loop with explicit and with online control, and print the exact
# certification of the table, the hit rate, the explicit-vs-online
# equivalence and the timing comparison. Leaves
# tables, trajectories, metrics and plots in OUT (default out/main-job).
set -euo pipefail
cd "$(dirname "$0")/.."
EMPC=build/bin/empc
OUT=${1:-out/main-job}
mkdir -p "$OUT"
echo "== model at the paper's linearisation points"
$EMPC model report
echo "== explicit table of paper-case1 (N = 20, default budget)"
$EMPC build --scenario paper-case1 --out "$OUT/paper-case1.empc" --quiet
$EMPC inspect "$OUT/paper-case1.empc"
echo "== exact certification of every region of the table"
$EMPC certify "$OUT/paper-case1.empc"
echo "== closed loop, online MPC"
$EMPC sim --scenario paper-case1 --controller online --out "$OUT/online"
echo "== closed loop, explicit MPC (table + exact fallback)"
$EMPC sim --scenario paper-case1 --controller explicit --table "$OUT/paper-case1.empc" --out "$OUT/explicit"
echo "== explicit vs online trajectories"
$EMPC compare "$OUT/online/trajectory.csv" "$OUT/explicit/trajectory.csv"
echo "== explicit lookup vs online QP timing"
$EMPC bench --table "$OUT/paper-case1.empc"
echo "main job done: plots in $OUT/online/plot.png and $OUT/explicit/plot.png"
