# Run by the test suite inside Blender (blender --background --factory-startup
# --python-exit-code 1 --python check_rig.py -- RIG.glb POSES.json EXPECTED.obj):
# imports the rig with tools/blender/facerig_rig.py, moves every handle empty to the pose
# of POSES.json (as `facerig pose MODEL --pose POSES.json` does), lets the add-on's
# depsgraph handler drive the shape keys, and compares the evaluated mesh with
# EXPECTED.obj (mm), written by `facerig pose` for the same handles. Fails over 0.05 mm.
import json
import os
import sys

import bpy
import numpy as np

args = sys.argv[sys.argv.index("--") + 1 :]
glb, poses, expected = args[:3]
here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "tools", "blender"))
import facerig_rig  # noqa: E402

facerig_rig.register()
rig = facerig_rig.import_rig(glb)
r = facerig_rig.rig_of(rig)
with open(poses, encoding="utf-8") as f:
    doc = json.load(f)
assert doc["controls"] == r.names, (doc["controls"], r.names)
d = np.array(doc["current"], float)

keys = rig.data.shape_keys.key_blocks
before = [k.value for k in keys]
# Move each handle as an artist would (its location in the rig's frame) and let the
# add-on's handler react: nothing calls update_rig here.
for k, name in enumerate(rig["facerig_handles"]):
    bpy.data.objects[name].location = facerig_rig.GLTF_TO_BLENDER @ ((r.rest[k] + d[3 * k : 3 * k + 3]) * 1e-3)
bpy.context.view_layer.update()
after = [k.value for k in keys]
moved = sum(abs(a - b) > 1e-9 for a, b in zip(after, before))
print(f"check_rig: the handler changed {moved} of {len(keys)} shape keys")
if moved == 0:
    print("check_rig: FAIL: moving the handles drove no shape key")
    sys.exit(1)

dg = bpy.context.evaluated_depsgraph_get()
ev = rig.evaluated_get(dg)
me = ev.to_mesh()
co = np.zeros(3 * len(me.vertices))
me.vertices.foreach_get("co", co)
got = (co.reshape(-1, 3) @ facerig_rig.GLTF_TO_BLENDER) * 1e3  # back to glTF axes, mm
ev.to_mesh_clear()

want = np.array([[float(x) for x in line.split()[1:4]] for line in open(expected) if line.startswith("v ")])
if want.shape != got.shape:
    print(f"check_rig: FAIL: {got.shape[0]} vertices in Blender, {want.shape[0]} from facerig pose")
    sys.exit(1)
err = np.linalg.norm(got - want, axis=1)
moved_mm = np.linalg.norm(want - (np.array([v.co for v in rig.data.vertices]) @ facerig_rig.GLTF_TO_BLENDER) * 1e3, axis=1)
print(f"check_rig: Blender against facerig pose: max {err.max():.5f} mm, mean {err.mean():.6f} mm "
      f"(the pose moves the face by up to {moved_mm.max():.2f} mm)")
far = facerig_rig.update_rig(rig)
print(f"check_rig: handles past twice their training range: {', '.join(far) if far else 'none'}")
if err.max() > 0.05 or moved_mm.max() < 1.0:
    print("check_rig: FAIL")
    sys.exit(1)
print("check_rig: OK")
