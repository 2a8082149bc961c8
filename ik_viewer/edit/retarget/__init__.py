"""Retargeting: a captured motion put on another character's skeleton, its feet kept planted.

:func:`retarget` runs the steps:

1. both skeletons checked as humanoids (two legs, two arms: one error naming what each file has),
   then the bone map (:mod:`~ik_viewer.edit.retarget.bonemap`: a :class:`BoneMap` given or loaded,
   or :func:`auto_map`), checked against both skeletons;
2. the pose transfer (:mod:`~ik_viewer.edit.retarget.transfer`): each mapped target segment turned
   as its source segment turns, the rest poses aligned (the pelvis and the chest as frames of two
   directions), the target's spine bones between its mapped ends taking a share of the bend;
3. the pelvis's path scaled by the ratio of the legs' lengths (thigh plus shin, each skeleton in its
   own metres). A target's ground root (a root above its pelvis) carries the horizontal path and the
   heading (``root_motion="ground"``, the default where the map leaves it out), stays at rest with
   the pelvis carrying everything (``"hips"``), or follows the source bone the map gives it (a ground
   root onto a ground root, as :func:`auto_map` maps two rigs that both have one);
4. the height: the target's planted soles where the source's stand. A rig's sole is its lowest foot
   point, each point less its height above the foot's lowest in the rig's own rest pose where that
   pose stands (a character with a mesh: above its foot's lowest vertex at rest, ``target_soles``,
   so the mesh stands on the floor); the source's floor is where its planted soles are, and a target whose
   planted soles would sink below the source's (a bent knee on legs of other proportions) is raised there;
   with ``target_lowest`` (a character's mesh), after the feet, the whole body lifted rigidly on the
   source's planted frames so that the feet's lowest vertex stands on that floor
   (:func:`~ik_viewer.edit.floor.floor_lift`, eased in and out);
5. the target's joint limits (an ASF's) counted, and held only with ``limits=True`` (CMU's own
   clips break their subjects' limits, so holding them by default would bend every CMU retarget);
6. with ``feet``, the source's planted spans (:func:`~ik_viewer.edit.detect_contacts` on the
   source), cut where the target's own point moves faster than the detector's speed, pinned by
   :func:`~ik_viewer.edit.clean_foot_skate` on the target's balls and toe tips (a target without toes:
   its feet's ends and ankles), the body carried over the held feet (``carry``) so that a leg held
   alone keeps the source's shape, and the change of size adds no slide;
   with ``hands``, the hands solved onto the source's hand paths, scaled about the root.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.contacts import (
    MIN_SPAN_SECONDS,
    Contacts,
    check_fps,
    check_motion,
    contact_signals,
    detect_contacts,
    planted_spans,
    runs_of,
)
from ik_viewer.edit.feet import clean_foot_skate
from ik_viewer.edit.floor import SLACK_M, floor_lift, held_convolution
from ik_viewer.edit.ops import CleanFeet
from ik_viewer.errors import SettingsError
from ik_viewer.ik import IKSettings, solve_ik_lanes
from ik_viewer.model.fk import BoneFrames, bone_end_points, bone_frames
from ik_viewer.model.humanoid import SIDES, Humanoid, find_humanoid, leg_length, metres_per_unit
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Motion, Skeleton

from .bonemap import NEEDED_PARTS, BoneMap, auto_map, check_humanoids, check_needed
from .transfer import (
    bone_angles,
    hinge_twists,
    local_values,
    segment_vectors,
    smallest_rotation,
    spread_bones,
    target_rotations,
    two_direction_frame,
    unit,
)

__all__ = [
    "NEEDED_PARTS",
    "ROOT_MOTIONS",
    "BoneMap",
    "RetargetReport",
    "auto_map",
    "describe_limits",
    "describe_root_motion",
    "retarget",
]

#: What a target's ground root may carry (``retarget(..., root_motion=...)``, ``--root-motion``).
ROOT_MOTIONS = ("ground", "hips")
#: A rest pose stands when its shins point down within this angle; its feet's rest heights are then its soles'.
STANDING_DEG = 30.0
#: Passes that turn the target's lower spine onto the source's trunk line (each leaves the share of the
#: error that the pelvis's and the chest's own parts of the line carry).
SPINE_STEPS = 4
#: The most a clavicle is turned off its source's direction to line the shoulders up as the source's, degrees
#: (the turns the shared rigs need are under 16 degrees; a line turned further is a girdle the rest alignment
#: did not match, left as the transfer gives it).
CLAVICLE_TURN_DEG = 30.0
#: How far (metres) a target's toes may go below the source's sole before they are bent up onto it.
TOE_SLACK_M = 0.005
#: The lift that puts the planted soles on the floor frame by frame is smoothed over this window, seconds.
LIFT_SMOOTH_S = 0.1
#: A planted sole may sink this far below the source's (metres) before the target is lifted off the floors' median.
LIFT_SLACK_M = 0.005
#: A rotation value beyond its limit by more than this (radians) breaks it.
LIMIT_SLACK = 1e-6


@dataclass(frozen=True, eq=False)
class RetargetReport:
    """What a retarget did.

    Attributes:
        mapped: ``(source bone, target bone)`` names, as the files write them.
        unmapped: Target bones with DOFs that follow no source segment (they keep their rest
            pose, or a share of their chain's bend).
        scale: Target leg length over source leg length (each in metres).
        angle_p95_deg: ``{target bone: p95 over frames of the angle between its segment and its
            source segment, degrees}``, for mapped segments of non-zero length.
        slide_source_mm, slide_target_mm: Horizontal travel per planted frame of the source's
            feet and of the target's, over the frames the source has planted, millimetres each in
            its own metres (0 without planted frames).
        frames: Frames written (every frame of the source).
        seconds: Wall time.
        root_motion: Where the target's root motion went: ``"root"`` (its root is its pelvis),
            ``"ground"`` (its ground root carries the path and the heading), ``"hips"`` (its ground root
            stays at rest) or ``"mapped"`` (its ground root follows the source bone the map gives it).
        ground_root: The target's ground root, or None.
        limit_frames: Frames in which some target rotation is beyond the target's limits (as transferred,
            before ``limits`` holds them); 0 for a BVH target (no limits).
        limit_breaks: ``{target bone: frames beyond its limits}``, the bones that break them.
        limits_held: Whether the limits were held (``limits=True``).
    """

    mapped: tuple[tuple[str, str], ...]
    unmapped: tuple[str, ...]
    scale: float
    angle_p95_deg: dict[str, float]
    slide_source_mm: float
    slide_target_mm: float
    frames: int
    seconds: float
    root_motion: str = "root"
    ground_root: str | None = None
    limit_frames: int = 0
    limit_breaks: dict[str, int] = field(default_factory=dict)
    limits_held: bool = False

    def root_motion_line(self) -> str:
        """:attr:`root_motion` in words (:func:`describe_root_motion`)."""
        return describe_root_motion(self.root_motion, self.ground_root)

    def limits_line(self) -> str:
        """The limit breaks in words (:func:`describe_limits`)."""
        return describe_limits(self.limit_frames, len(self.limit_breaks), self.limits_held)


def describe_root_motion(mode: str, ground_root: str | None) -> str:
    """A report's root-motion choice in words (the command's summary line, the viewer's retarget panel)."""
    return {
        "root": "root motion on the root (the pelvis)",
        "ground": f"root motion: path and heading on the ground root {ground_root}",
        "hips": f"root motion on the pelvis ({ground_root} at rest)",
        "mapped": f"root motion: {ground_root} follows the source bone mapped onto it",
    }.get(mode, f"root motion: {mode}")


