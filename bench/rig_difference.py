"""Per camera: a calibrated rig against the true one, poses relative to the first camera.

usage: rig_difference.py TRUE.yml CALIBRATED.yml   (OpenCV FileStorage YAML, as facerig writes)
"""
import re
import sys

import numpy as np


def read_rig(path):
    text = open(path).read()
    def matrix(key):
        m = re.search(key + r":\s*!!opencv-matrix\s*rows:\s*(\d+)\s*cols:\s*(\d+)\s*dt:\s*\w\s*data:\s*\[([^\]]*)\]", text)
        r, c = int(m.group(1)), int(m.group(2))
        return np.array([float(x) for x in m.group(3).replace("\n", " ").split(",")]).reshape(r, c)
    n = int(re.search(r"camera_count:\s*(\d+)", text).group(1))
    cams = []
    for i in range(n):
        p = "camera_%d_" % i
        cams.append(dict(name=re.search(p + r"name:\s*\"?([^\"\n]+)", text).group(1), K=matrix(p + "K"),
                         R=matrix(p + "R"), t=matrix(p + "t").reshape(3)))
    return cams


def relative(cams):  # camera c's pose relative to camera 0: x_c = R x_0 + t
    R0, t0 = cams[0]["R"], cams[0]["t"]
    return [(c["R"] @ R0.T, c["t"] - c["R"] @ R0.T @ t0) for c in cams]


truth, cal = read_rig(sys.argv[1]), read_rig(sys.argv[2])
print("| camera | focal length error | rotation error (vs cam0) | centre error (vs cam0) |")
print("| --- | --- | --- | --- |")
for (Rt, tt), (Rc, tc), a, b in zip(relative(truth), relative(cal), truth, cal):
    angle = np.degrees(np.arccos(np.clip((np.trace(Rc.T @ Rt) - 1) / 2, -1, 1)))
    centre = np.linalg.norm(-Rt.T @ tt + Rc.T @ tc)
    print("| %s | %.2f px | %.3f° | %.2f mm |" % (a["name"], b["K"][0, 0] - a["K"][0, 0], angle, centre))
