"""The cleanup's targets: each span pinned at one point, the foot brought onto it and off it.

For every span of every point (:mod:`ik_viewer.edit.contacts`) there is a *pin*, the one world
position the point is held at: the median of its positions over the span, or, where another
point of the same foot is already down, that point's pin plus the two points' median offset
(:func:`consistent_pins`), so that a foot's pins keep its shape. Each point has a weight, 1 on
its spans and falling to 0 over ``blend`` around them (:func:`fade_weights`, C²), and its goal
moves from where the point is to the pin by that weight (:func:`pin_path`): a foot that lands
moving slows onto its pin over ``blend`` instead of stopping dead on it, and lifts off the same
way. The points of one foot (points whose bones lie on one path: ball and toe) move together
(:func:`foot_moves`), and a toe is kept at its bone's length from its ball, so the targets are
ones a leg can meet exactly (:func:`foot_targets`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.contacts import Contacts
from ik_viewer.edit.falloff import falloff_weights
from ik_viewer.model.humanoid import SIDES, find_humanoid
from ik_viewer.model.skeleton import Skeleton


@dataclass(frozen=True)
class Foot:
    """The points of one foot and the leg that carries them.

    Attributes:
        columns: The points' columns in ``Contacts.points``.
        start: The leg chain's first bone (the thigh where it is known, else the root's child
            towards the points): the chain runs from it to the points.
        thigh, shin: The leg's thigh and shin bones (indices), or None when the rig has no such
            leg above the points (the knee is then not made stiffer).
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
        targets: ``(n_frames, k, 3)`` each point's target, file units (where its foot's weights
            are all 0, where the solve starts).
        weights: ``(n_frames, k)`` each point's weight: 1 on its spans, fading to 0 around them.
        pins: ``(n_frames, k, 3)`` the pin of the span a frame belongs to (read where
            ``weights > 0``), file units.
    """

    targets: NDArray[np.float64]
    weights: NDArray[np.float64]
    pins: NDArray[np.float64]


def foot_moves(
    base: NDArray[np.float64], weights: NDArray[np.float64], goals: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(m, g, 3)``: a foot's points (``base``, ``(m, g, 3)``) moved by the weighted mean of the moves
    that take them to their ``goals`` (weights ``(m, g)``, only their ratios count; a frame needs
    one above 0): the foot keeps its shape and its turn, and the move passes smoothly from one
    planted point's to another's as their weights rise and fall."""
    w = weights / np.maximum(weights.sum(axis=1), 1e-300)[:, None]
    return base + np.einsum("mg,mgi->mi", w, goals - base)[:, None]


def fade_weights(n_frames: int, spans: tuple[tuple[int, int], ...], blend_frames: float) -> NDArray[np.float64]:
    """``(n_frames,)``: 1 on the spans, falling to 0 over ``blend_frames`` on each side (C²,
    ``smoother``); in a gap shorter than twice that the larger of the two fades."""
    w = np.zeros(n_frames)
    i = np.arange(n_frames, dtype=np.float64)
    for first, last in spans:
        distance = np.maximum(np.maximum(first - i, i - last), 0.0)
        w = np.maximum(w, falloff_weights(distance, blend_frames, "smoother"))
    return w


