#!/usr/bin/env bash
# Runs the whole suite with ctest. GUI tests need an X display: when there is none (CI),
# a private Xvfb is started for the run and stopped afterwards.
set -euo pipefail
build=${1:-build}
xvfb_pid=""
cleanup() { [[ -n "$xvfb_pid" ]] && kill "$xvfb_pid" 2>/dev/null || true; }
trap cleanup EXIT
if [[ -z "${DISPLAY:-}" ]]; then
  for n in $(seq 90 140); do
    [[ -e /tmp/.X11-unix/X$n || -e /tmp/.X$n-lock ]] && continue
    Xvfb ":$n" -screen 0 1600x1000x24 -nolisten tcp >/dev/null 2>&1 &
    xvfb_pid=$!
    for _ in $(seq 50); do [[ -e /tmp/.X11-unix/X$n ]] && break; sleep 0.1; done
    export DISPLAY=":$n"
    break
  done
fi
cd "$build"
ctest --output-on-failure -j "$(nproc)" --timeout 900
