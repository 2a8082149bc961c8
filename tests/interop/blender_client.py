"""Blender as a test client: run under a Python that has ``bpy`` (Blender 4.5), never imported by the tests.

Usage: ``python blender_client.py JOBS.json OUT.json``. ``JOBS.json`` is a list of
``{"bvh": path, "frames": [1, ...], "export": path or null}``. For each job the
file is imported by Blender's own BVH importer (Y up, -Z forward, frames from 1,
no rate scaling, native rotation modes), the world position of every pose bone's
head is read at each frame, and, with ``"export"``, the armature is exported by
Blender's own BVH exporter. ``OUT.json`` gets one
``{"range": [first, last], "heads": {frame: {bone: [x, y, z]}}}`` per job, in
Blender's frame (Z up: Blender's ``(x, y, z)`` is the file's ``(x, -z, y)``).
"""

from __future__ import annotations

import json
import sys

import bpy


def run(job: dict) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(
        filepath=job["bvh"],
        global_scale=1.0,
        frame_start=1,
        use_fps_scale=False,
        rotate_mode="NATIVE",
        axis_forward="-Z",
        axis_up="Y",
    )
    ob = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    scene = bpy.context.scene
    first, last = (int(round(f)) for f in ob.animation_data.action.frame_range)
    heads = {}
    for f in job["frames"]:
        scene.frame_set(f)
        heads[str(f)] = {pb.name: list(ob.matrix_world @ pb.head) for pb in ob.pose.bones}
    if job.get("export"):
        scene.frame_start, scene.frame_end = first, last
        for o in bpy.data.objects:
            o.select_set(o is ob)
        bpy.context.view_layer.objects.active = ob
        bpy.ops.export_anim.bvh(
            filepath=job["export"], frame_start=first, frame_end=last, rotate_mode="NATIVE", root_transform_only=False
        )
    return {"range": [first, last], "heads": heads}


def main(run_job=run) -> None:
    """Run every job of ``sys.argv[1]`` with ``run_job`` and write the results to ``sys.argv[2]``
    (``blender_gltf_client.py`` passes its own)."""
    with open(sys.argv[1], encoding="utf-8") as f:
        jobs = json.load(f)
    out = [run_job(job) for job in jobs]
    with open(sys.argv[2], "w", encoding="utf-8") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
