"""One effector, ``dls``, in plain Python floats: the interactive drag's backend."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from operator import add, mul
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.ik.backends.base import LIMIT_SNAP, PUSH_TOLERANCE, one_lane
from ik_viewer.ik.linalg import solve_normal
from ik_viewer.ik.loop import SCALAR_OPS, Backend
from ik_viewer.ik.pose_tasks import orientation_error
from ik_viewer.ik.stiffness import faded_scales


class _FloatEval:
    __slots__ = ("e", "err", "merit", "p", "q", "rows", "scaled", "sec", "wmax")

    def __init__(
        self, q: list[float], p: Sequence[float], rows: list[list[float]], e: list[float], err: float, merit: float
    ) -> None:
        self.q, self.p, self.rows, self.e, self.err, self.merit = q, p, rows, e, err, merit
        self.wmax = err
        self.sec = 0.0
        self.scaled: list[list[float]] | None = None  # the rows times the column scales, once per evaluation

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
    ) -> None:
        """``kernel``, ``base``, ``values``: the chain's generated evaluator and its
        inputs (:meth:`~ik_viewer.ik.chain.Chain.python_kernel`, with the
        effector's frame when there is an orientation target); ``fixed``: the
        chain variables after the columns; ``goal``: the position target or
        None; ``limits``: ``(lower, upper, middle of the range or NaN)`` per
        column, as for :class:`Limits`; ``R_world_target``: the orientation
        target, 9 floats row-major, or None; ``w_orientation``: file units per
        radian; ``inverse_stiffness``: ``1/stiffness`` per column, or None for 1."""
        self.kernel, self.base, self.values, self.fixed, self.goal = kernel, base, values, fixed, goal
        self.limited = limits is not None
        self.lo, self.hi, self.mids = limits or ((), (), ())
        self.n_columns = len(self.lo)  # only read by the active set, which needs limits
        self.R_target = None if R_world_target is None else tuple(R_world_target)
        self.w_o = w_orientation
        self.stiffen(None if inverse_stiffness is None else [math.sqrt(w) for w in inverse_stiffness])

    def with_stiffness(self, err0: float, reach: float, inverse_stiffness: NDArray[np.float64]) -> FloatBackend:
        """This backend with the stiffness ``1/k`` per column faded by the start error
        (:func:`~ik_viewer.ik.stiffness.faded_scales`): set in place, an evaluation stays valid."""
        self.stiffen(faded_scales(inverse_stiffness, err0, reach))
        return self

    def stiffen(self, scales: list[float] | None) -> None:
        """Set the column scales ``1/√stiffness`` (None: all 1) before a solve (evaluations do not
        depend on them: one taken before stays valid)."""
        self.sc = scales

    def evaluate(self, theta: list[float], lanes: bool | None = None) -> _FloatEval:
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

    def update(
        self, ev: _FloatEval, lam: float, gain: float, free: tuple[int, ...] | None, pull: bool = True
    ) -> tuple[list[float] | None, bool]:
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

    def pushed(
        self, ev: _FloatEval, d: list[float] | None, free: tuple[int, ...] | None
    ) -> tuple[tuple[int, ...] | None, bool]:
        if d is None:
            return free, False
        tiny = PUSH_TOLERANCE * max(map(abs, d), default=0.0)
        hit = [
            j
            for j, (dj, t, a, b) in enumerate(zip(d, ev.q, self.lo, self.hi, strict=True))
            if (dj < -tiny and t <= a) or (dj > tiny and t >= b)
        ]
        if not hit:
            return free, False
        return (free or ()) + tuple(hit), True

    def max_abs(self, d: list[float] | None) -> float:
        return max(map(abs, d)) if d else 0.0

    def advance(self, theta: list[float], d: list[float] | None, scale: float) -> list[float]:
        assert d is not None  # the loop advances only where the update exists
        if self.limited:
            return [
                b if c >= b - LIMIT_SNAP else a if c <= a + LIMIT_SNAP else c
                for c, a, b in zip((t + scale * dj for t, dj in zip(theta, d, strict=True)), self.lo, self.hi)
            ]
        return [t + scale * dj for t, dj in zip(theta, d, strict=True)]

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
