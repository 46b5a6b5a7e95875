#!/usr/bin/env bash
# The README's "first rig in ten minutes" pictures: the editor driven by clicks, as an artist
# drives it, from a capture session to an exported pose. Needs a display (starts Xvfb when
# there is none). About two minutes on two cores. Usage: make-walkthrough-images.sh [FACERIG]
set -euo pipefail
exe=$(realpath "${1:-build/bin/facerig}")
out=$(pwd)/docs/images
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"; [[ -n "${xvfb:-}" ]] && kill "$xvfb"' EXIT
if [[ -z "${DISPLAY:-}" ]]; then
  Xvfb :93 -screen 0 1600x1000x24 >/dev/null 2>&1 &
  xvfb=$!
  export DISPLAY=:93
  sleep 1
fi
# A practice capture (a studio's session works the same): 4 sequences of 30 frames.
"$exe" synth --out "$tmp/home/S01" --seed 11 --sequences 4 --frames 30 2>/dev/null
cat >"$tmp/script.txt" <<SCRIPT
wait 3
click-at header:Capture
wait 2
click-at browse:session
wait 2
click-at S01
wait 2
screenshot $tmp/1.png
click-at OK
wait 3
click-at Register session
wait 3
screenshot $tmp/2.png
click-at header:Training
wait 2
click-at Search control points (511 combinations)
wait 3
screenshot $tmp/3.png
click-at Train and load
wait 3
click-at header:Capture
wait 2
grab lip_corner_L
drag 30 -20
wait 3
screenshot $tmp/4.png
click-at header:Export
wait 2
click-at browse:export
wait 2
browser-name first-smile
click-at OK
wait 3
quit
SCRIPT
start=$(date +%s)
HOME="$tmp/home" XDG_CACHE_HOME="$tmp/cache" XDG_CONFIG_HOME="$tmp/config" "$exe" edit --size 1280x800 --script "$tmp/script.txt"
echo "walkthrough: $(($(date +%s) - start)) s in the editor (the sample model built first)" >&2
test -s "$tmp/home/first-smile.glb"
for k in 1 2 3 4; do cp "$tmp/$k.png" "$out/walkthrough-$k.png"; done
