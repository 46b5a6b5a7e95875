"""Markers found from images against the true marker files of the same frames.

usage: marker_difference.py FOUND_DIR SESSION   (FOUND_DIR/SEQ/STEM.csv against SESSION/SEQ/STEM.csv)
A name is wrong when its point lies more than 2 mm from that marker's true position. Where
`facerig synth` recorded how many cameras see each dot (frame synth.cameras_seeing), also
the share named right of the markers two or more cameras see.
"""
import glob
import json
import os
import sys

import numpy as np


def read(path):
    out = {}
    for line in open(path).read().splitlines()[1:]:
        f = line.split(",")
        if len(f) == 4 and f[1] != "":
            out[f[0]] = np.array([float(x) for x in f[1:]])
    return out


def seen_by_cameras(session):
    """(sequence, marker file stem) -> {marker name: cameras seeing its dot}, where synth wrote it."""
    out = {}
    try:
        doc = json.load(open(os.path.join(session, "session.json")))
    except (OSError, ValueError):
        return out
    for seq in doc.get("sequences", []):
        for f in seq.get("frames", []):
            views = f.get("synth", {}).get("cameras_seeing")
            if views is None:
                continue
            truth_file = os.path.join(session, seq["name"], os.path.basename(f["markers"]))
            names = [line.split(",")[0] for line in open(truth_file).read().splitlines()[1:]]
            out[(seq["name"], os.path.basename(f["markers"]))] = dict(zip(names, views))
    return out


found_dir, session = sys.argv[1], sys.argv[2]
views = seen_by_cameras(session)
errors, wrong, frames, total = [], 0, 0, 0
seen2, right2 = 0, 0
for path in sorted(glob.glob(os.path.join(found_dir, "*", "[0-9]*.csv"))):
    seq, stem = path.split(os.sep)[-2], os.path.basename(path)
    got, truth = read(path), read(os.path.join(session, seq, stem))
    v = views.get((seq, stem), {})
    seen2 += sum(1 for name in truth if v.get(name, 0) >= 2)
    frames += 1
    total += len(truth)
    for name, p in got.items():
        if name not in truth:  # a marker the capture's own files miss: nothing to score against
            continue
        e = np.linalg.norm(p - truth[name])
        if e > 2.0:
            wrong += 1
        else:
            errors.append(e)
            right2 += v.get(name, 0) >= 2
e = np.array(errors)
print("%d frames: %d of %d markers named (%.1f %%), %d wrong names; error RMS %.3f mm, p95 %.3f mm, max %.3f mm"
      % (frames, len(e) + wrong, total, 100.0 * (len(e) + wrong) / max(total, 1), wrong, np.sqrt((e ** 2).mean()),
         np.percentile(e, 95), e.max()))
if seen2:
    print("  of the markers 2+ cameras see: %d of %d named right (%.1f %%)" % (right2, seen2, 100.0 * right2 / seen2))
