"""Backends of the solver loop (:mod:`ik_viewer.ik.loop`): evaluation, Jacobian, update.

* :class:`FloatBackend`: one effector, ``dls``, plain Python floats. The
  interactive hot path: for the tens of DOFs of a real body, small numpy
  calls (about a microsecond each) would cost more than the arithmetic.
* :class:`ArrayBackend`: one problem, any method and any number of
  effectors, numpy linear algebra over the generated kernel's or the numpy
  evaluator's Jacobian.
* :class:`LaneBackend`: many problems on one chain at once (for example the
  frames of a clip), numpy arrays with a leading lane axis; the lane values
  of the loop are arrays.

A backend owns the problem's data (targets, weights, limits, the middle of
the ranges) and applies the rules the loop hands it (``λ``, the bias gain,
the active set, the step scale); every decision stays in the loop.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from operator import add, mul
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .loop import ARRAY_OPS, SCALAR_OPS
from .pose_tasks import PoseTasks, orientation_error

Array = NDArray[np.float64]
#: A DOF at a limit is pushed into it by a step only beyond this fraction of the step's largest
#: component: a component at rounding level has no sign worth acting on (two evaluators of the
#: same chain, equal to the last bits, then agree on the active set).
PUSH_TOLERANCE = 1e-12
#: A step that ends within this of a limit (radians, file units) ends on it: whether a DOF
#: is at its limit must not hang on the last bit of the step.
LIMIT_SNAP = 1e-12
#: A lane backend evaluates only the lanes the loop will read when they are fewer than this
#: fraction of all (the line search's later halvings).
SUBSET_FRACTION = 0.5
Evaluator = Callable[[Array], tuple[Array, Array]]
"""``evaluate(q) -> (p (3k,), J (3k, n))`` at chain variables ``q``."""


# --------------------------------------------------------------------------- linear algebra


def _clamp_max_abs(w: Array, d: float) -> Array:
    m = float(np.max(np.abs(w))) if w.size else 0.0
    return w if m <= d else w * (d / m)


def pinv_step(J: Array, e: Array) -> Array | None:
    """``Jᵀ(JJᵀ)⁻¹ e``, or None when ``JJᵀ`` is singular (eigenvalue ratio < 1e-12)."""
    A = J @ J.T
    w = np.linalg.eigvalsh(A)
    if not (w[-1] > 0.0 and w[0] > 1e-12 * w[-1]):
        return None
    return J.T @ np.linalg.solve(A, e)


#: ``dls``'s ``λ²`` is at least this fraction of the mean diagonal of ``JJᵀ``. A ``λ`` negligible
#: against ``JJᵀ`` (a lane at its target, ``|e|`` ~ 1e-12, still solved with the live ones; a
#: tiny ``damping``) left a rank-deficient ``JJᵀ + λ²I`` singular in floating point, and its
#: solve raised. With the floor the system is positive definite with room to spare (its
#: condition number at most ``m/SINGULAR_DAMPING``): a singular solve is a damped step. The
#: floor is a continuous ``max``, far below ``λ`` in an ordinary solve (``λ = damping·|e|``,
#: ``|e| >= epsilon``), where the step is the same to the last bit.
SINGULAR_DAMPING = 1e-12


def dls_damping(lam: float, diagonal_sum: float, m: int) -> float:
    """``λ²`` for a system ``JJᵀ`` of ``m`` rows whose diagonal sums to ``diagonal_sum``,
    floored at :data:`SINGULAR_DAMPING` of its mean diagonal."""
    return max(lam * lam, SINGULAR_DAMPING * diagonal_sum / m) if m else lam * lam


def dls_step(J: Array, e: Array, lam: float) -> Array:
    """``Jᵀ(JJᵀ + λ²I)⁻¹ e`` (``λ > 0``, ``λ²`` floored by :func:`dls_damping`: a
    rank-deficient ``J`` with a negligible ``λ`` gives a finite damped step)."""
    A = J @ J.T
    diagonal = A.flat[:: A.shape[0] + 1]
    A.flat[:: A.shape[0] + 1] = diagonal + dls_damping(lam, float(diagonal.sum()), A.shape[0])
    return J.T @ np.linalg.solve(A, e)


def sdls_step(J: Array, e: Array, gamma_max: float) -> Array:
    """Selectively damped least squares (Buss and Kim, 2005), one update.

    Each singular direction ``i`` gets its own bound on the joint change,
    ``γ_i = min(1, N_i / M_i) · γ_max``, where ``N_i = Σ_l ||u_i,l||`` measures
    how far the effectors move along ``u_i`` and ``M_i = σ_i⁻¹ Σ_j |v_ji| Σ_l
    ||J_l,j||`` how far the joint change ``σ_i⁻¹ v_i`` may move them; the sum is
    clamped to ``γ_max`` as well.
    """
    k = J.shape[0] // 3
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    rho = np.linalg.norm(J.reshape(k, 3, -1), axis=1).sum(axis=0)  # Σ_l ||J_l,j||, (n,)
    out = np.zeros(J.shape[1])
    if S.size == 0 or S[0] <= 0.0:
        return out
    for i in range(S.size):
        s = float(S[i])
        if s <= 1e-12 * float(S[0]):
            break
        u, v = U[:, i], Vt[i]
        alpha = float(u @ e)
        N = float(np.linalg.norm(u.reshape(k, 3), axis=1).sum())
        M = float(np.abs(v) @ rho) / s
        gamma = gamma_max * min(1.0, N / M) if M > 0.0 else gamma_max
        out += _clamp_max_abs((alpha / s) * v, gamma)
    return _clamp_max_abs(out, gamma_max)


def method_step(method: str, J: Array, r: Array, lam: float, gamma_max: float) -> Array | None:
    """The method's ``J⁺ r`` for one problem (None: ``pinv`` on a singular ``JJᵀ``)."""
    if method == "dls" and lam > 0.0:
        return dls_step(J, r, lam)
    if method == "sdls":
        return sdls_step(J, r, gamma_max)
    return pinv_step(J, r)


