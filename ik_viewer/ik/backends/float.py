"""One effector, ``dls``, in plain Python floats: the interactive drag's backend."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from itertools import compress, repeat
from operator import add, ge, le, mul
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.ik.backends.base import LIMIT_SNAP, PUSH_TOLERANCE, one_lane
from ik_viewer.ik.kernels.codegen import generate_normal_sums, generate_step
from ik_viewer.ik.linalg import solve3, solve_normal
from ik_viewer.ik.loop import SCALAR_OPS, Backend
from ik_viewer.ik.pose_tasks import orientation_error
from ik_viewer.ik.stiffness import faded_scales


class _FloatEval:
    __slots__ = ("at_limits", "e", "err", "merit", "normal", "p", "q", "rows", "scaled", "sec", "wmax")

    def __init__(
        self, q: list[float], p: Sequence[float], rows: list[list[float]], e: list[float], err: float, merit: float
    ) -> None:
        self.q, self.p, self.rows, self.e, self.err, self.merit = q, p, rows, e, err, merit
        self.wmax = err
        self.sec = 0.0
        self.scaled: list[list[float]] | None = None  # the rows times the column scales, once per evaluation
        self.at_limits: tuple[list[int], list[int]] | None = None  # the columns at their lower, upper limits
        # From the normal-equations kernel: (A, c, u, the scales they were built with); rows are then J·S.
        self.normal: tuple[tuple[float, ...], tuple[float, ...], list[float], list[float] | None] | None = None

    def scaled_rows(self, sc: list[float]) -> list[list[float]]:
        """The rows times the column scales ``sc`` (``J·S``), computed on the first update that needs them."""
        if self.scaled is None:
            self.scaled = [list(map(mul, row, sc)) for row in self.rows]
        return self.scaled


class FloatBackend:
    """One effector, ``dls``, Python floats; ``q`` is a list of the columns' values.

    The effector has a position target, an orientation target or both: 3 or 6
    rows. With stiffness, the update is the weighted damped least squares
    ``W⁻¹Jᵀ(JW⁻¹Jᵀ + λ²I)⁻¹r`` (``W`` the diagonal of the stiffnesses) and the
    mid-range pull is ``W⁻¹z``, solved as :func:`weighted_step` solves it: in the
    scaled columns ``J·S`` (``S = W^-1/2``), the step scaled back by ``S``.
    ``(JSSJᵀ + λ²I)`` is 3x3 and inverted by its adjugate (6x6 with an
    orientation: numpy, :func:`solve_normal`); a singular one (only possible
    with ``λ = 0``) means no update.

    A position target alone is evaluated by the chain's normal-equations kernel
    (:meth:`~ik_viewer.ik.chain.Chain.normal_kernel`): one call gives the error,
    ``J·S``, ``(JS)(JS)ᵀ`` and ``(JS)·u`` (``u`` the scaled pull to mid-range), so an
    update without dropped DOFs is the 3x3 solve and one pass over the columns; an
    evaluation within the tolerance stops at the FK (the loop ends there).
    """

    ops = SCALAR_OPS
    secondary = False

    def __init__(
        self,
        *,
        kernel: Callable[..., Any],
        base: tuple[float, ...],
        values: list[float],
        fixed: list[float],
        goal: tuple[float, float, float] | None,
        limits: tuple[Sequence[float], Sequence[float], Sequence[float]] | None,
        R_world_target: Sequence[float] | None = None,
        w_orientation: float = 0.0,
        inverse_stiffness: Sequence[float] | None = None,
        normal: Callable[[bool], Callable[..., Any]] | None = None,
        epsilon: float = 0.0,
    ) -> None:
        """``kernel``, ``base``, ``values``: the chain's generated evaluator and its
        inputs (:meth:`~ik_viewer.ik.chain.Chain.python_kernel`, with the
        effector's frame when there is an orientation target); ``fixed``: the
        chain variables after the columns; ``goal``: the position target or
        None; ``limits``: ``(lower, upper, middle of the range or NaN)`` per
        column, as for :class:`Limits`; ``R_world_target``: the orientation
        target, 9 floats row-major, or None; ``w_orientation``: file units per
        radian; ``inverse_stiffness``: ``1/stiffness`` per column, or None for 1; ``normal``: for a
        position target alone, ``normal(scaled)`` gives the chain's normal-equations kernel
        (:meth:`~ik_viewer.ik.chain.Chain.normal_kernel`), which then evaluates (None: ``kernel``);
        ``epsilon``: the solve's tolerance (an evaluation within it, where the loop stops, computes
        no Jacobian)."""
        self.epsilon = epsilon
        self.kernel, self.base, self.values, self.fixed, self.goal = kernel, base, values, fixed, goal
        self.normal = normal if goal is not None and R_world_target is None else None
        self.limited = limits is not None
        self.lo, self.hi, self.mids = limits or ((), (), ())
        # A step that ends within LIMIT_SNAP of a limit ends on it (advance; computed there, on first use).
        self.snap: tuple[list[float], list[float]] | None = None
        self.n_columns = len(self.lo)  # only read by the active set, which needs limits
        self.R_target = None if R_world_target is None else tuple(R_world_target)
        self.w_o = w_orientation
        self.stiffen(None if inverse_stiffness is None else [math.sqrt(w) for w in inverse_stiffness])
        # The update's step from the normal equations, unrolled, per (scaled, pulled) (on first use).
        self.steps: dict[tuple[bool, bool], Callable[..., list[float]]] | None = None
        self.largest: tuple[list[float] | None, float] = (None, 0.0)  # an update and its largest |d_j|

    def with_stiffness(self, err0: float, reach: float, inverse_stiffness: NDArray[np.float64]) -> FloatBackend:
        """This backend with the stiffness ``1/k`` per column faded by the start error
        (:func:`~ik_viewer.ik.stiffness.faded_scales`): set in place, an evaluation stays valid."""
        self.stiffen(faded_scales(inverse_stiffness, err0, reach))
        return self

    def stiffen(self, scales: list[float] | None) -> None:
        """Set the column scales ``1/√stiffness`` (None: all 1) before a solve (evaluations do not
        depend on them: one taken before stays valid)."""
        self.sc = scales
        # The normal-equations kernel that reads these scales (looked up once, not per evaluation).
        self.normal_fn = None if self.normal is None else self.normal(scales is not None)

    def evaluate(self, theta: list[float], lanes: bool | None = None) -> _FloatEval:
        if self.normal is not None:
            return self._evaluate_normal(theta)
        p, rows = self.kernel(theta + self.fixed, self.base, self.values, True)
        e: list[float] = []
        out: list[list[float]] = []
        d2 = o2 = 0.0
        if self.goal is not None:
            gx, gy, gz = self.goal
            e = [gx - p[0], gy - p[1], gz - p[2]]
            out = rows[:3]
            d2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
        if self.R_target is not None:
            w = self.w_o
            ox, oy, oz = orientation_error(self.R_target, p[3:12])
            e = [*e, w * ox, w * oy, w * oz]
            out = [*out, *([w * x for x in row] for row in rows[3:6])]
            o2 = w * w * (ox * ox + oy * oy + oz * oz)
        return _FloatEval(theta, p, out, e, math.sqrt(max(d2, o2)), d2 + o2)

    def _evaluate_normal(self, theta: list[float], eps: float | None = None) -> _FloatEval:
        """:meth:`evaluate` by the normal-equations kernel (a position target alone); within the
        tolerance ``eps`` (default the solve's) the target is met and no Jacobian is computed."""
        assert self.normal_fn is not None
        sc = self.sc
        p, e, d2, err, eqs = self.normal_fn(
            theta + self.fixed if self.fixed else theta,
            self.base,
            self.values,
            sc,
            self.goal,
            self.epsilon if eps is None else eps,
        )
        ev = _FloatEval(theta, p, [], list(e), err, d2)
        if eqs is not None:
            x, y, z, A, c, u = eqs
            ev.rows, ev.normal = [x, y, z], (A, c, u, sc)
        return ev

    def update(
        self, ev: _FloatEval, lam: float, gain: float, free: tuple[int, ...] | None, pull: bool = True
    ) -> tuple[list[float] | None, bool]:
        if self.normal is not None:
            return self._update_normal(ev, lam, gain, free)
        # In the scaled columns (θ = S·φ): rows J·S, the pull S·gain·(θ_mid − θ), the step S·(…).
        sc = self.sc
        rows = ev.rows if sc is None else ev.scaled if ev.scaled is not None else ev.scaled_rows(sc)
        z: list[float] | None = None
        if gain > 0.0:
            if sc is None:
                z = [0.0 if m != m else gain * (m - t) for m, t in zip(self.mids, ev.q, strict=True)]
            else:
                z = [0.0 if m != m else gain * (m - t) * c for m, t, c in zip(self.mids, ev.q, sc, strict=True)]
        if free is not None:  # the DOFs dropped by the active set
            rows = [list(row) for row in rows]
            for j in free:
                for row in rows:
                    row[j] = 0.0
                if z is not None:
                    z[j] = 0.0
        r = ev.e
        if z is not None:
            r = [ri - sum(map(mul, row, z)) for ri, row in zip(r, rows, strict=True)]
        d = solve_normal(rows, r, lam * lam)
        if d is None:
            return None, False
        if sc is not None:
            d = list(map(mul, d, sc)) if z is None else [(x + y) * c for x, y, c in zip(d, z, sc, strict=True)]
        elif z is not None:
            d = list(map(add, d, z))
        return d, True

    def _update_normal(
        self, ev: _FloatEval, lam: float, gain: float, free: tuple[int, ...] | None
    ) -> tuple[list[float] | None, bool]:
        """:meth:`update` from the kernel's normal equations: ``A = (JS)(JS)ᵀ``, ``c = (JS)u``, the
        pull ``z = gain·u`` (scaled columns); the DOFs in ``free`` zeroed in ``J·S`` and ``u``."""
        sc = self.sc
        if ev.normal is None:  # the target was met (not asked for by the loop): the equations now
            fresh = self._evaluate_normal(ev.q, -math.inf)
            ev.rows, ev.normal = fresh.rows, fresh.normal
        elif ev.normal[3] is not sc:  # evaluated before the stiffness was set (the attempt's first)
            self._rescale(ev)
        assert ev.normal is not None
        A, c, u, _ = ev.normal
        jx, jy, jz = ev.rows
        if free is None:
            a00, a01, a02, a11, a12, a22 = A
            c0, c1, c2 = c
        else:  # the DOFs dropped by the active set: their columns and pull zeroed
            jx, jy, jz, u = list(jx), list(jy), list(jz), list(u)
            for j in free:
                jx[j] = jy[j] = jz[j] = u[j] = 0.0
            (a00, a01, a02, a11, a12, a22), (c0, c1, c2) = generate_normal_sums(len(jx)).fn(jx, jy, jz, u)
        lam2 = lam * lam
        r0, r1, r2 = ev.e
        if gain > 0.0:
            r0, r1, r2 = r0 - gain * c0, r1 - gain * c1, r2 - gain * c2
        y = solve3(a00 + lam2, a01, a02, a11 + lam2, a12, a22 + lam2, r0, r1, r2)
        if y is None:
            return None, False
        y0, y1, y2 = y
        steps = self.steps
        if steps is None:
            n = len(jx)
            steps = self.steps = {(a, b): generate_step(n, a, b).fn for a in (False, True) for b in (False, True)}
        return steps[sc is not None, gain > 0.0](jx, jy, jz, u, sc, y0, y1, y2, gain), True

    def _rescale(self, ev: _FloatEval) -> None:
        """Bring an evaluation of the normal-equations kernel to the current column scales: from
        unit scales in Python (the same floats the kernel gives), else by evaluating again."""
        assert ev.normal is not None
        sc = self.sc
        if ev.normal[3] is not None or sc is None:
            fresh = self._evaluate_normal(ev.q, -math.inf)
            ev.rows, ev.normal = fresh.rows, fresh.normal
            return
        jx, jy, jz = (list(map(mul, row, sc)) for row in ev.rows)
        u = list(map(mul, ev.normal[2], sc))
        A, c = generate_normal_sums(len(jx)).fn(jx, jy, jz, u)
        ev.rows, ev.normal = [jx, jy, jz], (A, c, u, sc)

    def pushed(
        self, ev: _FloatEval, d: list[float] | None, free: tuple[int, ...] | None
    ) -> tuple[tuple[int, ...] | None, bool]:
        if d is None:
            return free, False
        at = ev.at_limits
        if at is None:  # the DOFs at a limit: once per evaluation, however many rounds the active set takes
            q, cols = ev.q, range(len(ev.q))
            at = ev.at_limits = (list(compress(cols, map(le, q, self.lo))), list(compress(cols, map(ge, q, self.hi))))
        at_lo, at_hi = at
        if not at_lo and not at_hi:
            return free, False
        largest = max(map(abs, d), default=0.0)
        self.largest = (d, largest)  # max_abs(d) of the same update: read, not computed again
        tiny = PUSH_TOLERANCE * largest
        hit = [j for j in at_lo if d[j] < -tiny] + [j for j in at_hi if d[j] > tiny]
        if not hit:
            return free, False
        return (free or ()) + tuple(sorted(hit)), True

    def max_abs(self, d: list[float] | None) -> float:
        if d is self.largest[0]:
            return self.largest[1]
        return max(map(abs, d)) if d else 0.0

    def advance(self, theta: list[float], d: list[float] | None, scale: float) -> list[float]:
        assert d is not None  # the loop advances only where the update exists
        if self.limited:  # t + scale·dj, stopped at a limit it ends within LIMIT_SNAP of or beyond
            snap = self.snap
            if snap is None:
                snap = self.snap = ([a + LIMIT_SNAP for a in self.lo], [b - LIMIT_SNAP for b in self.hi])
            return [
                b if (c := t + x * scale) >= bs else a if c <= as_ else c
                for t, x, a, as_, b, bs in zip(theta, d, self.lo, snap[0], self.hi, snap[1])
            ]
        return list(map(add, theta, map(mul, d, repeat(scale))))

    @staticmethod
    def select(mask: bool, new: _FloatEval, old: _FloatEval) -> _FloatEval:
        return new if mask else old

    narrow = merge = staticmethod(one_lane)

    def finish(self, ev: _FloatEval) -> tuple[list[float], tuple[float, ...]]:
        """``(chain variables, effector end points)`` of the loop's result."""
        return ev.q + self.fixed, tuple(ev.p)


def _is_a_backend(
    b: FloatBackend,
) -> Backend[list[float], _FloatEval, list[float] | None, tuple[int, ...], float, bool]:
    """For the type checker: :class:`FloatBackend` is a :class:`~ik_viewer.ik.loop.Backend` of these types."""
    return b
