#!/usr/bin/env bash
# Registration and the model on real motion (issue 28), beside scripted motion: two people
# used nowhere in development, one performing the script (seed 43: brows_eyes, cheeks_nose,
# mouth, mixed; `mixed` held out), one performing four real Live Link Face takes (seed 47:
# S07-001 held out, trained on S88-001, apfel and MySlate_3). Each: synth -> register ->
# register-eval -> train --controls auto without the held-out take -> evaluate it, posed
# from its markers. Prints one markdown row per stage. About 5 minutes on 2 cores.
# usage: bench/real_motion.sh [build/bin/facerig] [FRAMES per sequence] [PERFORMANCES]
set -euo pipefail
exe=$(realpath "${1:-build/bin/facerig}")
frames=${2:-50}
takes=$(realpath "${3:-../shared/data/performances}")
here=$(dirname "$(realpath "$0")")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
session() {  # kind, held-out sequence index, synth options...
  local kind=$1 held_index=$2
  shift 2
  local s="$work/$kind"
  "$exe" synth --out "$s" --frames "$frames" "$@" >/dev/null 2>&1
  local held
  held=$(/usr/bin/python3 -c "import json; print(json.load(open('$s/session.json'))['sequences'][$held_index]['name'])")
  "$exe" register "$s" >/dev/null 2>&1
  "$exe" register-eval "$s" --out "$work/$kind-reg.csv" >"$work/$kind-reg.log"
  "$exe" train "$s" --controls auto --exclude "$held" --out "$work/$kind.facerig" >"$work/$kind-train.log" 2>&1
  "$exe" evaluate "$work/$kind.facerig" "$s" --sequences "$held" --out "$work/$kind-eval" >/dev/null 2>&1
  /usr/bin/python3 "$here/real_motion_table.py" "$kind" "$work/$kind-reg.log" "$work/$kind-reg.csv" "$s/registered/report.csv" \
    "$work/$kind-eval" "$held"
}
echo "| session | stage | figures (mm, every vertex against the truth unless said) |"
echo "| --- | --- | --- |"
session "scripted (seed 43)" 3 --seed 43
session "real takes (seed 47)" 0 --seed 47 --performance "$takes/S07-001.csv" --performance "$takes/S88-001.csv" \
  --performance "$takes/apfel.csv" --performance "$takes/MySlate_3_Jason_Millers_iPhone.csv"
