#!/usr/bin/env bash
# `make lint`: clang-tidy with the checks in .clang-tidy over facerig's own sources
# (core/, app/, ui/), or over the files given (the ones you touched):
#   scripts/lint.sh                      every file (about 10 minutes on 2 cores)
#   scripts/lint.sh core/io/image.cpp    one file (10-20 s)
# It configures build-lint/ (compile_commands.json, no build) on first use. Exit status 1
# and each finding with its place and check when the tree is not clean.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
cd "$here"
tidy=$(command -v clang-tidy || command -v clang-tidy-14 || true)
if [[ -z "$tidy" ]]; then
  echo "lint: clang-tidy is not installed (Debian: apt-get install clang-tidy)" >&2
  exit 2
fi
if [[ ! -f build-lint/compile_commands.json ]]; then
  echo "lint: configuring build-lint/ for its compile commands" >&2
  cmake -S . -B build-lint -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON -DFACERIG_UNITY_BUILD=OFF >/dev/null
fi
if [[ $# -gt 0 ]]; then
  files=("$@")
else
  mapfile -t files < <(git ls-files 'core/*.cpp' 'app/*.cpp' 'ui/*.cpp')
fi
log=$(mktemp -d)
trap 'rm -rf "$log"' EXIT
echo "lint: clang-tidy on ${#files[@]} file(s), $(nproc) at a time" >&2
printf '%s\n' "${files[@]}" | xargs -P "$(nproc)" -I{} sh -c \
  '"$0" -p build-lint --quiet "$1" >"$2/$(echo "$1" | tr / _).log" 2>&1 || echo "$1" >>"$2/failed"' "$tidy" {} "$log"
cat "$log"/*.log | grep -E '(warning|error):' | sort -u || true
if [[ -f "$log/failed" ]]; then
  echo "lint: $(wc -l <"$log/failed") file(s) with findings" >&2
  exit 1
fi
echo "lint: clean" >&2
