"""The cleanup's targets: each span pinned at its median, eased in and out, each foot moved rigidly.

For every span of every point (:mod:`ik_viewer.edit.contacts`) there is a *pin*, the one world
position the point is held at: the median of its positions over the span. A span's *weight*
eases from 0 to 1 over its first :data:`EASE_SECONDS` and back over its last, so a foot that
lands moving is taken to its pin over a few frames instead of stopping dead. The points of one
foot (points whose bones lie on one path, such as ankle, ball and toe) move together: in each
frame the foot takes the rigid move that best fits its points to their pins by those weights
(:func:`foot_moves`), and each planted point is then pulled the rest of the way onto its own pin
by its weight (:func:`foot_targets`). The ankle (the start of the foot) is moved with its foot,
so the leg's reach can be checked before the solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.contacts import Contacts
from ik_viewer.edit.falloff import falloff_weights
from ik_viewer.model.humanoid import SIDES, find_humanoid
from ik_viewer.model.skeleton import Skeleton

#: Seconds over which a span's weight eases from 0 to 1 at its start (and back at its end).
EASE_SECONDS = 0.02


@dataclass(frozen=True)
class Foot:
    """The points of one foot and the leg that carries them.

    Attributes:
        columns: The points' columns in ``Contacts.points``.
        start: The leg chain's first bone (the thigh where it is known, else the root's child
            towards the points): the chain runs from it to the points.
        thigh, shin: The leg's thigh and shin bones (indices), or None when the rig has no such
            leg above the points: then the leg's reach is not checked.
    """

    columns: tuple[int, ...]
    start: str
    thigh: int | None
    shin: int | None


def feet_of(skel: Skeleton, points: tuple[str, ...]) -> tuple[Foot, ...]:
    """The points grouped by foot (one point's bone an ancestor of another's), with their legs."""
    idx = [skel.index(p) for p in points]
    group = list(range(len(points)))
    for a in range(len(points)):
        for b in range(a):
            if idx[b] in skel.ancestors(idx[a]) or idx[a] in skel.ancestors(idx[b]):
                old, new = group[a], group[b]
                group = [new if g == old else g for g in group]
    h = find_humanoid(skel)
    out = []
    for g in sorted(set(group)):
        cols = tuple(r for r in range(len(points)) if group[r] == g)
        above = set.intersection(*(set(skel.ancestors(idx[r])) for r in cols))
        thigh = shin = None
        for side in SIDES:
            t, s = h.roles.get(f"{side}_thigh"), h.roles.get(f"{side}_shin")
            if t is not None and s is not None and t in above and skel.bones[s].parent == t:
                thigh, shin = t, s
        if thigh is None:  # the root's child on the way to the points
            deepest = max(above, key=lambda i: skel.depths[i])
            first = [i for i in skel.ancestors(deepest) if skel.bones[i].parent == 0]
            start = first[0] if first else deepest
        else:
            start = thigh
        out.append(Foot(cols, skel.bones[start].name, thigh, shin))
    return tuple(out)


@dataclass(frozen=True)
class FootTargets:
    """The cleanup's targets (see the module docstring).

    Attributes:
        targets: ``(n_frames, k, 3)`` each point's target, file units: where it is planted, its
            pin and eased path; where another point of its foot is, the foot's rigid move; else its
            original position.
        weights: ``(n_frames, k)`` 1 where a point is planted, else 0.
        pins: ``(n_frames, k, 3)`` the pin of the span a frame belongs to (read where
            ``weights > 0``), file units.
        ankles: ``(n_frames, n_feet, 3)`` each foot's ankle (the shin's end) moved with its
            foot, file units.
    """

    targets: NDArray[np.float64]
    weights: NDArray[np.float64]
    pins: NDArray[np.float64]
    ankles: NDArray[np.float64]


def eased_weights(n_frames: int, spans: tuple[tuple[int, int], ...], ease_frames: float) -> NDArray[np.float64]:
    """``(n_frames,)``: 0 outside the spans; inside, C² from near 0 at a span's first and last frame
    to 1 at ``ease_frames`` from them (a short span peaks below 1 in its middle)."""
    w = np.zeros(n_frames)
    for first, last in spans:
        i = np.arange(first, last + 1, dtype=np.float64)
        edge = np.minimum(i - first, last - i) + 1.0  # 1 at the span's ends
        w[first : last + 1] = 1.0 - falloff_weights(edge, ease_frames + 1.0, "smoother")
    return w


#: Regularisation of the foot's rigid fit, relative to the foot's size squared: the
#: fit keeps the foot's original orientation about any axis the pins leave free.
FIT_REGULARISATION = 0.01


def foot_moves(
    original: NDArray[np.float64], weights: NDArray[np.float64], goals: NDArray[np.float64], size2: float
) -> NDArray[np.float64]:
    """The foot's rigid move in each frame, applied to its points.

    The move is the weighted fit of the foot's points to their goals (weights ``w``, only their
    ratios count; a frame needs one above 0): the rotation ``R`` about the points' weighted centre
    ``c`` that maximises ``tr(R·(Σ ŵ d bᵀ + ε I))`` (Kabsch, with ``ŵ = w / Σ w``, ``d`` and ``b``
    the points and goals about their centres ``c`` and ``c*``; ``ε =`` :data:`FIT_REGULARISATION`
    ``· size2`` keeps the original orientation about an axis the goals leave free, so that the
    fit is unique and moves smoothly as a weight rises from 0, and is the identity for one
    point), then the shift ``c* − c``. A whole foot that slides, turns or rolls on the floor thus
    keeps its shape: its points' targets never contradict one another.

    Args:
        original: ``(m, g, 3)`` the foot's points, original positions.
        weights: ``(m, g)`` their weights.
        goals: ``(m, g, 3)`` their goals (read where the weight is not 0).
        size2: The foot's size squared (``Σ |p − mean p|²`` of its points), file units².

    Returns:
        ``(m, g, 3)`` the moved points.
    """
    w = weights / np.maximum(weights.sum(axis=1), 1e-300)[:, None]
    c = np.einsum("mg,mgi->mi", w, original)
    c_goal = np.einsum("mg,mgi->mi", w, goals)
    d = original - c[:, None]
    b = goals - c_goal[:, None]
    R = _kabsch(np.einsum("mg,mgi,mgj->mij", w, d, b) + FIT_REGULARISATION * size2 * np.eye(3))
    return c_goal[:, None] + d @ R.transpose(0, 2, 1)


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


def eased_path(path: NDArray[np.float64], ease_frames: float) -> NDArray[np.float64]:
    """``(n, 3)``: how far a planted point's goal is from its pin over a span whose original
    positions are ``path`` (``(n, 3)``): it enters with the point's speed at the span's first
    frame, slowing to rest over ``ease_frames`` (``v·(E/3)(1 − (1 − t/E)³)``, C² into the rest),
    and leaves the same way at its last, 0 in between."""
    n = len(path)
    E = min(float(ease_frames), (n - 1) / 2.0)
    if n < 2 or E <= 0.0:
        return np.zeros_like(path)
    rest = E / 3.0

    def h(t: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.clip(1.0 - t / E, 0.0, 1.0)
        return rest * (1.0 - u * u * u)

    t = np.arange(n, dtype=np.float64)
    v_in, v_out = path[1] - path[0], path[-1] - path[-2]
    return (h(t) - rest)[:, None] * v_in + (rest - h(n - 1 - t))[:, None] * v_out


def foot_targets(
    skel: Skeleton,
    contacts: Contacts,
    feet: tuple[Foot, ...],
    original: NDArray[np.float64],
    ankles: NDArray[np.float64],
    ease_frames: float,
) -> FootTargets:
    """The cleanup's targets: each span's pin at its median, eased at the span's ends.

    A planted point's target is its pin plus, near the span's ends, :func:`eased_path`: it keeps
    its landing speed into the span and comes to rest on the pin over ``ease_frames``, and
    leaves it the same way; the joint-space fade around the span takes the foot onto the path.
    In a frame where some of a foot's points are planted, the foot takes the rigid move that best
    fits them to their goals, weighted by their eased weights (:func:`foot_moves`, :func:`eased_weights`);
    each point's target passes from that move to its own goal as its weight ``e`` rises
    (``e·goal + (1 − e)·M(p)``), and the points that are not planted, and the ankle (what the
    leg's reach is checked against before the solve), take the move. So a point that lands or
    lifts while others of its foot hold changes nothing abruptly, and the foot keeps its shape.

    Args:
        skel: The skeleton.
        contacts: The spans.
        feet: :func:`feet_of` the contacts' points.
        original: ``(n_frames, k, 3)`` the points' original positions, file units.
        ankles: ``(n_frames, n_feet, 3)`` each foot's original ankle (any value for a foot without a shin).
        ease_frames: Frames over which a target eases from the foot's motion to its pin.
    """
    F, k = original.shape[0], len(contacts.points)
    weights = np.zeros((F, k))
    eased = np.zeros((F, k))
    pins = np.zeros((F, k, 3))
    goals = original.copy()
    for r, p in enumerate(contacts.points):
        eased[:, r] = eased_weights(F, contacts.spans[p], ease_frames)
        for first, last in contacts.spans[p]:
            i = np.arange(first, last + 1)
            pins[i, r] = np.median(original[i, r], axis=0)
            weights[i, r] = 1.0
            goals[i, r] = pins[i, r] + eased_path(original[i, r], ease_frames)
    targets = original.copy()
    moved_ankles = ankles.copy()
    for n, foot in enumerate(feet):
        cols = list(foot.columns)
        on = weights[:, cols].sum(axis=1) > 0.0
        if not on.any():
            continue
        m = int(on.sum())
        pts = np.concatenate([original[on][:, cols], ankles[on, n][:, None]], axis=1)  # the ankle last
        e = np.concatenate([eased[on][:, cols], np.zeros((m, 1))], axis=1)
        goal = np.concatenate([goals[on][:, cols], np.zeros((m, 1, 3))], axis=1)
        size2 = float(((pts - pts.mean(axis=1, keepdims=True)) ** 2).sum(axis=2).mean())
        moved = foot_moves(pts, e, goal, max(size2, 1e-12))
        own = e[:, :-1, None]
        targets[np.ix_(on, cols)] = own * goal[:, :-1] + (1.0 - own) * moved[:, :-1]
        moved_ankles[on, n] = moved[:, -1]
    return FootTargets(targets, weights, pins, moved_ankles)
