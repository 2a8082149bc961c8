"""Retargeting in the viewer: the motion shown put on a target skeleton, the source kept beside it.

After :class:`~ik_viewer.viewer.intents.RetargetTo` the state's skeleton and motion *are* the target
and the retargeted motion (:func:`~ik_viewer.edit.retarget.retarget`), so every tool (keys, the
cleanup, undo, the timeline, Save motion) works on the result as on any motion; the source, its
map and the report are the state's :class:`~ik_viewer.viewer.state.RetargetSession`, drawn beside.

Undo: opening a target, another target and Back to source are like loading a file: they start a
new history (the skeleton changes). A map row, a loaded map or the options run the retarget again
as one undo step: undo gives back the map, the report and the motion (with its keys and cleanups)
of before. Keys and cleanups on the result are kept across a map edit, applied to the new result.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit import MotionEdit
from ik_viewer.edit.retarget import BoneMap, RetargetReport, auto_map, retarget
from ik_viewer.edit.retarget.transfer import segment_vectors, unit
from ik_viewer.errors import BoneNameError, IKViewerError
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import SIDES, find_humanoid, metres_per_unit
from ik_viewer.model.skeleton import Motion, Skeleton
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.state import RetargetSession, ViewerState, display_scale

from .build import build_state, load_said, show_edit
from .host import Host, typed_path
from .playback import show_frame
from .view import frame_camera

KEPT = (
    "solver",
    "solve_continuously",
    "show_axes",
    "show_mesh",
    "show_bones",
    "recent",
    "loop",
    "follow",
    "show_help",
    "frame_ms",
)
"""The settings that go with the window, not the files: kept across a retarget and Back to source."""
SIDE_BY_SIDE = 0.45
"""The source is drawn this many of the taller figure's heights sideways of the target (about a body width)."""


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's; False if it is not."""
    s = c.state
    match intent:
        case it.RetargetTo() | it.LeaveRetarget():
            if isinstance(intent, it.LeaveRetarget) and s.retarget is None:
                raise IKViewerError("not retargeting: Retarget... opens a target skeleton first")
            if s.retarget is not None and s.unsaved:
                s.unsaved_prompt = intent  # the retargeted motion would be dropped: ask first
            else:
                resume(c, intent)
        case it.SetRetargetBone(target, source):
            session = _session(s)
            run_again(c, bone_map=with_row(session.bone_map, session.source_skeleton, s.skeleton, target, source))
        case it.SetRetargetOptions(feet, hands):
            run_again(c, feet=bool(feet), hands=bool(hands))
        case it.LoadBoneMap(path):
            _session(s)
            path = typed_path(path, "give the path of a bone map (.json) to load")
            run_again(c, bone_map=BoneMap.load(path))
            s = c.state
            s.message = f"loaded the bone map {Path(path).absolute()}; {s.message}"
        case it.SaveBoneMap(path):
            session = _session(s)
            path = typed_path(path, "give a file name (.json) to save the bone map to")
            session.bone_map.save(path)
            s.message = f"saved the bone map ({len(session.bone_map.pairs)} bones) to {Path(path).absolute()}"
        case _:
            return False
    return True


def resume(c: Host, intent: it.Intent) -> None:
    """Carry out a retarget or Back to source, whatever is unsaved (the prompt was answered)."""
    match intent:
        case it.RetargetTo(path):
            retarget_to(c, path)
        case it.LeaveRetarget():
            leave(c)


def _session(s: ViewerState) -> RetargetSession:
    if s.retarget is None:
        raise IKViewerError("not retargeting: Retarget... opens a target skeleton first")
    return s.retarget