def describe_limits(frames: int, bones: int, held: bool) -> str:
    """A report's limit breaks in words: frames and bones beyond the target's limits, and whether held."""
    if not frames:
        return "no joint limit broken"
    how = "held (limits on)" if held else "not held (--limits holds them)"
    return f"joint limits broken in {frames} frames by {bones} bones, {how}"


def retarget(
    source_skel: Skeleton,
    source_motion: Motion,
    target_skel: Skeleton,
    bone_map: BoneMap | None = None,
    *,
    feet: bool = True,
    hands: bool = False,
    fps: float | None = None,
    root_motion: str | None = None,
    limits: bool = False,
    target_soles: Mapping[str, float] | None = None,
    target_lowest: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
) -> tuple[Motion, RetargetReport]:
    """The source motion on the target skeleton (the module docstring's steps).

    Args:
        source_skel: The captured skeleton.
        source_motion: Its motion.
        target_skel: The character's skeleton.
        bone_map: Which target segment follows which source segment; default :func:`auto_map`.
        feet: Pin the target's feet on the source's planted spans.
        hands: Solve the target's hands onto the source's hand paths, scaled.
        fps: Frames per second of the motion (default: its own frame time, else 120).
        root_motion: For a target with a ground root: ``"ground"`` (it carries the horizontal path and
            the heading, the pelvis the rest), ``"hips"`` (it stays at rest, the pelvis carries all; a
            pelvis without translation channels cannot, and the ground root carries the path then), or
            None: ``"ground"`` unless the map maps it (then it follows its source bone).
        limits: Hold the target's joint limits (an ASF's); they are counted in the report either way.
        target_soles: ``{"left": y, "right": y}``: the height of each target foot's sole at rest, file
            units (a character's lowest foot vertex, :func:`~ik_viewer.formats.gltf.sole_heights`); its
            foot points' heights above it take the place of their heights above the lowest of them.
            A foot left out, or a rest pose that does not stand, uses its points alone.
        target_lowest: ``(F, n_dofs)`` target poses to ``(F,)`` the height of the lowest point of its feet
            at each (file units; a character's lowest foot vertex,
            :func:`~ik_viewer.formats.gltf.feet_lowest`): the body is lifted to stand it on the floor
            on the source's planted frames (:func:`~ik_viewer.edit.floor.floor_lift`).

    Returns:
        The target's motion (every source frame, numbered as the source's) and a :class:`RetargetReport`.

    Raises:
        BoneNameError: A map naming bones that do not exist, or a target bone mapped twice.
        SettingsError: An unknown ``root_motion``.
        IKViewerError: A source without frames, a skeleton that is not a humanoid (the message names
            the limbs found in each file), or target limbs left unmapped (with the map lines to add).
    """
    t0 = time.perf_counter()
    check_motion(source_motion)
    if root_motion is not None and root_motion not in ROOT_MOTIONS:
        raise SettingsError(f"root_motion must be one of {', '.join(ROOT_MOTIONS)} (or None), got {root_motion!r}")
    rate = check_fps(
        fps if fps is not None else (1.0 / source_motion.frame_time if source_motion.frame_time else 120.0)
    )
    if target_soles is not None and not (
        set(target_soles) <= set(SIDES) and all(np.isfinite(float(v)) for v in target_soles.values())
    ):
        raise SettingsError(f"target_soles must map left and right to finite heights, got {dict(target_soles)!r}")
    check_humanoids(source_skel, target_skel)
    bone_map = bone_map if bone_map is not None else auto_map(source_skel, target_skel)
    pairs = bone_map.resolve(source_skel, target_skel)
    check_needed(source_skel, target_skel, pairs)
    hs, ht = find_humanoid(source_skel), find_humanoid(target_skel)
    mode = _root_mode(root_motion, ht, target_skel, pairs)
    if mode in ("ground", "hips"):
        pairs = [(s, t) for s, t in pairs if t != ht.ground]
    F = len(source_motion)
    mapped = {t for _, t in pairs}
    spread = spread_bones(target_skel, ht.spine, mapped)
    at_rest = _branch_frames(source_skel, target_skel, hs, ht, pairs)
    rotations = target_rotations(source_skel, source_motion.values, target_skel, pairs, spread, at_rest)
    hinge_twists(target_skel, rotations)
    m_s, m_t = metres_per_unit(source_skel), metres_per_unit(target_skel)
    leg_s, leg_t = leg_length(source_skel), leg_length(target_skel)
    scale = (leg_t * m_t) / (leg_s * m_s) if leg_s and leg_t else 1.0
    to_target = m_s * scale / m_t

    def pose(rotations: dict[int, NDArray[np.float64]]) -> NDArray[np.float64]:
        values = local_values(target_skel, rotations, F)
        _follow_translations(source_skel, source_motion.values, target_skel, values, pairs, {0, ht.pelvis}, to_target)
        return values

    s_frames = bone_frames(source_skel, source_motion.values)
    t_frames = bone_frames(target_skel, pose(rotations))  # the transfer's pose, before the trunk is turned
    # (the turns below leave each other's points where they are: the clavicles move with the chest, the
    # toes are not above the spine)
    trunk = _Trunk(s_frames.start_world, t_frames.start_world, hs, ht)
    _spine_line(trunk, rotations)
    _shoulders(trunk, rotations)
    _level_toes(target_skel, t_frames, rotations, ht, mapped)
    if mode == "ground" and ht.ground is not None:
        rotations[ht.ground] = _heading(target_skel, ht, rotations[ht.pelvis])
    values = pose(rotations)
    limit_frames, limit_breaks = _limit_breaks(target_skel, values)
    if limits:
        _hold_limits(target_skel, values)

    # the pelvis's path scaled by the legs' ratio, in each skeleton's metres
    pelvis = s_frames.start_world[:, hs.pelvis] * to_target  # target units
    ground = None
    if mode == "mapped" and ht.ground is not None:
        ground = s_frames.start_world[:, dict((t, s) for s, t in pairs)[ht.ground]] * to_target
    mode = _place(target_skel, values, ht, mode, pelvis, ground)

    # the height: the target's planted soles where the source's stand
    s_points, t_points = _foot_pairs(source_skel, target_skel, hs, ht)
    contacts = detect_contacts(source_skel, source_motion, s_points, fps=rate)
    planted = _planted_frames(contacts, F)
    s_sole = _sole(source_skel, source_motion.values, hs) * m_s
    t_sole = _sole(target_skel, values, ht, target_soles) * m_t
    lift = _lift(s_sole, t_sole, planted, rate) / m_t
    pelvis[:, 1] += lift
    if ground is not None:
        ground[:, 1] += lift
    _place(target_skel, values, ht, mode, pelvis, ground)
    if _toes_over_floor(target_skel, values, ht, s_sole / m_t, TOE_SLACK_M / m_t, target_soles) and limits:
        _hold_limits(target_skel, values)
    motion = Motion(values, source_motion.frame_numbers, source_motion.frame_time)

    if feet and contacts.n_spans:
        ankles = {target_skel.bones[ht.roles[f"{side}_shin"]].name for side in SIDES}
        on_target = _target_contacts(target_skel, motion, contacts, s_points, t_points, scale, ankles)
        cleaned = clean_foot_skate(target_skel, motion, on_target, carry=True)[0]
        if mode == "hips" and ht.ground is not None:  # the carry goes on the pelvis: the ground root stays at rest
            moved = cleaned.values.copy()
            shift = np.zeros((F, 3))
            for axis, column in _translation_columns(target_skel, 0):
                shift[:, axis] = moved[:, column] - values[:, column]
                moved[:, column] = values[:, column]
            _place(target_skel, moved, ht, mode, pelvis + shift, None)
            cleaned = Motion(moved, cleaned.frame_numbers, cleaned.frame_time)
        motion = cleaned
    if target_lowest is not None:
        floor = _floor(s_sole, planted) / m_t
        up = floor_lift(target_lowest(motion.values), planted.any(axis=1), floor, rate, slack=SLACK_M / m_t)
        motion = Motion(_lifted(target_skel, motion.values, ht, mode, up), motion.frame_numbers, motion.frame_time)
    if hands:
        motion = _hold_hands(source_skel, source_motion, target_skel, motion, scale, m_s, m_t)

    report = RetargetReport(
        mapped=tuple((source_skel.bones[s].name, target_skel.bones[t].name) for s, t in pairs),
        unmapped=tuple(b.name for b in target_skel.bones if b.dofs and not b.helper and b.index not in mapped),
        scale=scale,
        angle_p95_deg=_angles_p95(source_skel, source_motion, target_skel, motion, pairs),
        slide_source_mm=_slide_mm(source_skel, source_motion.values, s_points, contacts, m_s),
        slide_target_mm=_slide_mm(target_skel, motion.values, t_points, contacts, m_t, s_points),
        frames=F,
        seconds=time.perf_counter() - t0,
        root_motion=mode,
        ground_root=target_skel.bones[ht.ground].name if ht.ground is not None else None,
        limit_frames=limit_frames,
        limit_breaks=limit_breaks,
        limits_held=limits,
    )
    return motion, report


