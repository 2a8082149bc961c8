"""Blender's glTF importer on a character file that ik-viewer wrote a motion into: run under a Python with ``bpy``.

Usage: ``python blender_gltf_into_client.py JOBS.json OUT.json``. ``JOBS.json`` is a list of
``{"gltf": path, "fps": whole frames per second, "track": NLA track name or null, "frames": [k, ...]}``.
Each file is imported with the importer's defaults, the scene at ``fps`` (so key ``k`` of a clip at
that rate is frame ``k``). ``OUT.json`` gets, per job, the counts of what was imported (``meshes``,
``materials``, ``images``, ``armatures``, ``skinned``: mesh objects with an Armature modifier), and
with a ``track`` (made every object's action, as ``blender_gltf_read_client.py`` does), at each frame
every pose bone's head (world, Blender's Z up) and the lowest world ``z`` of the skinned meshes as the
depsgraph evaluates them (the armature applied).
"""

from __future__ import annotations

import bpy
from blender_client import main
from blender_gltf_read_client import _positions, _use, imported


def _skinned() -> list:
    return [o for o in bpy.data.objects if o.type == "MESH" and any(m.type == "ARMATURE" for m in o.modifiers)]


def _lowest(objects: list) -> float:
    dg = bpy.context.evaluated_depsgraph_get()
    low = float("inf")
    for ob in objects:
        ev = ob.evaluated_get(dg)
        me = ev.to_mesh()
        M = ev.matrix_world
        for v in me.vertices:
            low = min(low, (M @ v.co).z)
        ev.to_mesh_clear()
    return low


def run(job: dict) -> dict:
    scene = imported(job)
    skinned = _skinned()
    out: dict = {
        "meshes": len(bpy.data.meshes),
        "materials": len(bpy.data.materials),
        "images": len(bpy.data.images),
        "armatures": len(bpy.data.armatures),
        "skinned": len(skinned),
        "heads": {},
        "lowest": {},
    }
    if job["track"] is None:
        return out
    _use(job["track"])
    for f in job["frames"]:
        scene.frame_set(int(f))
        out["heads"][str(f)] = _positions()
        out["lowest"][str(f)] = _lowest(skinned)
    return out


if __name__ == "__main__":
    main(run)