@dataclass(frozen=True)
class Limits:
    """Limits and the middle of the ranges of the columns (radians; file units for translation).

    Attributes:
        lower, upper: ``(n,)``, or ``(L, n)`` per lane: the ASF limits, widened to
            the start value where a DOF starts outside them (it may stay there,
            not go further).
        mids: ``(n,)``: the middle of each finite range, 0 elsewhere.
        biased: ``(n,)``: 1.0 where the range is finite (the bias pulls), else 0.
    """

    lower: Array
    upper: Array
    mids: Array
    biased: Array

    @classmethod
    def widened(cls, lower: Sequence[float], upper: Sequence[float], mids: Sequence[float], theta0: Array) -> Limits:
        """From the ASF limits and the middle of each range (NaN: none), widened to ``theta0``."""
        m = np.array(mids)
        finite = np.isfinite(m)
        return cls(np.minimum(lower, theta0), np.maximum(upper, theta0), np.where(finite, m, 0.0), finite * 1.0)

    def take(self, keep: NDArray[np.int64]) -> Limits:
        """The limits of the lanes ``keep`` (shared ones as they are)."""
        lower = self.lower[keep] if self.lower.ndim == 2 else self.lower
        upper = self.upper[keep] if self.upper.ndim == 2 else self.upper
        return Limits(lower, upper, self.mids, self.biased)


def _one_lane(*_: Any) -> Any:
    raise AssertionError("a backend of one problem is never narrowed")


#: From this many lanes on, :func:`lane_solve` factors the systems itself (below it, numpy's
#: per-matrix LAPACK calls cost less than the factorisation's numpy calls).
CHOLESKY_LANES = 64


