#!/usr/bin/env python3
"""drive_heldout.sh's table: the held-out frames posed from the take's ARKit curves
(drive's meshes) and from their markers (evaluate's labels.csv), each against the truth.
usage: drive_compare.py SESSION HELD DRIVE_DIR LABELS_CSV TAKE SECONDS"""
import csv
import json
import pathlib
import sys

import numpy as np

TYPES = {"float": "f4", "float32": "f4", "double": "f8", "float64": "f8", "uchar": "u1", "uint8": "u1", "char": "i1",
         "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4", "short": "i2", "ushort": "u2"}


def ply_vertices(path):
    data = pathlib.Path(path).read_bytes()
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii").split("\n")
    fmt, count, props, in_vertex = None, 0, [], False
    for line in header:
        w = line.split()
        if not w:
            continue
        if w[0] == "format":
            fmt = w[1]
        elif w[0] == "element":
            in_vertex = w[1] == "vertex"
            if in_vertex:
                count = int(w[2])
        elif w[0] == "property" and in_vertex:
            props.append((w[-1], TYPES[w[1]]))
    if fmt == "ascii":
        rows = data[end:].decode("ascii").split("\n")[:count]
        table = np.array([[float(x) for x in r.split()[: len(props)]] for r in rows])
        cols = [n for n, _ in props]
        return table[:, [cols.index("x"), cols.index("y"), cols.index("z")]]
    dt = np.dtype([(n, ("<" if fmt == "binary_little_endian" else ">") + t) for n, t in props])
    v = np.frombuffer(data, dtype=dt, count=count, offset=end)
    return np.stack([v["x"], v["y"], v["z"]], axis=1).astype(float)


def tracked_rows(take):
    rows = list(csv.reader(open(take, encoding="utf-8-sig")))
    n = 0
    for r in rows[1:]:
        if len(r) > 2:  # a tracking-lost row is "<timecode>,0"
            n += 1
    return n


def main():
    session, held, drive_dir, labels_csv, take, seconds = sys.argv[1:7]
    ses = json.load(open(pathlib.Path(session) / "session.json"))
    seq = next(q for q in ses["sequences"] if q["name"] == held)
    frames = seq["frames"]
    n_rows = tracked_rows(take)
    per_label = {}
    for f, fr in enumerate(frames):
        row = round(f * (n_rows - 1) / (len(frames) - 1)) if len(frames) > 1 else 0
        truth = ply_vertices(pathlib.Path(session) / fr["truth"])
        driven = ply_vertices(pathlib.Path(drive_dir) / f"{row:05d}.ply")
        err = float(np.linalg.norm(driven - truth, axis=1).mean())
        per_label.setdefault(fr.get("label", ""), []).append(err)
        per_label.setdefault("(all)", []).append(err)
    markers = {}
    for r in csv.DictReader(open(labels_csv)):
        markers[r["label"].strip('"')] = (float(r["model_truth_mean_mm"]), float(r["no_motion_truth_mean_mm"]))
    print(f"Held-out take `{held}` ({len(frames)} frames), mean vertex error to the truth (mm), every vertex; "
          f"drive wrote {n_rows} meshes and the animation in {float(seconds):.1f} s.\n")
    print("| label | frames | from markers | from ARKit curves (drive) | ratio | no motion |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label in sorted(per_label, key=lambda k: (k == "(all)", k)):
        e = per_label[label]
        d = float(np.mean(e))
        m, nm = markers.get(label, (float("nan"), float("nan")))
        print(f"| {label} | {len(e)} | {m:.3f} | {d:.3f} | {d / m:.2f} | {nm:.3f} |")


if __name__ == "__main__":
    main()
