"""Many problems on one chain at once (the frames of a clip): numpy arrays with a leading lane axis."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ik_viewer.ik.backends.base import PUSH_TOLERANCE, Array, NumpyBackendBase, onto_limits
from ik_viewer.ik.linalg import CHOLESKY_LANES, SINGULAR_DAMPING, lane_solve, weighted_step
from ik_viewer.ik.loop import ARRAY_OPS, Backend
from ik_viewer.ik.stiffness import faded

#: A lane backend evaluates only the lanes the loop will read when they are fewer than this
#: fraction of all (the line search's later halvings).
SUBSET_FRACTION = 0.5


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


class LaneBackend(NumpyBackendBase):
    """Many problems on one chain: ``q`` is ``(L, n_vars)``, lane values ``(L,)``.

    Each lane has its own targets, start values and limits (``Limits.lower``
    and ``upper`` may be ``(L, n)``); weights are shared. ``dls`` solves all
    lanes' ``(JJᵀ + λ²I)`` systems in one batched call from
    :data:`CHOLESKY_LANES` lanes on; below that, and for the other methods, it
    solves lane by lane with :class:`ArrayBackend`'s arithmetic.

    Built from a :class:`~ik_viewer.ik.backends.base.NumpyProblem` whose ``evaluate``
    takes lanes (for example :class:`~ik_viewer.ik.kernels.lane.LaneEvaluator`; the
    backend weights its ``J`` in place), ``goal`` ``(L, k, 3)`` and
    ``inverse_stiffness`` ``(n,)`` or ``(L, n)``.
    """

    ops = ARRAY_OPS

    @property
    def L(self) -> int:
        """Number of lanes."""
        return int(self.g_flat.shape[0])

    def with_stiffness(self, err0: Array, reach: float, inverse_stiffness: Array) -> LaneBackend:
        """The problems with the stiffness ``1/k`` per column faded by each lane's start error
        ``(L,)`` (:func:`~ik_viewer.ik.stiffness.faded`: ``(L, n)``)."""
        return LaneBackend(replace(self.problem, inverse_stiffness=faded(inverse_stiffness, err0, reach)))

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
            cand = onto_limits(cand, self.limits)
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
    def select(mask: NDArray[np.bool_], new: _LaneEval, old: _LaneEval) -> _LaneEval:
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


def _is_a_backend(b: LaneBackend) -> Backend[Array, _LaneEval, Array, NDArray[np.bool_], Array, NDArray[np.bool_]]:
    """For the type checker: :class:`LaneBackend` is a :class:`~ik_viewer.ik.loop.Backend` of these types."""
    return b