def lane_solve(A: Array, b: Array) -> Array:
    """``(L, m)``: the solutions of the symmetric positive definite systems ``A x = b``
    (``(L, m, m)``, ``(L, m)``).

    For many lanes, a Cholesky factorisation vectorised over the lanes (the lane axis
    last, one step per column): numpy's batched ``solve`` runs one LAPACK call per
    small matrix, which costs more. A lane whose factorisation breaks down (not
    positive definite in floating point) is solved by the pseudo-inverse (the
    minimum-norm least-squares solution: a singular system has a defined one, and
    a regular indefinite one its inverse's); a lane with a non-finite entry gets
    NaN. The solver's systems are floored (:func:`dls_damping`) and never break down.
    """
    L, m = b.shape
    if L < CHOLESKY_LANES:
        try:
            return np.asarray(np.linalg.solve(A, b[..., None])[..., 0], dtype=np.float64)
        except np.linalg.LinAlgError:  # a lane singular to the last bit
            return _pinv_solve(A, b, np.ones(L, dtype=bool))
    # Right-looking: column j of the factor, then the rank-one update of the trailing
    # block's lower triangle in place, row by row (long vector operations into one
    # scratch array, no reductions over a middle axis); the forward substitution rides
    # along on b's copy.
    W = np.ascontiguousarray(A.transpose(1, 2, 0))  # (m, m, L), its lower triangle overwritten by the factor
    y = np.array(b.T)  # (m, L)
    tmp = np.empty((m, L))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # a breakdown: NaN, solved below
        for j in range(m):
            np.sqrt(W[j, j], out=W[j, j])
            piv = W[j, j]
            col = W[j + 1 :, j]
            col /= piv
            y[j] /= piv
            if j + 1 < m:
                y[j + 1 :] -= col * y[j]
                for i in range(j + 1, m):
                    t = tmp[: i - j]
                    np.multiply(col[: i - j], W[i, j], out=t)
                    W[i, j + 1 : i + 1] -= t
        for j in range(m - 1, -1, -1):  # back substitution, column by column
            y[j] /= W[j, j]
            if j:
                y[:j] -= W[j, :j] * y[j]
    out = y.T
    bad = ~np.all(np.isfinite(out), axis=1)
    if bad.any():
        out = out.copy()
        out[bad] = _pinv_solve(A[bad], b[bad], np.ones(int(bad.sum()), dtype=bool))
    return out


def _pinv_solve(A: Array, b: Array, lanes: NDArray[np.bool_]) -> Array:
    """``A⁺b`` per lane (symmetric ``A``, by its eigenvalues), NaN for a lane with a non-finite entry."""
    out = np.full(b.shape, np.nan)
    finite = np.all(np.isfinite(A.reshape(len(A), -1)), axis=1) & np.all(np.isfinite(b), axis=1) & lanes
    if finite.any():
        out[finite] = (np.linalg.pinv(A[finite], hermitian=True) @ b[finite][..., None])[..., 0]
    return out


# --------------------------------------------------------------------------- one effector, floats