class _Trunk(NamedTuple):
    """What the trunk's alignments read: ``(F, n_bones, 3)`` the bones' starts, the source's and the target's
    (in the transfer's pose), and each rig's humanoid roles."""

    source_starts: NDArray[np.float64]
    target_starts: NDArray[np.float64]
    hs: Humanoid
    ht: Humanoid


def _spine_line(trunk: _Trunk, rotations: dict[int, NDArray[np.float64]]) -> None:
    """The target's spine below its chest turned so that its trunk line, from the pelvis to the neck's
    base, points as the source's (``source_starts``, ``target_starts``: ``(F, n_bones, 3)`` the bones' starts,
    the target's in the transfer's pose): spines of other shapes (DAZ's hip bone reaching a fifth of the
    way up the back, Mixamo's short one) bend differently bone for bone but keep the trunk's line.

    The lower spine turns by ``D`` about its first bone's start, the chest keeping its own turn, so the line
    is ``p + D·c + n`` (pelvis to that start, that start to the chest's, the chest's to the neck's: ``n``
    turns with ``D`` too where the chest follows no source bone); ``D`` is found in
    :data:`SPINE_STEPS` smallest turns of that line onto the source's."""
    source_starts, target_starts, hs, ht = trunk
    s_neck, t_neck = hs.roles.get("neck"), ht.roles.get("neck")
    lower = [b for b in ht.spine[:-1] if b in rotations]
    if s_neck is None or t_neck is None or not hs.spine or not lower:
        return
    want = unit(source_starts[:, s_neck] - source_starts[:, hs.pelvis])
    chest = ht.spine[-1]
    pivot = target_starts[:, lower[0]]
    p = pivot - target_starts[:, ht.pelvis]
    c = target_starts[:, chest] - pivot
    n = target_starts[:, t_neck] - target_starts[:, chest]
    if chest not in rotations:
        c, n = c + n, np.zeros_like(n)
    D = np.broadcast_to(np.eye(3), (len(want), 3, 3)).copy()
    for _ in range(SPINE_STEPS):
        line = p + np.einsum("fij,fj->fi", D, c) + n
        D = smallest_rotation(unit(line), want) @ D
    for b in lower:
        rotations[b] = D @ rotations[b]


