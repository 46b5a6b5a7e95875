#!/usr/bin/env bash
# What the skin correction (the skin follows every handle) does to held-out accuracy: one
# person used nowhere in development (seed 505), synth -> register -> train --controls auto
# on three takes -> evaluate the fourth take (`mixed`) as `facerig pose` reconstructs it,
# with the correction and without it (--without-skin-correction). About 5 minutes on 2 cores.
# usage: bench/skin_correction_heldout.sh [build/bin/facerig]
set -euo pipefail
exe=${1:-build/bin/facerig}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$exe" synth --out "$work/s" --seed 505 >/dev/null 2>&1
"$exe" register "$work/s" >/dev/null 2>&1
"$exe" train "$work/s" --controls auto --exclude mixed --out "$work/m.facerig" >"$work/train.log" 2>&1
for variant in with without; do
  flag=""
  [[ $variant == without ]] && flag=--without-skin-correction
  "$exe" evaluate "$work/m.facerig" "$work/s" --sequences mixed $flag --out "$work/$variant" >/dev/null 2>&1
  awk -F, -v v="$variant" 'FNR > 1 && $1 == "\"(all)\"" { printf "%-8s skin correction: mean %.4f mm, p95 %.4f mm (no motion %.4f mm)\n", v, $6, $8, $10 }' \
    "$work/$variant/labels.csv"
done
