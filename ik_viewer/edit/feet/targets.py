"""The cleanup's targets: each foot moves rigidly, and its planted points onto their pins.

For every span of every point (:mod:`ik_viewer.edit.contacts`) there is a *pin*, the
one world position the point is held at. The points of one foot (points whose bones
lie on one path, such as ankle, ball and toe) move together: in each frame the foot
takes the rigid move that best fits its planted points to their pins
(:func:`foot_moves`), and each planted point is then pulled the rest of the way onto
its own pin by its weight (:func:`foot_targets`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.contacts import Contacts
from ik_viewer.edit.falloff import span_weights
from ik_viewer.model.skeleton import Skeleton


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
