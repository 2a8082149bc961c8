"""Retargeting: a captured motion put on another character's skeleton, its feet kept planted.

:func:`retarget` runs the steps:

1. the bone map (:mod:`~ik_viewer.edit.retarget.bonemap`: a :class:`BoneMap` given or loaded, or
   :func:`auto_map` of two humanoids), checked against both skeletons;
2. the pose transfer (:mod:`~ik_viewer.edit.retarget.transfer`): each mapped target segment
   turned as its source segment turns, the rest poses aligned, the target's spine bones between
   its mapped ends taking a share of the bend; the root's rotation copied;
3. the root's path scaled by the ratio of the legs' lengths (thigh plus shin, each skeleton in its
   own metres), and its height set so that the target's feet stand where the source's stand;
4. with ``feet``, the source's planted spans (:func:`~ik_viewer.edit.detect_contacts` on the
   source) pinned on the target's balls and toe tips by :func:`~ik_viewer.edit.clean_foot_skate`,
   so the change of size adds no slide; with ``hands``, the hands solved onto the source's hand
   paths, scaled about the root.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.contacts import Contacts, check_fps, check_motion, detect_contacts
from ik_viewer.edit.feet import clean_foot_skate
from ik_viewer.edit.feet.solve import root_translation_columns
from ik_viewer.ik import IKSettings, solve_ik_lanes
from ik_viewer.model.fk import bone_end_points, bone_frames
from ik_viewer.model.humanoid import SIDES, find_humanoid, leg_length, metres_per_unit_of
from ik_viewer.model.skeleton import Motion, Skeleton

from .bonemap import NEEDED_PARTS, BoneMap, auto_map, check_needed
from .transfer import local_values, segment_vectors, spread_bones, target_rotations, unit

__all__ = ["NEEDED_PARTS", "BoneMap", "RetargetReport", "auto_map", "retarget"]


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
    """

    mapped: tuple[tuple[str, str], ...]
    unmapped: tuple[str, ...]
    scale: float
    angle_p95_deg: dict[str, float]
    slide_source_mm: float
    slide_target_mm: float
    frames: int
    seconds: float


def retarget(
    source_skel: Skeleton,
    source_motion: Motion,
    target_skel: Skeleton,
    bone_map: BoneMap | None = None,
    *,
    feet: bool = True,
    hands: bool = False,
    fps: float | None = None,
) -> tuple[Motion, RetargetReport]:
    """The source motion on the target skeleton (the module docstring's steps).

    Args:
        source_skel, source_motion: The captured skeleton and motion.
        target_skel: The character's skeleton.
        bone_map: Which target segment follows which source segment; default :func:`auto_map`.
        feet: Pin the target's feet on the source's planted spans.
        hands: Solve the target's hands onto the source's hand paths, scaled.
        fps: Frames per second of the motion (default: its own frame time, else 120).

    Returns:
        The target's motion (every source frame, numbered as the source's) and a :class:`RetargetReport`.

    Raises:
        BoneNameError: A map naming bones that do not exist, or a target bone mapped twice.
        IKViewerError: A source without frames, a target without legs, or target limbs left unmapped
            (the message lists them and the map lines to add).
    """
    t0 = time.perf_counter()
    check_motion(source_motion)
    rate = check_fps(
        fps if fps is not None else (1.0 / source_motion.frame_time if source_motion.frame_time else 120.0)
    )
    bone_map = bone_map if bone_map is not None else auto_map(source_skel, target_skel)
    pairs = bone_map.resolve(source_skel, target_skel)
    check_needed(source_skel, target_skel, pairs)
    F = len(source_motion)
    mapped = {t for _, t in pairs}
    ht = find_humanoid(target_skel)
    spread = spread_bones(target_skel, ht.spine, mapped)
    rotations = target_rotations(source_skel, source_motion.values, target_skel, pairs, spread)
    values = local_values(target_skel, rotations, F)

    # the root: its path scaled by the legs' ratio, in each skeleton's metres
    m_s, m_t = metres_per_unit_of(source_skel), metres_per_unit_of(target_skel)
    leg_s, leg_t = leg_length(source_skel), leg_length(target_skel)
    scale = (leg_t * m_t) / (leg_s * m_s) if leg_s and leg_t else 1.0
    root_s = bone_end_points(source_skel, source_motion.values, [0])[:, 0] * m_s  # metres
    root_t = root_s * scale / m_t - target_skel.root_position
    _set_root(target_skel, values, root_t)
    _hold_limits(target_skel, values)
    # its height: the target's feet stand where the source's stand (their lowest few per cent)
    s_points, t_points = _foot_pairs(source_skel, target_skel)
    if s_points:
        ground_s = _ground(source_skel, source_motion.values, s_points) * m_s * scale
        ground_t = _ground(target_skel, values, t_points) * m_t
        root_t[:, 1] += (ground_s - ground_t) / m_t
        _set_root(target_skel, values, root_t)
    motion = Motion(values, source_motion.frame_numbers, source_motion.frame_time)

    contacts = None
    if s_points:
        contacts = detect_contacts(source_skel, source_motion, s_points, fps=rate)
        if feet and contacts.n_spans:
            on_target = Contacts(
                tuple(t_points), {t: contacts.spans[s] for s, t in zip(s_points, t_points)}, F, rate, contacts.up
            )
            motion = clean_foot_skate(target_skel, motion, on_target)[0]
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
    )
    return motion, report


def _set_root(skel: Skeleton, values: NDArray[np.float64], position: NDArray[np.float64]) -> None:
    """The root's translation DOFs set so that its world position is ``root_position + position``."""
    for axis, column in root_translation_columns(skel):
        values[:, column] = position[:, axis]


def _hold_limits(skel: Skeleton, values: NDArray[np.float64]) -> None:
    """Rotation values clipped to the skeleton's limits (an ASF's; a BVH has none)."""
    rot = skel.rotation_mask()
    lo, hi = skel.lower_limits(), skel.upper_limits()
    values[:, rot] = np.clip(values[:, rot], lo[rot], hi[rot])


def _foot_pairs(source: Skeleton, target: Skeleton) -> tuple[list[str], list[str]]:
    """The balls and toe tips (the ends of the foot and toes bones, as :func:`~ik_viewer.edit.default_points`
    gives them) of the source and of the target, of the roles both have."""
    hs, ht = find_humanoid(source), find_humanoid(target)
    s_out, t_out = [], []
    for part in ("foot", "toes"):
        for side in SIDES:
            s, t = hs.roles.get(f"{side}_{part}"), ht.roles.get(f"{side}_{part}")
            if s is not None and t is not None:
                s_out.append(source.bones[s].name)
                t_out.append(target.bones[t].name)
    return s_out, t_out


def _ground(skel: Skeleton, values: NDArray[np.float64], points: list[str]) -> float:
    """The feet's ground level, file units: the lowest of the points' 5th-percentile heights."""
    y = bone_end_points(skel, values, [skel.index(p) for p in points])[:, :, 1]
    return float(np.percentile(y, 5.0, axis=0).min())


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
