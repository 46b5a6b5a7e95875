#!/usr/bin/env bash
# How registration error grows with scan noise and hole size: one short synthetic session
# per setting (2 sequences x 12 frames), registered and compared with its truth.
# usage: bench/registration_table.sh [build/bin/facerig]
set -euo pipefail
exe=${1:-build/bin/facerig}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
row() {  # label, synth options...
  local label=$1; shift
  rm -rf "$tmp/s"
  "$exe" synth --out "$tmp/s" --sequences 2 --frames 12 --seed 11 "$@" 2>/dev/null
  "$exe" register "$tmp/s" 2>/dev/null
  "$exe" register-eval "$tmp/s" | awk -v l="$label" '
    /^frames compared/ {n=$3}
    /robust mean/ {a=$9; w=$12}
    /covered by the scan/ {c=$11; p=$14}
    /all base vertices/ {m=$7}
    /^flipped triangles/ {f=$3}
    END {printf "| %s | %s | %s | %s | %s | %s | %s | %s |\n", l, n, a, w, c, p, m, f}' | tr -d ','
}
echo "| setting | frames aligned (of 24) | align mean | align worst | covered mean | covered p95 | all mean | flipped |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
for s in 0.1 0.3 0.5 1.0 2.0; do row "noise σ $s mm" --noise $s; done
row "holes: none" --holes 0
row "holes: 3 a frame, up to 8 mm (default)" --holes 3
row "holes: 8 a frame" --holes 8
row "holes: 3 a frame, up to 15 mm" --holes 3 --hole-size 15
row "holes: 3 a frame, up to 25 mm" --holes 3 --hole-size 25
