#!/usr/bin/env bash
# Opens the editor; without a display it says so instead of failing obscurely.
set -euo pipefail
exe=${1:-build/bin/facerig}
shift || true
if [[ -z "${DISPLAY:-}" && -z "${WAYLAND_DISPLAY:-}" ]]; then
  echo "run-editor: no display (DISPLAY is unset). On a desktop run 'make run' from a terminal" >&2
  echo "in your session; on a headless machine try: xvfb-run -s '-screen 0 1600x1000x24' $exe" >&2
  exit 1
fi
exec "$exe" edit "$@"
