"""What the backends share: limits, the problem the numpy backends are built from, tolerances."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
#: A DOF at a limit is pushed into it by a step only beyond this fraction of the step's largest
#: component: a component at rounding level has no sign worth acting on (two evaluators of the
#: same chain, equal to the last bits, then agree on the active set).
PUSH_TOLERANCE = 1e-12
#: A step that ends within this of a limit (radians, file units) ends on it: whether a DOF
#: is at its limit must not hang on the last bit of the step.
LIMIT_SNAP = 1e-12
Evaluator = Callable[[Array], tuple[Array, Array]]
"""``evaluate(q) -> (p (3k,), J (3k, n))`` at chain variables ``q``."""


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


def one_lane(*_: Any) -> Any:
    """A backend of one problem's ``narrow`` and ``merge``: never called (one lane is never narrowed)."""
    raise AssertionError("a backend of one problem is never narrowed")


def onto_limits(cand: Array, limits: Limits) -> Array:
    """``cand`` clamped to the limits, and snapped onto one it ends within :data:`LIMIT_SNAP` of."""
    lo, hi = limits.lower, limits.upper
    return np.where(cand >= hi - LIMIT_SNAP, hi, np.where(cand <= lo + LIMIT_SNAP, lo, cand))


@dataclass(frozen=True)
class NumpyProblem:
    """The problem (or one per lane) a numpy backend solves, named field by field.

    Attributes:
        evaluate: The chain's FK and Jacobian: for one problem ``evaluate(q (n_vars,)) ->
            (p (m,), J (m, n))`` (:data:`Evaluator`); for lanes ``evaluate(q (L', n_vars),
            rows) -> (p (L', 3k), J (L', 3k, n))`` for the lanes ``rows`` (``(L',)``
            indices, None: all ``L``), ``J`` a new array each call.
        n_columns: ``n``, the free DOFs (the first ``n`` chain variables).
        goal: Position targets ``(k, 3)``, or ``(L, k, 3)`` for lanes; world, file units.
        method: One of :data:`~ik_viewer.ik.settings.METHODS`.
        gamma_max: ``sdls``'s bound on a DOF's change, radians (``max_joint_step``).
        weights: Per effector weight ``(k,)``, or None for 1.
        limits: The columns' limits, or None (limits off).
        inverse_stiffness: ``1/k`` per column ``(n,)`` (``(L, n)`` per lane), or None for 1.
    """

    evaluate: Callable[..., tuple[Array, Array]]
    n_columns: int
    goal: Array
    method: str
    gamma_max: float
    weights: Array | None = None
    limits: Limits | None = None
    inverse_stiffness: Array | None = None


class NumpyBackendBase:
    """What the numpy backends share: targets ``(..., k, 3)`` (one problem, or one
    per lane), weights per effector, limits, stiffness and the method's step."""

    secondary = False

    def __init__(self, problem: NumpyProblem) -> None:
        self.problem = problem
        self._evaluate, self.n_columns = problem.evaluate, problem.n_columns
        self.method, self.gamma_max = problem.method, problem.gamma_max
        goal, weights, limits = problem.goal, problem.weights, problem.limits
        self.k = goal.shape[-2]
        self.g_flat = goal.reshape(*goal.shape[:-2], -1)
        self.wk = np.ones(self.k) if weights is None else weights
        self.root_w = np.sqrt(self.wk)
        self.sw = None if weights is None else np.repeat(self.root_w, 3)
        self.limits = limits
        self.limited = limits is not None
        self.winv = problem.inverse_stiffness
        self.sc = None if self.winv is None else np.sqrt(self.winv)

    def _pull(self, q: Array, gain: Any) -> Array:
        """The mid-range pull ``W⁻¹·gain·(θ_mid − θ)`` on the limited columns (``q`` (..., n_vars))."""
        assert self.limits is not None
        z = (self.limits.mids - q[..., : self.n_columns]) * (self.limits.biased * gain)
        return z if self.winv is None else z * self.winv
