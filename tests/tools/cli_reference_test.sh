#!/usr/bin/env bash
# docs/cli.md is checked against the program: for every command listed in
# COMMANDS (data: tests/tools/cli_reference_commands.txt) the options printed
# by `empc CMD --help` and those written in the section "## empc CMD" of
# docs/cli.md must be the same set, and every command of `empc --help` must
# be listed. Usage: cli_reference_test.sh EMPC DOCS/cli.md COMMANDS
set -u
EMPC="$1"; DOC="$2"; LIST="$3"
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
"$EMPC" --help > "$W/top" || { echo "FAIL: empc --help exits non-zero"; exit 1; }
grep -v '^#' "$LIST" | sed '/^[[:space:]]*$/d' > "$W/list"
while read -r words; do
  # shellcheck disable=SC2086
  if ! "$EMPC" $words --help > "$W/help.$(echo $words | tr ' ' _)" 2>"$W/err"; then
    echo "FAIL: empc $words --help exits non-zero: $(head -1 "$W/err")"; exit 1
  fi
done < "$W/list"
python3 - "$W" "$DOC" <<'PY'
import os, re, sys
work, doc = sys.argv[1], sys.argv[2]
opt = re.compile(r"--[a-z][a-z0-9-]*")
listed = [l.strip() for l in open(os.path.join(work, "list")) if l.strip()]
# Commands of `empc --help`: the indented first words after "commands:".
top = open(os.path.join(work, "top")).read().split("commands:", 1)[-1]
commands = [l.split()[0] for l in top.splitlines() if l.startswith("  ") and l.split()]
fail = False
for c in commands:
    if c not in listed:
        print(f"FAIL: '{c}' is a command of empc --help but not in cli_reference_commands.txt"); fail = True
# Sections "## empc WORDS" of the reference.
sections, cur = {}, None
for line in open(doc):
    m = re.match(r"^## empc (.+?)\s*$", line)
    if m:
        cur = m.group(1).strip("` ")
        sections[cur] = ""
    elif line.startswith("## "):
        cur = None
    elif cur is not None:
        sections[cur] += line
for words in listed:
    helptext = open(os.path.join(work, "help." + words.replace(" ", "_"))).read()
    in_help = set(opt.findall(helptext)) - {"--help"}
    if words not in sections:
        print(f"FAIL: docs/cli.md has no section '## empc {words}'"); fail = True; continue
    in_doc = set(opt.findall(sections[words])) - {"--help"}
    for o in sorted(in_help - in_doc):
        print(f"FAIL: empc {words}: {o} is in --help but not documented in docs/cli.md"); fail = True
    for o in sorted(in_doc - in_help):
        print(f"FAIL: empc {words}: docs/cli.md documents {o}, which --help does not print"); fail = True
    if not fail: print(f"ok   empc {words}: {len(in_help)} options")
for s in sections:
    if s not in listed:
        print(f"FAIL: docs/cli.md section 'empc {s}' is not in cli_reference_commands.txt"); fail = True
sys.exit(1 if fail else 0)
PY