def retarget_to(c: Host, path: str) -> None:
    """Retarget the source (the motion shown, or in retarget mode the first source) onto the skeleton
    in ``path``; a bad file or a retarget that fails leaves the state as it was, with the error."""
    path = typed_path(path, "give the path of the target skeleton (.bvh or .asf)")
    if Path(path).suffix.lower() not in (".bvh", ".asf"):
        raise IKViewerError(f"{path}: the target is a skeleton, a .bvh or .asf file")
    old = c.state
    session = old.retarget
    source = session.source if session is not None else old
    if source.motion is None:
        raise IKViewerError("no motion is loaded: retargeting puts a motion on another skeleton")
    src_skel, src_motion = source.skeleton, source.motion
    feet, hands = (session.feet, session.hands) if session is not None else (True, False)
    loaded, said = load_said(path, None)  # raises ParseError / OSError: the old state stays
    target = loaded.skeleton
    bone_map = auto_map(src_skel, target)
    motion, report = retarget(src_skel, src_motion, target, bone_map, feet=feet, hands=hands, fps=source.fps)
    new = build_state(target, path, motion, None, viewport=c.viewport, warnings=said)
    for name in KEPT:
        setattr(new, name, getattr(old, name))
    new.fps = source.fps
    show_edit(new, MotionEdit(target, motion, fps=source.fps))
    new.saved_edit = None  # unsaved until Save motion writes it
    new.retarget = RetargetSession(
        source=source,
        source_skeleton=src_skel,
        source_motion=src_motion,
        target_path=path,
        bone_map=bone_map,
        report=report,
        feet=feet,
        hands=hands,
        offset_m=source_offset(src_skel, src_motion, new),
        source_scale=metres_per_unit(src_skel),
        angles_deg=map_angles(src_skel, src_motion, target, motion, bone_map, report),
    )
    show_frame(new, min(old.frame_index, len(motion) - 1) if old.motion is not None else 0)
    frame_both(new, c.viewport)
    new.playing = old.playing
    new.message = "; ".join(
        [f"warning: {w}" for w in said] + [f"retargeted onto {Path(path).name}: {summary(report)} (unsaved)"]
    )
    c.state = new
    c.forget_history()


def leave(c: Host) -> None:
    """Back to the source: the state before the first retarget (its edits, chain and camera)."""
    s = c.state
    session = _session(s)
    back = session.source
    for name in KEPT:
        setattr(back, name, getattr(s, name))
    back.unsaved_prompt = None
    back.playing = s.playing
    if back.motion is not None:
        show_frame(back, min(s.frame_index, len(back.motion) - 1))
    back.error = None
    back.message = f"back to the source {Path(back.motion_path or back.skeleton_path).name}"
    c.state = back
    c.forget_history()


def run_again(c: Host, *, bone_map: BoneMap | None = None, feet: bool | None = None, hands: bool | None = None) -> None:
    """Retarget again with a new map or options; the keys and cleanups on the result are applied to the
    new result. A map the retarget refuses leaves everything as it was, with the error."""
    s = c.state
    session = _session(s)
    bone_map = bone_map if bone_map is not None else session.bone_map
    feet = session.feet if feet is None else feet
    hands = session.hands if hands is None else hands
    motion, report = retarget(
        session.source_skeleton, session.source_motion, s.skeleton, bone_map, feet=feet, hands=hands, fps=s.fps
    )
    ops, fps = (s.edit.ops, s.edit.rate) if s.edit is not None else ((), s.fps)
    s.playing = False
    show_edit(s, MotionEdit(s.skeleton, motion, ops, fps))  # raises before anything changes: the state stays
    angles = map_angles(session.source_skeleton, session.source_motion, s.skeleton, motion, bone_map, report)
    s.retarget = replace(session, bone_map=bone_map, report=report, feet=feet, hands=hands, angles_deg=angles)
    show_frame(s, min(s.frame_index, len(motion) - 1))
    s.message = f"retargeted again: {summary(report)}"


def with_row(
    bone_map: BoneMap, source: Skeleton, target: Skeleton, target_bone: str, source_bone: str | None
) -> BoneMap:
    """``bone_map`` with the target bone following ``source_bone`` (None: no bone). A source bone
    follows one target bone in a map file (``{source: target}``), so its other row is cleared.

    Raises:
        BoneNameError: A name that is not a bone of its skeleton.
    """
    ti = target.find(target_bone)
    if ti is None or target.bones[ti].helper:
        raise BoneNameError(f"{target_bone!r} is not a bone of the target {Path(target.path or '').name}")
    if ti == 0:
        raise IKViewerError("the root always follows the source's root")
    si = None
    if source_bone is not None:
        si = source.find(source_bone)
        if si is None or source.bones[si].helper:
            raise BoneNameError(f"{source_bone!r} is not a bone of the source {Path(source.path or '').name}")
    pairs = [(s, t) for s, t in bone_map.pairs if target.find(t) != ti and (si is None or source.find(s) != si)]
    if si is not None:
        pairs.append((source.bones[si].name, target.bones[ti].name))
    return BoneMap(tuple(pairs))


