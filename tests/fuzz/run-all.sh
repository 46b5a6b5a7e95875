#!/usr/bin/env bash
# Runs every libFuzzer target for SECONDS each (default 600), one after the other, on a
# working copy of the seed corpus, and prints a line per target: executions, corpus size
# and findings. Findings (crash-*, leak-*, timeout-*) are kept in OUT/TARGET/ to be added
# to tests/fuzz/corpus/TARGET once fixed.
#
#   cmake -S . -B build-fuzz -DFACERIG_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang
#   cmake --build build-fuzz -j --target fuzz_ply fuzz_obj ...   (or the whole build)
#   tests/fuzz/run-all.sh build-fuzz 600 /tmp/fuzz-out [ply,obj,...]
set -euo pipefail
build=$(cd "${1:?usage: run-all.sh BUILD_DIR [SECONDS] [OUT] [TARGETS]}" && pwd)
seconds=${2:-600}
out=${3:-/tmp/facerig-fuzz}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
out=$(cd "$out" && pwd)
targets=${4:-}
printf '%-8s %12s %8s %9s\n' target executions corpus findings
for bin in "$build"/tests/fuzz_*; do
  t=${bin##*/fuzz_}
  [[ -z "$targets" || ",$targets," == *",$t,"* ]] || continue
  work="$out/$t"
  mkdir -p "$work/corpus"
  cp -n "$here/corpus/$t"/* "$work/corpus/" 2>/dev/null || true
  (cd "$work" && "$bin" corpus -max_total_time="$seconds" -timeout=20 -rss_limit_mb=2048 -print_final_stats=1 \
       -artifact_prefix="$work/" >"$work/log.txt" 2>&1) || true
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work/log.txt" | grep -o '[0-9]*$' || echo "?")
  findings=$(find "$work" -maxdepth 1 \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' \) | wc -l)
  printf '%-8s %12s %8s %9s\n' "$t" "${execs:-?}" "$(ls "$work/corpus" | wc -l)" "$findings"
done
