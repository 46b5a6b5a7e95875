#!/usr/bin/env bash
# Runs every benchmark and prints its figures (the README quotes them).
set -euo pipefail
build=${1:-build}
"$build/bin/facerig_bench" "${@:2}"
