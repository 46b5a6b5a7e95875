#!/usr/bin/env bash
# Regenerates the README's pictures with `facerig render` (so they stay true).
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
