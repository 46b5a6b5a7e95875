#!/usr/bin/env bash
# The whole pipeline on people used nowhere in development (seeds 202, 303, 404 and 616;
# the defaults were tuned on seeds 1, 3, 11, 77 and 101; 616 was added when 303's training
# log had shown a fault, so that one person stays unseen), each captured differently: per person
# synth -> register -> train --controls auto on three takes -> evaluate the fourth take
# (`mixed`) exactly as `facerig pose` reconstructs it, against the truth over every base
# vertex. Then leave-one-sequence-out on the first person, per label, beside the two
# baselines (every fold chooses its own controls and hyperparameters). Writes the README's
# tables to OUT/tables.md and the per-label chart to OUT/evaluation.svg.
# About 20 minutes on 2 cores.
# usage: bench/evaluation_unseen.sh [build/bin/facerig] [OUT]
set -euo pipefail
exe=${1:-build/bin/facerig}
out=${2:-eval-unseen}
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The "(all)" row of labels.csv, and the labels and regions worse than no motion.
summarise() {  # person label, evaluation dir, points
  awk -F, -v who="$1" -v pts="$3" '
    FNR == 1 { next }
    FILENAME ~ /labels.csv$/ && $1 == "\"(all)\"" { m = $6; p95 = $8; b = $9; n = $10; next }
    FILENAME ~ /labels.csv$/ { if ($6 > $10) { gsub(/"/, "", $1); worse = worse (worse == "" ? "" : "; ") sprintf("%s %.3f vs %.3f", $1, $6, $10) } }
    FILENAME ~ /regions.csv$/ { if ($3 > $5) { gsub(/"/, "", $1); worse = worse (worse == "" ? "" : "; ") sprintf("%s %.3f vs %.3f", $1, $3, $5) } }
    END { printf "| %s | %s | **%.3f** | %.3f | %.3f | %.3f | %s |\n", who, pts, m, p95, b, n, worse == "" ? "none" : worse }' \
    "$2/labels.csv" "$2/regions.csv"
}

person() {  # label, seed, synth options...
  local label=$1 seed=$2; shift 2
  local s="$work/p$seed"
  "$exe" synth --out "$s" --seed "$seed" "$@" >/dev/null 2>&1
  "$exe" register "$s" >/dev/null 2>&1
  "$exe" train "$s" --controls auto --exclude mixed --out "$work/p$seed.facerig" >"$work/train$seed.log" 2>&1
  local points
  points=$(sed -n 's/^  controls:  \([0-9]*\):.*/\1/p' "$work/train$seed.log")
  "$exe" evaluate "$work/p$seed.facerig" "$s" --sequences mixed --out "$out/heldout-$seed" >"$out/heldout-$seed.txt" 2>&1
  summarise "$label" "$out/heldout-$seed" "$points" >>"$out/heldout.md"
}

{
  echo "| person (seed, capture) | points | model mean (mm) | model p95 | biharmonic mean | no motion mean | labels and regions worse than no motion (model vs no motion, mm) |"
  echo "| --- | --- | --- | --- | --- | --- | --- |"
} >"$out/heldout.md"
person "202: defaults" 202
person "303: --intensity 1.3, scanner turned 90°" 303 --intensity 1.3 --camera-position 600,0,0 --camera-direction -1,0,0
person "404: --identity-scale 1.2, rig frame" 404 --identity-scale 1.2 --camera-position 250,-400,1800 --camera-direction 0.2,0.3,-1 --camera-up 0.1,1,0
person "616: --intensity 1.25, --identity-scale 0.9, scanner above and left" 616 --intensity 1.25 --identity-scale 0.9 --camera-position -300,200,900 --camera-direction 0.3,-0.2,-1

# Leave one sequence out on the first person, per label.
"$exe" evaluate "$work/p202" --out "$out/cv-202" >"$out/cv-202.txt" 2>&1
cp "$out/cv-202/labels.svg" "$out/evaluation.svg"
{
  echo "| label | frames | model mean (mm) | model p95 | biharmonic mean | no motion mean |"
  echo "| --- | --- | --- | --- | --- | --- |"
  awk -F, 'FNR > 1 { gsub(/"/, "", $1); printf "| %s | %s | **%.3f** | %.3f | %.3f | %.3f |\n", $1, $2, $6, $8, $9, $10 }' "$out/cv-202/labels.csv"
} >"$out/cv.md"
{
  echo "### Held-out take"; echo; cat "$out/heldout.md"; echo
  echo "### Leave one sequence out, person 202"; echo; cat "$out/cv.md"
} >"$out/tables.md"
cat "$out/tables.md"