def _shoulders(trunk: _Trunk, rotations: dict[int, NDArray[np.float64]]) -> None:
    """The target's clavicles turned so that its shoulder line (from the left upper arm's start to the right
    one's) points as the source's: a Bandai clavicle starts 5 cm out and is 5 cm long, a CMU one starts at
    the centre and is 17 cm long, so the transfer, turning them alike, tilts the CMU rig's line about twice
    as much in a shrug (Bandai's dance onto CMU-type rigs was 9.4-12.5 degrees off). The girdle turn is
    the smallest rotation of the target's line onto the source's, about the chest's centre (the midpoint of
    the clavicles' starts); each shoulder goes where that turn puts it as seen from the centre, so the
    correction is the line's alone, split between the two sides, and a rig keeps its own shoulders' height
    and depth (turning each shoulder onto its source's direction from the centre carried the rigs'
    proportions: a constant 19 degrees on a Bandai clavicle under a CMU ASF). A clavicle starting ``o``
    from the centre, of length ``L``, reaches the direction ``u`` at ``λu`` with ``|λu − o| = L``; the turn
    is at most :data:`CLAVICLE_TURN_DEG`. ``target_starts``: the bones' starts in the transfer's pose (a
    turn of the spine below the chest moves the chest's points together, so their differences hold)."""
    source_starts, target_starts, hs, ht = trunk
    chest = ht.spine[-1] if ht.spine else None
    roles = ("left_clavicle", "right_clavicle", "left_upper_arm", "right_upper_arm")
    if chest is None or chest not in rotations or not all(r in hs.roles and r in ht.roles for r in roles):
        return

    def line(starts: NDArray[np.float64], h: Humanoid) -> NDArray[np.float64]:
        return starts[:, h.roles["right_upper_arm"]] - starts[:, h.roles["left_upper_arm"]]

    t_centre = 0.5 * (target_starts[:, ht.roles["left_clavicle"]] + target_starts[:, ht.roles["right_clavicle"]])
    girdle = smallest_rotation(unit(line(target_starts, ht)), unit(line(source_starts, hs)))  # (F, 3, 3)
    for side in SIDES:
        clavicle, arm = ht.roles[f"{side}_clavicle"], ht.roles[f"{side}_upper_arm"]
        if clavicle not in rotations:
            continue
        u = unit(np.einsum("fij,fj->fi", girdle, target_starts[:, arm] - t_centre))
        seg = target_starts[:, arm] - target_starts[:, clavicle]
        length = np.linalg.norm(seg, axis=1)
        if not length.min() > 0:
            continue
        o = target_starts[:, clavicle] - t_centre  # (F, 3)
        uo = np.einsum("fi,fi->f", u, o)
        lam = uo + np.sqrt(np.maximum(uo * uo - np.einsum("fi,fi->f", o, o) + length * length, 0.0))
        want = unit(lam[:, None] * u - o)
        now = unit(seg)
        axis = np.cross(now, want)
        turn = np.arctan2(np.linalg.norm(axis, axis=1), np.einsum("fi,fi->f", now, want))
        capped = np.minimum(turn, np.radians(CLAVICLE_TURN_DEG))
        rotations[clavicle] = _axis_angle(unit(axis), capped) @ rotations[clavicle]


def _level_toes(
    target: Skeleton,
    fr: BoneFrames,
    rotations: dict[int, NDArray[np.float64]],
    ht: Humanoid,
    mapped: set[int],
) -> None:
    """A target's toes that follow no source toes (a source without toe joints, or with toes of no length,
    as Bandai's are) keep their rest under the foot, so a foot pitched down on tiptoe would stand on their
    tips, a toe's length below the ball: such toes are turned up about their joint where they point
    below the level, as toes bend on the floor. ``fr``: the target's frames in the transfer's pose."""
    toes = [ht.roles[f"{side}_toes"] for side in SIDES if f"{side}_toes" in ht.roles]
    toes = [t for t in toes if t not in mapped]
    if not toes:
        return
    up = np.array([0.0, 1.0, 0.0])
    for toe in toes:
        tip = max(target.subtree(toe), key=lambda b: float(np.linalg.norm(fr.end_world[0, b] - fr.start_world[0, toe])))
        v = fr.end_world[:, tip] - fr.start_world[:, toe]
        length = np.maximum(np.linalg.norm(v, axis=1), 1e-300)
        down = v[:, 1] < 0.0
        if not down.any():
            continue
        G = fr.G_world_bone[:, toe].copy()
        angle = -np.arcsin(np.clip(v[down, 1] / length[down], -1.0, 1.0))
        G[down] = _axis_angle(unit(np.cross(v[down], up)), angle) @ G[down]
        rotations[toe] = G