def _inverse3(A: Sequence[Sequence[float]]) -> list[list[float]] | None:
    """The inverse of a 3x3 symmetric positive definite ``A`` (upper triangle read), by
    its adjugate; None when ``det A ≤ 1e-12·(trace A)³`` (singular for the solver)."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = A
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not det > 1e-12 * (a00 + a11 + a22) ** 3:
        return None
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    return [[c00 / det, c01 / det, c02 / det], [c01 / det, c11 / det, c12 / det], [c02 / det, c12 / det, c22 / det]]


def _solve_normal(rows: list[list[float]], r: list[float], lam2: float) -> list[float] | None:
    """``Jᵀ(JJᵀ + λ²I)⁻¹r`` for 3 rows (Python floats, the adjugate) or 6
    (position and orientation: numpy, cheaper at that size than 21 Python dot
    products); None when the system is singular (only possible with ``λ = 0``)."""
    if len(rows) != 3:
        J = np.array(rows)
        A = J @ J.T
        diagonal = A.flat[:: A.shape[0] + 1]
        if lam2 > 0.0:  # floored (dls_damping): A is regular, a singular J gives a damped step
            lam2 = max(lam2, SINGULAR_DAMPING * float(diagonal.sum()) / A.shape[0])
        A.flat[:: A.shape[0] + 1] = diagonal + lam2
        if lam2 <= 0.0 and not np.linalg.det(A) > 1e-12 * float(np.trace(A)) ** A.shape[0]:
            return None
        return (np.linalg.solve(A, np.array(r)) @ J).tolist()
    jx, jy, jz = rows
    A3 = [
        [sum(map(mul, jx, jx)) + lam2, sum(map(mul, jx, jy)), sum(map(mul, jx, jz))],
        [0.0, sum(map(mul, jy, jy)) + lam2, sum(map(mul, jy, jz))],
        [0.0, 0.0, sum(map(mul, jz, jz)) + lam2],
    ]
    inv = _inverse3(A3)
    if inv is None:
        return None
    y0, y1, y2 = (sum(map(mul, row, r)) for row in inv)
    return [x * y0 + v * y1 + w * y2 for x, v, w in zip(jx, jy, jz, strict=True)]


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
    orientation: numpy, :func:`_solve_normal`); a singular one (only possible
    with ``λ = 0``) means no update.
    """

    ops = SCALAR_OPS
    secondary = False

    def __init__(
        self,
        kernel: Callable[..., Any],
        base: tuple[float, ...],
        values: list[float],
        fixed: list[float],
        goal: tuple[float, float, float] | None,
        limits: tuple[Sequence[float], Sequence[float], Sequence[float]] | None,
        *,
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
        d = _solve_normal(rows, r, lam * lam)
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

    def advance(self, theta: list[float], d: list[float], scale: float) -> list[float]:
        if self.limited:
            return [
                b if c >= b - LIMIT_SNAP else a if c <= a + LIMIT_SNAP else c
                for c, a, b in zip((t + scale * dj for t, dj in zip(theta, d, strict=True)), self.lo, self.hi)
            ]
        return [t + scale * dj for t, dj in zip(theta, d, strict=True)]

    @staticmethod
    def select(mask: bool, new: Any, old: Any) -> Any:
        return new if mask else old

    narrow = merge = staticmethod(_one_lane)

    def finish(self, ev: _FloatEval) -> tuple[list[float], tuple[float, ...]]:
        """``(chain variables, effector end points)`` of the loop's result."""
        return ev.q + self.fixed, tuple(ev.p)


# --------------------------------------------------------------------------- one problem, numpy


class _ArrayEval:
    __slots__ = ("G", "Jw", "err", "ew", "merit", "p", "phi", "q", "sec", "wmax")

    def __init__(self, q: Array, p: Array, Jw: Array, ew: Array, err: float, merit: float, wmax: float) -> None:
        self.q, self.p, self.Jw, self.ew, self.err, self.merit, self.wmax = q, p, Jw, ew, err, merit, wmax
        self.sec = 0.0
        self.phi: Array | None = None  # pole swivel angles (n_poles,), NaN where undefined
        self.G: Array | None = None  # their rows ∂φ/∂θ (n_poles, n)


#: Weight of the poles' residual (the elbow's arc distance from the plane, squared) in the merit the
#: line search lowers: small, so a step is judged by the effectors first.
POLE_MERIT_WEIGHT = 0.01
#: Largest swivel change a pole asks for in one iteration, and largest change of a DOF its step makes, radians.
POLE_MAX_STEP = 0.5
#: Damping of the poles' step (radians of swivel per radian of DOF): bounds it where the limits leave little room.
POLE_DAMPING = 0.1


def weighted_step(method: str, J: Array, r: Array, lam: float, gamma_max: float, sc: Array | None) -> Array | None:
    """:func:`method_step` with per-column scales ``sc = 1/√stiffness`` (None: 1): the method's
    ``J⁺`` of ``J·diag(sc)``, scaled back, so a stiff DOF moves less (for ``dls``,
    ``W⁻¹Jᵀ(JW⁻¹Jᵀ + λ²I)⁻¹r``)."""
    if sc is None:
        return method_step(method, J, r, lam, gamma_max)
    d = method_step(method, J * sc, r, lam, gamma_max)
    return None if d is None else d * sc


def _onto_limits(cand: Array, limits: Limits) -> Array:
    """``cand`` clamped to the limits, and snapped onto one it ends within :data:`LIMIT_SNAP` of."""
    lo, hi = limits.lower, limits.upper
    return np.where(cand >= hi - LIMIT_SNAP, hi, np.where(cand <= lo + LIMIT_SNAP, lo, cand))


class _NumpyProblems:
    """What the numpy backends share: targets ``(..., k, 3)`` (one problem, or one
    per lane), weights per effector, limits, stiffness and the method's step."""

    secondary = False

    def __init__(
        self,
        evaluate: Callable[..., tuple[Array, Array]],
        n_columns: int,
        goal: Array,
        weights: Array | None,
        limits: Limits | None,
        method: str,
        gamma_max: float,
        inverse_stiffness: Array | None = None,
    ) -> None:
        self._evaluate, self.n_columns, self.method, self.gamma_max = evaluate, n_columns, method, gamma_max
        self.k = goal.shape[-2]
        self.g_flat = goal.reshape(*goal.shape[:-2], -1)
        self.wk = np.ones(self.k) if weights is None else weights
        self.root_w = np.sqrt(self.wk)
        self.sw = None if weights is None else np.repeat(self.root_w, 3)
        self.limits = limits
        self.limited = limits is not None
        self.winv = inverse_stiffness
        self.sc = None if inverse_stiffness is None else np.sqrt(inverse_stiffness)

    def _pull(self, q: Array, gain: Any) -> Array:
        """The mid-range pull ``W⁻¹·gain·(θ_mid − θ)`` on the limited columns (``q`` (..., n_vars))."""
        assert self.limits is not None
        z = (self.limits.mids - q[..., : self.n_columns]) * (self.limits.biased * gain)
        return z if self.winv is None else z * self.winv


class ArrayBackend(_NumpyProblems):
    """One problem, any method, any number of effectors; ``q`` is the chain variables ``(n_vars,)``.

    The evaluation holds the weighted residual ``√w·e`` and Jacobian ``√w·J``:
    the position rows, then (with :class:`~ik_viewer.ik.pose_tasks.PoseTasks`)
    the orientation rows, weighted by ``w_o``. Pole targets are a secondary
    objective: a pull in the null space of that Jacobian (see :meth:`update`).
    """

    ops = SCALAR_OPS

    def __init__(self, *args: Any, tasks: PoseTasks | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.tasks = tasks
        self.secondary = tasks is not None and bool(tasks.poles)

    def evaluate(self, q: Array, lanes: bool | None = None) -> _ArrayEval:
        p, J = self._evaluate(q)
        tasks = self.tasks
        kp = self.g_flat.shape[-1]
        e = self.g_flat - p[:kp]
        diff = e.reshape(self.k, 3)
        dist = np.sqrt((diff * diff).sum(axis=1))
        Jp = J if tasks is None else J[:kp]
        if self.sw is not None:
            e, Jp = e * self.sw, Jp * self.sw[:, None]
        if tasks is None or not tasks.R_world_target.size:
            norms, w, Jw, ew = dist, self.wk, Jp, e
        else:
            eo, Jo, angles = tasks.orientation_rows(p, J)
            wf = tasks.frame_weights
            swf = np.repeat(np.sqrt(wf), 3)
            norms = np.concatenate([dist, tasks.w_orientation * angles])
            w = np.concatenate([self.wk, wf])
            Jw, ew = np.vstack([Jp, Jo * swf[:, None]]), np.concatenate([e, eo * swf])
        merit = float(w @ (norms * norms))
        ev = _ArrayEval(q, p, Jw, ew, float(norms.max()), merit, float((np.sqrt(w) * norms).max()))
        if self.secondary:
            assert tasks is not None
            sws, ev.G = tasks.swivels(p, J)
            ev.phi = np.array([math.nan if sw is None else sw.phi for sw in sws])
            ev.sec = math.sqrt(sum(sw.arc * sw.arc for sw in sws if sw is not None))
            ev.merit += POLE_MERIT_WEIGHT * ev.sec * ev.sec
        return ev

    def update(
        self, ev: _ArrayEval, lam: float, gain: float, free: NDArray[np.bool_] | None, pull: bool = True
    ) -> tuple[Array | None, bool]:
        """``J⁺(e − Jz) + z``; with ``pull``, the poles' swivel step in the null space of ``J`` is added."""
        Jw = ev.Jw
        z = None
        if gain > 0.0 and self.limits is not None:
            z = self._pull(ev.q, gain)
        if free is not None:  # the DOFs dropped by the active set
            Jw = Jw.copy()
            Jw[:, free] = 0.0
            if z is not None:
                z[free] = 0.0
        r = ev.ew if z is None else ev.ew - Jw @ z
        d = weighted_step(self.method, Jw, r, lam, self.gamma_max, self.sc)
        if d is not None and z is not None:
            d = d + z
        if d is not None and pull and ev.G is not None:
            d = d + self._swivel_step(ev, Jw, d, free)
        return d, d is not None

    def _swivel_step(self, ev: _ArrayEval, Jw: Array, d: Array, free: NDArray[np.bool_] | None) -> Array:
        """The poles' Gauss-Newton step, exactly in the null space of ``Jw`` (task priority,
        Siciliano and Slotine 1991): in the stiffness-scaled columns, ``ĝ = g N`` with
        ``N = I − Jw⁺Jw``, and ``Δ = ĝᵀ(ĝĝᵀ + μ²I)⁻¹(−φ − g d)`` (``μ``: :data:`POLE_DAMPING`;
        the swivel asked for and the step capped at :data:`POLE_MAX_STEP`), so the
        effectors do not feel it to first order."""
        assert ev.G is not None and ev.phi is not None
        n = self.n_columns
        keep = np.ones(n) if free is None else (~free) * 1.0
        sc = keep if self.sc is None else keep * self.sc
        defined = np.isfinite(ev.phi)
        if not defined.any():
            return np.zeros(n)
        G = ev.G[defined] * sc
        Js = Jw * sc
        N = np.diag(keep) - np.linalg.pinv(Js, rcond=1e-10) @ Js
        Gh = G @ N
        want = np.clip(-ev.phi[defined] - ev.G[defined] @ d, -POLE_MAX_STEP, POLE_MAX_STEP)
        A = Gh @ Gh.T
        A.flat[:: A.shape[0] + 1] += POLE_DAMPING**2
        step = (Gh.T @ np.linalg.solve(A, want)) * sc
        # Where the limits leave the swivel little room (ĝ small), the step would grow
        # without bound and the loop's cap would shrink the effectors' step with it.
        return _clamp_max_abs(step, POLE_MAX_STEP)

    def pushed(
        self, ev: _ArrayEval, d: Array | None, free: NDArray[np.bool_] | None
    ) -> tuple[NDArray[np.bool_] | None, bool]:
        if d is None or self.limits is None:
            return free, False
        theta = ev.q[: self.n_columns]
        tiny = PUSH_TOLERANCE * (float(np.abs(d).max()) if d.size else 0.0)
        hit = ((d < -tiny) & (theta <= self.limits.lower)) | ((d > tiny) & (theta >= self.limits.upper))
        if not hit.any():
            return free, False
        return hit if free is None else (hit | free), True

    def max_abs(self, d: Array | None) -> float:
        return float(np.abs(d).max()) if d is not None and d.size else 0.0

    def advance(self, q: Array, d: Array, scale: float) -> Array:
        cand = q[: self.n_columns] + scale * d
        if self.limits is not None:
            cand = _onto_limits(cand, self.limits)
        out = q.copy()
        out[: self.n_columns] = cand
        return out

    @staticmethod
    def select(mask: bool, new: Any, old: Any) -> Any:
        return new if mask else old

    narrow = merge = staticmethod(_one_lane)

    def finish(self, ev: _ArrayEval) -> tuple[list[float], tuple[float, ...]]:
        return ev.q.tolist(), tuple(ev.p.tolist())


# --------------------------------------------------------------------------- many problems, numpy lanes


class _LaneEval:
    __slots__ = ("Jw", "err", "ew", "merit", "p", "q", "sec", "wmax")

    def __init__(self, q: Array, p: Array, Jw: Array, ew: Array, err: Array, merit: Array, wmax: Array) -> None:
        self.q, self.p, self.Jw, self.ew, self.err, self.merit, self.wmax = q, p, Jw, ew, err, merit, wmax
        self.sec = 0.0  # no secondary objective in lanes

    def take(self, keep: NDArray[np.int64]) -> _LaneEval:
        """The evaluation of the lanes ``keep``."""
        return _LaneEval(*(getattr(self, f)[keep] for f in _LANE_FIELDS))

    def put(self, rows: NDArray[np.int64], part: _LaneEval) -> _LaneEval:
        """A copy with the lanes ``rows`` replaced by ``part``."""
        out = _LaneEval(*(getattr(self, f).copy() for f in _LANE_FIELDS))
        for f in _LANE_FIELDS:
            getattr(out, f)[rows] = getattr(part, f)
        return out


_LANE_FIELDS = ("q", "p", "Jw", "ew", "err", "merit", "wmax")


class LaneBackend(_NumpyProblems):
    """Many problems on one chain: ``q`` is ``(L, n_vars)``, lane values ``(L,)``.

    Each lane has its own targets, start values and limits (``Limits.lower``
    and ``upper`` may be ``(L, n)``); weights are shared. ``dls`` solves all
    lanes' ``(JJᵀ + λ²I)`` systems in one batched call from
    :data:`CHOLESKY_LANES` lanes on; below that, and for the other methods, it
    solves lane by lane with :class:`ArrayBackend`'s arithmetic.

    Args:
        evaluate: ``evaluate(q (m, n_vars), rows) -> (p (m, 3k), J (m, 3k, n))`` for the
            lanes ``rows`` (``(m,)`` indices; None: all ``L``), e.g.
            :class:`~ik_viewer.ik.chain.LaneEvaluator`; ``J`` a new array each call
            (the backend weights it in place).
        goal: ``(L, k, 3)``.
        inverse_stiffness: ``1/k`` per column ``(n,)``, or per lane and column ``(L, n)``.
    """

    ops = ARRAY_OPS

    @property
    def L(self) -> int:
        """Number of lanes."""
        return int(self.g_flat.shape[0])

    def evaluate(self, q: Array, lanes: NDArray[np.bool_] | None = None) -> _LaneEval:
        """All lanes, or (when ``lanes`` selects under :data:`SUBSET_FRACTION` of them)
        only those: the others get merit, error and distance ``inf`` and zero values."""
        if lanes is None or np.count_nonzero(lanes) >= SUBSET_FRACTION * self.L:
            return self._evaluate_rows(q, self.g_flat, None)
        idx = np.flatnonzero(lanes)
        sub = self._evaluate_rows(q[idx], self.g_flat[idx], idx)
        L, k, n = self.L, 3 * self.k, self.n_columns
        p, Jw, ew = np.zeros((L, k)), np.zeros((L, k, n)), np.zeros((L, k))
        err, merit, wmax = np.full(L, np.inf), np.full(L, np.inf), np.full(L, np.inf)
        p[idx], Jw[idx], ew[idx], err[idx], merit[idx], wmax[idx] = sub.p, sub.Jw, sub.ew, sub.err, sub.merit, sub.wmax
        return _LaneEval(q, p, Jw, ew, err, merit, wmax)

    def _evaluate_rows(self, q: Array, g_flat: Array, rows: NDArray[np.int64] | None) -> _LaneEval:
        p, J = self._evaluate(q, rows)
        e = g_flat - p
        diff = e.reshape(len(q), self.k, 3)
        dist = np.sqrt((diff * diff).sum(axis=2))
        merit = (dist * dist) @ self.wk
        wmax = (dist * self.root_w).max(axis=1)
        if self.sw is not None:  # J is the evaluator's new array: weighted in place
            e = e * self.sw
            J *= self.sw[:, None]
        return _LaneEval(q, p, J, e, dist.max(axis=1), merit, wmax)

    def update(
        self, ev: _LaneEval, lam: Array, gain: Array, free: NDArray[np.bool_] | None, pull: bool = True
    ) -> tuple[Array, NDArray[np.bool_]]:
        Jw = ev.Jw
        z = None
        if self.limits is not None and bool(np.any(gain > 0.0)):
            z = self._pull(ev.q, gain[:, None])
        if free is not None:
            Jw = np.where(free[:, None, :], 0.0, Jw)
            if z is not None:
                z = np.where(free, 0.0, z)
        d = np.zeros((self.L, self.n_columns))
        ok = np.ones(self.L, dtype=bool)
        # dls in one batched solve from CHOLESKY_LANES lanes on (a clip's frames), where it pays;
        # below that lane by lane too, so the lanes are the problems solved alone to the last bit.
        batched = (lam > 0.0) if self.method == "dls" and self.L >= CHOLESKY_LANES else np.zeros(self.L, dtype=bool)
        every = bool(batched.all())
        if every or batched.any():  # (all lanes: no copies by boolean indexing)
            Jb, rb = (Jw, ev.ew) if every else (Jw[batched], ev.ew[batched])
            if z is not None:
                rb = rb - np.einsum("lmn,ln->lm", Jb, z if every else z[batched])
            sc = self._lane_scales(None if every else batched)
            Jbs = Jb if sc is None else Jb * sc
            A = Jbs @ Jbs.transpose(0, 2, 1)
            m = A.shape[1]
            diagonal = A.reshape(A.shape[0], -1)[:, :: m + 1]  # a view: + λ² on the diagonal only
            lam2 = np.maximum((lam if every else lam[batched]) ** 2, SINGULAR_DAMPING / m * diagonal.sum(axis=1))
            diagonal += lam2[:, None]  # floored as in dls_damping
            y = lane_solve(A, rb)
            db = np.einsum("lmn,lm->ln", Jbs, y)
            if sc is not None:
                db = db * sc[:, 0, :]
            finite = np.all(np.isfinite(db), axis=1)
            if not finite.all():  # a system with a non-finite entry: no update (singular)
                db = np.where(finite[:, None], db, 0.0)
                ok[np.flatnonzero(batched)[~finite]] = False
            if every:
                d = db
            else:
                d[batched] = db
        # The rest lane by lane, with the arithmetic of ArrayBackend: sdls's per-direction
        # clamps make it sensitive to the last bit of J⁺'s input.
        for i in np.flatnonzero(~batched):
            r = ev.ew[i] if z is None else ev.ew[i] - Jw[i] @ z[i]
            sci = self.sc if self.sc is None or self.sc.ndim == 1 else self.sc[i]
            di = weighted_step(self.method, Jw[i], r, float(lam[i]), self.gamma_max, sci)
            if di is None:
                ok[i] = False
            else:
                d[i] = di
        if z is not None:
            d = d + z
        return d, ok

    def _lane_scales(self, rows: NDArray[np.bool_] | None) -> Array | None:
        """The column scales ``(m, 1, n)`` of the lanes ``rows`` (None: all), or None (no stiffness)."""
        if self.sc is None:
            return None
        sc = self.sc if self.sc.ndim == 1 else self.sc if rows is None else self.sc[rows]
        return np.broadcast_to(sc, (self.L if rows is None else int(np.count_nonzero(rows)), sc.shape[-1]))[:, None, :]

    def pushed(
        self, ev: _LaneEval, d: Array, free: NDArray[np.bool_] | None
    ) -> tuple[NDArray[np.bool_] | None, NDArray[np.bool_]]:
        if self.limits is None:
            return free, np.zeros(self.L, dtype=bool)
        theta = ev.q[:, : self.n_columns]
        tiny = PUSH_TOLERANCE * (np.abs(d).max(axis=1, keepdims=True) if d.shape[1] else 0.0)
        hit = ((d < -tiny) & (theta <= self.limits.lower)) | ((d > tiny) & (theta >= self.limits.upper))
        any_hit = np.any(hit, axis=1)
        if not any_hit.any():
            return free, any_hit
        return (hit if free is None else hit | free), any_hit

    def max_abs(self, d: Array) -> Array:
        return np.abs(d).max(axis=1) if d.shape[1] else np.zeros(self.L)

    def advance(self, q: Array, d: Array, scale: Array) -> Array:
        cand = q[:, : self.n_columns] + scale[:, None] * d
        if self.limits is not None:
            cand = _onto_limits(cand, self.limits)
        out = q.copy()
        out[:, : self.n_columns] = cand
        return out

    def narrow(self, ev: _LaneEval, keep: NDArray[np.int64]) -> tuple[LaneBackend, _LaneEval]:
        """The problems of the lanes ``keep`` alone (sharing the evaluator), and ``ev`` of them."""
        sub = copy.copy(self)
        sub.g_flat = self.g_flat[keep]
        if self.limits is not None:
            sub.limits = self.limits.take(keep)
        if self.winv is not None and self.winv.ndim == 2:  # stiffness per lane
            sub.winv, sub.sc = self.winv[keep], self.sc[keep] if self.sc is not None else None
        inner = self._evaluate

        def evaluate(q: Array, rows: NDArray[np.int64] | None = None) -> tuple[Array, Array]:
            return inner(q, keep if rows is None else keep[rows])

        sub._evaluate = evaluate
        return sub, ev.take(keep)

    @staticmethod
    def merge(ev: _LaneEval, rows: NDArray[np.int64], part: _LaneEval) -> _LaneEval:
        return ev.put(rows, part)

    @staticmethod
    def select(mask: NDArray[np.bool_], new: Any, old: Any) -> Any:
        if new is old or not mask.any():
            return old
        if mask.all():
            return new
        m2 = mask[:, None]
        return _LaneEval(
            np.where(m2, new.q, old.q),
            np.where(m2, new.p, old.p),
            np.where(m2[..., None], new.Jw, old.Jw),
            np.where(m2, new.ew, old.ew),
            np.where(mask, new.err, old.err),
            np.where(mask, new.merit, old.merit),
            np.where(mask, new.wmax, old.wmax),
        )
