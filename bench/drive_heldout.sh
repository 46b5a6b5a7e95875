#!/usr/bin/env bash
# `facerig drive` against posing from markers, on a person used nowhere in development
# (seed 808) who performs real Live Link Face takes (PERFORMANCES, default
# ../shared/data/performances): synth -> register -> train --controls auto on S88-001 and
# apfel, held out on S07-001. The held-out frames are posed twice: from their markers
# (`evaluate MODEL SESSION --sequences HELD`) and from the take's ARKit curves (`drive`),
# both against the truth, every vertex, per label. Writes OUT/drive.md. About 6 minutes on
# 2 cores. usage: bench/drive_heldout.sh [build/bin/facerig] [OUT] [FRAMES] [PERFORMANCES]
set -euo pipefail
exe=$(realpath "${1:-build/bin/facerig}")
out=${2:-drive-heldout}
frames=${3:-60}
takes=$(realpath "${4:-../shared/data/performances}")
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
s="$work/S"
"$exe" synth --out "$s" --seed 808 --frames "$frames" --performance "$takes/S88-001.csv" --performance "$takes/apfel.csv" \
  --performance "$takes/S07-001.csv" >/dev/null 2>&1
held=$(/usr/bin/python3 -c "import json,sys; print(json.load(open('$s/session.json'))['sequences'][2]['name'])")
"$exe" register "$s" >/dev/null 2>&1
"$exe" train "$s" --controls auto --exclude "$held" --out "$work/m.facerig" >"$out/train.log" 2>&1
"$exe" evaluate "$work/m.facerig" "$s" --sequences "$held" --out "$work/eval" >"$out/evaluate.log" 2>&1
start=$(date +%s.%N)
"$exe" drive "$work/m.facerig" "$takes/S07-001.csv" --out-dir "$work/drive" --out "$work/drive.glb" >"$out/drive.log" 2>&1
end=$(date +%s.%N)
/usr/bin/python3 "$(dirname "$0")/drive_compare.py" "$s" "$held" "$work/drive" "$work/eval/labels.csv" "$takes/S07-001.csv" \
  "$(echo "$end - $start" | bc)" >"$out/drive.md"
cat "$out/drive.md"