def _root_mode(root_motion: str | None, ht: Humanoid, target: Skeleton, pairs: list[tuple[int, int]]) -> str:
    """The report's ``root_motion``: what the target's ground root (if any) carries."""
    if ht.ground is None:
        return "root"
    if root_motion is None:
        return "mapped" if any(t == ht.ground for _, t in pairs) else "ground"
    if root_motion == "hips" and len(_translation_columns(target, ht.pelvis)) < 3:
        return "ground"  # a pelvis without translation channels cannot carry the path
    return root_motion


def _branch_frames(
    source: Skeleton, target: Skeleton, hs: Humanoid, ht: Humanoid, pairs: list[tuple[int, int]]
) -> dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """``{target bone: (source rest frame, target rest frame)}`` of the mapped pelvis (across: the hip line,
    up: to the neck's base) and chest (across: the shoulder line, up: to the neck's base), where both
    skeletons give both directions and the two bones are mapped onto each other."""
    rest_s = bone_frames(source, np.zeros(source.n_dofs)).start_world
    rest_t = bone_frames(target, np.zeros(target.n_dofs)).start_world
    onto = {t: s for s, t in pairs}
    out = {}
    for h_role, across in (("pelvis", "thigh"), ("chest", "upper_arm")):
        s_bone = hs.pelvis if h_role == "pelvis" else (hs.spine[-1] if hs.spine else None)
        t_bone = ht.pelvis if h_role == "pelvis" else (ht.spine[-1] if ht.spine else None)
        if s_bone is None or t_bone is None or onto.get(t_bone) != s_bone:
            continue
        frames = []
        for h, rest, bone in ((hs, rest_s, s_bone), (ht, rest_t, t_bone)):
            line = _across(h, rest, across)
            top = h.roles.get("neck", h.roles.get("head"))
            if line is None or top is None:
                break
            frame = two_direction_frame(line, rest[top] - rest[_below(source if h is hs else target, rest, bone, top)])
            if frame is None:
                break
            frames.append(frame)
        if len(frames) == 2:
            out[t_bone] = (frames[0], frames[1])
    return out


def _below(skel: Skeleton, rest: NDArray[np.float64], bone: int, top: int) -> int:
    """``bone``, or the nearest bone below it whose start is apart from ``top``'s (CMU's chest joint is
    where its neck starts, so its up is the spine's segment below it)."""
    size = max(float(np.ptp(rest, axis=0).max()), 1e-300)
    while np.linalg.norm(rest[top] - rest[bone]) < 1e-6 * size and skel.bones[bone].parent >= 0:
        bone = skel.bones[bone].parent
    return bone


def _across(h: Humanoid, rest: NDArray[np.float64], part: str) -> NDArray[np.float64] | None:
    """The rest line from the left ``part``'s start to the right one's; for the upper arms, the clavicles'
    starts where they are apart (a rig whose clavicles turn at rest, as Bandai's do, would tilt the line
    through the upper arms), else None without both."""
    left, right = h.roles.get(f"left_{part}"), h.roles.get(f"right_{part}")
    if left is None or right is None:
        return None
    line = rest[right] - rest[left]
    cl, cr = h.roles.get("left_clavicle"), h.roles.get("right_clavicle")
    if part == "upper_arm" and cl is not None and cr is not None:
        inner = rest[cr] - rest[cl]
        if np.linalg.norm(inner) > 0.25 * np.linalg.norm(line):
            return inner
    return line


def _heading(target: Skeleton, ht: Humanoid, pelvis_world: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F, 3, 3)``: the ground root's world rotation, a turn about +Y by the pelvis's heading (its
    forward, up × the hip line, on the floor) from the target's rest heading (+Z where the rest pose
    does not say)."""
    rest = bone_frames(target, np.zeros(target.n_dofs))
    left, right = ht.roles["left_thigh"], ht.roles["right_thigh"]
    across0 = rest.start_world[right] - rest.start_world[left]
    up = np.array([0.0, 1.0, 0.0])
    fwd0 = np.cross(up, across0)
    fwd0[1] = 0.0
    fwd0 = fwd0 / np.linalg.norm(fwd0) if np.linalg.norm(fwd0) > 0.5 * np.linalg.norm(across0) else np.eye(3)[2]
    across = pelvis_world @ (rest.G_world_bone[ht.pelvis].T @ across0)  # (F, 3)
    fwd = np.cross(up, across)
    yaw = np.arctan2(fwd[:, 0], fwd[:, 2]) - np.arctan2(fwd0[0], fwd0[2])
    c, s = np.cos(yaw), np.sin(yaw)
    H = np.zeros((len(yaw), 3, 3))
    H[:, 0, 0], H[:, 0, 2], H[:, 1, 1], H[:, 2, 0], H[:, 2, 2] = c, s, 1.0, -s, c
    return H


def _translation_columns(skel: Skeleton, bone: int) -> list[tuple[int, int]]:
    """``(axis, value column)`` of a bone's translation DOFs."""
    b = skel.bones[bone]
    return [(TRANSLATION_DOFS.index(d), b.dof_start + k) for k, d in enumerate(b.dofs) if d in TRANSLATION_DOFS]


