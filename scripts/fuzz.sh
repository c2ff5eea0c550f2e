#!/usr/bin/env bash
# Builds the libFuzzer targets (CMakePresets.json "fuzz": clang 14, fuzzer + address +
# undefined, only the fuzz targets) and fuzzes each one for SECONDS (default 60), seeded from a
# copy of its corpus tests/fuzz/corpus/TARGET, so the repository's corpus stays as it is.
#
#   scripts/fuzz.sh [SECONDS]
#
# A finding (a crash, a sanitizer report, a target's FINDING: abort, an input slower than 25 s
# or past libFuzzer's memory limit) fails the script (exit 1) once every target has run; the
# input is kept as build-fuzz/findings/TARGET/crash-... (or timeout-, oom-, leak-), and its path
# is printed. Replay it with build-fuzz/tests/fuzz/fuzz_TARGET FILE; with its fix it goes into
# tests/fuzz/corpus/TARGET/, where the FuzzReplay test runs it (docs/development.md).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
if ! [[ $seconds =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: scripts/fuzz.sh [SECONDS]  (seconds per target, a whole number > 0)" >&2
  exit 2
fi
# The targets, as tests/fuzz/CMakeLists.txt lists them.
read -r -a targets < <(sed -n 's/^set(PDAMP_FUZZ_TARGETS \(.*\))$/\1/p' tests/fuzz/CMakeLists.txt)
[ ${#targets[@]} -gt 0 ] || { echo "scripts/fuzz.sh: no PDAMP_FUZZ_TARGETS in tests/fuzz/CMakeLists.txt" >&2; exit 2; }

start=$(date +%s)
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j"$(nproc)"
echo "fuzz: built in $(($(date +%s) - start)) s"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p build-fuzz/findings build-fuzz/fuzz-logs
failed=()
for t in "${targets[@]}"; do
  artifacts=build-fuzz/findings/$t
  log=build-fuzz/fuzz-logs/$t.log
  rm -rf "$artifacts"
  mkdir -p "$artifacts" "$work/$t"
  cp -R "tests/fuzz/corpus/$t/." "$work/$t/"
  rc=0
  build-fuzz/tests/fuzz/fuzz_"$t" -max_total_time="$seconds" -timeout=25 -print_final_stats=1 \
    -artifact_prefix="$artifacts/" "$work/$t" >"$log" 2>&1 || rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  found=$(find "$artifacts" -type f | sort)
  if [ "$rc" -ne 0 ] || [ -n "$found" ]; then
    failed+=("$t")
    echo "fuzz_$t: FINDING (exit $rc) after ${runs:-?} runs; the log is $log:"
    { grep -E 'FINDING|ERROR|SUMMARY|deadly signal|Test unit written' "$log" || tail -20 "$log"; } | head -20
    for f in $found; do echo "  input: $f"; done
    [ -n "$found" ] || echo "  (no input saved: see $log)"
  else
    echo "fuzz_$t: ${runs:-?} runs in $seconds s, ${rate:-?} exec/s, no finding"
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: findings in ${failed[*]}" >&2
  exit 1
fi
