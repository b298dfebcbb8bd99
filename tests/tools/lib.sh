# Helpers shared by the CLI contract tests (tests/tools/cli_*_test.sh),
# sourced after `set -u`:
#   W                  a fresh work directory, removed on exit (a script
#                      that needs more clean-up sets its own EXIT trap)
#   fail               0; any failed check sets it to 1 (exit "$fail")
#   run WANT CMD...    runs CMD (stdout in $W/out, stderr in $W/err) and
#                      checks that it exits with WANT; for WANT != 0 also
#                      that the error is one line, unless the script set
#                      RUN_ONE_LINE_ERRORS=0 before sourcing
#   py ARGS...         runs the Python check read from stdin with ARGS
#   nonempty FILE      FILE exists and is not empty
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
fail=0
RUN_ONE_LINE_ERRORS=${RUN_ONE_LINE_ERRORS:-1}
run() {
  local want="$1"; shift
  "$@" >"$W/out" 2>"$W/err"; local rc=$?
  if [ "$rc" != "$want" ]; then echo "FAIL ($*): exit $rc, wanted $want: $(tail -2 "$W/err")"; fail=1; return 1; fi
  if [ "$RUN_ONE_LINE_ERRORS" = 1 ] && [ "$want" != 0 ] && [ "$(grep -c . "$W/err")" != 1 ]; then
    echo "FAIL ($*): error not one line"; cat "$W/err"; fail=1; return 1
  fi
  echo "ok   $*"
}
py() { python3 - "$@" || { echo "FAIL python check $*"; fail=1; }; }
nonempty() { [ -s "$1" ] || { echo "FAIL: $1 missing or empty"; fail=1; }; }