def _place(
    skel: Skeleton,
    values: NDArray[np.float64],
    h: Humanoid,
    mode: str,
    pelvis: NDArray[np.float64],
    ground: NDArray[np.float64] | None,
) -> str:
    """Set the translations that put the pelvis's start at ``pelvis`` (``(F, 3)`` world, file units): the
    root's (``"root"``), or the ground root's (under the pelvis on the rest floor, ``"ground"``; at
    ``ground``, ``"mapped"``; at rest, ``"hips"``) and then the pelvis's own. Returns the mode used (a
    pelvis without its own translation channels leaves the path to the ground root: ``"ground"``)."""
    root_cols = _translation_columns(skel, 0)
    if mode == "root" or h.ground is None:
        for axis, column in root_cols:
            values[:, column] = pelvis[:, axis] - skel.root_position[axis]
        return "root"
    own = _translation_columns(skel, h.pelvis)
    if len(own) < 3 and mode == "hips":
        mode = "ground"
    if mode == "ground":
        spot = pelvis.copy()
        spot[:, 1] = skel.root_position[1]
    elif mode == "mapped" and ground is not None:
        spot = ground
    else:
        spot = np.broadcast_to(skel.root_position, pelvis.shape)
    for axis, column in root_cols:
        values[:, column] = spot[:, axis] - skel.root_position[axis]
    for _, column in own:
        values[:, column] = 0.0
    fr = bone_frames(skel, values)
    gap = pelvis - fr.start_world[:, h.pelvis]
    if len(own) == 3:
        b = skel.bones[h.pelvis]
        local = np.einsum("fji,fj->fi", fr.G_world_bone[:, b.parent] @ b.C_world_axis, gap)
        for axis, column in own:
            values[:, column] = local[:, axis]
    else:  # the ground root carries it
        for axis, column in root_cols:
            values[:, column] += gap[:, axis]
    return mode


def _lifted(
    skel: Skeleton, values: NDArray[np.float64], h: Humanoid, mode: str, lift: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``values`` with the whole body raised by ``lift`` (``(F,)`` file units): the pelvis (and a mapped ground
    root) placed that much higher by :func:`_place`, every rotation kept."""
    out = values.copy()
    starts = bone_frames(skel, values).start_world
    up = np.outer(lift, [0.0, 1.0, 0.0])
    ground = starts[:, h.ground] + up if mode == "mapped" and h.ground is not None else None
    _place(skel, out, h, mode, starts[:, h.pelvis] + up, ground)
    return out


def _follow_translations(
    source: Skeleton,
    source_values: NDArray[np.float64],
    target: Skeleton,
    values: NDArray[np.float64],
    pairs: list[tuple[int, int]],
    skip: set[int],
    to_target: float,
) -> None:
    """A mapped target bone's translation DOFs (a BVH joint with position channels, as every Bandai joint
    has) take its source bone's of the same tokens, scaled to the target's size; the root's and the
    pelvis's (``skip``) are set by the path instead."""
    for s, t in pairs:
        if t in skip:
            continue
        src = {d: source.bones[s].dof_start + k for k, d in enumerate(source.bones[s].dofs) if d in TRANSLATION_DOFS}
        for d, column in ((d, target.bones[t].dof_start + k) for k, d in enumerate(target.bones[t].dofs)):
            if d in src:
                values[:, column] = source_values[:, src[d]] * to_target


def _limit_breaks(skel: Skeleton, values: NDArray[np.float64]) -> tuple[int, dict[str, int]]:
    """``(frames with a break, {bone: frames it breaks})``: rotation values beyond the skeleton's limits."""
    rot = skel.rotation_mask()
    lo, hi = skel.lower_limits(), skel.upper_limits()
    out = (values < lo - LIMIT_SLACK) | (values > hi + LIMIT_SLACK)
    out[:, ~rot] = False
    per_bone = {}
    for b in skel.bones:
        if b.dofs:
            n = int(out[:, b.dof_slice].any(axis=1).sum())
            if n:
                per_bone[b.name] = n
    return int(out.any(axis=1).sum()), per_bone


def _hold_limits(skel: Skeleton, values: NDArray[np.float64]) -> None:
    """Rotation values clipped to the skeleton's limits (an ASF's; a BVH has none)."""
    rot = skel.rotation_mask()
    lo, hi = skel.lower_limits(), skel.upper_limits()
    values[:, rot] = np.clip(values[:, rot], lo[rot], hi[rot])


def _foot_pairs(source: Skeleton, target: Skeleton, hs: Humanoid, ht: Humanoid) -> tuple[list[str], list[str]]:
    """The points pinned (bone names whose ends they are) of the source and of the target, one pair a line:
    the balls and toe tips (foot and toes ends) where both have toes; the target's toe tips on the source's
    feet's ends where only the target has toes (a foot without toes ends at its tip); where the target has no
    toes, the feet's ends and the ankles (the shins' ends), so that its foot is held at both ends."""
    s_out, t_out = [], []
    for side in SIDES:
        s_toes, t_toes = hs.roles.get(f"{side}_toes"), ht.roles.get(f"{side}_toes")
        if s_toes is not None and t_toes is not None:
            parts = [("foot", "foot"), ("toes", "toes")]
        elif t_toes is not None:  # the source's foot ends at its toe tip: the target's toe tip takes it
            parts = [("foot", "toes")]
        else:
            parts = [("foot", "foot"), ("shin", "shin")]
        for sp, tp in parts:
            s, t = hs.roles.get(f"{side}_{sp}"), ht.roles.get(f"{side}_{tp}")
            if s is not None and t is not None:
                s_out.append(source.bones[s].name)
                t_out.append(target.bones[t].name)
    return s_out, t_out


