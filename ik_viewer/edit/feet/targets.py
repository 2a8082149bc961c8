"""The cleanup's targets: each planted foot moved as one rigid body, onto what it stands on.

A foot's points (:mod:`ik_viewer.edit.contacts`: the ball and the toe tip, or the foot's end and the
ankle on a rig without toes) each have spans. The foot is not bent to meet every point's place. It
keeps the input's turn in every frame and is moved, as a whole, along the ground by one offset
(:func:`hold_offsets`), so that the point it stands on stays where it is held (:func:`hold_weights`):
the ball over every frame it is planted (the foot flat, or the heel off: the foot pivots about the
ball), else the toe tip (the toe off: it pivots about the tip), the hold passed on over a few frames
just after the ball's span. A step's first point is held at the middle of the range its positions
cover (so the foot moves least at either end of the step); a point that takes the hold over, where
the foot puts it then (it never jumps). While ball and tip are both down the heading is held too
(:func:`heading_hold`). Between steps the offset is carried on with the slope it had and faded out
over ``blend`` (C¹), or, where two steps are closer than twice ``blend``, passed from the one to the
next (cubic Hermite, :func:`fill_between`). The offset is horizontal: every point keeps its input
height, so no foot goes lower than the input's. With ``carry`` (:func:`carry_path`, the retarget's choice) the
root moves along the ground with the held feet instead, each step pinned where the carry puts it, and the foot
keeps the input's heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.contacts import Contacts, runs_of
from ik_viewer.edit.falloff import falloff_weights
from ik_viewer.model.humanoid import SIDES, find_humanoid, metres_per_unit
from ik_viewer.model.skeleton import ROTATION_DOFS, Skeleton

from .legs import Leg, rotation_about


@dataclass(frozen=True)
class Foot:
    """The points of one foot and the leg that carries them.

    Attributes:
        columns: The points' columns in ``Contacts.points``; the one it stands on first (the ball: the
            end of the foot bone) first.
        start: The leg chain's first bone (the thigh where it is known, else the root's child
            towards the points).
        thigh, shin: The leg's thigh and shin bones (indices), or None when the rig has no such
            leg above the points (the leg is then solved by IK).
        leg: The bones the closed-form leg solve turns (:class:`~ik_viewer.edit.feet.legs.Leg`), or None.
    """

    columns: tuple[int, ...]
    start: str
    thigh: int | None
    shin: int | None
    leg: Leg | None = None


def _foot_bone(skel: Skeleton, shin: int, deepest: int) -> int | None:
    """The first bone below ``shin`` towards ``deepest`` with a rotation DOF, or None."""
    path = list(reversed(skel.ancestors(deepest)))
    below = path[path.index(shin) + 1 :]
    return next((b for b in below if any(d in ROTATION_DOFS for d in skel.bones[b].dofs)), None)


def _only_helpers_between(skel: Skeleton, upper: int, lower: int) -> bool:
    """True where ``upper`` is an ancestor of ``lower`` with no rotating bone between them."""
    path = skel.ancestors(lower)
    if upper not in path:
        return False
    between = path[1 : path.index(upper)]
    return not any(d in ROTATION_DOFS for b in between for d in skel.bones[b].dofs)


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
            if t is not None and s is not None and t in above and s in above and _only_helpers_between(skel, t, s):
                thigh, shin = t, s
        leg = None
        if thigh is None:  # the root's child on the way to the points
            deepest = max(above, key=lambda i: skel.depths[i])
            first = [i for i in skel.ancestors(deepest) if skel.bones[i].parent == 0]
            start = first[0] if first else deepest
        else:
            assert shin is not None
            start = thigh
            deepest = max((idx[r] for r in cols), key=lambda i: skel.depths[i])
            foot = _foot_bone(skel, shin, deepest) if deepest != shin else None
            toes = _foot_bone(skel, foot, deepest) if foot is not None and deepest != foot else None
            leg = Leg(thigh, shin, foot, toes)
            if foot is not None:  # the ball (the foot bone's end) first, then the rest in their order
                cols = tuple(sorted(cols, key=lambda r: idx[r] != foot))
        out.append(Foot(cols, skel.bones[start].name, thigh, shin, leg))
    return tuple(out)


@dataclass(frozen=True)
class FootTargets:
    """The cleanup's targets (see the module docstring).

    Attributes:
        targets: ``(n_frames, k, 3)`` where each point is to be, file units (where its foot's weight
            is 0, where it was).
        weights: ``(n_frames, k)`` the weight of each point's foot: 1 on and between its held frames,
            falling to 0 over ``blend`` after and before; a frame is solved where it is above 0.
        pins: ``(n_frames, k, 3)`` where each point is held (NaN where it does not hold), file units.
        offsets: ``(n_frames, n_feet, 3)`` each foot's move (``feet`` order), file units: along the ground,
            and up by what ``base`` lost of the input's height (a root moved down).
        holds: ``(n_frames, k)`` how much each point holds its foot (:func:`hold_weights`).
        turns: ``(n_frames, n_feet)`` each foot's turn about the vertical through its first point, radians
            (:func:`heading_hold`), before its offset.
        up: The up axis.
        carry: ``(n_frames, 3)`` the root's move along the ground that carries the body over the held feet
            (:func:`carry_path`), file units, or None (the root stays).
    """

    targets: NDArray[np.float64]
    weights: NDArray[np.float64]
    pins: NDArray[np.float64]
    offsets: NDArray[np.float64]
    holds: NDArray[np.float64]
    turns: NDArray[np.float64]
    up: str = "y"
    carry: NDArray[np.float64] | None = None


#: A held point's horizontal speed over one frame, metres per second, beyond which the move is a glitch of
#: the input (three times the default planted speed): the hold follows it rather than the leg taking it.
GLITCH_M_S = 1.5
#: Most frames over which the held point passes from the ball to the toe tip (or back) inside their spans.
HANDOFF_FRAMES_MAX_S = 0.1


def _slope(o: NDArray[np.float64], frame: int, inward: int, run: tuple[int, int]) -> NDArray[np.float64]:
    """The offset's slope per frame at the end ``frame`` of ``run`` (``inward``: +1 at its first frame,
    -1 at its last), the mean over up to 3 frames, signed forwards in time."""
    first, last = run
    n = min(3, last - first)
    if n <= 0:
        return np.zeros(o.shape[1])
    other = frame + inward * n
    return (o[frame] - o[other]) / n * (-inward)


def hold_weights(planted: NDArray[np.bool_], handoff_frames: float) -> NDArray[np.float64]:
    """``(F, g)`` how much each point of a foot holds it in each frame: the first column wherever it is
    planted, the next where the first is not, and so on. Where the first point's span ends (or begins)
    while another of the foot is planted, it passes the hold on over ``handoff_frames`` just after its
    span (or takes it over just before), C²: the first point is held on every frame it is planted."""
    F, g = planted.shape
    hold = np.zeros((F, g))
    free = np.ones(F)  # what the points before have left to hold
    for c in range(g):
        w = np.zeros(F)
        others = np.asarray(planted[:, [k for k in range(g) if k != c]].any(axis=1))
        for first, last in runs_of(planted[:, c]):
            w[first : last + 1] = 1.0
            if c > 0:
                continue
            ramp = max(1.0, handoff_frames)
            after = np.arange(last + 1, min(F, last + math.ceil(ramp)))
            after = after[: np.argmin(np.r_[others[after], False])] if after.size else after
            w[after] = np.maximum(w[after], falloff_weights(after - last, ramp, "smoother"))
            before = np.arange(max(0, first - math.ceil(ramp) + 1), first)[::-1]
            before = before[: np.argmin(np.r_[others[before], False])] if before.size else before
            w[before] = np.maximum(w[before], falloff_weights(first - before, ramp, "smoother"))
        hold[:, c] = w * free
        free = free * (1.0 - w)
    return hold


def hold_offsets(
    planted: NDArray[np.bool_],
    positions: NDArray[np.float64],
    blend_frames: float,
    handoff_frames: float,
    jump: float = math.inf,
    carry: NDArray[np.float64] | None = None,
    pins: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """One foot's offset ``(F, 3)``, weight ``(F,)``, pins ``(F, g, 3)`` and holds ``(F, g)`` (the module
    docstring).

    The points hold by :func:`hold_weights`. A point that begins to hold while none of the foot does (a
    step's first) is pinned at the middle of the range of its positions over that run; one that takes the hold over
    from another is pinned where the foot, held by the other, puts it then, so the foot never jumps
    (:func:`_pin_run`).

    Args:
        planted: ``(F, g)`` where each point of the foot is planted; column 0 is held first.
        positions: ``(F, g, 3)`` the points where the solve starts, their heights zeroed (the offset is
            horizontal).
        blend_frames: Frames over which the offset fades out after a step and in before one.
        handoff_frames: Frames over which the held point passes to another inside their spans.
        jump: A point's move in one frame (file units) beyond which it is a glitch of the input: its pin
            follows that move (:func:`glitch_steps`).
        carry: ``(F, 3)`` the root's move along the ground (:func:`carry_path`), or None. With it, the offset
            is filled between steps from where the carry takes the foot (a foot with no weight goes with the root),
            and the offset returned is from the input's place.
        pins: ``(F, g, 3)`` the pins, where they are already known (:func:`carry_path`), or None.
    """
    F, g = planted.shape
    hold = hold_weights(planted, handoff_frames)
    if pins is None:
        steps = glitch_steps(positions, jump)  # (F, g, 3) each point's glitch moves so far
        pins = np.full((F, g, 3), np.nan)
        for a, col, b in sorted((a, k, b) for k in range(g) for a, b in runs_of(hold[:, k] > 0.0)):
            _pin_run(pins, hold, positions, steps, a, col, b, None)
    total = hold.sum(axis=1)
    inside = total > 0.0
    o = np.zeros((F, 3))
    moves = np.where(hold[:, :, None] > 0.0, pins - positions, 0.0)
    o[inside] = np.einsum("fg,fgi->fi", hold[inside], moves[inside]) / total[inside, None]
    if carry is None:
        weight = fill_between(o, inside, blend_frames)
        return o, weight, pins, hold
    o[inside] -= carry[inside]  # the offset from where the carry takes the foot: faded to it (to 0) between steps
    weight = fill_between(o, inside, blend_frames)
    return o + carry, weight, pins, hold


def glitch_steps(positions: NDArray[np.float64], jump: float) -> NDArray[np.float64]:
    """``(F, g, 3)``: the sum, up to each frame, of each point's moves in one frame that are longer than
    ``jump`` (file units): the input's glitches (a marker that jumps centimetres in a frame). A held point
    follows them, so its leg does not take the jump that the input's own foot takes."""
    d = np.diff(positions, axis=0)
    big = np.linalg.norm(d, axis=2) > jump
    out = np.zeros(positions.shape)
    out[1:] = np.cumsum(np.where(big[:, :, None], d, 0.0), axis=0)
    return out


def _pin_run(
    pins: NDArray[np.float64],
    hold: NDArray[np.float64],
    positions: NDArray[np.float64],
    steps: NDArray[np.float64],
    a: int,
    c: int,
    b: int,
    start: NDArray[np.float64] | None,
) -> None:
    """Set ``pins[a : b + 1, c]`` (in place; one foot's ``(F, g, 3)``) for point ``c``'s run of hold from frame
    ``a`` to ``b``: where the foot puts it then, held by its other points that hold it at ``a`` and are pinned;
    else (a step's first point) at the middle of the range of its positions over the run, or, given ``start``
    (``(3,)``, the carry at ``a``), where it is at ``a`` moved by that, :data:`CARRY_PAYBACK` of the way to that
    middle. The glitches within the run (``steps``: :func:`glitch_steps`) are followed."""
    g = hold.shape[1]
    by = [k for k in range(g) if k != c and hold[a, k] > 0.0 and not np.isnan(pins[a, k, 0])]
    follow = steps[a : b + 1, c] - steps[a, c]
    if by:
        w = hold[a, by]
        pins[a : b + 1, c] = positions[a, c] + (w @ (pins[a, by] - positions[a, by])) / w.sum() + follow
    else:
        seg = positions[a : b + 1, c] - follow
        middle = 0.5 * (seg.min(axis=0) + seg.max(axis=0))
        if start is None:
            pins[a : b + 1, c] = middle + follow
        else:  # the carry taken on, less the share paid back towards the step's own middle
            chained = positions[a, c] + start
            pins[a : b + 1, c] = chained + CARRY_PAYBACK * (middle - chained) + follow


#: Seconds over which a held foot's share of the carry (:func:`carry_path`) rises after its hold begins and
#: falls before it ends.
CARRY_RAMP_SECONDS = 0.1
#: The share of the carry a step pays back: its first point is pinned this much of the way from where the carry
#: puts it to the middle of its own range (0: the carry runs on, summing the input's slides into the path; 1: each
#: step on its own, the carry jumping between the feet's offsets in double support).
CARRY_PAYBACK = 0.3
#: The longest carry, metres: the body stays this near the input's path (the held legs take the rest).
CARRY_MAX_M = 0.04


def carry_path(
    holds: list[NDArray[np.float64]],
    positions: list[NDArray[np.float64]],
    ramp_frames: float,
    jump: float,
    most: float = math.inf,
) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """The root's move along the ground that carries the body over its held feet, ``(F, 3)``, and each foot's
    pins (``(F, g, 3)``, :func:`hold_offsets`' ``pins``), so that a foot held alone stands still with its leg
    in the input's shape.

    The carry is the mean of the held feet's offsets (each foot's: its points' pins less their positions,
    weighted by how much each holds it; the feet weighted by their holds, each ramped in over ``ramp_frames``
    after its hold begins and out before it ends, C²), and where no foot holds it keeps its last value (0
    before the first hold). A step's first point is pinned where it is in the step's first frame, moved by
    the carry then, so a foot put down takes the body's carry on and never makes it jump; the steps are
    pinned in time order (:func:`_pin_run`).

    Args:
        holds: Per foot, ``(F, g)`` how much each of its points holds it (:func:`hold_weights`).
        positions: Per foot, ``(F, g, 3)`` its points, their heights zeroed.
        ramp_frames: Frames over which a foot's share rises and falls at the ends of its hold.
        jump: A point's move in one frame beyond which it is a glitch of the input (file units): its pin
            follows it (:func:`glitch_steps`).
        most: The longest carry (file units): the body stays that near the input's path, the held legs taking
            the rest of a foot's offset.
    """
    F = holds[0].shape[0] if holds else 0
    steps = [glitch_steps(pos, jump) for pos in positions]
    pins = [np.full(pos.shape, np.nan) for pos in positions]
    shares = []
    for hold in holds:
        total = hold.sum(axis=1)
        share = np.zeros(F)
        for first, last in runs_of(total > 0.0):
            f = np.arange(first, last + 1)
            edge = np.minimum(f - first, last - f) + 1.0  # 1 at either end of the hold
            share[first : last + 1] = total[first : last + 1] * (1.0 - falloff_weights(edge, ramp_frames, "smoother"))
        shares.append(share)

    def carry_at(frames: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The carry at ``frames`` from the pins known so far, and the weight behind it (0: none holds)."""
        total, weight = np.zeros((len(frames), 3)), np.zeros(len(frames))
        for hold, pos, pin, share in zip(holds, positions, pins, shares):
            h = np.where(np.isnan(pin[frames, :, 0]), 0.0, hold[frames])
            held = h.sum(axis=1)
            ok = held > 0.0
            move = np.einsum("fg,fgi->fi", h, np.nan_to_num(pin[frames] - pos[frames]))
            move /= np.maximum(held, 1e-300)[:, None]
            total[ok] += share[frames][ok, None] * move[ok]
            weight[ok] += share[frames][ok]
        return _at_most(total / np.maximum(weight, 1e-300)[:, None], most), weight

    def last_carry(frame: int) -> NDArray[np.float64]:
        """The carry at ``frame``, or at the last frame before it where some foot holds (0 before any)."""
        for f in range(frame, -1, -1):
            value, weight = carry_at(np.array([f]))
            if weight[0] > 0.0:
                return value[0]
        return np.zeros(3)

    starts = sorted((a, n, c, b) for n, hold in enumerate(holds) for c in range(hold.shape[1])
                    for a, b in runs_of(hold[:, c] > 0.0))  # fmt: skip
    for a, n, c, b in starts:
        _pin_run(pins[n], holds[n], positions[n], steps[n], a, c, b, last_carry(a))
    value, weight = carry_at(np.arange(F))
    held = weight > 0.0
    latest = np.maximum.accumulate(np.where(held, np.arange(F), -1))  # the carry kept where none holds
    carry = np.where((latest >= 0)[:, None], value[np.maximum(latest, 0)], 0.0)
    return carry, pins


def _at_most(v: NDArray[np.float64], most: float) -> NDArray[np.float64]:
    """``(n, 3)`` vectors each shortened to at most ``most`` long."""
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return v * np.minimum(1.0, most / np.maximum(length, 1e-300))


def fill_between(o: NDArray[np.float64], inside: NDArray[np.bool_], blend_frames: float) -> NDArray[np.float64]:
    """Fill ``o`` (``(F, d)``, in place) outside the runs of ``inside``: in a gap shorter than twice
    ``blend_frames``, from the value and slope at one end to those at the other (cubic Hermite); else
    carried on from each end with its slope and faded to 0 over ``blend_frames`` (C¹). Returns ``(F,)``:
    1 inside and in the short gaps, the fade in the others, 0 beyond (where ``o`` is 0)."""
    weight = inside.astype(np.float64)
    runs = runs_of(inside)
    width = max(blend_frames, 1e-9)
    for j, run in enumerate(runs):
        first, last = run
        nxt = runs[j + 1] if j + 1 < len(runs) else None
        if nxt is not None and nxt[0] - last - 1 < 2.0 * blend_frames:  # a short gap: from one step to the next
            a, b = last, nxt[0]
            T = float(b - a)
            t = (np.arange(a + 1, b) - a) / T
            h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
            h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
            va, vb = _slope(o, a, -1, run), _slope(o, b, +1, nxt)
            o[a + 1 : b] = h00[:, None] * o[a] + h10[:, None] * T * va + h01[:, None] * o[b] + h11[:, None] * T * vb
            weight[a + 1 : b] = 1.0
            continue
        # fade out after the step
        end = min(len(o), last + math.ceil(width))
        tau = np.arange(last + 1, end) - last
        fade = falloff_weights(tau, width, "smoother")
        o[last + 1 : end] = (o[last] + np.outer(tau, _slope(o, last, -1, run))) * fade[:, None]
        weight[last + 1 : end] = np.maximum(weight[last + 1 : end], fade)
    for j, run in enumerate(runs):  # fade in before each step that has no short gap before it
        first, last = run
        prev = runs[j - 1] if j > 0 else None
        if prev is not None and first - prev[1] - 1 < 2.0 * blend_frames:
            continue
        begin = max(0, first - math.ceil(width) + 1)
        tau = first - np.arange(begin, first)
        fade = falloff_weights(tau, width, "smoother")
        o[begin:first] = (o[first] - np.outer(tau, _slope(o, first, +1, run))) * fade[:, None]
        weight[begin:first] = np.maximum(weight[begin:first], fade)
    return weight


def foot_targets(
    skel: Skeleton,
    contacts: Contacts,
    feet: tuple[Foot, ...],
    original: NDArray[np.float64],
    base: NDArray[np.float64],
    blend_frames: float,
    carry: bool = False,
) -> FootTargets:
    """The cleanup's targets (the module docstring).

    Args:
        skel: The skeleton.
        contacts: The spans.
        feet: :func:`feet_of` the contacts' points.
        original: ``(n_frames, k, 3)`` the points' original positions, file units.
        base: ``(n_frames, k, 3)`` the points where the solve starts (``original``, or moved with
            the root), file units: the pins' source.
        blend_frames: Frames over which a foot's offset fades out after a step and in before one.
        carry: Carry the root along the ground over the held feet (:func:`carry_path`, in
            :attr:`FootTargets.carry`), each step pinned where it begins, moved by the carry then.
    """
    F, k = original.shape[0], len(contacts.points)
    up = "xyz".index(contacts.up)
    axis = np.eye(3)[up]
    planted = contacts.planted().T  # (F, k)
    targets = base.copy()
    weights = np.zeros((F, k))
    holds = np.zeros((F, k))
    pins = np.full((F, k, 3), np.nan)
    offsets = np.zeros((F, len(feet), 3))
    turns = np.zeros((F, len(feet)))
    handoff = HANDOFF_FRAMES_MAX_S * contacts.fps
    jump = GLITCH_M_S / contacts.fps / metres_per_unit(skel)
    turned_feet = []
    for foot in feet:
        cols = list(foot.columns)
        if carry:  # the foot keeps the input's turn: a turn held about its first point would bend the leg
            turn, turned = np.zeros(F), np.zeros(F)
        else:
            turn, turned = heading_hold(planted[:, cols], base[:, cols], up, blend_frames)
        centre = base[:, cols[0]]
        R = rotation_about(np.broadcast_to(axis, (F, 3)), turn)
        moved = centre[:, None] + np.einsum("fij,fgj->fgi", R, base[:, cols] - centre[:, None])
        flat = moved.copy()
        flat[:, :, up] = 0.0
        turned_feet.append((turn, turned, moved, flat))
    path, carried = None, None
    if carry:
        holds_of = [hold_weights(planted[:, list(foot.columns)], handoff) for foot in feet]
        flats = [t[3] for t in turned_feet]
        most = CARRY_MAX_M / metres_per_unit(skel)
        path, carried = carry_path(holds_of, flats, CARRY_RAMP_SECONDS * contacts.fps, jump, most)
    for n, foot in enumerate(feet):
        cols = list(foot.columns)
        turn, turned, moved, flat = turned_feet[n]
        given = None if carried is None else carried[n]
        o, w, pin, hold = hold_offsets(planted[:, cols], flat, blend_frames, handoff, jump, path, given)
        o[:, up] = original[:, cols[0], up] - base[:, cols[0], up]  # a foot the root moved down kept at its height
        w = np.where(o[:, up] != 0.0, 1.0, w)
        offsets[:, n] = o
        turns[:, n] = turn
        targets[:, cols] = moved + o[:, None, :]
        weights[:, cols] = np.maximum(w, turned)[:, None]
        holds[:, cols] = hold
        pin[:, :, up] = original[:, cols, up]
        pins[:, cols] = pin
    return FootTargets(targets, weights, pins, offsets, holds, turns, contacts.up, path)


#: The most a planted foot is turned about the vertical to hold its heading, degrees: a foot the input
#: turns further while planted is pivoting (on its ball, its toe) and is let turn.
MAX_HEADING_TURN_DEG = 6.0


def heading_hold(
    planted: NDArray[np.bool_], points: NDArray[np.float64], up: int, blend_frames: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One foot's turn about the vertical (``(F,)``, radians, about its first point) that holds its heading
    while its first two points are both planted (the foot flat, or its heel off), and its weight ``(F,)``.

    In each run of such frames the heading (of the first point to the second, along the ground) is the
    one the run began with; the turn, softly held under :data:`MAX_HEADING_TURN_DEG` (``tanh``), is passed between runs
    and faded out as the offsets are (:func:`fill_between`). A foot whose two points stand one above the
    other (no length along the ground) is not turned."""
    F, g = planted.shape
    turn = np.zeros((F, 1))
    if g < 2:
        return turn[:, 0], np.zeros(F)
    a1, a2 = [i for i in range(3) if i != up][::-1] if up == 1 else [i for i in range(3) if i != up]
    d = points[:, 1] - points[:, 0]
    length = np.hypot(d[:, a1], d[:, a2])
    both = planted[:, 0] & planted[:, 1] & (length > 0.25 * max(float(length.max()), 1e-300))
    heading = np.unwrap(np.arctan2(d[:, a2], d[:, a1]))
    limit = math.radians(MAX_HEADING_TURN_DEG)
    for first, last in runs_of(both):
        turn[first : last + 1, 0] = limit * np.tanh((heading[first] - heading[first : last + 1]) / limit)
    weight = fill_between(turn, both, blend_frames)
    return turn[:, 0], weight
