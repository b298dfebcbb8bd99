#!/usr/bin/env bash
# empc export: CLI contract (usage errors, bad tables: one-line reason) and
# the exported files compiling as strict C99 on their own.
set -u
EMPC="$1"; DATA="$2"; CC="${3:-cc}"
source "$(dirname "$0")/lib.sh"
run 0 "$EMPC" export --help
run 2 "$EMPC" export
run 2 "$EMPC" export "$DATA/table_v1.empc"
run 2 "$EMPC" export "$DATA/table_v1.empc" --c "$W/g" --prefix 9bad
run 2 "$EMPC" export "$DATA/table_v1.empc" --c "$W/g" --float --float-tolerance -1
run 1 "$EMPC" export "$W/missing.empc" --c "$W/g"
grep -q "cannot open" "$W/err" || { echo "FAIL missing: $(cat "$W/err")"; fail=1; }
cp "$DATA/table_v1.empc" "$W/bad.empc"
printf '\xff' | dd of="$W/bad.empc" bs=1 seek=100 conv=notrunc 2>/dev/null
run 1 "$EMPC" export "$W/bad.empc" --c "$W/g"
grep -q "checksum" "$W/err" || { echo "FAIL corrupt: $(cat "$W/err")"; fail=1; }
[ ! -e "$W/g/empc_table.c" ] || { echo "FAIL: files written for a bad table"; fail=1; }
run 0 "$EMPC" export "$DATA/table_v1.empc" --c "$W/g" --json
python3 - "$W/out" <<'PY' || fail=1
import json, os, sys
d = json.load(open(sys.argv[1]))
assert d["regions"] == 26 and d["has_controller"] is False and d["precision"] == "double", d
assert os.path.getsize(d["source"]) == d["source_bytes"] and os.path.exists(d["header"]), d
PY
run 0 "$EMPC" export "$DATA/table_v1.empc" --c "$W/g" --prefix golden_f --float
for f in "$W/g/empc_table.c" "$W/g/golden_f.c"; do
  run 0 "$CC" -std=c99 -Wall -Wextra -Werror -pedantic -c "$f" -o "$W/x.o"
done
grep -q "empc_table_step" "$W/g/empc_table.h" && { echo "FAIL: step without controller data"; fail=1; }
[ "$fail" = 0 ] && echo "all export checks passed"
exit "$fail"
