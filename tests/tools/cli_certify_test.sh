#!/usr/bin/env bash
# `empc certify` on a whole partition: paper-case2 with N = 5 over its
# default box (12 235 regions, every region and 2 facets each). Its
# slivers (Chebyshev radius down to 1e-8 in normalised coordinates) are
# below what the double LP resolves from the stored rows: before the exact
# LP for small balls, 24 regions failed "centre not strictly inside".
# Also: the report does not depend on the thread count, and the gap check's
# search of the tree's leaf finds a region beyond every facet.
set -u
EMPC="$1"
source "$(dirname "$0")/lib.sh"

run 0 "$EMPC" build --scenario paper-case2 --horizon 5 --max-regions 40000 --threads 2 --out "$W/n5.empc" --quiet
run 0 "$EMPC" certify "$W/n5.empc" --threads 2 --json
cp "$W/out" "$W/two.json"
py "$W/two.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["ok"] is True and d["failures"] == [], d["failures"][:5]
assert d["regions_checked"] > 12000 and d["facets_checked"] > 20000, d
assert d["max_law_error"] < 1e-8, d["max_law_error"]
# Exhausted: every feasible point beyond a checked facet lies in a region
# the tree's leaf lists (the gap check searches the leaf only).
assert d["facets_uncovered"] == 0, d["facets_uncovered"]
PY
run 0 "$EMPC" certify "$W/n5.empc" --threads 1 --max-regions 500 --json
cp "$W/out" "$W/one.json"
run 0 "$EMPC" certify "$W/n5.empc" --threads 2 --max-regions 500 --json
py "$W/one.json" "$W/out" <<'PY'
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:3])
assert a == b, (a, b)
PY
exit "$fail"
