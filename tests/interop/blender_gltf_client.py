"""Blender's own glTF importer as a test client: run under a Python that has ``bpy`` (Blender 4.5).

Usage: ``python blender_gltf_client.py JOBS.json OUT.json``. ``JOBS.json`` is a list of
``{"gltf": path, "fps": frames per second, "frames": [0-based frame index, ...]}``. For
each job the scene's frame rate is set to the clip's (``render.fps`` and ``fps_base``),
the file is imported by ``bpy.ops.import_scene.gltf`` with its defaults, and the world
position of every pose bone's head is read at the ``k``-th keyed frame of the
armature's action for each frame index ``k`` (Blender's importer puts the key of time
``t`` at frame ``t·fps·fps_base``, so with ``fps_base ≠ 1`` its keys are not whole frames).
``OUT.json`` gets one ``{"range": [first, last], "fps": fps, "fps_base": fps_base, "keys":
[frame of each key], "meshes": [mesh object names], "heads": {k: {bone: [x, y, z]}}}`` per
job, in Blender's frame (Z up: Blender's ``(x, y, z)`` is glTF's ``(x, -z, y)``).
"""

from __future__ import annotations

import bpy
from blender_client import main  # the same jobs-in, results-out loop (this script's folder is on sys.path)


def run(job: dict) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rate = float(job["fps"])
    scene.render.fps = max(1, round(rate))
    scene.render.fps_base = scene.render.fps / rate
    bpy.ops.import_scene.gltf(filepath=job["gltf"])
    ob = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    action = ob.animation_data.action
    first, last = (float(f) for f in action.frame_range)
    longest = max(action.fcurves, key=lambda fc: len(fc.keyframe_points))
    keys = [float(kp.co[0]) for kp in longest.keyframe_points]
    heads = {}
    for k in job["frames"]:
        frame = keys[k]
        whole = int(frame // 1)
        scene.frame_set(whole, subframe=frame - whole)
        bpy.context.view_layer.update()
        heads[str(k)] = {pb.name: list(ob.matrix_world @ pb.head) for pb in ob.pose.bones}
    return {
        "range": [first, last],
        "fps": scene.render.fps,
        "fps_base": scene.render.fps_base,
        "keys": keys,
        "meshes": sorted(o.name for o in bpy.data.objects if o.type == "MESH" and o.find_armature() is ob),
        "heads": heads,
    }


if __name__ == "__main__":
    main(run)
