"""The attempt policy above the loop, written once over :class:`~ik_viewer.ik.loop.LaneOps`.

An *attempt* is one run of :func:`~ik_viewer.ik.loop.iterate`. What decides how it
runs is the same for one problem and for lanes (:class:`Policy`):

* a problem whose targets lie within the chain's reach (:func:`within_reach`) gets
  the mid-range pull and the plain error-scaled damping; out of reach the pull
  only fights the stretch, and ``λ = damping·|e|`` stops growing at
  ``damping·reach`` (with the whole error, far above every singular value of
  ``J``, the step is a tiny gradient step and the arm takes hundreds of
  iterations to straighten);
* stiffness is set once, from the start error (:meth:`StiffBackend.with_stiffness`,
  :func:`~ik_viewer.ik.stiffness.faded`): :func:`first_run`.

Above that, one problem (:func:`attempts`) finishes without its secondary
objective (the poles) an attempt the poles keep from converging, and re-seeds
a stalled solve within reach up to ``restarts`` times (:func:`reseed`), keeping
the best attempt. Lanes never re-seed: a re-seeded frame of a clip would jump
away from its neighbours.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from .chain import Chain
from .loop import Backend, Evaluation, LaneBool, LaneFloat, LaneOps, Run, iterate
from .settings import REASONS, IKSettings

B = TypeVar("B", bound="StiffBackend")


class StiffBackend(Backend, Protocol):
    """A :class:`~ik_viewer.ik.loop.Backend` whose stiffness is set from the start error."""

    def with_stiffness(self: B, err0: Any, reach: float, inverse_stiffness: NDArray[np.float64]) -> B:
        """The backend with ``1/k`` per column ``(n,)`` faded by the start error ``err0`` (lane
        values, file units) against ``reach``; evaluations taken before stay valid."""
        ...


class ProblemBackend(StiffBackend, Protocol):
    """A :class:`StiffBackend` of one problem (one lane)."""

    def finish(self, ev: Any) -> tuple[list[float], tuple[float, ...]]:
        """``(chain variables, kernel outputs)`` of the evaluation ``ev``."""
        ...


class Policy(NamedTuple):
    """How the attempts of a problem (or of each lane) run (a named tuple: one a solve).

    Attributes:
        reach: The chain's largest summed bone length, file units.
        sqrt_sum_w: ``√(Σ w)`` over the effectors' rows (1 for one effector).
        lam_cap: Cap on ``|e|`` in ``λ = damping·|e|`` (lane values; ``inf`` within reach).
        bias_on: Lanes where the mid-range pull applies (lane bools: within reach and biased).
    """

    reach: float
    sqrt_sum_w: float
    lam_cap: LaneFloat
    bias_on: LaneBool

    @classmethod
    def of(cls, ops: LaneOps, within: LaneBool, reach: float, sqrt_sum_w: float, biased: bool) -> Policy:
        """From the lanes ``within`` reach and whether the problem has a mid-range pull at all
        (limits on, ``limit_bias > 0``, some finite range)."""
        return cls(reach, sqrt_sum_w, ops.where(within | (reach <= 0.0), math.inf, reach), within & biased)


def within_reach(
    chain: Chain,
    base: Sequence[float],
    q0: Sequence[float],
    goal: Sequence[Sequence[float]],
    cfg: IKSettings,
) -> bool:
    """Whether every target is within the summed bone lengths of its chain: necessary
    for it to be reachable, so a stall there is worth a re-seed.

    Args:
        chain: The chain.
        base: :meth:`Chain.base_frame` (12 floats).
        q0: The start chain variables.
        goal: The position targets ``(k, 3)``, world, file units.
        cfg: Settings (``root_translation``).
    """
    if cfg.root_translation and chain.start == 0:
        return True
    pivot = list(base[9:12])
    root = chain.slots[0]
    if root.is_root:
        pivot = [c + (q0[v] if v >= 0 else 0.0) for c, v in zip(pivot, root.t_vars, strict=True)]
    reaches = chain.reach[: len(goal)]  # the position targets come first
    return all(math.dist(g, pivot) <= reach * (1.0 + 1e-9) for g, reach in zip(goal, reaches, strict=True))


def run(backend: Backend, q: Any, cfg: IKSettings, policy: Policy, budget: Any, start: Any = None) -> Run:
    """One attempt from ``q`` with ``budget`` iterations (lane ints); ``start``: the evaluation at ``q``."""
    return iterate(
        backend,
        q,
        cfg,
        budget=budget,
        reach=policy.reach,
        sqrt_sum_w=policy.sqrt_sum_w,
        lam_cap=policy.lam_cap,
        bias_on=policy.bias_on,
        start=start,
    )


def first_run(
    backend: B,
    q0: Any,
    cfg: IKSettings,
    policy: Policy,
    inverse_stiffness: NDArray[np.float64] | None,
    budget: Any,
) -> tuple[B, Run]:
    """The first attempt, its stiffness (``1/k`` per column, None: none) faded by the start error:
    ``(the backend it ran on, its run)``. An evaluation does not depend on the stiffness, so
    the one that sets it is the attempt's first."""
    ev0: Evaluation[Any] | None = None
    if inverse_stiffness is not None:
        ev0 = backend.evaluate(q0)
        backend = backend.with_stiffness(ev0.err, policy.reach, inverse_stiffness)
    reach, sqrt_sum_w, lam_cap, bias_on = policy
    r = iterate(
        backend, q0, cfg, budget=budget, reach=reach, sqrt_sum_w=sqrt_sum_w, lam_cap=lam_cap, bias_on=bias_on, start=ev0
    )
    return backend, r  # (run's call, inline: a drag solves one a frame)


