#!/usr/bin/env bash
# The prior over the controls on people used nowhere in development (the prior was
# developed on seed 77; these are seeds 505 and 909), each captured differently: synth ->
# register -> train --controls auto on three takes -> evaluate the held-out take (`mixed`)
# with --only, for every pair of mirrored controls and every single control the model
# chose, in 3D and in the front view (x, y only). Each row: the completion, the others
# at rest, every control given, the share of the gap between the two closed, and the
# labels where the completion is worse than at rest. A third person (seed 606) performs
# real Live Link Face takes (PERFORMANCES, default ../shared/data/performances): trained
# on S88-001, apfel and the first half of S07-001, held out on the second half of S07-001.
# Person 1212 was added when the quiet controls were (the rule was set before any figure
# of it was seen), since 505's one miss had been seen by then; its one miss in turn led to
# the face metric and the spread shrink, and 1313 (scripted) and 1414 (real takes, S88-001
# held out) were added after them, run once with the code before and once after.
# The pull-back of a novel query was chosen on this bench among three changes (see the README).
# Writes OUT/prior.md. About 12 minutes on 2 cores. With WORK=DIR the sessions, models and
# evaluations are kept in DIR (for bench/prior_bound.sh); otherwise they are removed.
# usage: [WORK=DIR] bench/prior_unseen.sh [build/bin/facerig] [OUT] [FRAMES] [PERFORMANCES]
set -euo pipefail
exe=${1:-build/bin/facerig}
out=${2:-prior-unseen}
frames=${3:-60}
takes=${4:-../shared/data/performances}
mkdir -p "$out"
if [[ -n "${WORK:-}" ]]; then
  work=$WORK
  mkdir -p "$work"
else
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi

# shellcheck source=bench/prior_row.sh
source "$(dirname "$0")/prior_row.sh"

person() {  # label, seed, held-out sequence, synth options...
  local label=$1 seed=$2 held=$3; shift 3
  local s="$work/p$seed"
  "$exe" synth --out "$s" --seed "$seed" --frames "$frames" "$@" >/dev/null 2>&1
  "$exe" register "$s" >/dev/null 2>&1
  "$exe" train "$s" --controls auto --exclude "$held" --out "$work/p$seed.facerig" >"$out/train-$seed.log" 2>&1
  local names
  names=$(sed -n 's/^  controls:  [0-9]*: *//p' "$out/train-$seed.log")
  local specs=() done=" "
  for n in $names; do
    [[ "$done" == *" $n "* ]] && continue
    local partner=""
    case $n in *_L) partner=${n%_L}_R ;; *_R) partner=${n%_R}_L ;; esac
    if [[ -n "$partner" && " $names " == *" $partner "* ]]; then
      specs+=("$n,$partner" "$n:xy,$partner:xy")
      done="$done$n $partner "
    else
      specs+=("$n" "$n:xy")
      done="$done$n "
    fi
  done
  for spec in "${specs[@]}"; do
    local dir="$work/ev-$seed-${spec//[:,]/_}"
    "$exe" evaluate "$work/p$seed.facerig" "$s" --sequences "$held" --only "$spec" --out "$dir" >/dev/null 2>&1
    row "$label" "$spec" "$dir/labels.csv" "$dir/controls.csv" >>"$out/prior.md"
  done
}

{
  echo "| person (seed, capture) | given | completed (mm) | others at rest | every control given | gap closed | labels worse than at rest (completed vs at rest, mm; every control given) |"
  echo "| --- | --- | --- | --- | --- | --- | --- |"
} >"$out/prior.md"
person "505: defaults" 505 mixed
person "909: --intensity 1.3, scanner turned 90°" 909 mixed --intensity 1.3 --camera-position 600,0,0 --camera-direction -1,0,0
person "1212: --intensity 1.2, coarser scans, more head motion (added with the quiet controls)" 1212 mixed --intensity 1.2 --spacing 1.5 \
  --head-rotation 6 --head-translation 6
person "1313: --intensity 1.3, scanner below and right, denser scans (added after the spread shrink)" 1313 mixed --intensity 1.3 \
  --camera-position 300,-250,850 --camera-direction -0.35,0.3,-1 --spacing 0.85
if [[ -f "$takes/S07-001.csv" ]]; then
  person "606: real performances, scanner above and left" 606 take_S07-001_4 --camera-position -300,200,900 --camera-direction 0.3,-0.2,-1 \
    --performance "$takes/S88-001.csv" --performance "$takes/apfel.csv" --performance "$takes/S07-001.csv:0:34" \
    --performance "$takes/S07-001.csv:34:68"
  person "1414: real performances, S88-001 held out, scanner 45° right (added after the spread shrink)" 1414 take_S88-001_4 \
    --camera-position 550,100,550 --camera-direction -0.7,-0.1,-0.7 --performance "$takes/S07-001.csv" \
    --performance "$takes/MySlate_3_Jason_Millers_iPhone.csv" --performance "$takes/apfel.csv" --performance "$takes/S88-001.csv"
fi
cat "$out/prior.md"
