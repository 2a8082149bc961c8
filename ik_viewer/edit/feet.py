"""Foot-skate cleanup: each planted foot point held at one world position per span.

For every span of every point (:mod:`.contacts`) there is a *pin*, the one
world position the point is held at. The point is moved towards it by the
span's weight (1 on the span, fading to 0 over ``blend``
seconds on each side with :func:`~ik_viewer.edit.falloff.span_weights`; the
fades of two spans of one point never overlap). The other points of the same
foot (points whose bones lie on one path, such as ankle, ball and toe) move
with it: the targets of a foot are one rigid move of the original foot
(:func:`foot_targets`), so they never contradict one another, and a foot with
no span near keeps its original position.

All the frames whose weights are not all zero are solved together by
:func:`~ik_viewer.ik.solve_ik_lanes` (the one solver loop over numpy lanes),
each from its original pose, with no pull to mid-range and no re-seeding, so a
frame's solution moves smoothly with its target. The chain runs from the root
to the points: the legs' DOFs, and the root translation when ``root`` is
true; the root rotation is locked. Every other value is copied bit for bit,
and so is every frame outside the spans and their fades.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.ik import REASONS, IKSettings, solve_ik_lanes
from ik_viewer.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Motion, Skeleton

from .contacts import Contacts, check_fps, check_motion, detect_contacts, metres_per_unit_of, point_positions
from .falloff import span_weights

#: Convergence tolerance of the cleanup's solves, metres (converted to file units).
EPSILON_M = 1e-4
#: Solver weight of a point that is a bone's end with a foot point below it (the
#: ankle above the ball): where a rolling foot cannot meet every pin at once, the
#: ball and the toe win.
UPPER_POINT_WEIGHT = 0.1


def cleanup_settings(skel: Skeleton, root: bool) -> IKSettings:
    """The solver settings of a cleanup: ``dls`` without the mid-range pull (a pull
    per frame makes neighbouring frames differ), limits on, :data:`EPSILON_M`."""
    return IKSettings(
        method="dls",
        epsilon=EPSILON_M / metres_per_unit_of(skel),
        max_iterations=12,
        limit_bias=0.0,
        restarts=0,
        root_translation=root,
    )


@dataclass(frozen=True, eq=False)
class CleanupReport:
    """What a cleanup did.

    Attributes:
        contacts: The spans that were pinned.
        slide_before_mm, slide_after_mm: Horizontal travel of the planted points
            between consecutive frames of a span, summed over every point and span,
            per planted frame, millimetres; before and after the cleanup.
        max_drift_mm: The largest distance of a planted point from its pin after
            the cleanup, millimetres (0 without spans).
        changed_frames: Frames in which any value changed.
        max_angle_change_deg: The largest change of one rotation DOF, degrees.
        seconds: Wall time of the cleanup.
    """

    contacts: Contacts
    slide_before_mm: float
    slide_after_mm: float
    max_drift_mm: float
    changed_frames: int
    max_angle_change_deg: float
    seconds: float


def slide_mm(positions: NDArray[np.float64], contacts: Contacts, metres: float, up: str = "y") -> float:
    """Horizontal travel per planted frame, mm (see :attr:`CleanupReport.slide_before_mm`).

    Args:
        positions: ``(n_frames, n_points, 3)`` the points' positions, file units.
        contacts: The spans, points in the order of ``positions``.
        metres: Metres per file unit.
        up: The up axis.
    """
    flat = [i for i in range(3) if i != "xyz".index(up)]
    travel, frames = 0.0, 0
    for r, p in enumerate(contacts.points):
        for first, last in contacts.spans[p]:
            step = np.diff(positions[first : last + 1, r][:, flat], axis=0)
            travel += float(np.sqrt((step * step).sum(axis=1)).sum())
            frames += last - first + 1
    return 1000.0 * metres * travel / frames if frames else 0.0


def _groups(skel: Skeleton, points: tuple[str, ...]) -> list[list[int]]:
    """Points grouped by foot: two points are on one foot when one's bone is an ancestor of the other's."""
    idx = [skel.index(p) for p in points]
    group = list(range(len(points)))
    for a in range(len(points)):
        for b in range(a):
            if idx[b] in skel.ancestors(idx[a]) or idx[a] in skel.ancestors(idx[b]):
                old, new = group[a], group[b]
                group = [new if g == old else g for g in group]
    return [[r for r in range(len(points)) if group[r] == g] for g in sorted(set(group))]


@dataclass(frozen=True)
class FootTargets:
    """The cleanup's targets (see the module docstring).

    Attributes:
        targets: ``(n_frames, k, 3)`` each point's target, file units.
        weights: ``(n_frames, k)`` each point's span weight.
        pins: ``(n_frames, k, 3)`` the pin of the span a frame belongs to (read
            where ``weights > 0``), file units.
    """

    targets: NDArray[np.float64]
    weights: NDArray[np.float64]
    pins: NDArray[np.float64]


def foot_targets(skel: Skeleton, contacts: Contacts, original: NDArray[np.float64], blend_frames: float) -> FootTargets:
    """The cleanup's targets: every point of a foot moves by one displacement per frame.

    A foot's displacement is ``D(t) = Σ_s w_s(t)·(pin_s − p_s(t)) / max(Σ_s w_s(t), 1)``
    over the spans ``s`` of its points (``p_s`` the original position of the span's
    point): a rigid move of the original foot, so its targets never contradict one
    another. A span that starts while other spans of its foot hold is pinned so
    that its move then is theirs, ``p(first) + Σ_s w_s (pin_s − p_s(first)) / Σ_s w_s``
    (so, as long as the original foot slides without turning, they all agree and
    every planted point meets its pin); one that starts alone is pinned at its
    point's mean position over the span.

    Args:
        skel: The skeleton.
        contacts: The spans.
        original: ``(n_frames, k, 3)`` the points' original positions, file units.
        blend_frames: Fade length on each side of a span, frames (fades of two spans
            of one point stop halfway between them).
    """
    F, k = original.shape[0], len(contacts.points)
    weights = np.zeros((F, k))
    pins = np.zeros((F, k, 3))
    targets = original.copy()
    for group in _groups(skel, contacts.points):
        spans = sorted(
            (first, last, r, s) for r in group for s, (first, last) in enumerate(contacts.spans[contacts.points[r]])
        )
        pull = np.zeros((F, 3))  # Σ w_s (pin_s − p_s)
        total = np.zeros(F)  # Σ w_s
        for first, last, r, s in spans:
            own = contacts.spans[contacts.points[r]]
            gap_before = first - own[s - 1][1] if s > 0 else math.inf
            gap_after = own[s + 1][0] - last if s + 1 < len(own) else math.inf
            w = span_weights(F, first, last, min(blend_frames, gap_before / 2), min(blend_frames, gap_after / 2))
            if total[first] > 0.0:
                pin = original[first, r] + pull[first] / total[first]
            else:
                pin = original[first : last + 1, r].mean(axis=0)
            on = w > 0.0
            weights[on, r] = w[on]
            pins[on, r] = pin
            pull += w[:, None] * (pin - original[:, r])
            total += w
        shared = pull / np.maximum(total, 1.0)[:, None]  # the foot's move, (F, 3)
        for r in group:  # a planted point meets its own pin; the others move with the foot
            w = weights[:, r, None]
            targets[:, r] += w * (pins[:, r] - original[:, r]) + (1.0 - w) * shared
    return FootTargets(targets, weights, pins)


def point_weights(skel: Skeleton, points: tuple[str, ...]) -> dict[str, float] | None:
    """:data:`UPPER_POINT_WEIGHT` for each point that is an ancestor of another point, else 1."""
    idx = [skel.index(p) for p in points]
    upper = {p for p, i in zip(points, idx) if any(i != j and i in skel.ancestors(j) for j in idx)}
    return {p: UPPER_POINT_WEIGHT for p in upper} if upper and len(points) > 1 else None


#: Iterations of the first round of :func:`solve_in_rounds`; each later round doubles it.
FIRST_ROUND = 4


def solve_in_rounds(
    skel: Skeleton,
    values: NDArray[np.float64],
    points: tuple[str, ...],
    targets: NDArray[np.float64],
    locked: dict[str, list[str]] | None,
    weights: dict[str, float] | None,
    cfg: IKSettings,
) -> NDArray[np.float64]:
    """:func:`~ik_viewer.ik.solve_ik_lanes` over all frames, then again, from where they
    stopped, over only the frames that ran out of iterations: most frames converge in a
    few iterations, and a batch costs as many iterations as its slowest lane.

    Args:
        values: ``(L, n_dofs)`` start poses.
        targets: ``(L, k, 3)`` the points' targets, file units.
        cfg: Settings; ``max_iterations`` is the budget of a frame over all rounds.

    Returns:
        ``(L, n_dofs)`` the solved poses.
    """
    out = values.copy()
    todo = np.arange(values.shape[0])
    used, budget = 0, FIRST_ROUND
    while todo.size and used < cfg.max_iterations:
        budget = min(budget, cfg.max_iterations - used)
        solved = solve_ik_lanes(
            skel,
            out[todo],
            {p: targets[todo, r] for r, p in enumerate(points)},
            locked=locked,
            weights=weights,
            settings=replace(cfg, max_iterations=budget),
        )
        out[todo] = solved.values
        todo = todo[solved.reason == REASONS.index("max_iterations")]
        used += budget
        budget *= 2
    return out


def clean_foot_skate(
    skel: Skeleton,
    motion: Motion,
    contacts: Contacts | None = None,
    blend: float = 0.1,
    root: bool = True,
    *,
    fps: float = 120.0,
    settings: IKSettings | None = None,
) -> tuple[Motion, CleanupReport]:
    """Pin the planted feet: the cleanup of the module docstring.

    Args:
        skel: The skeleton.
        motion: The motion (not changed).
        contacts: The spans to pin; default :func:`detect_contacts` with its defaults at ``fps``.
        blend: Seconds over which the change fades in before and out after each span.
        root: Let the root translation move too (a leg that cannot reach still can).
        fps: Frames per second, when ``contacts`` is None (otherwise ``contacts.fps``).
        settings: Solver settings; default :func:`cleanup_settings`.

    Returns:
        The cleaned motion (same frame numbers) and a :class:`CleanupReport`.

    Raises:
        SettingsError: A negative or non-finite ``blend``, or a bad ``fps``.
        IKViewerError: A motion without frames, or contacts of another motion.
    """
    t0 = time.perf_counter()
    check_motion(motion)
    if not (math.isfinite(blend) and blend >= 0.0):
        raise SettingsError(f"blend must be a number of seconds >= 0, got {blend}")
    if contacts is None:
        contacts = detect_contacts(skel, motion, fps=check_fps(fps))
    if contacts.n_frames != len(motion):
        raise IKViewerError(f"the contacts are for {contacts.n_frames} frames, the motion has {len(motion)}")
    metres = metres_per_unit_of(skel)
    values0 = motion.values
    before = point_positions(skel, values0, contacts.points)
    goal = foot_targets(skel, contacts, before, blend * contacts.fps)
    lanes = np.flatnonzero(goal.weights.max(axis=1) > 0.0) if goal.weights.size else np.zeros(0, dtype=np.int64)
    values = values0.copy()
    if lanes.size:
        root_bone = skel.bones[0]
        fixed = [d for d in root_bone.dofs if d in ROTATION_DOFS or (not root and d in TRANSLATION_DOFS)]
        cfg = settings if settings is not None else cleanup_settings(skel, root)
        locked = {root_bone.name: fixed} if fixed else None
        weights = point_weights(skel, contacts.points)
        values[lanes] = solve_in_rounds(
            skel, values0[lanes], contacts.points, goal.targets[lanes], locked, weights, cfg
        )
    out = Motion(values, motion.frame_numbers, motion.frame_time)
    after = point_positions(skel, values, contacts.points) if lanes.size else before
    planted = contacts.planted().T  # (F, k)
    drift = np.sqrt(((after - goal.pins) ** 2).sum(axis=2))[planted]
    changed = np.any(values != values0, axis=1)
    rot = skel.rotation_mask()
    report = CleanupReport(
        contacts=contacts,
        slide_before_mm=slide_mm(before, contacts, metres),
        slide_after_mm=slide_mm(after, contacts, metres),
        max_drift_mm=1000.0 * metres * float(drift.max()) if drift.size else 0.0,
        changed_frames=int(changed.sum()),
        max_angle_change_deg=math.degrees(float(np.abs(values - values0)[:, rot].max())) if rot.any() else 0.0,
        seconds=time.perf_counter() - t0,
    )
    return out, report
