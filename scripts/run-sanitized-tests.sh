#!/usr/bin/env bash
# The second half of the test command: the readers (the PNG decoder too), writers, session, model, prior and
# search tests, the camera rig file and bundle adjustment tests, the Live Link Face
# reader, and the fuzz corpus replay,
# rebuilt with AddressSanitizer and
# UndefinedBehaviorSanitizer (-DFACERIG_SANITIZE=ON) in their own build folder. Any
# memory error, leak or undefined behaviour fails the run. (The registration and
# fit-base tests, calibration from images and the camera-image tests are left out here:
# they take minutes each under the sanitizers; and the one test that runs the facerig
# program, which this build does not make: only the test binary and the fuzz replay.)
# The suites run in one test process per core (gtest shards), so a suite's fixture (the
# model file tests train a model) is built once a process, not once a test.
# usage: run-sanitized-tests.sh [--build-only|--run-only] [BUILD_DIR]: both by default;
# scripts/test-all.sh builds while the main suite runs, then runs.
set -euo pipefail
mode=all
case ${1:-} in --build-only) mode=build; shift ;; --run-only) mode=run; shift ;; esac
build=${1:-build-asan}
here=$(cd "$(dirname "$0")/.." && pwd)
jobs=$(nproc)
if [[ $mode != run ]]; then
  echo "sanitizers: building $build (AddressSanitizer + UndefinedBehaviorSanitizer)" >&2
  generator=()
  [[ -f "$build/CMakeCache.txt" ]] || generator=(-G Ninja)  # a folder configured before keeps its own
  cmake -S "$here" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release -DFACERIG_SANITIZE=ON >/dev/null
  cmake --build "$build" -j "$jobs" --target facerig_tests facerig_fuzz_replay 2>&1 | grep -E "error|Error" || true
fi
test -x "$build/tests/facerig_tests" || { echo "sanitizers: the build failed" >&2; exit 1; }
[[ $mode == build ]] && exit 0
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
suites="MeshIO PngFile BadMesh RealFiles HostileFiles NothingLost TextFiles Session BadSession Landmarks ModelFile Regressor Search Align Parallel Capture Prior LiveLink"
filter=$(printf '%s.*:' $suites)
filter="${filter%:}:-Search.FramesMissing*:Capture.Calibration*:HostileFiles.DegenerateTrianglesDoNotAbortInfo"
cd "$build/tests"
logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
pids=()
for ((i = 0; i < jobs; ++i)); do
  GTEST_TOTAL_SHARDS=$jobs GTEST_SHARD_INDEX=$i ./facerig_tests --gtest_filter="$filter" --gtest_brief=1 >"$logs/$i.log" 2>&1 &
  pids+=($!)
done
failed=0
for ((i = 0; i < jobs; ++i)); do
  if wait "${pids[$i]}"; then
    grep -h "tests from .* test suites ran\|PASSED" "$logs/$i.log" | sed "s/^/sanitizers, shard $i: /"
  else
    echo "sanitizers, shard $i FAILED:" >&2
    cat "$logs/$i.log" >&2
    failed=1
  fi
done
cd ..
ctest --output-on-failure -j "$jobs" --timeout 900 -R '^fuzz\.replay_' || failed=1
exit $failed
