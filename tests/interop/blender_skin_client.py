"""Blender's evaluated skinned meshes as a test client: run under a Python that has ``bpy`` (and numpy).

Usage: ``python blender_skin_client.py JOBS.json OUT.json``. ``JOBS.json`` is a list of
``{"gltf": path, "fps": whole frames per second, "track": NLA track name, "times": [seconds, ...],
"ours": path of an .npy (n, 3) array, "out": path of the .npy to write}``. For each job the scene
runs at ``fps`` and the file is imported by ``bpy.ops.import_scene.gltf`` with its defaults; the
track's action is made every object's action (as ``blender_gltf_read_client.py`` does). At each
time, every mesh object with an Armature modifier (the importer's bone shape, an ``Icosphere``,
has none) is evaluated through the depsgraph (the armature applied) and its vertices taken to
world space (Blender's Z up). At the first time, each of ``ours`` (the project's skinned vertices
there, already in Blender's frame) is matched to the nearest evaluated vertex (a KD-tree over
them); the ``.npy`` written is ``(len(times), n, 3)``: those matched vertices at every time, so a
vertex is followed through the frames. ``OUT.json`` gets ``{"vertices": how many Blender
evaluated, "first_gap": the largest distance from one of ours to its match at the first time,
"back_gap": the largest from one of Blender's to the nearest of ours then}`` per job.
"""

from __future__ import annotations

import bpy
import numpy as np
from blender_client import main  # the jobs-in, results-out loop (this script's folder is on sys.path)
from blender_gltf_read_client import _use
from mathutils.kdtree import KDTree


def _evaluated() -> np.ndarray:
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    parts = []
    for ob in bpy.data.objects:
        if ob.type != "MESH" or not any(m.type == "ARMATURE" for m in ob.modifiers):
            continue
        ev = ob.evaluated_get(dg)
        me = ev.to_mesh()
        co = np.empty(len(me.vertices) * 3, dtype=np.float64)
        me.vertices.foreach_get("co", co)
        M = np.array(ev.matrix_world)
        parts.append(co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3])
        ev.to_mesh_clear()
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def run(job: dict) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = int(job["fps"])
    scene.render.fps_base = 1.0
    bpy.ops.import_scene.gltf(filepath=job["gltf"])
    _use(job["track"])
    ours = np.load(job["ours"])
    frames, match, gap, back_gap, count = [], None, 0.0, 0.0, 0
    for t in job["times"]:
        frame = float(t) * scene.render.fps
        whole = int(frame // 1)
        scene.frame_set(whole, subframe=frame - whole)
        verts = _evaluated()
        if match is None:
            tree = KDTree(len(verts))
            for i, v in enumerate(verts):
                tree.insert(v, i)
            tree.balance()
            found = [tree.find(p) for p in ours]
            match = np.array([i for _, i, _ in found], dtype=np.int64)
            gap = max((d for _, _, d in found), default=0.0)
            count = len(verts)
            back = KDTree(len(ours))
            for i, v in enumerate(ours):
                back.insert(v, i)
            back.balance()
            back_gap = max((back.find(v)[2] for v in verts), default=0.0)
        frames.append(verts[match])
    np.save(job["out"], np.array(frames))
    return {"vertices": count, "first_gap": gap, "back_gap": back_gap}


if __name__ == "__main__":
    main(run)
