# facerig rig for Blender: imports a rig written by `facerig export-rig MODEL --out RIG.glb`
# (RIG.glb and RIG.rig.json beside it, see docs/rig-format.md), creates one handle empty per
# control point and drives the rig's shape keys live from the handles, as the facerig
# editor poses the face.
#
# Install: Edit > Preferences > Add-ons > Install..., pick this file, enable "facerig rig".
# Then File > Import > facerig rig (.glb). Python and numpy only: the GLB is read here, not
# through Blender's glTF importer (which breaks on Debian's numpy).
#
# Without the user interface (blender --background --python script.py):
#     import facerig_rig
#     facerig_rig.register()
#     rig = facerig_rig.import_rig("/path/RIG.glb")

bl_info = {
    "name": "facerig rig",
    "author": "facerig",
    "version": (1, 0, 0),
    "blender": (3, 4, 0),
    "location": "File > Import > facerig rig (.glb)",
    "description": "A facerig face rig: shape keys driven by control-point handles",
    "category": "Import-Export",
}

import json
import os
import struct

import numpy as np

try:
    import bpy
    from bpy.app.handlers import persistent
    from bpy_extras.io_utils import ImportHelper
except ImportError:  # outside Blender: the file reading and the maths still work
    bpy = None

    def persistent(f):
        return f

    class ImportHelper:
        pass

# glTF is y-up, Blender z-up: blender = GLTF_TO_BLENDER @ gltf (as Blender's own importer).
GLTF_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
SLIDER_LIMIT = 10.0  # Blender clamps shape-key values to [-10, 10]


# ----- the files

_COMPONENT = {5126: ("<f4", 4), 5125: ("<u4", 4), 5123: ("<u2", 2), 5121: ("u1", 1)}
_WIDTH = {"SCALAR": 1, "VEC3": 3}


