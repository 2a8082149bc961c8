"""The solver's iteration, written once for every backend.

One iteration, for any method (the rules of this module; backends only
evaluate, give the Jacobian and compute the update):

    1. Evaluate the effector end points ``p`` and the exact Jacobian ``J``
       (rows weighted by ``√w`` per effector); ``e = target − p``.
    2. With the limit bias on, a secondary task ``z = κ(θ_mid − θ)`` for each
       limited DOF, pulling it towards the middle of its range, is projected
       into the null space of ``J``: ``Δθ = z + J⁺(e − J z)``, where ``J⁺`` is
       the method's inverse (``pinv``: ``Jᵀ(JJᵀ)⁻¹``; ``dls``: ``Jᵀ(JJᵀ + λ²I)⁻¹``
       with ``λ = damping·min(|e|, cap)``; ``sdls``: Buss and Kim's per-singular
       value damping). ``κ`` fades as the error falls below half the chain's
       reach (:func:`bias_gain`).
    3. Limits, as an active set: every DOF that sits at a limit and whose
       update pushes past it is removed (its column and its ``z`` zeroed) and
       the update is recomputed without it, until no such DOF is left.
    4. ``Δθ`` is scaled by ``step`` and capped at ``max_joint_step`` per DOF.
    5. Line search: take the update (a DOF that would cross a limit inside
       the step stops at it) only if it lowers ``Σ w|e|²`` and keeps every
       weighted distance ``√w|e|`` at or below the largest one at the start of
       the attempt (or the secondary objective's residual there, if larger;
       times ``1 + 1e-12``); otherwise halve it, up to
       :data:`BACKTRACKS` times. If none is acceptable with the pull ``z``, the
       update is recomputed without it and searched again; no acceptable
       update then means the attempt has stalled.
    6. Progress: an iteration is *slow* when it lowers ``√(Σ w|e|²)`` by less
       than ``stall_tolerance · min(√(Σ w|e|²), reach·√(Σ w))``
       (:func:`progress_scale`); ``stall_iterations`` slow iterations in a row
       end the attempt as stalled.
    7. A secondary objective (pole targets: ``ev.sec``, in file units, 0 when
       there is none) is a pull in the null space of ``J``, added with the
       mid-range pull and dropped with it (step 5). A lane converges when its
       effectors are within ``epsilon`` *and* ``sec < epsilon``; a lane whose
       effectors are within ``epsilon`` but whose secondary objective can make
       no more progress (no acceptable update, or stalled) has converged too.

The loop runs over *lanes*: independent problems on one chain, each with its
own error, step scale, active set and stop reason. A backend of one problem
has one lane, whose values are plain Python floats and bools
(:data:`SCALAR_OPS`); a batched backend holds arrays with one entry per lane
(:data:`ARRAY_OPS`). The loop only combines lane values with arithmetic,
comparisons, ``&``, ``|`` and the few functions of :class:`LaneOps`.

Once fewer than :data:`NARROW_FRACTION` of the lanes it works on are still
live, the loop *narrows* to them (:meth:`Backend.narrow`): the stopped lanes'
outcome is kept aside and merged back at the end, so an iteration costs what
its live lanes cost. A lane's solve is the same either way (one lane is never
narrowed).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from .settings import REASONS, IKSettings

LaneFloat = float | NDArray[np.float64]
"""A lane value: a float for one problem, ``(L,)`` for lanes."""
LaneBool = bool | NDArray[np.bool_]
"""A lane mask: a bool for one problem, ``(L,)`` for lanes."""
LaneInt = int | NDArray[np.int64]
"""Lane counts or codes: an int for one problem, ``(L,)`` for lanes."""

#: Halvings of the step the line search tries before the update is rejected.
BACKTRACKS = 8
#: Tolerance on the "never above the largest starting distance" bound.
BOUND_SLACK = 1e-12
#: The loop narrows to the live lanes when fewer than this fraction of those it works on are live.
NARROW_FRACTION = 0.75

#: Stop reasons as lane codes: ``REASONS[code]``.
CONVERGED, MAX_ITERATIONS, STALLED, SINGULAR = (
    REASONS.index(r) for r in ("converged", "max_iterations", "stalled", "singular")
)


@dataclass(frozen=True)
class LaneOps:
    """The lane functions the loop needs: plain Python for one lane, numpy for many.

    Every argument and result is a lane value (:data:`LaneFloat`, :data:`LaneBool`,
    :data:`LaneInt`: a Python scalar for one problem, ``(L,)`` for lanes) unless said.

    Attributes:
        minimum, maximum: ``(a, b) -> `` the lane-wise min and max.
        sqrt: ``(a) ->`` the lane-wise square root.
        where: ``(mask, a, b) ->`` ``a`` where ``mask``, else ``b``.
        any: ``(mask) -> bool``: some lane is true.
        full_like: ``(lane values, v) ->`` ``v`` in every lane.
        count: ``(mask) -> int``: how many lanes are true.
        take: ``(lane values, indices (m,)) ->`` those lanes' values (a lane-independent
            scalar as it is).
        put: ``(lane values, indices (m,), values of those lanes) ->`` a copy with them replaced.
    """

    minimum: Callable[[Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    sqrt: Callable[[Any], Any]
    where: Callable[[Any, Any, Any], Any]
    any: Callable[[Any], bool]
    full_like: Callable[[Any, Any], Any]
    count: Callable[[Any], int]
    take: Callable[[Any, NDArray[np.int64]], Any]
    put: Callable[[Any, NDArray[np.int64], Any], Any]


def _pick(c: bool, a: Any, b: Any) -> Any:
    return a if c else b


def _take(x: Any, idx: Any) -> Any:
    return x[idx] if np.ndim(x) else x


def _put(full: Any, idx: Any, part: Any) -> Any:
    out = np.array(full, copy=True)
    out[idx] = part
    return out


def _one_lane(*_: Any) -> Any:
    raise AssertionError("one lane is never narrowed")


SCALAR_OPS = LaneOps(min, max, math.sqrt, _pick, bool, lambda x, v: v, int, _one_lane, _one_lane)
ARRAY_OPS = LaneOps(
    np.minimum,
    np.maximum,
    np.sqrt,
    np.where,
    np.any,
    lambda x, v: np.full(np.shape(x), v),
    np.count_nonzero,
    _take,
    _put,
)


Q_co = TypeVar("Q_co", covariant=True)


class Evaluation(Protocol[Q_co]):
    """What the loop reads of a backend's evaluation, lane values (a float for one problem,
    ``(L,)`` for lanes).

    Attributes (read only):
        q: The values evaluated, in the backend's representation (one problem: a list
            of the columns or ``(n_vars,)``; lanes: ``(L, n_vars)``).
        err: Largest effector error (a distance; ``w_o·angle`` for an orientation), file units.
        merit: ``Σ w |e|²`` (plus a small multiple of ``sec²``), file units squared.
        wmax: Largest weighted error ``√w |e|``, file units.
        sec: The secondary objective's residual, file units (0: none or met).
    """

    @property
    def q(self) -> Q_co: ...
    @property
    def err(self) -> LaneFloat: ...
    @property
    def merit(self) -> LaneFloat: ...
    @property
    def wmax(self) -> LaneFloat: ...
    @property
    def sec(self) -> LaneFloat: ...


Q = TypeVar("Q")
E = TypeVar("E", bound=Evaluation[Any])
D = TypeVar("D")
F = TypeVar("F")
V = TypeVar("V")
M = TypeVar("M")


class Backend(Protocol[Q, E, D, F, V, M]):
    """Evaluation, Jacobian and update of one or many problems on one chain.

    ``Backend[Q, E, D, F, V, M]``:

    * ``Q``: the backend's values of the chain (one problem: the columns as a list,
      or ``(n_vars,)``; lanes: ``(L, n_vars)``);
    * ``E``: its :class:`Evaluation` at ``ev.q``;
    * ``D``: an update (``(n,)``, a list, or ``(L, n)``; None where ``pinv`` finds
      ``JJᵀ`` singular);
    * ``F``: the columns the active set has dropped (indices, or an ``(n,)`` /
      ``(L, n)`` mask); None: none dropped;
    * ``V``, ``M``: lane values and lane masks (``float``, ``bool`` for one problem;
      ``(L,)`` arrays for lanes), combined with :data:`SCALAR_OPS` or :data:`ARRAY_OPS`.

    Attributes:
        ops: The lane functions of ``V`` and ``M``.
        limited: It has limits (the active set runs).
        n_columns: ``n``, the free DOFs.
        secondary: It has a secondary objective (pulled with the mid-range pull).
    """

    ops: LaneOps
    limited: bool
    n_columns: int
    secondary: bool

    def evaluate(self, q: Q, lanes: M | None = None) -> E:
        """The evaluation at ``q``; only the ``lanes`` (None: all) are read, so a backend of
        many lanes may leave the others out (merit ``inf``)."""
        ...

    def update(self, ev: E, lam: V, gain: V, free: F | None, pull: bool) -> tuple[D, M]:
        """``(J⁺(e − J z) + z, ok)`` with ``z = gain·(θ_mid − θ)`` (plus, with ``pull``, the
        secondary objective's null-space step); columns in ``free`` are zero; ``ok``: the
        lanes whose update exists (``pinv`` reports a singular ``JJᵀ`` as not ok)."""
        ...

    def pushed(self, ev: E, d: D, free: F | None) -> tuple[F | None, M]:
        """``(free with the DOFs at a limit that d pushes past it, lanes with any such DOF)``."""
        ...

    def max_abs(self, d: D) -> V:
        """The largest ``|d_j|`` per lane (0 without columns)."""
        ...

    def advance(self, q: Q, d: D, scale: V) -> Q:
        """``q + scale·d``, each DOF stopped at its limits (only called where ``d`` exists)."""
        ...

    def select(self, mask: M, new: E, old: E) -> E:
        """Per lane, the evaluation ``new`` where ``mask`` else ``old``."""
        ...

    def narrow(self, ev: E, keep: NDArray[np.int64]) -> tuple[Backend[Q, E, D, F, V, M], E]:
        """The problems of the lanes ``keep`` (indices) alone, and ``ev`` of those lanes
        (only called on a backend of several lanes)."""
        ...

    def merge(self, ev: E, rows: NDArray[np.int64], part: E) -> E:
        """``ev`` with the lanes ``rows`` replaced by the evaluation ``part`` of them."""
        ...


@dataclass
class Run(Generic[E]):
    """The outcome of :func:`iterate`, lane values.

    Attributes:
        ev: The evaluation of the final values (``ev.q``).
        err0: Largest effector distance at the start (lane floats).
        reason: Stop reason codes (lane ints, ``REASONS[code]``).
        trace: Per iteration, ``(err, moved)``: the error after it, and the lanes
            that took a step (a lane's history is its ``err`` where it moved).
    """

    ev: E
    err0: Any
    reason: Any
    trace: list[tuple[Any, Any]]


def bias_gain(cfg: IKSettings, err: Any, reach: float, ops: LaneOps) -> Any:
    """``κ`` while the error is large, fading linearly below half the chain's reach:
    it shapes big moves, not the final approach or small drags."""
    if reach <= 0.0:
        return ops.full_like(err, cfg.limit_bias)
    return cfg.limit_bias * ops.minimum(1.0, 2.0 * err / reach)


def progress_scale(merit_root: Any, reach_w: float, ops: LaneOps) -> Any:
    """The length an iteration's decrease of ``√merit`` is compared with (times ``stall_tolerance``).

    ``min(√merit, reach)``: relative to the error near the target (a fast final
    approach is never "slow"), but never more than the chain's reach. With
    the error alone, a target far out of reach made every useful stretching
    step look negligible (1e-3 of a distance of 1000 is more than a whole
    iteration's progress), and the arm stopped before it had straightened.
    """
    return ops.minimum(merit_root, reach_w) if reach_w > 0.0 else merit_root


def iterate(
    backend: Backend[Q, E, Any, Any, Any, Any],
    q: Q,
    cfg: IKSettings,
    *,
    budget: Any,
    reach: float,
    sqrt_sum_w: float,
    lam_cap: Any,
    bias_on: Any,
    start: Any = None,
) -> Run[E]:
    """Run the iteration of the module docstring from ``q`` until every lane stops.

    Args:
        backend: The problem(s).
        q: Start values.
        cfg: Settings (method-independent rules read from it).
        budget: Iterations allowed (lane ints).
        reach: The chain's largest summed bone length, file units.
        sqrt_sum_w: ``√(Σ w)`` over the effectors (1 for one effector).
        lam_cap: Cap on ``|e|`` in ``λ = damping·|e|``, file units (lane values;
            ``inf``: none).
        bias_on: Lanes where the limit bias applies (lane bools).
        start: The evaluation at ``q``, when the caller has it (None: evaluated here).
    """
    ops = backend.ops
    where, minimum, maximum, sqrt, any_ = ops.where, ops.minimum, ops.maximum, ops.sqrt, ops.any
    evaluate, update, select = backend.evaluate, backend.update, backend.select
    eps, step, max_step = cfg.epsilon, cfg.step, cfg.max_joint_step
    reach_w = reach * sqrt_sum_w
    cap_w = lam_cap * sqrt_sum_w
    ev = evaluate(q) if start is None else start
    err0 = ev.err
    # A secondary objective may move the effectors (second order) as far as its own residual.
    bound = maximum(ev.wmax, ev.sec) * (1.0 + BOUND_SLACK)
    reason = ops.full_like(err0, MAX_ITERATIONS)
    slow = it = ops.full_like(err0, 0)
    live = ops.full_like(err0, True)
    none = ops.full_like(err0, False)
    no_gain = ops.full_like(err0, 0.0)
    trace: list[tuple[Any, Any]] = []
    # Narrowing: the lanes worked on are rows (indices into all lanes; None: all),
    # the others' outcome is in kept_ev and kept_reason.
    top, rows, width = backend, None, ops.count(live)
    kept_ev: Any = None
    kept_reason: Any = None
    not_moved = none
    # Lane masks combine with & and |; "x ^ True" is "not x" for Python bools and
    # numpy bool arrays alike. Reasons change only where a lane stops.
    while True:
        done = live & (ev.err < eps) & (ev.sec < eps)
        if any_(done):
            reason = where(done, CONVERGED, reason)
        live = live & (done ^ True) & (it < budget)
        if not any_(live):
            break
        if ops.count(live) < NARROW_FRACTION * width:  # never with one lane
            keep = np.flatnonzero(live)
            kept_ev = ev if rows is None else top.merge(kept_ev, rows, ev)
            kept_reason = reason if rows is None else ops.put(kept_reason, rows, reason)
            rows = keep if rows is None else rows[keep]
            backend, ev = backend.narrow(ev, keep)
            evaluate, update, select = backend.evaluate, backend.update, backend.select
            bound, reason, slow, it, live, budget, cap_w, bias_on, none, no_gain = (
                ops.take(x, keep) for x in (bound, reason, slow, it, live, budget, cap_w, bias_on, none, no_gain)
            )
            width = keep.size
        lam = cfg.damping * minimum(sqrt(ev.merit), cap_w)
        trying = live
        accepted = dropped_last = none
        ok_last = live
        evn = ev
        # With the mid-range pull first; lanes with no acceptable update with it
        # try again without it (far from the target the damped J⁺ hardly projects
        # z out of the task).
        for with_bias in (True, False):
            gain = bias_gain(cfg, ev.err, reach, ops) * bias_on if with_bias else no_gain
            free = None
            d, ok = update(ev, lam, gain, free, with_bias)
            dropped = none
            if backend.limited:
                for _ in range(backend.n_columns + 1):  # the active set
                    free, pushed = backend.pushed(ev, d, free)
                    pushed = pushed & ok & trying
                    if not any_(pushed):
                        break
                    dropped = dropped | pushed
                    d, ok = update(ev, lam, gain, free, with_bias)
            idle = trying ^ True
            ok_last = (trying & ok) | (ok_last & idle)
            dropped_last = (trying & dropped) | (dropped_last & idle)
            pending = trying & ok
            scale = minimum(step, max_step / maximum(backend.max_abs(d), 1e-300))
            for _ in range(BACKTRACKS):
                if not any_(pending):
                    break
                evc = evaluate(backend.advance(ev.q, d, scale), pending)
                good = pending & (evc.merit < ev.merit) & (evc.wmax <= bound)
                evn = select(good, evc, evn)
                accepted = accepted | good
                pending = pending & (good ^ True)
                scale = scale * 0.5
            trying = trying & (accepted ^ True) & ((gain > 0.0) | backend.secondary)
            if not any_(trying):
                break
        failed = live & (accepted ^ True)
        if any_(failed):  # no update (pinv: singular), or none that lowers the error
            stuck = where(ok_last, STALLED, where(dropped_last, STALLED, SINGULAR))
            reason = where(failed, where(ev.err < eps, CONVERGED, stuck), reason)
        it = it + accepted
        merit_root = sqrt(ev.merit)
        is_slow = merit_root - sqrt(evn.merit) < cfg.stall_tolerance * progress_scale(merit_root, reach_w, ops)
        slow = (slow + 1) * is_slow  # read only where the lane moved
        ev = evn
        if rows is None:
            trace.append((ev.err, accepted))
        else:
            trace.append((ops.put(kept_ev.err, rows, ev.err), ops.put(not_moved, rows, accepted)))
        stalled = accepted & (slow >= cfg.stall_iterations) & ((ev.err >= eps) | (ev.sec >= eps))
        if any_(stalled):
            reason = where(stalled, where(ev.err < eps, CONVERGED, STALLED), reason)
        live = accepted & (stalled ^ True)
    if rows is not None:
        ev, reason = top.merge(kept_ev, rows, ev), ops.put(kept_reason, rows, reason)
    return Run(ev, err0, reason, trace)
