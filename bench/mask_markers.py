"""The true markers of a session with the image markers' gaps: every marker the images
did not find is left out of the true file too, so that two registrations differ only by
where the markers are, not by which were seen.

usage: mask_markers.py SESSION FOUND_DIR OUT_DIR
Writes OUT_DIR/SEQ/NNNN.csv (relative to SESSION) and points session.json's frames to them.
"""
import json
import os
import sys

session, found_dir, out_dir = sys.argv[1], sys.argv[2], sys.argv[3]
doc = json.load(open(os.path.join(session, "session.json")))
for seq in doc["sequences"]:
    os.makedirs(os.path.join(session, out_dir, seq["name"]), exist_ok=True)
    for i, frame in enumerate(seq["frames"]):
        stem = "%04d.csv" % i
        truth = open(os.path.join(session, seq["name"], stem)).read().splitlines()
        found = {l.split(",")[0]: l.split(",")[1] != "" for l in open(os.path.join(found_dir, seq["name"], stem)).read().splitlines()[1:]}
        lines = [truth[0]] + [l if found.get(l.split(",")[0], False) else l.split(",")[0] + ",,," for l in truth[1:]]
        open(os.path.join(session, out_dir, seq["name"], stem), "w").write("\n".join(lines) + "\n")
        frame["markers"] = out_dir + "/" + seq["name"] + "/" + stem
json.dump(doc, open(os.path.join(session, "session.json"), "w"), indent=1)
