"""Foot-skate cleanup: each planted foot point held at one world position per span.

For every span of every point (:mod:`.contacts`) there is a *pin*, the one
world position the point is held at. The points of one foot (points whose
bones lie on one path, such as ankle, ball and toe) move together: in each
frame the foot takes the rigid move (a rotation and a shift) that best fits
its planted points to their pins, weighted by the spans' weights (1 on the
span, fading to 0 over ``blend`` seconds on each side with
:func:`~ik_viewer.edit.falloff.span_weights`; the fades of two spans of one
point never overlap), and each planted point is then pulled the rest of the
way onto its own pin by its weight (:func:`foot_targets`). A foot that turns
or rolls on the floor therefore keeps its shape, its targets do not
contradict one another, and a foot with no span near keeps its original
position.

All the frames whose weights are not all zero are solved together by
:func:`~ik_viewer.ik.solve_ik_lanes` (the one solver loop over numpy lanes),
each from its original pose, with no pull to mid-range and no re-seeding;
the solved change is then low-passed in time and solved a few iterations
more from there (:func:`solve_cleanup`), so that it is a displacement map
that is smooth in time rather than a slightly different compromise in each
frame. The chain runs from the root to the points: the legs' DOFs, and the
root translation when ``root`` is true; the root rotation is locked. Every
other value is copied bit for bit, and so is every frame outside the spans
and their fades.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.ik import IKSettings, solve_ik_lanes
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Motion, Skeleton

from .contacts import Contacts, check_fps, check_motion, detect_contacts, metres_per_unit_of, point_positions
from .falloff import span_weights

#: Convergence tolerance of the cleanup's solves, metres (converted to file units).
EPSILON_M = 1e-4
#: Damping of the cleanup's ``dls`` (``λ = damping·|e|``): ten times the solver's
#: default. Mocap feet often sit at their joint limits; with little damping, the
#: last millimetres of a pin were met by large swings of the root and both legs
#: that differ from frame to frame.
DAMPING = 3.0
#: Solver weight of a point that is a bone's end with a foot point below it (the
#: ankle above the ball): where a rolling foot cannot meet every pin at once, the
#: ball and the toe win.
UPPER_POINT_WEIGHT = 0.1


def cleanup_settings(skel: Skeleton, root: bool, metres: float | None = None) -> IKSettings:
    """The solver settings of a cleanup: ``dls`` without the mid-range pull (a pull
    per frame makes neighbouring frames differ), limits on, :data:`EPSILON_M`,
    :data:`DAMPING` (``metres``: the skeleton's metres per unit, when known)."""
    return IKSettings(
        method="dls",
        epsilon=EPSILON_M / (metres_per_unit_of(skel) if metres is None else metres),
        damping=DAMPING,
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
    step = np.diff(positions[:, :, flat], axis=0)  # (F - 1, k, 2)
    length = np.ascontiguousarray(np.sqrt((step * step).sum(axis=2)).T)  # (k, F - 1): each point's steps
    for r, p in enumerate(contacts.points):
        for first, last in contacts.spans[p]:
            travel += float(length[r, first:last].sum())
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


#: Regularisation of the foot's rigid fit, relative to the foot's size squared: the
#: fit keeps the foot's original orientation about any axis the pins leave free.
FIT_REGULARISATION = 0.01


def foot_moves(
    original: NDArray[np.float64], weights: NDArray[np.float64], pins: NDArray[np.float64], size2: float
) -> NDArray[np.float64]:
    """The foot's rigid move in each frame, applied to its points.

    The move is the weighted fit of the foot's planted points to their pins
    (weights ``w``, the span weights): the rotation ``R`` about their weighted
    centre ``c`` that maximises ``tr(R·(Σ w d bᵀ + ε I))`` (Kabsch, with ``d`` and
    ``b`` the points and pins about their centres ``c`` and ``c*``; ``ε =``
    :data:`FIT_REGULARISATION` ``· size2`` keeps the original orientation about an
    axis the pins leave free, so that the fit is unique and moves smoothly with
    the weights, and is the identity for one planted point), then the shift
    ``min(Σ w, 1)·(c* − c)``. A whole foot that slides, turns or rolls on the
    floor thus keeps its shape: its points' targets never contradict one another.

    Args:
        original: ``(m, g, 3)`` the foot's points, original positions.
        weights: ``(m, g)`` their span weights.
        pins: ``(m, g, 3)`` their pins (read where the weight is not 0).
        size2: The foot's size squared (``Σ |p − mean p|²`` of its points), file units².

    Returns:
        ``(m, g, 3)`` the moved points.
    """
    total = weights.sum(axis=1)
    norm = np.maximum(total, 1e-300)[:, None]
    c = np.einsum("mg,mgi->mi", weights, original) / norm
    c_pin = np.einsum("mg,mgi->mi", weights, pins) / norm
    d = original - c[:, None]
    b = pins - c_pin[:, None]
    H = np.einsum("mg,mgi,mgj->mij", weights, d, b) + FIT_REGULARISATION * size2 * np.eye(3)
    pairs = (total * total - (weights * weights).sum(axis=1)) / 2.0  # Σ_{i<j} w_i w_j
    R = _scaled_rotation(_kabsch(H), np.minimum(pairs, 1.0))
    shift = np.minimum(total, 1.0)[:, None] * (c_pin - c)
    return (c + shift)[:, None] + d @ R.transpose(0, 2, 1)


#: Most Newton iterations of the polar decomposition in :func:`_kabsch`.
POLAR_ITERATIONS = 12


def _kabsch(H: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(m, 3, 3)``: the rotations ``R`` that maximise ``tr(R H)``.

    ``R = Qᵀ`` for the polar decomposition ``H = Q P``, by Newton's iteration
    ``X ← (ζX + (ζX)⁻ᵀ)/2`` with ``ζ = |det X|^(-1/3)`` (the inverse from the
    cofactors, all frames at once: a batched SVD of many 3x3 matrices costs two to
    three times more). A frame with ``det H <= 0`` or that has not converged, and
    every frame of a call with only a few, takes the SVD (with Kabsch's reflection fix).
    """
    R = np.empty_like(H)
    ok = np.linalg.det(H) > 0.0  # Newton's iteration keeps the sign of det X
    if len(H) < 64:  # a few frames: the SVD costs less than the iteration's numpy calls
        ok[:] = False
    X = H[ok]
    x = [[X[:, i, j] for j in range(3)] for i in range(3)]
    for _ in range(POLAR_ITERATIONS):
        cof = [
            [x[(i + 1) % 3][(j + 1) % 3] * x[(i + 2) % 3][(j + 2) % 3]
             - x[(i + 1) % 3][(j + 2) % 3] * x[(i + 2) % 3][(j + 1) % 3] for j in range(3)]
            for i in range(3)
        ]  # fmt: skip
        det = x[0][0] * cof[0][0] + x[0][1] * cof[0][1] + x[0][2] * cof[0][2]
        zeta = det ** (-1.0 / 3.0)
        inv = 1.0 / (zeta * det)
        new = [[0.5 * (zeta * x[i][j] + inv * cof[i][j]) for j in range(3)] for i in range(3)]
        step = max(float(np.abs(new[i][j] - x[i][j]).max(initial=0.0)) for i in range(3) for j in range(3))
        x = new
        if step < 1e-15:
            break
    Q = np.stack([np.stack(row, axis=1) for row in x], axis=1)
    R[ok] = Q.transpose(0, 2, 1)
    err = np.abs(Q @ Q.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2))
    bad = ~ok
    bad[ok] = ~(err < 1e-12)
    if bad.any():
        U, _, Vt = np.linalg.svd(H[bad])
        V = Vt.transpose(0, 2, 1)
        V[:, :, 2] *= np.sign(np.linalg.det(V @ U.transpose(0, 2, 1)))[:, None]
        R[bad] = V @ U.transpose(0, 2, 1)
    return R


def _scaled_rotation(R: NDArray[np.float64], scale: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(m, 3, 3)``: each rotation's angle times its ``scale`` (``(m,)``), about its own axis
    (the rotations turn by less than half a turn)."""
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    sin2 = np.sqrt((w * w).sum(axis=1))  # 2 sin(angle)
    angle = np.arctan2(0.5 * sin2, 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0))
    axis = w / np.maximum(sin2, 1e-300)[:, None]
    a = scale * angle
    K = np.zeros_like(R)
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
    return np.eye(3) + np.sin(a)[:, None, None] * K + (1.0 - np.cos(a))[:, None, None] * (K @ K)


def _on_at(fade: tuple[int, NDArray[np.float64]], frame: int) -> bool:
    """Whether a span's weight (``(lo, weights from frame lo)``) is above 0 at ``frame``."""
    lo, w = fade
    return 0 <= frame - lo < w.size and bool(w[frame - lo] > 0.0)


def foot_targets(
    skel: Skeleton, contacts: Contacts, original: NDArray[np.float64], blend_frames: float, up: str = "y"
) -> FootTargets:
    """The cleanup's targets: each foot moves rigidly, and its planted points onto their pins.

    In each frame a foot's points take the foot's rigid move (:func:`foot_moves`,
    fitted to the pins of its planted points), and each planted point is then
    pulled the rest of the way onto its own pin by its weight ``w``:
    ``target = M(p) + w·(pin − M(p))``. Where the pins agree with the foot's
    shape (it slides and turns on the floor), every point meets its pin and the
    targets are one rigid move; where they do not (a foot that rolls or flexes),
    only the small rest is left to the solver, not a whole turn of the foot.

    A span that starts while other spans of its foot hold is pinned where the
    foot's move then puts its point; one that starts alone is pinned at its
    point's mean position over the span.

    Args:
        skel: The skeleton.
        contacts: The spans.
        original: ``(n_frames, k, 3)`` the points' original positions, file units.
        blend_frames: Fade length on each side of a span, frames (fades of two spans
            of one point stop halfway between them).
        up: The up axis.
    """
    F, k = original.shape[0], len(contacts.points)
    weights = np.zeros((F, k))
    pins = np.zeros((F, k, 3))
    targets = original.copy()
    for group in _groups(skel, contacts.points):
        spans = sorted(
            (first, last, r, s) for r in group for s, (first, last) in enumerate(contacts.spans[contacts.points[r]])
        )
        col = {r: j for j, r in enumerate(group)}
        foot = original[:, group]
        size2 = float(((foot - foot.mean(axis=1, keepdims=True)) ** 2).sum(axis=2).mean()) if len(group) > 1 else 1.0
        fades = []  # per span: (lo, the weights on frames lo..)
        for first, last, r, s in spans:
            own = contacts.spans[contacts.points[r]]
            gap_before = first - own[s - 1][1] if s > 0 else math.inf
            gap_after = own[s + 1][0] - last if s + 1 < len(own) else math.inf
            before, after = min(blend_frames, gap_before / 2), min(blend_frames, gap_after / 2)
            lo, hi = max(0, math.floor(first - before)), min(F, math.ceil(last + after) + 1)  # where w may be > 0
            fades.append((lo, span_weights(hi - lo, first - lo, last - lo, before, after)))
        # The spans (earlier in time order) whose weight is on at each span's first frame:
        # a span's pin follows from theirs, so pins are found in waves, one foot_moves call each.
        fade_lo = np.array([lo for lo, _ in fades], dtype=np.int64)
        fade_hi = fade_lo + np.array([w.size for _, w in fades], dtype=np.int64)
        firsts = [sp[0] for sp in spans]
        near = [np.flatnonzero((fade_lo[:j] <= f) & (f < fade_hi[:j])).tolist() for j, f in enumerate(firsts)]
        holds = [[i for i in near[j] if _on_at(fades[i], spans[j][0])] for j in range(len(spans))]
        wave: list[int] = []
        for j in range(len(spans)):
            wave.append(1 + max((wave[i] for i in holds[j]), default=-1))
        pin_of = np.zeros((len(spans), 3))
        for k in range(max(wave, default=-1) + 1):
            todo = [j for j in range(len(spans)) if wave[j] == k]
            if k == 0:
                for j in todo:
                    first, last, r, _ = spans[j]
                    pin_of[j] = original[first : last + 1, r].mean(axis=0)
                continue
            w_at, pin_at = np.zeros((len(todo), len(group))), np.zeros((len(todo), len(group), 3))
            for m, j in enumerate(todo):
                first = spans[j][0]
                for i in holds[j]:
                    w_at[m, col[spans[i][2]]] = fades[i][1][first - fades[i][0]]
                    pin_at[m, col[spans[i][2]]] = pin_of[i]
            at = [spans[j][0] for j in todo]
            moved = foot_moves(foot[at], w_at, pin_at, size2)
            for m, j in enumerate(todo):
                pin_of[j] = moved[m, col[spans[j][2]]]
        w_foot, pin_foot = np.zeros((F, len(group))), np.zeros((F, len(group), 3))
        for j, (_, _, r, _) in enumerate(spans):
            lo, w = fades[j]
            on = lo + np.flatnonzero(w > 0.0)
            w_foot[on, col[r]] = w[on - lo]
            pin_foot[on, col[r]] = pin_of[j]
        weights[:, group], pins[:, group] = w_foot, pin_foot
        on = w_foot.sum(axis=1) > 0.0
        moved = foot_moves(foot[on], w_foot[on], pin_foot[on], size2)
        targets[np.ix_(on, group)] = moved + w_foot[on][..., None] * (pin_foot[on] - moved)
    return FootTargets(targets, weights, pins)


def point_weights(skel: Skeleton, points: tuple[str, ...]) -> dict[str, float] | None:
    """:data:`UPPER_POINT_WEIGHT` for each point that is an ancestor of another point, else 1."""
    idx = [skel.index(p) for p in points]
    upper = {p for p, i in zip(points, idx) if any(i != j and i in skel.ancestors(j) for j in idx)}
    return {p: UPPER_POINT_WEIGHT for p in upper} if upper and len(points) > 1 else None


#: Standard deviation of the low-pass filter over the solved change, seconds.
SMOOTH_SECONDS = 1.0 / 30.0
#: Iterations of the solve from the smoothed change.
RESOLVE_ITERATIONS = 3
#: The first solve takes every so many frames of each run (and its last); the change
#: is interpolated in between before it is smoothed.
KEY_STRIDE = 4


def smooth_change(
    values0: NDArray[np.float64],
    solved: NDArray[np.float64],
    lanes: NDArray[np.int64],
    sigma: float,
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The solved change ``solved − values0`` low-passed in time, added back to ``values0``.

    Each run of consecutive solved frames is filtered on its own by a Gaussian of
    ``sigma`` frames, the change taken as 0 outside the run (it fades to 0 there),
    and clipped to the limits (widened to the input's values, as the solver's are).
    Only the ``lanes`` change: the filtered change of the neighbouring frames of one
    frame is the change of a displacement map that is smooth in time, where a solve
    per frame settles on a slightly different compromise in each frame.

    Args:
        values0: ``(L, n_dofs)`` the start poses of the solved frames.
        solved: ``(L, n_dofs)`` their solved poses.
        lanes: ``(L,)`` their frame indices, increasing.
        sigma: The filter's standard deviation, frames (``<= 0``: ``solved`` as it is).
        lower, upper: ``(n_dofs,)`` the limits.
    """
    if sigma <= 0.0 or lanes.size == 0:
        return solved
    radius = max(1, math.ceil(3.0 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    change = solved - values0
    moved = np.flatnonzero(np.any(change != 0.0, axis=0))  # the others keep their values bit for bit
    # All runs in one array, each followed by `radius` zero rows (and the first preceded
    # by them), so that one filter pass never mixes two runs.
    run = np.r_[0, np.cumsum(np.diff(lanes) != 1)]  # each lane's run
    rows = np.arange(lanes.size) + radius * (run + 1)
    padded = np.zeros((rows[-1] + radius + 1, moved.size))
    padded[rows] = change[:, moved]
    filtered = np.zeros((padded.shape[0] - 2 * radius, moved.size))
    for i in range(2 * radius + 1):
        filtered += kernel[i] * padded[i : i + filtered.shape[0]]
    out = solved.copy()
    out[:, moved] = values0[:, moved] + filtered[rows - radius]
    lo, hi = np.minimum(lower, values0), np.maximum(upper, values0)
    return np.minimum(np.maximum(out, lo), hi)


def key_lanes(lanes: NDArray[np.int64], stride: int) -> NDArray[np.int64]:
    """Positions in ``lanes`` (frame indices, increasing) of every ``stride``-th frame of
    each run of consecutive frames, and of each run's last frame."""
    cuts = np.flatnonzero(np.diff(lanes) != 1) + 1
    keys = [np.r_[np.arange(a, b, stride), b - 1] for a, b in zip(np.r_[0, cuts], np.r_[cuts, lanes.size], strict=True)]
    return np.unique(np.concatenate(keys)) if keys else np.zeros(0, dtype=np.int64)


def interpolate_change(n: int, keys: NDArray[np.int64], change: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n, n_dofs)``: the ``change`` of the positions ``keys`` (from :func:`key_lanes`, so
    that a run's ends are keys), linear in between."""
    if keys.size == n:
        return change
    j = np.arange(n)
    k = np.clip(np.searchsorted(keys, j, side="right") - 1, 0, max(keys.size - 2, 0))
    if keys.size < 2:
        return np.broadcast_to(change[k], (n, change.shape[1])).copy()
    t = ((j - keys[k]) / (keys[k + 1] - keys[k]))[:, None]
    return (1.0 - t) * change[k] + t * change[k + 1]


Solver = Callable[
    [Skeleton, NDArray[np.float64], Mapping[str, NDArray[np.float64]], Mapping[str, list[str]] | None,
     Mapping[str, float] | None, IKSettings],
    NDArray[np.float64],
]  # fmt: skip
"""``solve(skel, poses (L, n_dofs), {point: (L, 3) targets}, locked, weights, settings) -> (L, n_dofs)``."""


def solve_lanes(
    skel: Skeleton,
    poses: NDArray[np.float64],
    targets: Mapping[str, NDArray[np.float64]],
    locked: Mapping[str, list[str]] | None,
    weights: Mapping[str, float] | None,
    cfg: IKSettings,
) -> NDArray[np.float64]:
    """The cleanup's :data:`Solver`: :func:`~ik_viewer.ik.solve_ik_lanes`, all frames at once."""
    return solve_ik_lanes(skel, poses, targets, locked=locked, weights=weights, settings=cfg).values


def solve_cleanup(
    skel: Skeleton,
    values0: NDArray[np.float64],
    lanes: NDArray[np.int64],
    points: tuple[str, ...],
    targets: NDArray[np.float64],
    root: bool,
    fps: float,
    settings: IKSettings | None = None,
    solve: Solver = solve_lanes,
) -> NDArray[np.float64]:
    """The cleanup's solve of the frames ``lanes``: each from its original pose, then the
    change low-passed in time (:func:`smooth_change`, :data:`SMOOTH_SECONDS`), then
    :data:`RESOLVE_ITERATIONS` more iterations from there.

    Args:
        values0: ``(n_frames, n_dofs)`` the original poses.
        lanes: ``(L,)`` the frames to solve, increasing.
        points: The foot points.
        targets: ``(L, k, 3)`` their targets.
        root: The root translation may move.
        fps: Frames per second.
        settings: Solver settings; default :func:`cleanup_settings`.
        solve: How a pass is solved (default :func:`solve_lanes`; the benchmark's
            baseline solves frame by frame).

    Returns:
        ``(L, n_dofs)`` the solved poses of the frames ``lanes``.
    """
    root_bone = skel.bones[0]
    fixed = [d for d in root_bone.dofs if d in ROTATION_DOFS or (not root and d in TRANSLATION_DOFS)]
    cfg = settings if settings is not None else cleanup_settings(skel, root)
    locked = {root_bone.name: fixed} if fixed else None
    weights = point_weights(skel, points)
    goal = {p: targets[:, r] for r, p in enumerate(points)}
    start = values0[lanes]
    keys = key_lanes(lanes, KEY_STRIDE)
    solved = solve(skel, start[keys], {p: t[keys] for p, t in goal.items()}, locked, weights, cfg)
    change = interpolate_change(lanes.size, keys, solved - start[keys])
    smoothed = smooth_change(
        start, start + change, lanes, SMOOTH_SECONDS * fps, skel.lower_limits(), skel.upper_limits()
    )
    if RESOLVE_ITERATIONS <= 0:
        return smoothed
    return solve(skel, smoothed, goal, locked, weights, replace(cfg, max_iterations=RESOLVE_ITERATIONS))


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
        values[lanes] = solve_cleanup(
            skel, values0, lanes, contacts.points, goal.targets[lanes], root, contacts.fps,
            settings if settings is not None else cleanup_settings(skel, root, metres),
        )  # fmt: skip
    out = Motion(values, motion.frame_numbers, motion.frame_time)
    after = before.copy()
    if lanes.size:  # only the solved frames changed
        after[lanes] = point_positions(skel, values[lanes], contacts.points)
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