def _foot_points(
    skel: Skeleton, h: Humanoid, side: str, soles: Mapping[str, float] | None = None
) -> tuple[list[int], NDArray[np.float64]]:
    """A foot's points (bones whose ends they are: the shin's, the ankle; the foot's and every bone's below
    it) and each one's height above the lowest of them (or above the foot's sole in ``soles``: a mesh's)
    in the rest pose where that pose stands (:data:`STANDING_DEG`), else 0, file units."""
    rest = bone_frames(skel, np.zeros(skel.n_dofs))
    foot = h.roles.get(f"{side}_foot")
    bones = [h.roles[f"{side}_shin"]] + ([] if foot is None else skel.subtree(foot))
    shin = rest.end_world[bones[0]] - rest.start_world[bones[0]]
    y0 = rest.end_world[bones, 1]
    stands = -shin[1] >= np.cos(np.radians(STANDING_DEG)) * np.linalg.norm(shin)
    floor = soles[side] if soles is not None and side in soles else y0.min()
    return bones, (y0 - floor) if stands else np.zeros(len(bones))


def _sole(
    skel: Skeleton, values: NDArray[np.float64], h: Humanoid, soles: Mapping[str, float] | None = None
) -> NDArray[np.float64]:
    """``(F, 2)`` each foot's sole height, file units: the lowest of its points (:func:`_foot_points`: the
    ankle and the ends of the foot's bones, End Sites too), each less its height at rest."""
    out = []
    for side in SIDES:
        bones, clearance = _foot_points(skel, h, side, soles)
        out.append((bone_end_points(skel, values, bones)[:, :, 1] - clearance).min(axis=1))
    return np.stack(out, axis=1)


def _toes_over_floor(
    skel: Skeleton,
    values: NDArray[np.float64],
    h: Humanoid,
    wanted: NDArray[np.float64],
    slack: float,
    soles: Mapping[str, float] | None = None,
) -> bool:
    """Where a target's toes would go lower than the source's sole (``wanted``: ``(F, 2)`` file units) by more
    than ``slack`` (a source without toes pitching its whole foot about its tip, onto a target with long
    toes), the toes are bent up about their joint until their lowest point is there (their values in
    ``values`` set; the bones below them keep their own). Whether any toe was bent."""
    fr = bone_frames(skel, values)
    up = np.array([0.0, 1.0, 0.0])
    bent = False
    for k, side in enumerate(SIDES):
        toe = h.roles.get(f"{side}_toes")
        if toe is None:
            continue
        bones, clearance = _foot_points(skel, h, side, soles)
        mine = [r for r, b in enumerate(bones) if b in set(skel.subtree(toe))]
        ends = fr.end_world[:, [bones[r] for r in mine]]  # (F, k, 3)
        low = np.argmin(ends[:, :, 1] - clearance[mine], axis=1)
        frames = np.arange(len(values))
        deficit = wanted[:, k] - (ends[frames, low, 1] - clearance[mine][low])
        need = deficit > slack
        if not need.any():
            continue
        v = ends[frames, low] - fr.start_world[:, toe]  # the toe joint to its lowest point
        length = np.maximum(np.linalg.norm(v, axis=1), 1e-300)
        lift = np.arcsin(np.clip((v[:, 1] + deficit) / length, -1.0, 1.0)) - np.arcsin(np.clip(v[:, 1] / length, -1, 1))
        axis = unit(np.cross(v, up))
        b = skel.bones[toe]
        columns = [b.dof_start + j for j, d in enumerate(b.dofs) if d in ROTATION_DOFS]
        if not columns:
            continue
        G = fr.G_world_bone[:, toe].copy()  # every frame, so that the angles stay continuous
        G[need] = _axis_angle(axis[need], lift[need]) @ G[need]
        values[:, columns] = bone_angles(skel, toe, fr.G_world_bone[:, b.parent], G)
        bent = True
    return bent


def _axis_angle(axis: NDArray[np.float64], angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n, 3, 3)``: turns by ``angle`` (radians) about unit ``axis`` (``(n, 3)``)."""
    K = np.zeros((len(axis), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
    a = angle[:, None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def _target_contacts(
    target: Skeleton,
    motion: Motion,
    contacts: Contacts,
    s_points: list[str],
    t_points: list[str],
    scale: float,
    ankles: set[str],
    speed: float = CleanFeet.speed,
) -> Contacts:
    """The source's planted spans on the target's points (``t_points[i]`` takes ``s_points[i]``'s), each cut
    where the target's own point moves faster than ``speed`` (m/s, scaled by the legs' ratio) along the ground
    in the transferred motion: a target whose foot rolls about its toe tip while the source's ball is still
    planted stands on its toe tip then, not on a ball that moves (spans then under the detector's shortest
    dropped). An ankle (of ``ankles``: a foot without toes is held at its end and its ankle) holds only from the
    heel strike until its foot's end comes down, never after (the foot rolls off its end)."""
    _, moving = contact_signals(target, motion, t_points, contacts.fps, contacts.up)
    min_frames = max(2, round(MIN_SPAN_SECONDS * contacts.fps))
    planted = np.zeros((contacts.n_frames, len(t_points)), dtype=bool)
    for r, s in enumerate(s_points):
        for a, b in contacts.spans[s]:
            planted[a : b + 1, r] = True
    planted &= moving < speed * scale
    for r, t in enumerate(t_points):  # an ankle holds from the heel strike until its foot's end comes down
        if t not in ankles:
            continue
        below = [k for k, u in enumerate(t_points) if target.index(t) in target.ancestors(target.index(u))]
        if not below:
            continue
        tip = below[0]
        for a, b in runs_of(planted[:, r] | planted[:, tip]):
            down = np.flatnonzero(planted[a : b + 1, tip])
            if down.size:
                planted[a + down[0] : b + 1, r] = False
    pins = {t: planted_spans(planted[:, r], min_frames) for r, t in enumerate(t_points)}
    return Contacts(tuple(pins), pins, contacts.n_frames, contacts.fps, contacts.up)


