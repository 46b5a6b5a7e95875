#!/usr/bin/env bash
# Markers from images on rigs and heads facerig's defaults were not tuned on: a seated
# person's head moving up to ~20-30 mm between frames (--head-jerk), dots of uneven glow
# (--dim-dots), fewer and smaller cameras, sensor noise, a Bayer mosaic. 40 frames each,
# marker noise 0 so that the marker files are the dots' true positions.
# usage: bench/markers_moving_head.sh [FACERIG] [OUT_DIR]   (about 2 minutes on 2 cores)
#        SEEDS="121 122" bench/markers_moving_head.sh ...     every rig on each of those seeds
#        instead of seeds 71-73 (about 40 s a seed); the sessions are removed after each run.
set -euo pipefail
bin=${1:-build/bin/facerig}
out=${2:-$(mktemp -d)}
here=$(cd "$(dirname "$0")" && pwd)
py=/usr/bin/python3
common=(--sequences 1 --frames 40 --images --miss-rate 0 --marker-noise 0 --head-jerk 6 --calibration-views 0)
run() {
  local name=$1 seed=$2
  shift 2
  "$bin" synth --out "$out/$name" --seed "$seed" "${common[@]}" "$@" >/dev/null 2>&1
  local log
  log=$("$bin" markers "$out/$name" 2>&1)
  echo "$name (seed $seed; $*):"
  echo "  $(echo "$log" | grep 'a frame,' | head -1)"
  echo "  $(echo "$log" | grep 'markers found' | head -1)"
  echo "  $("$py" "$here/marker_difference.py" "$out/$name/markers-from-images" "$out/$name")"
}
six=(--cameras 6 --image-size 1024x768 --image-noise 3 --dim-dots 0.3)
four=(--cameras 4 --image-size 800x600 --image-noise 5 --dim-dots 0.2)
bayer=("${four[@]}" --bayer --image-blur 0.9)
if [ -z "${SEEDS:-}" ]; then
  run six-cameras 71 "${six[@]}"
  run four-small 72 "${four[@]}"
  run four-bayer 73 "${bayer[@]}"
  exit 0
fi
for seed in $SEEDS; do
  run six-cameras-$seed "$seed" "${six[@]}"
  run four-small-$seed "$seed" "${four[@]}"
  run four-bayer-$seed "$seed" "${bayer[@]}"
  rm -rf "$out/six-cameras-$seed" "$out/four-small-$seed" "$out/four-bayer-$seed"
done
