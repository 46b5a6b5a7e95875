"""Two registrations of the same session, vertex by vertex.

usage: mesh_difference.py REG_A REG_B [label]   (REG/SEQ/NNNN.ply, binary PLY as facerig writes)
"""
import glob
import os
import sys

import numpy as np


def vertices(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    n = int(next(l for l in header if l.startswith("element vertex")).split()[2])


    types = {"double": "<f8", "float": "<f4", "int": "<i4", "uchar": "u1"}
    vprops = []
    for l in header[header.index(next(l for l in header if l.startswith("element vertex"))) + 1:]:
        if not l.startswith("property"):
            break
        vprops.append((l.split()[2], types[l.split()[1]]))
    rec = np.frombuffer(data, dtype=np.dtype(vprops), count=n, offset=end)
    return np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(float)


a, b = sys.argv[1], sys.argv[2]
label = sys.argv[3] if len(sys.argv) > 3 else b
means, worst = [], 0.0
for pa in sorted(glob.glob(os.path.join(a, "*", "[0-9]*.ply"))):
    pb = os.path.join(b, *pa.split(os.sep)[-2:])
    if not os.path.exists(pb):
        continue
    d = np.linalg.norm(vertices(pa) - vertices(pb), axis=1)
    means.append(d.mean())
    worst = max(worst, d.max())
m = np.array(means)
print("%s: %d frames, mean vertex distance %.4f mm (frame mean at most %.4f mm), largest vertex distance %.3f mm"
      % (label, len(m), m.mean(), m.max(), worst))
