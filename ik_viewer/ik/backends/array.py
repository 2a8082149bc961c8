"""One problem, any method and any number of effectors, numpy linear algebra; pole targets."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ik_viewer.ik.backends.base import PUSH_TOLERANCE, Array, NumpyBackendBase, NumpyProblem, one_lane, onto_limits
from ik_viewer.ik.linalg import clamp_max_abs, weighted_step
from ik_viewer.ik.loop import SCALAR_OPS, Backend
from ik_viewer.ik.pose_tasks import PoseTasks
from ik_viewer.ik.stiffness import faded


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


class ArrayBackend(NumpyBackendBase):
    """One problem, any method, any number of effectors; ``q`` is the chain variables ``(n_vars,)``.

    The evaluation holds the weighted residual ``√w·e`` and Jacobian ``√w·J``:
    the position rows, then (with :class:`~ik_viewer.ik.pose_tasks.PoseTasks`)
    the orientation rows, weighted by ``w_o``. Pole targets are a secondary
    objective: a pull in the null space of that Jacobian (see :meth:`update`).
    """

    ops = SCALAR_OPS

    def __init__(self, problem: NumpyProblem, tasks: PoseTasks | None = None) -> None:
        super().__init__(problem)
        self.tasks = tasks
        self.secondary = tasks is not None and bool(tasks.poles)

    def with_stiffness(self, err0: float, reach: float, inverse_stiffness: Array) -> ArrayBackend:
        """The problem with the stiffness ``1/k`` per column faded by the start error
        (:func:`~ik_viewer.ik.stiffness.faded`)."""
        return ArrayBackend(replace(self.problem, inverse_stiffness=faded(inverse_stiffness, err0, reach)), self.tasks)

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
        return clamp_max_abs(step, POLE_MAX_STEP)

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

    def advance(self, q: Array, d: Array | None, scale: float) -> Array:
        assert d is not None  # the loop advances only where the update exists
        cand = q[: self.n_columns] + scale * d
        if self.limits is not None:
            cand = onto_limits(cand, self.limits)
        out = q.copy()
        out[: self.n_columns] = cand
        return out

    @staticmethod
    def select(mask: bool, new: _ArrayEval, old: _ArrayEval) -> _ArrayEval:
        return new if mask else old

    narrow = merge = staticmethod(one_lane)

    def finish(self, ev: _ArrayEval) -> tuple[list[float], tuple[float, ...]]:
        return ev.q.tolist(), tuple(ev.p.tolist())


def _is_a_backend(b: ArrayBackend) -> Backend[Array, _ArrayEval, Array | None, NDArray[np.bool_], float, bool]:
    """For the type checker: :class:`ArrayBackend` is a :class:`~ik_viewer.ik.loop.Backend` of these types."""
    return b