def pin_path(n_frames: int, spans: tuple[tuple[int, int], ...], pins: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n_frames, 3)``: each span's pin on the span (``pins``: ``(n_spans, 3)``); before the first
    span and after the last, the nearest pin; in a gap, from one pin to the next (C², ``smoother``)."""
    out = np.zeros((n_frames, 3))
    if not spans:
        return out
    for (first, last), pin in zip(spans, pins):
        out[first : last + 1] = pin
    out[: spans[0][0]] = pins[0]
    out[spans[-1][1] + 1 :] = pins[-1]
    for j in range(len(spans) - 1):
        prev, nxt = spans[j][1], spans[j + 1][0]
        gap = np.arange(prev + 1, nxt)
        if gap.size:
            s = 1.0 - falloff_weights((gap - prev) / (nxt - prev), 1.0, "smoother")
            out[gap] = (1.0 - s)[:, None] * pins[j] + s[:, None] * pins[j + 1]
    return out


def consistent_pins(
    contacts: Contacts, feet: tuple[Foot, ...], original: NDArray[np.float64], blend_frames: float
) -> list[NDArray[np.float64]]:
    """Each point's pins, ``(n_spans, 3)`` per point, in ``contacts.points`` order.

    A span's pin is the median of its point's positions over the span, unless a span of another
    point of the same foot began earlier and still holds at its start, or ended less than
    ``blend_frames`` before it (the ball down when the toe lands, or just lifted): then the pin is
    that span's pin plus the median of the point's original offset from that point over their
    overlap (or over the frames between them), the one with the longest overlap; so the foot's
    pins keep its shape and a leg can meet them all at once.
    """
    out = [np.zeros((len(contacts.spans[p]), 3)) for p in contacts.points]
    for foot in feet:
        order = sorted(
            (a, b, r, j) for r in foot.columns for j, (a, b) in enumerate(contacts.spans[contacts.points[r]])
        )
        done: list[tuple[int, int, int, int]] = []
        for a, b, r, j in order:
            best = None
            for _, b2, r2, j2 in done:
                if r2 == r or a - b2 > blend_frames:
                    continue
                overlap = min(b, b2) - a + 1
                if best is None or overlap > best[0]:
                    best = (overlap, r2, j2, b2)
            if best is None:
                out[r][j] = np.median(original[a : b + 1, r], axis=0)
            else:
                overlap, r2, j2, b2 = best
                frames = slice(a, a + overlap) if overlap > 0 else slice(b2, a + 1)
                out[r][j] = out[r2][j2] + np.median(original[frames, r] - original[frames, r2], axis=0)
            done.append((a, b, r, j))
    return out


def foot_targets(
    skel: Skeleton,
    contacts: Contacts,
    feet: tuple[Foot, ...],
    original: NDArray[np.float64],
    base: NDArray[np.float64],
    blend_frames: float,
) -> FootTargets:
    """The cleanup's targets (the module docstring).

    A point's goal is ``p + w·(pin − p)`` (``p`` where the solve starts, ``w`` its weight, the pin
    :func:`pin_path`'s). In each frame its foot takes the move ``M``, the weighted mean of its
    points' moves to their goals (:func:`foot_moves`); a point's target is ``w·goal + (1 − w)·M(p)``,
    and the whole foot's change is scaled by its largest weight ``W``: ``p + W·(target − p)``. So
    a foot with no span near keeps its place (``W = 0``: the frame is not solved), a point that
    lands or lifts while another of its foot holds changes nothing abruptly, and the toe stays at
    its bone's length from the ball (:func:`_keep_lengths`).

    Args:
        skel: The skeleton.
        contacts: The spans.
        feet: :func:`feet_of` the contacts' points.
        original: ``(n_frames, k, 3)`` the points' original positions, file units (the pins' source).
        base: ``(n_frames, k, 3)`` the points where the solve starts (``original``, or moved with
            the root's drop), file units.
        blend_frames: Frames over which a foot is brought onto a pin before its span and off it after.
    """
    F, k = original.shape[0], len(contacts.points)
    weights = np.zeros((F, k))
    pins = np.zeros((F, k, 3))
    goals = base.copy()
    span_pins = consistent_pins(contacts, feet, original, blend_frames)
    for r, p in enumerate(contacts.points):
        spans = contacts.spans[p]
        if not spans:
            continue
        weights[:, r] = fade_weights(F, spans, blend_frames)
        path = pin_path(F, spans, span_pins[r])
        for first, last in spans:
            pins[first : last + 1, r] = path[first : last + 1]
        goals[:, r] += weights[:, r, None] * (path - base[:, r])
    targets = base.copy()
    for foot in feet:
        cols = list(foot.columns)
        W = weights[:, cols].max(axis=1)
        on = W > 0.0
        if not on.any():
            continue
        pts, w, goal = base[on][:, cols], weights[on][:, cols], goals[on][:, cols]
        own = w[:, :, None]
        blended = own * goal + (1.0 - own) * foot_moves(pts, w, goal)
        scaled = pts + W[on][:, None, None] * (blended - pts)
        targets[np.ix_(on, cols)] = _keep_lengths(skel, [contacts.points[c] for c in cols], scaled, w)
    return FootTargets(targets, weights, pins)


def _keep_lengths(
    skel: Skeleton, names: list[str], targets: NDArray[np.float64], weights: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``targets`` (``(m, g, 3)``) of one foot's points with each point whose bone is the child of
    another point's bone (the toe tip below the ball) kept at its bone's length from it: the one of
    the two with the smaller weight is moved along the line between them. Targets a leg can meet
    exactly, so no compromise between them is left to the solver."""
    out = targets.copy()
    idx = [skel.index(p) for p in names]
    for j, bone in enumerate(idx):
        parent = skel.bones[bone].parent
        if parent not in idx:
            continue
        i = idx.index(parent)
        length = skel.bones[bone].length
        d = out[:, j] - out[:, i]
        unit = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
        child_moves = weights[:, j] <= weights[:, i]
        out[:, j] = np.where(child_moves[:, None], out[:, i] + length * unit, out[:, j])
        out[:, i] = np.where(child_moves[:, None], out[:, i], out[:, j] - length * unit)
    return out
