#!/usr/bin/env bash
# Regenerates the README's pictures with `facerig render`, `select` and `evaluate` (so they
# stay true); the editor screenshots come from the GUI tests (tests/test_gui.cpp: build/tests/
# one-drag.png, one-drag-alone.png, new-person.png, camera-images.png).
set -euo pipefail
exe=${1:-build/bin/facerig}
out=docs/images
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$exe" render --handles --view three-quarter --size 600x600 --out "$out/layout.png"
"$exe" synth --out "$tmp/s" --seed 3 --sequences 1 --frames 8 --labels "smile with open mouth" 2>/dev/null
"$exe" render "$tmp/s" --sequence brows_eyes --frame 7 --scan --view left --size 600x600 --out "$out/scan.png"
"$exe" render "$tmp/s" --sequence brows_eyes --frame 7 --heatmap displacement --heat-max 10 --size 600x600 --out "$out/heatmap.png"
"$exe" register "$tmp/s" --frames 7 2>/dev/null
"$exe" render "$tmp/s" --sequence brows_eyes --frame 7 --heatmap trusted --view three-quarter --size 600x600 --out "$out/trusted.png"
# The search and evaluation charts, from the default session (400 frames, seed 1): about
# four minutes on two cores. The README's search and evaluation figures are these runs'.
"$exe" synth --out "$tmp/d" 2>/dev/null
"$exe" register "$tmp/d" 2>/dev/null
"$exe" register-eval "$tmp/d"
"$exe" select "$tmp/d" --out "$tmp/d/search" 2>/dev/null
cp "$tmp/d/search/best_by_points.svg" "$out/search.svg"
"$exe" evaluate "$tmp/d" --controls inner_brows,cheeks,lip_corners --C 30 --gamma 0.0105 --out "$tmp/d/evaluation" 2>/dev/null
cp "$tmp/d/evaluation/labels.svg" "$out/evaluation.svg"
# Markers from camera images: the detections drawn over one camera's image, cropped.
"$exe" synth --out "$tmp/c" --seed 5 --sequences 1 --frames 1 --images --calibration-views 0 2>/dev/null
"$exe" markers "$tmp/c" --overlay 1 2>/dev/null
python3 scripts/crop-png.py "$tmp/c/markers-from-images/brows_eyes/overlay/cam3/0000.png" "$out/markers-overlay.png" 470 430 400 330
scripts/make-walkthrough-images.sh "$exe"
# A real Live Link Face take through the sample person's rig (facerig drive): three rows.
sample=$(ls "${XDG_CACHE_HOME:-$HOME/.cache}"/facerig/sample-v*.facerig 2>/dev/null | tail -1)
if [[ -n "$sample" ]]; then
  "$exe" drive "$sample" tests/data/livelink/MySlate_3_Jason_Millers_iPhone.csv --out-dir "$tmp/drive" >/dev/null 2>&1
  for r in 00123 00210 00236; do "$exe" render "$tmp/drive/$r.ply" --size 300x300 --out "$tmp/drive-$r.png"; done
  /usr/bin/python3 scripts/crop-png.py --row "$out/drive.png" "$tmp/drive-00123.png" "$tmp/drive-00210.png" "$tmp/drive-00236.png"
else
  echo "make-docs-images: no sample model in the cache (run the editor once) for docs/images/drive.png" >&2
fi
