"""Blender's own glTF importer as a test client for *reading* characters: run under a Python that has ``bpy``.

Usage: ``python blender_gltf_read_client.py JOBS.json OUT.json``. ``JOBS.json`` is a list of
``{"gltf": path, "fps": whole frames per second, "track": NLA track name or null, "times": [seconds, ...]}``.
For each job the scene runs at ``fps`` (``fps_base`` 1, so the importer puts the key of time
``t`` at frame ``t·fps``) and the file is imported by ``bpy.ops.import_scene.gltf`` with its
defaults. With a ``track`` (an animation: its name, ``Anim_<index>`` unnamed, as the importer
names its NLA tracks), that track's action is made every object's action, as the importer
restores its first animation, and at each time the world position of every pose bone's head
and of every object is read. Without one (a file with no animation: the importer poses each
bone where its node's TRS puts it), they are read once, as time 0. ``OUT.json`` gets one
``{"tracks": [NLA track names], "at": {time index: {name: [x, y, z]}}}`` per job, in Blender's
frame (Z up: Blender's ``(x, y, z)`` is glTF's ``(x, -z, y)``); a bone and an object of one
name: the bone's.
"""

from __future__ import annotations

import bpy
from blender_client import main  # the same jobs-in, results-out loop (this script's folder is on sys.path)


def _positions() -> dict[str, list[float]]:
    bpy.context.view_layer.update()
    out: dict[str, list[float]] = {}
    for ob in bpy.data.objects:
        out.setdefault(ob.name, list(ob.matrix_world.translation))
    for ob in bpy.data.objects:
        if ob.type == "ARMATURE":
            for pb in ob.pose.bones:
                out[pb.name] = list(ob.matrix_world @ pb.head)
    return out


def _use(track_name: str) -> None:
    """Every object's action: its NLA track of that name (none: no action); every track muted."""
    for ob in bpy.data.objects:
        data = ob.animation_data
        if data is None:
            continue
        chosen = None
        for track in data.nla_tracks:
            track.mute = True
            if track.name == track_name and track.strips:
                chosen = track.strips[0]
        data.action = chosen.action if chosen is not None else None
        if chosen is not None:
            data.action_slot = chosen.action_slot


def imported(job: dict):
    """An empty scene at the job's whole ``fps`` (``fps_base`` 1) with ``job["gltf"]`` imported; the scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = int(job["fps"])
    scene.render.fps_base = 1.0
    bpy.ops.import_scene.gltf(filepath=job["gltf"])
    return scene


def run(job: dict) -> dict:
    scene = imported(job)
    tracks: list[str] = []
    for ob in bpy.data.objects:
        if ob.animation_data is not None:
            tracks += [t.name for t in ob.animation_data.nla_tracks if t.name not in tracks]
    out: dict = {"tracks": tracks, "at": {}}
    if job["track"] is None:
        out["at"]["0"] = _positions()
        return out
    _use(job["track"])
    for k, t in enumerate(job["times"]):
        frame = float(t) * scene.render.fps
        whole = int(frame // 1)
        scene.frame_set(whole, subframe=frame - whole)
        out["at"][str(k)] = _positions()
    return out


if __name__ == "__main__":
    main(run)
