#!/usr/bin/env bash
# Registration on captures laid out the way other scanners write them: one full synthetic
# session (4 sequences x 100 frames, stronger expressions: --intensity 1.4) per scanner
# placement, registered and compared with its truth. Seed 21 is used nowhere else (the
# defaults were tuned on seeds 1, 3 and 11). About 2 minutes a row on 2 cores.
# usage: bench/registration_placements.sh [build/bin/facerig] [frames per sequence]
set -euo pipefail
exe=${1:-build/bin/facerig}
frames=${2:-100}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
row() {  # label, synth options...
  local label=$1; shift
  rm -rf "$tmp/s"
  "$exe" synth --out "$tmp/s" --frames "$frames" --seed 21 --intensity 1.4 "$@" 2>/dev/null
  local refused
  refused=$("$exe" register "$tmp/s" 2>&1 | sed -n 's/.* \([0-9]*\) refused;.*/\1/p')
  local flagged
  flagged=$(awk -F, 'NR > 1 && $5 != "" {n++} END {print n + 0}' "$tmp/s/registered/report.csv")
  "$exe" register-eval "$tmp/s" | awk -v l="$label" -v r="$refused" -v g="$flagged" '
    /^frames compared/ {n=$3}
    /robust mean/ {a=$9; w=$12}
    /covered by the scan/ {c=$11; p=$14}
    /all base vertices/ {m=$7}
    /^flipped triangles/ {f=$3}
    END {printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", l, n, r, g, a, w, c, p, m, f}' | tr -d ','
}
echo "| scanner placement (--intensity 1.4) | frames | refused | flagged | align mean | align worst | covered mean | covered p95 | all mean | flipped |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
row "camera at the origin looking down -z (facerig's own)"
row "head at the origin; camera 600 mm up +z" --camera-position 0,0,600
row "orthographic; head at the origin" --camera-position 0,0,600 --projection orthographic
row "turned 90° about the vertical (camera on +x)" --camera-position 600,0,0 --camera-direction -1,0,0
row "rig frame: camera at (250; -400; 1800) tilted and rolled" --camera-position 250,-400,1800 --camera-direction 0.2,0.3,-1 --camera-up 0.1,1,0