def map_angles(
    source: Skeleton, source_motion: Motion, target: Skeleton, motion: Motion, bone_map: BoneMap, report: RetargetReport
) -> dict[str, float]:
    """The map table's p95 segment angle (degrees) of every mapped target bone: the report's, and for
    the rows it leaves blank (a segment of zero length: Mixamo's ``Spine2``, a hand with fingers) the
    same measure along the segment :func:`~ik_viewer.edit.retarget.transfer.segment_vectors` gives it
    (its first child's). A segment that is still of zero length has none."""
    out = dict(report.angle_p95_deg)
    missing = [(s, t) for s, t in bone_map.pairs if t not in out and source.find(s) not in (None, 0)]
    missing = [(s, t) for s, t in missing if target.find(t) is not None]
    if not missing:
        return out
    fs, ft = bone_frames(source, source_motion.values), bone_frames(target, motion.values)
    ds = segment_vectors(source, fs.end_world, fs.start_world)
    dt = segment_vectors(target, ft.end_world, ft.start_world)
    for s, t in missing:
        a, b = ds[:, source.index(s)], dt[:, target.index(t)]
        if np.linalg.norm(a, axis=1).min() <= 1e-12 or np.linalg.norm(b, axis=1).min() <= 1e-12:
            continue
        cos = np.clip(np.einsum("fi,fi->f", unit(a), unit(b)), -1.0, 1.0)
        out[target.bone(t).name] = float(np.degrees(np.percentile(np.arccos(cos), 95)))
    return out


MAP_GROUPS = ("Spine and head", "Left arm", "Left fingers", "Right arm", "Right fingers", "Left leg", "Right leg")
"""The map table's groups, in order (a bone in none of them: "Other")."""
FOLDED_GROUPS = ("Left fingers", "Right fingers")
"""The groups the map table shows folded at first."""


def map_groups(target: Skeleton, bones: list[str]) -> list[tuple[str, list[str]]]:
    """The map table's rows by limb (:data:`MAP_GROUPS`), found by
    :func:`~ik_viewer.model.humanoid.find_humanoid`: a bone below a hand is a finger, one from the
    clavicle (or upper arm) to the hand an arm's, one from the thigh down a leg's; the rest the spine
    and head's. Empty groups are left out; the bones keep their order."""
    roles = find_humanoid(target)
    anchors: list[tuple[str, int, bool]] = []  # (group, bone, strictly below it)
    for side in SIDES:
        name = side.capitalize()
        hand = roles.bone(f"{side}_hand")
        if hand is not None:
            anchors.append((f"{name} fingers", hand, True))
        arm = roles.bone(f"{side}_clavicle")
        arm = arm if arm is not None else roles.bone(f"{side}_upper_arm")
        if arm is not None:
            anchors.append((f"{name} arm", arm, False))
        thigh = roles.bone(f"{side}_thigh")
        if thigh is not None:
            anchors.append((f"{name} leg", thigh, False))
    groups: dict[str, list[str]] = {}
    for bone in bones:
        i = target.index(bone)
        up = set(target.ancestors(i))
        group = next(
            (g for g, a, below in anchors if (a in up and a != i) or (not below and a == i)),
            "Spine and head",
        )
        groups.setdefault(group, []).append(bone)
    order = [*MAP_GROUPS, "Other"]
    return sorted(groups.items(), key=lambda kv: order.index(kv[0]))


def summary(report: RetargetReport) -> str:
    """One line of a retarget's figures."""
    return (
        f"{report.frames} frames, {len(report.mapped)} segments mapped, scale {report.scale:.3f}, feet slide "
        f"{report.slide_source_mm:.2f} -> {report.slide_target_mm:.2f} mm per planted frame"
    )


def source_offset(source: Skeleton, motion: Motion, target: ViewerState) -> NDArray[np.float64]:
    """Where the source is drawn (:attr:`RetargetSession.offset_m`): its first root beside the target's,
    to the left of it as the camera looks, by :data:`SIDE_BY_SIDE` of the taller height; its ground on
    the target's."""
    m = metres_per_unit(source)
    first = bone_frames(source, motion.values[0])
    _, ground_units, height_m = display_scale(source, first)
    forward = np.asarray(target.camera.forward, dtype=np.float64)
    right = np.array([-forward[2], 0.0, forward[0]])
    n = float(np.linalg.norm(right))
    right = right / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])  # looking straight down: along x
    offset = np.asarray(target.frames.start_world[0]) * target.scale - first.start_world[0] * m
    offset[1] = target.ground_y * target.scale - ground_units * m
    return np.asarray(offset - right * SIDE_BY_SIDE * max(height_m, target.height_m), dtype=np.float64)


def frame_both(s: ViewerState, viewport: Viewport) -> None:
    """Aim the camera at the target, its target point and the source beside it (Home returns there)."""
    frame_camera(s, viewport, home=True)
