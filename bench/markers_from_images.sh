#!/usr/bin/env bash
# Markers from camera images over a long capture, and what registration makes of them.
# A synthetic session with camera images (8 cameras, 1280x1024, exact marker files as the
# truth: --marker-noise 0 --miss-rate 0), seed 31, used nowhere else; then:
#   1. facerig calibrate on its checkerboard views (the rig a studio would have);
#   2. facerig markers with the true rig, then with the calibrated one (placed on the
#      scans by facerig itself), each compared marker by marker with the truth: named,
#      wrong names (a marker more than 2 mm from its own true position), RMS error;
#   3. facerig register from the true markers and from each set of image markers, and the
#      registered meshes compared vertex by vertex.
# usage: bench/markers_from_images.sh [build/bin/facerig] [sequences] [frames each]
# (defaults 2 x 200 = 400 frames: about 12 minutes on 2 cores; needs /usr/bin/python3 with numpy)
set -euo pipefail
exe=$(realpath "${1:-build/bin/facerig}")
sequences=${2:-2}
frames=${3:-200}
here=$(cd "$(dirname "$0")" && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp"
py=/usr/bin/python3
t0=$(date +%s)
"$exe" synth --out s --seed 31 --sequences "$sequences" --frames "$frames" --images --marker-noise 0 --miss-rate 0 2>/dev/null
echo "synth: $(( $(date +%s) - t0 )) s" >&2
cp s/rig.yml rig-true.yml

echo "## calibration (12 checkerboard views a camera)"
"$exe" calibrate s/calibration --board 9x6 --square 20 --out cal.yml 2>/dev/null
$py "$here/rig_difference.py" rig-true.yml cal.yml

register_into() {  # folder for the registered frames
  "$exe" register s >/dev/null 2>&1
  mv s/registered "$1"
}
register_into reg-truth

echo "## markers from images, the true rig"
t0=$(date +%s)
"$exe" markers s --use --jobs 1 2>&1 | grep -v "^markers frames" || true
echo "time: $(( $(date +%s) - t0 )) s for $((sequences * frames)) frames, one core"
$py "$here/marker_difference.py" s/markers-from-images s
register_into reg-images-true-rig
cp s/session.json session-images.json
$py "$here/mask_markers.py" s s/markers-from-images true-markers-seen  # the truth, where the images saw a marker
register_into reg-truth-seen
cp session-images.json s/session.json

echo "## markers from images, the calibrated rig"
cp cal.yml s/rig.yml
"$exe" markers s 2>&1 | grep -v "^markers frames" || true
$py "$here/marker_difference.py" s/markers-from-images s
register_into reg-images-calibrated-rig

echo "## registration from image markers against registration from the true markers"
echo "(the true markers where the images found them; then every true marker, seen or not)"
$py "$here/mesh_difference.py" reg-truth-seen reg-images-true-rig "true rig, same markers"
$py "$here/mesh_difference.py" reg-truth-seen reg-images-calibrated-rig "calibrated rig, same markers"
$py "$here/mesh_difference.py" reg-truth reg-images-true-rig "true rig, all true markers"
$py "$here/mesh_difference.py" reg-truth reg-images-calibrated-rig "calibrated rig, all true markers"
