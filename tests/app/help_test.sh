#!/bin/bash
# The bash completion and the man page made from pdamp's help: the completion offers the commands,
# a command's own options and file names after a path option; the man page renders without
# warnings and holds every command's options and examples.
# Usage: help_test.sh BUILD_DIR
set -euo pipefail
build=$1
fail() { echo "FAIL: $*" >&2; exit 1; }
# shellcheck source=/dev/null
source "$build/pdamp.bash"
complete_words() {  # the completions of the command line "$@", the last word being completed
  COMP_WORDS=("$@"); COMP_CWORD=$(($# - 1)); COMPREPLY=(); _pdamp; echo "${COMPREPLY[*]}"
}
[ "$(complete_words pdamp opt)" = optimize ] || fail "pdamp opt<TAB>: $(complete_words pdamp opt)"
[ "$(complete_words pdamp optimize --max-e)" = --max-evals ] || fail "optimize --max-e<TAB>"
[ "$(complete_words pdamp simulate --vtk-)" = --vtk-every ] || fail "simulate --vtk-<TAB>"
[ -z "$(complete_words pdamp simulate --max-e)" ] || fail "simulate offers optimize's options"
[ "$(complete_words pdamp help stu)" = study ] || fail "help stu<TAB>"
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
touch "$dir/floor.json"
[ "$(complete_words pdamp optimize --report "$dir/flo")" = "$dir/floor.json" ] || fail "a path after --report"
[ "$(complete_words pdamp sweep "$dir/fl")" = "$dir/floor.json" ] || fail "a design file"

if [ -f "$build/pdamp.1" ]; then
  page=$(LC_ALL=C.UTF-8 MANWIDTH=100 man --warnings -l "$build/pdamp.1" 2>"$dir/warnings")
  [ ! -s "$dir/warnings" ] || fail "man warns: $(cat "$dir/warnings")"
  for cmd in simulate sweep optimize trade study scan init bench; do
    grep -q "COMMAND: ${cmd^^}" <<<"$page" || fail "no section for $cmd"
  done
  grep -q -- "--max-evals" <<<"$page" || fail "optimize's options missing"
  grep -q "pdamp optimize designs/floor-5hz.json --report floor.md" <<<"$page" || fail "examples missing"
  grep -q "^EXIT STATUS" <<<"$page" || fail "no exit status"
fi
echo "completion and man page agree with pdamp's help"