@dataclass
class Attempt:
    """One problem's attempt, finished.

    Attributes:
        q: The chain variables reached.
        p: The kernel outputs there.
        err: Its largest error, file units.
        history: Its error after each iteration that moved.
        reason: Its stop reason (one of :data:`REASONS`).
        err0: The error at its start.
    """

    q: list[float]
    p: tuple[float, ...]
    err: float
    history: list[float]
    reason: str
    err0: float


class Outcome(NamedTuple):
    """One problem's attempts: the best, the history of them all, and the re-seeds used.

    Attributes:
        best: The attempt returned.
        history: After each iteration of all attempts, the best error so far
            (re-seeds) or the attempt's own (the first and the hand-over without poles).
        restarts: Re-seeds used.
        initial_error: The error at the start pose.
    """

    best: Attempt
    history: list[float]
    restarts: int
    initial_error: float


def _finished(backend: ProblemBackend, r: Run) -> Attempt:
    q_vars, p = backend.finish(r.ev)
    return Attempt(q_vars, p, r.ev.err, [e for e, moved in r.trace if moved], REASONS[r.reason], r.err0)


def attempts(
    backend: ProblemBackend,
    without_secondary: Callable[[], ProblemBackend] | None,
    q0: Any,
    to_q: Callable[[list[float]], Any],
    cfg: IKSettings,
    policy: Policy,
    inverse_stiffness: NDArray[np.float64] | None,
    reseed_from: Callable[[list[float], np.random.Generator], list[float]] | None,
) -> Outcome:
    """The attempts of one problem (the module docstring), within ``cfg.max_iterations`` in all.

    Args:
        backend: The problem.
        without_secondary: The problem without its secondary objective (None: it has none).
        q0: Start values, as ``backend`` reads them.
        to_q: Chain variables (a list) to values as ``backend`` reads them.
        cfg: Settings (``max_iterations``, ``restarts``, ``seed``).
        policy: How the attempts run.
        inverse_stiffness: ``1/k`` per column, or None.
        reseed_from: A fresh start from the best chain variables so far (None: the
            targets are out of reach, no re-seed).
    """
    backend, r = first_run(backend, q0, cfg, policy, inverse_stiffness, cfg.max_iterations)
    best = _finished(backend, r)
    initial_error, history = best.err0, best.history
    if without_secondary is not None:
        plain = without_secondary()
        if inverse_stiffness is not None:
            plain = plain.with_stiffness(best.err0, policy.reach, inverse_stiffness)
        if best.reason != "converged" and len(history) < cfg.max_iterations:
            # An attempt with the poles that does not converge is finished without them.
            last = _finished(plain, run(plain, to_q(best.q), cfg, policy, cfg.max_iterations - len(history)))
            history = history + last.history
            if last.err <= best.err:
                best = last
        backend = plain
    used = 0
    if best.reason == "stalled" and cfg.restarts > 0 and reseed_from is not None:
        history = list(history)
        rng = np.random.default_rng(cfg.seed)
        last = best
        while last.reason == "stalled" and used < cfg.restarts and len(history) < cfg.max_iterations:
            q = to_q(reseed_from(best.q, rng))
            last = _finished(backend, run(backend, q, cfg, policy, cfg.max_iterations - len(history)))
            used += 1
            # history holds the best error so far, so it never rises and ends at the
            # returned error; a re-seed that takes no step is not a solve to return.
            running = best.err
            for e in last.history:
                running = min(running, e)
                history.append(running)
            if last.history and last.err < best.err:
                best = last
    return Outcome(best, history, used, initial_error)


def reseed(
    q: list[float],
    n: int,
    lo: Sequence[float] | None,
    hi: Sequence[float] | None,
    rng: np.random.Generator,
) -> list[float]:
    """A fresh start for a stalled solve: each free DOF drawn around the middle of
    its range (``σ`` a quarter of the range, clipped to it), away from the limits
    that trapped the last attempt. Unlimited DOFs use ``q ± π`` as their range."""
    out = list(q)
    for j in range(n):
        a = lo[j] if lo is not None and math.isfinite(lo[j]) else q[j] - math.pi
        b = hi[j] if hi is not None and math.isfinite(hi[j]) else q[j] + math.pi
        v = 0.5 * (a + b) + 0.25 * (b - a) * float(rng.standard_normal())
        out[j] = min(max(v, a), b)
    return out