def _planted_frames(contacts: Contacts, n_frames: int) -> NDArray[np.bool_]:
    """``(F, 2)``: frames in which some point of each foot (the contacts' points, left ones first) is planted."""
    out = np.zeros((n_frames, 2), dtype=bool)
    half = len(contacts.points) // 2
    for k, p in enumerate(contacts.points):
        for a, b in contacts.spans[p]:
            out[a : b + 1, 0 if k < half else 1] = True
    return out


def _lift(
    s_sole: NDArray[np.float64], t_sole: NDArray[np.float64], planted: NDArray[np.bool_], fps: float
) -> NDArray[np.float64]:
    """``(F,)``: how far to raise the target (metres) so that its planted soles stand where the source's do
    (``s_sole``, ``t_sole``: ``(F, 2)`` metres; ``planted``: ``(F, 2)``, the source's planted feet).

    The floors' difference (:func:`_floor`: the medians over the planted frames) sets it, but the pelvis's
    path is scaled by the legs' ratio, which holds a straight leg's height: a bent knee lowers a rig with
    a longer shin for its thigh further (CMU's thigh is 0.74 of its shin, Bandai's 0.95: Bandai's dance
    sank CMU feet 3-4 cm in its squats). So where a planted sole would sink more than :data:`LIFT_SLACK_M`
    below the source's, the target is raised by the rest: the gap on each frame is the larger of the
    planted feet's (neither sinks), where none is planted but the source's lower sole is within
    :attr:`CleanFeet.height` of its floor that foot's, run linearly between such frames and smoothed over
    :data:`LIFT_SMOOTH_S`. It only raises, and only past the slack: the pelvis moving under a held foot
    bends its knee (a lift that followed every frame's gap bent CMU 12_01's legs onto CMU 94_01 7 degrees)."""
    n = len(s_sole)
    base = _floor(s_sole, planted) - _floor(t_sole, planted)
    lower = np.argmin(s_sole, axis=1)
    frames = np.arange(n)
    near = s_sole[frames, lower] - _floor(s_sole, planted) < CleanFeet.height  # standing, slow or not
    have = planted.any(axis=1) | near
    if not have.any():
        return np.full(n, base)
    gap = np.where(planted, s_sole - t_sole, -np.inf).max(axis=1)
    gap = np.where(planted.any(axis=1), gap, (s_sole - t_sole)[frames, lower])
    lift = np.interp(np.arange(n), np.flatnonzero(have), gap[have])
    half = max(int(round(0.5 * LIFT_SMOOTH_S * fps)), 0)
    if half and n > 1:
        lift = held_convolution(lift, np.full(2 * half + 1, 1.0 / (2 * half + 1)))
    return base + np.maximum(lift - base - LIFT_SLACK_M, 0.0)


def _floor(sole: NDArray[np.float64], planted: NDArray[np.bool_]) -> float:
    """The median sole height over the planted frames (without any, the 5th percentile of every frame)."""
    return float(np.median(sole[planted])) if planted.any() else float(np.percentile(sole, 5.0))


def _hold_hands(
    source: Skeleton, source_motion: Motion, target: Skeleton, motion: Motion, scale: float, m_s: float, m_t: float
) -> Motion:
    """The target's hands solved onto the source's hand paths, scaled about the root."""
    hs, ht = find_humanoid(source), find_humanoid(target)
    values = motion.values.copy()
    root_s = bone_end_points(source, source_motion.values, [0])[:, 0]
    root_t = bone_end_points(target, values, [0])[:, 0]
    for side in SIDES:
        s_hand, t_hand = hs.roles.get(f"{side}_hand"), ht.roles.get(f"{side}_hand")
        start = ht.roles.get(f"{side}_clavicle", ht.roles.get(f"{side}_upper_arm"))
        if s_hand is None or t_hand is None or start is None:
            continue
        path = bone_end_points(source, source_motion.values, [s_hand])[:, 0]
        goal = root_t + (path - root_s) * m_s * scale / m_t
        settings = IKSettings(epsilon=1e-4 / m_t, max_iterations=30, restarts=0, limit_bias=0.0)
        name = target.bones[t_hand].name
        values = solve_ik_lanes(target, values, {name: goal}, start=target.bones[start].name, settings=settings).values
    return Motion(values, motion.frame_numbers, motion.frame_time)


def _angles_p95(
    source: Skeleton, source_motion: Motion, target: Skeleton, motion: Motion, pairs: list[tuple[int, int]]
) -> dict[str, float]:
    fs = bone_frames(source, source_motion.values)
    ft = bone_frames(target, motion.values)
    ds = unit(segment_vectors(source, fs.end_world, fs.start_world))
    dt = unit(segment_vectors(target, ft.end_world, ft.start_world))
    out = {}
    for si, ti in pairs:
        if si == 0 or source.bones[si].length <= 1e-12 or target.bones[ti].length <= 1e-12:
            continue
        cos = np.clip(np.einsum("fi,fi->f", ds[:, si], dt[:, ti]), -1.0, 1.0)
        out[target.bones[ti].name] = float(np.degrees(np.percentile(np.arccos(cos), 95)))
    return out


def _slide_mm(
    skel: Skeleton,
    values: NDArray[np.float64],
    points: list[str],
    contacts: Contacts | None,
    metres: float,
    spans_of: list[str] | None = None,
) -> float:
    """Horizontal travel per planted frame over the source's spans (``spans_of``: the source point
    whose spans each of ``points`` takes), millimetres."""
    if contacts is None or not points:
        return 0.0
    pos = bone_end_points(skel, values, [skel.index(p) for p in points])
    travel, frames = 0.0, 0
    for r, p in enumerate(spans_of or points):
        for a, b in contacts.spans[p]:
            step = np.diff(pos[a : b + 1, r][:, [0, 2]], axis=0)
            travel += float(np.sqrt((step * step).sum(axis=1)).sum())
            frames += b - a + 1
    return 1000.0 * metres * travel / frames if frames else 0.0
