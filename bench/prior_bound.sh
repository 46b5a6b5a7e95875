#!/usr/bin/env bash
# What a prior could give that knew the held-out performer: for every person and every
# `--only` evaluation that `WORK=DIR bench/prior_unseen.sh` left in DIR, the same evaluation
# with `--own-take-prior` (each frame completed by the model's prior family learnt on the
# other frames of the held-out take itself, without the training takes' quiet and untold
# flags), beside the model's own prior. Each row: the share of the gap between "others at
# rest" and "every control given" closed, and the labels worse than at rest, for both.
# Writes OUT/bound.md. About 3 minutes on 2 cores after prior_unseen.sh.
# usage: bench/prior_bound.sh WORK [build/bin/facerig] [OUT]
set -euo pipefail
work=${1:?usage: bench/prior_bound.sh WORK [build/bin/facerig] [OUT]}
exe=${2:-build/bin/facerig}
out=${3:-prior-bound}
mkdir -p "$out"
# shellcheck source=bench/prior_row.sh
source "$(dirname "$0")/prior_row.sh"

# gap closed and the count of labels worse than at rest (each says "all given") from a row
brief() { awk -F' \\| ' '{ n = gsub(/\(all given/, "", $7); printf "%s, %d worse", $6, n }'; }

{
  echo "| person | given | model's prior: gap closed, labels worse than at rest | prior learnt on the held-out take's other frames | its labels worse than at rest |"
  echo "| --- | --- | --- | --- | --- |"
} >"$out/bound.md"
for model in "$work"/p*.facerig; do
  seed=${model##*/p}
  seed=${seed%.facerig}
  for dir in "$work"/ev-"$seed"-*/; do
    dir=${dir%/}
    [[ "$dir" != *.own && -f "$dir/controls.csv" ]] || continue  # not this script's own evaluations
    held=$(awk -F, 'NR == 2 { print $1 }' "$dir/controls.csv")
    spec=$(awk -F, 'NR > 1 && $5 != "" && !seen[$4]++ { printf "%s%s%s", n++ ? "," : "", $4, ($5 == "xyz" ? "" : ":" $5) }' "$dir/controls.csv")
    "$exe" evaluate "$model" "$work/p$seed" --sequences "$held" --only "$spec" --own-take-prior --out "$dir.own" >/dev/null 2>&1
    mine=$(row "$seed" "$spec" "$dir/labels.csv" "$dir/controls.csv")
    own=$(row "$seed" "$spec" "$dir.own/labels.csv" "$dir.own/controls.csv")
    worse=$(awk -F' \\| ' '{ sub(/ \|$/, "", $7); print $7 }' <<<"$own")
    echo "| $seed | $spec | $(brief <<<"$mine") | $(brief <<<"$own") | $worse |" >>"$out/bound.md"
  done
done
cat "$out/bound.md"