def read_glb(path):
    """Positions (n, 3), triangles (m, 3), named morph targets and asset.extras of the
    first mesh of a GLB, as the file has them (metres, glTF axes)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 20 or data[:4] != b"glTF":
        raise ValueError(f"{path}: not a GLB file")
    version, length = struct.unpack_from("<II", data, 4)
    if version != 2 or length > len(data):
        raise ValueError(f"{path}: GLB version {version} or length {length} that the file does not hold")
    doc, binary, at = None, b"", 12
    while at + 8 <= length:
        size, kind = struct.unpack_from("<II", data, at)
        chunk = data[at + 8 : at + 8 + size]
        if kind == 0x4E4F534A:
            doc = json.loads(chunk.decode("utf-8"))
        elif kind == 0x004E4942:
            binary = chunk
        at += 8 + size
    if doc is None or not doc.get("meshes"):
        raise ValueError(f"{path}: no glTF JSON or no mesh")

    def accessor(i):
        a = doc["accessors"][i]
        dtype, size = _COMPONENT[a["componentType"]]
        width = _WIDTH[a["type"]]
        view = doc["bufferViews"][a["bufferView"]]
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = view.get("byteStride", size * width)
        count = a["count"]
        raw = np.frombuffer(binary, dtype=np.uint8, count=stride * (count - 1) + size * width, offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, size * width), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width).astype(np.float64)

    mesh = doc["meshes"][0]
    prim = mesh["primitives"][0]
    positions = accessor(prim["attributes"]["POSITION"])
    faces = accessor(prim["indices"]).astype(np.int64).reshape(-1, 3)
    names = mesh.get("extras", {}).get("targetNames", [])
    targets = [(names[k] if k < len(names) else f"target_{k}", accessor(t["POSITION"])) for k, t in enumerate(prim.get("targets", []))]
    return {"positions": positions, "faces": faces, "targets": targets, "extras": doc.get("asset", {}).get("extras", {})}


def rig_data_path(glb_path, extras=None):
    name = (extras or {}).get("rig") or os.path.splitext(os.path.basename(glb_path))[0] + ".rig.json"
    return os.path.join(os.path.dirname(os.path.abspath(glb_path)), os.path.basename(name))


# ----- the maths of docs/rig-format.md (mm, glTF axes)


class Rig:
    def __init__(self, data):
        if data.get("format") != "facerig-rig" or data.get("version") != 1:
            raise ValueError("not a facerig rig, version 1")
        c = data["controls"]
        self.names = [x["name"] for x in c]
        self.rest = np.array([x["rest"] for x in c], float)                        # controls x 3
        self.bound_constant = np.array([x["bound_constant"] for x in c], float)    # controls x 3
        self.bound_weights = np.array([x["bound_weights"] for x in c], float)      # controls x J x 3
        self.range = np.array([x.get("training_range_mm", 0.0) for x in c], float)
        w = data["weights"]
        self.kind = w["kind"]
        self.in_mean = np.array(w["in_mean"], float)
        self.in_scale = float(w["in_scale"])
        if self.kind == "rbf":
            self.gamma = float(w["gamma"])
            self.support = np.array(w["support"], float)
            self.A = np.array(w["A"], float)
            self.offset = np.array(w["offset"], float)
            self.zscale = np.array(w["zscale"], float)
            self.trend = np.array(w["trend"], float) if w["trend"] else None
        elif self.kind != "linear":
            raise ValueError(f"unknown weight kind {self.kind!r}")
        b = w.get("input_bound")
        self.bound_axes = np.array(b["axes"], float) if b else None    # inputs x inputs
        self.bound_edges = np.array(b["edges"], float) if b else None  # 2 x inputs: + and - edges
        self.targets = data["targets"]

    def bounded(self, d):
        """d as the model takes it: past each edge along the axes, the square root of the overshoot."""
        if self.bound_axes is None:
            return d
        p = self.bound_axes.T @ d
        e = np.where(p > 0, self.bound_edges[0], self.bound_edges[1])
        past = np.abs(p) > e
        if not past.any():
            return d
        p[past] = np.sign(p[past]) * e[past] * np.sqrt(np.abs(p[past]) / e[past])
        return self.bound_axes @ p

    def weights(self, d):
        xs = (self.bounded(np.asarray(d, float)) - self.in_mean) / self.in_scale
        if self.kind == "linear":
            return xs
        k = np.exp(-self.gamma * np.sum((self.support - xs) ** 2, axis=1))
        w = (self.A.T @ k + self.offset) * self.zscale
        if self.trend is not None:
            w = w + self.trend.T @ xs
        return w

    def values(self, d):
        """Shape-key value per target name for handle displacements d (mm, 3 per control)."""
        d = np.asarray(d, float)
        w = self.weights(d)
        R = d.reshape(-1, 3) - (self.bound_constant + np.einsum("j,cja->ca", w, self.bound_weights))
        out = {}
        for t in self.targets:
            role = t["role"]
            if role == "constant":
                out[t["name"]] = 1.0
            elif role == "weight":
                out[t["name"]] = w[t["weight"]] / t["scale"]
            elif role == "skin":
                out[t["name"]] = R[t["control"], t["axis"]] / t["scale"]
        return out


# ----- Blender

_rigs = {}  # rig object name -> Rig
_updating = False


def _link(obj, collection):
    (collection or bpy.context.scene.collection).objects.link(obj)


def import_rig(glb_path, collection=None, handle_size=0.003):
    """Creates the rig's mesh object with its shape keys and one handle empty per control;
    returns the mesh object."""
    g = read_glb(glb_path)
    data_path = rig_data_path(glb_path, g["extras"])
    with open(data_path, encoding="utf-8") as f:
        rig = Rig(json.load(f))
    base = g["positions"] @ GLTF_TO_BLENDER.T
    name = os.path.splitext(os.path.basename(glb_path))[0]
    mesh = bpy.data.meshes.new(name)
    n, m = len(base), len(g["faces"])
    mesh.vertices.add(n)
    mesh.vertices.foreach_set("co", base.astype(np.float32).ravel())
    mesh.loops.add(3 * m)
    mesh.loops.foreach_set("vertex_index", g["faces"].astype(np.int32).ravel())
    mesh.polygons.add(m)
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * m, 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(m, 3, dtype=np.int32))
    mesh.update()
    mesh.validate()
    obj = bpy.data.objects.new(name, mesh)
    _link(obj, collection)
    obj.shape_key_add(name="Basis", from_mix=False)
    for tname, delta in g["targets"]:
        kb = obj.shape_key_add(name=tname, from_mix=False)
        kb.slider_min, kb.slider_max = -SLIDER_LIMIT, SLIDER_LIMIT
        kb.data.foreach_set("co", (base + delta @ GLTF_TO_BLENDER.T).astype(np.float32).ravel())
    obj["facerig_rig_data"] = data_path
    handles = []
    for k, cname in enumerate(rig.names):
        e = bpy.data.objects.new(f"handle {cname}", None)
        e.empty_display_type = "SPHERE"
        e.empty_display_size = handle_size
        e.parent = obj  # handles live in the rig's own frame: moving the rig moves them with it
        e.location = GLTF_TO_BLENDER @ (rig.rest[k] * 1e-3)
        e["facerig_rig"] = obj.name
        e["facerig_control"] = k
        _link(e, collection)
        handles.append(e.name)
    obj["facerig_handles"] = handles
    _rigs[obj.name] = rig
    update_rig(obj)
    return obj


def rig_of(obj):
    if obj.name not in _rigs:
        with open(obj["facerig_rig_data"], encoding="utf-8") as f:
            _rigs[obj.name] = Rig(json.load(f))
    return _rigs[obj.name]


def handle_displacements(obj):
    """The handles' displacements from rest, mm in the rig's glTF axes (3 per control)."""
    rig = rig_of(obj)
    d = np.zeros(3 * len(rig.names))
    for k, hname in enumerate(obj["facerig_handles"]):
        e = bpy.data.objects[hname]
        local = np.array(e.location)  # parented to the rig: its own frame
        d[3 * k : 3 * k + 3] = GLTF_TO_BLENDER.T @ local * 1e3 - rig.rest[k]
    return d


def update_rig(obj):
    """Sets the shape keys from the handles; returns the names of controls past twice
    their training range (the model extrapolates there, as the editor warns)."""
    rig = rig_of(obj)
    d = handle_displacements(obj)
    keys = obj.data.shape_keys.key_blocks
    clamped = []
    for tname, v in rig.values(d).items():
        if abs(v) > SLIDER_LIMIT:
            clamped.append(tname)
        if abs(keys[tname].value - v) > 1e-9:
            keys[tname].value = v
    if clamped:
        print(f"facerig rig: {len(clamped)} shape keys past Blender's limit of ±{SLIDER_LIMIT:g} (handles far past the training range)")
    far = np.linalg.norm(d.reshape(-1, 3), axis=1) > 2 * np.maximum(rig.range, 1e-9)
    return [rig.names[k] for k in np.flatnonzero(far)]


@persistent
def _on_depsgraph_update(scene, depsgraph):
    global _updating
    if _updating:
        return
    rigs = set()
    for u in depsgraph.updates:
        idv = getattr(u.id, "original", u.id)
        if isinstance(idv, bpy.types.Object) and "facerig_rig" in idv.keys():
            rigs.add(idv["facerig_rig"])
    _updating = True
    try:
        for name in rigs:
            if name in bpy.data.objects:
                update_rig(bpy.data.objects[name])
    finally:
        _updating = False


class IMPORT_OT_facerig_rig(bpy.types.Operator if bpy else object, ImportHelper):
    """Import a facerig rig (RIG.glb with RIG.rig.json beside it)"""

    bl_idname = "import_scene.facerig_rig"
    bl_label = "Import facerig rig"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".glb"

    def execute(self, context):
        try:
            obj = import_rig(self.filepath, context.collection)
        except (OSError, ValueError, KeyError) as e:
            self.report({"ERROR"}, f"facerig rig: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"facerig rig: {obj.name} with {len(obj['facerig_handles'])} handles")
        return {"FINISHED"}


def _menu(self, context):
    self.layout.operator(IMPORT_OT_facerig_rig.bl_idname, text="facerig rig (.glb)")


def register():
    bpy.utils.register_class(IMPORT_OT_facerig_rig)
    bpy.types.TOPBAR_MT_file_import.append(_menu)
    if _on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph_update)


def unregister():
    if _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph_update)
    bpy.types.TOPBAR_MT_file_import.remove(_menu)
    bpy.utils.unregister_class(IMPORT_OT_facerig_rig)
