#!/usr/bin/env bash
# Markers from images on faces driven by real Live Link Face takes (synth --performance),
# where the mouth moves farther between two frames than the layout's spacing: a 40-frame
# session spread over S07-001 (seed 141) on three rigs, the take at stronger scripted
# expressions for comparison, and 8-frame sessions spread over two other takes.
# usage: bench/markers_performance.sh [FACERIG] [OUT_DIR] [TAKES_DIR]   (about 3 minutes on 2 cores)
#        TAKES_DIR: default ../shared/data/performances; the 8-frame takes are tests/data/livelink's.
set -euo pipefail
bin=${1:-build/bin/facerig}
out=${2:-$(mktemp -d)}
here=$(cd "$(dirname "$0")" && pwd)
takes=$(realpath "${3:-../shared/data/performances}")
livelink=$here/../tests/data/livelink
py=/usr/bin/python3
common=(--sequences 1 --images --miss-rate 0 --marker-noise 0 --calibration-views 0)
run() {
  local name=$1
  shift
  "$bin" synth --out "$out/$name" "${common[@]}" "$@" >/dev/null 2>&1
  local log
  log=$("$bin" markers "$out/$name" 2>&1)
  echo "$name ($*):"
  echo "  $(echo "$log" | grep 'a frame,' | head -1)"
  echo "  $("$py" "$here/marker_difference.py" "$out/$name/markers-from-images" "$out/$name")"
  rm -rf "${out:?}/$name"
}
six=(--cameras 6 --image-size 1024x768 --image-noise 3 --dim-dots 0.3)
four=(--cameras 4 --image-size 800x600 --image-noise 5 --dim-dots 0.2)
small=(--cameras 4 --image-size 800x600 --image-noise 4 --dim-dots 0.3)
run four-S07 --seed 141 --frames 40 --head-jerk 6 --performance "$takes/S07-001.csv" "${four[@]}"
run six-S07 --seed 141 --frames 40 --head-jerk 6 --performance "$takes/S07-001.csv" "${six[@]}"
run six-S07-head-still --seed 141 --frames 40 --performance "$takes/S07-001.csv" "${six[@]}"
run four-intensity-1.4 --seed 142 --frames 40 --head-jerk 6 --intensity 1.4 "${four[@]}"
for seed in 29 31; do
  run small-S88-$seed --seed $seed --frames 8 --performance "$livelink/S88-001-first450.csv" "${small[@]}"
  run small-MySlate-$seed --seed $seed --frames 8 --performance "$livelink/MySlate_3_Jason_Millers_iPhone.csv" "${small[@]}"
done
