#!/usr/bin/env bash
# Each stage's time on captures made for this and used nowhere else (seeds 616 and 617):
# registration of 300 frames (4 takes x 75, scans 0.71 mm apart: ~57k points, the density of
# the captures #29 measured on) and
# train --controls auto over them, both with --jobs 2; markers from 8 cameras' images
# (1280 x 1024) over 24 frames of another person, pinned to one core. Prints a Markdown table for
# the README. About 4 minutes on 2 cores.
# usage: bench/stage_times.sh [build/bin/facerig]
set -euo pipefail
exe=$(realpath "${1:-build/bin/facerig}")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
now() { date +%s.%N; }
"$exe" synth --out "$work/a" --seed 616 --sequences 4 --frames 75 --spacing 0.71 >/dev/null 2>&1
points=$(/usr/bin/python3 -c "
import glob,re
scans=[f for f in sorted(glob.glob('$work/a/*/*.ply')) if not f.endswith('_truth.ply')]  # not the truth meshes
n=[int(re.search(rb'element vertex (\d+)', open(f,'rb').read(400)).group(1)) for f in scans[:20]]
print(sum(n)//len(n))")
t0=$(now)
"$exe" register "$work/a" --jobs 2 >/dev/null 2>&1
t1=$(now)
per_frame=$(/usr/bin/python3 -c "
import csv
r=list(csv.DictReader(open('$work/a/registered/report.csv')))
print('%.2f' % (sum(float(x['seconds']) for x in r) / len(r)))")
"$exe" train "$work/a" --controls auto --jobs 2 --out "$work/a.facerig" >"$work/train.log" 2>&1
t2=$(now)
"$exe" synth --out "$work/b" --seed 617 --sequences 1 --frames 24 --images --calibration-views 0 >/dev/null 2>&1
# One core for markers: pinned, so that OpenCV's own threads cannot use a second one.
one_core=(); command -v taskset >/dev/null && one_core=(taskset -c 0)
marks=$("${one_core[@]}" "$exe" markers "$work/b" --jobs 1 2>&1 | sed -n 's/.*(\([0-9.]*\) s a frame.*checking the rig \([0-9.]*\) s.*/\1 \2/p')
echo "| stage | measured | budget |"
echo "| --- | --- | --- |"
printf "| markers from images, 8 cameras 1280x1024, one core | %s s a frame (rig check %s s once) | 0.30 s |\n" ${marks}
printf "| registration, %s-point scans, one core a frame | %s s a frame (300 frames in %.0f s on 2 cores) | 0.40 s |\n" "$points" "$per_frame" "$(echo "$t1 - $t0" | bc)"
printf "| train --controls auto, 300 frames, 2 cores | %.0f s (search, prior, cross validation, fit) | 30 s |\n" "$(echo "$t2 - $t1" | bc)"
