#!/usr/bin/env bash
# `make test` after the build: the whole suite (scripts/run-tests.sh), and the sanitized
# half (scripts/run-sanitized-tests.sh). The sanitized build starts at once, at the lowest
# CPU priority, so that it takes only the cycles the suite leaves idle (a GUI test waiting
# on the X server, a suite down to its last long test); its tests run once both are done.
# usage: scripts/test-all.sh BUILD_DIR SANITIZED_BUILD_DIR
set -uo pipefail
build=${1:-build}
san=${2:-build-asan}
here=$(cd "$(dirname "$0")" && pwd)
log=$(mktemp)
trap 'rm -f "$log"' EXIT
t0=$SECONDS
(
  nice -n 19 "$here/run-sanitized-tests.sh" --build-only "$san"
  echo "sanitized build finished at +$((SECONDS - t0)) s"
) >"$log" 2>&1 &
san_pid=$!
"$here/run-tests.sh" "$build"
suite=$?
t_suite=$((SECONDS - t0))
wait "$san_pid"
built=$?
t_built=$((SECONDS - t0))
cat "$log" >&2
if [[ $built -ne 0 ]]; then
  echo "test-all: the sanitized build failed" >&2
  exit 1
fi
"$here/run-sanitized-tests.sh" --run-only "$san"
sanitized=$?
t_all=$((SECONDS - t0))
# Each stage's time (the build before this script is make's own, printed by it).
echo "test-all: suite ${t_suite} s; sanitized build done at ${t_built} s (beside the suite); sanitized tests $((t_all - t_built)) s; ${t_all} s after the build" >&2
[[ $suite -eq 0 && $sanitized -eq 0 ]]
