"""Many IK problems on one chain at once (the frames of a clip): arrays out, or one result each.

Each problem is a *lane* of :class:`~ik_viewer.ik.backends.LaneBackend`: the
loop (:mod:`ik_viewer.ik.loop`) and the attempt policy
(:func:`~ik_viewer.ik.attempts.first_run`) are those of one problem, run over
numpy arrays; lanes never re-seed (a re-seeded frame would jump away from its
neighbours).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, ParamSpec, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import ChainError, IKViewerError
from ik_viewer.model.skeleton import Skeleton

from .attempts import Policy, first_run, within_reach
from .backends import LaneBackend, Limits, NumpyProblem
from .chain import Chain, build_chain
from .front import from_keywords
from .goals import Goal, PositionGoal
from .inputs import effector_weights
from .loop import ARRAY_OPS
from .results import make_result
from .settings import REASONS, IKResult, IKSettings
from .stiffness import inverse_stiffness


@dataclass(frozen=True)
class LaneResults:
    """The outcome of :func:`solve_ik_lanes`: one row per problem, arrays only.

    Attributes:
        values: ``(L, n_dofs)`` solved poses, radians (only the chain's DOFs
            differ from the start poses; locked ones are copied bit for bit).
        error: ``(L,)`` final largest effector distance, file units.
        initial_error: ``(L,)`` the same at the start poses.
        iterations: ``(L,)`` update steps taken.
        reason: ``(L,)`` stop reason codes, ``REASONS[code]``.
        positions: ``(L, k, 3)`` final effector end points, effectors in the
            order of ``targets``.
        history: Per iteration of the batch, ``(error (L,), moved (L,))``: a
            lane's history is its error where it moved.
        chain: The chain the lanes were solved on (its ``effectors`` in the order of ``positions``).
    """

    values: NDArray[np.float64]
    error: NDArray[np.float64]
    initial_error: NDArray[np.float64]
    iterations: NDArray[np.int64]
    reason: NDArray[np.int64]
    positions: NDArray[np.float64]
    history: tuple[tuple[NDArray[np.float64], NDArray[np.bool_]], ...] = field(repr=False)
    chain: Chain = field(repr=False)

    @property
    def converged(self) -> NDArray[np.bool_]:
        """``(L,)``: every effector within ``epsilon`` of its target."""
        return self.reason == REASONS.index("converged")


def lane_targets(goals: tuple[Goal, ...], L: int) -> tuple[list[str], NDArray[np.float64]]:
    """The effectors of a batched solve's goals and their targets ``(L, k, 3)``, world, file units
    (a goal's one point is every lane's).

    Raises:
        ChainError: Two position goals on one bone.
        IKViewerError: A goal that is not a :class:`~ik_viewer.ik.goals.PositionGoal`, or per-lane
            targets for another number of lanes.
    """
    names: list[str] = []
    goal = np.empty((L, len(goals), 3))
    for r, g in enumerate(goals):
        if type(g) is not PositionGoal:
            raise IKViewerError(f"batched solves take position goals only, got {g!r}")
        if g.bone in names:
            raise ChainError(f"each bone may have only one PositionGoal; {g.bone!r} has two")
        names.append(g.bone)
        lanes = g.lanes
        if lanes is not None and lanes != L:
            raise IKViewerError(f"targets of {g.bone!r} must have shape ({L}, 3) or (3,), got ({lanes}, 3)")
        goal[:, r] = np.array(g.target, dtype=np.float64).reshape(-1, 3)
    return names, goal


def solve_ik_lanes(
    skel: Skeleton,
    poses: ArrayLike,
    targets: Mapping[str, ArrayLike] | Iterable[Goal],
    *,
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    weights: Mapping[str, float] | None = None,
    stiffness: Mapping[str, float] | None = None,
    settings: IKSettings | None = None,
    **overrides: Any,
) -> LaneResults:
    """Solve one IK problem per row of ``poses``, all at once, on one chain; arrays out.

    Each row is solved as :func:`solve_ik` with ``restarts=0`` would solve it
    alone (the same loop, on :class:`~ik_viewer.ik.backends.LaneBackend`, whose
    FK and Jacobian are the chain's generated kernel vectorised over the rows,
    :meth:`~ik_viewer.ik.chain.Chain.lane_evaluator`): its own error, step,
    active set and stop. Batched solves never re-seed: a re-seeded frame of a
    clip would jump away from its neighbours.

    Args:
        skel: The skeleton.
        poses: ``(L, n_dofs)`` start poses, radians (for example the frames of a clip).
        targets: The goals, as for :func:`solve_ik`: :class:`~ik_viewer.ik.goals.PositionGoal`
            objects whose target is ``(L, 3)`` (one point per row) or ``(3,)`` (every row's), or
            ``{effector bone: (L, 3) or (3,)}``; world, file units. Position goals only.
        start: As for :func:`solve_ik`.
        locked: As for :func:`solve_ik`.
        weights: As for :func:`solve_ik`.
        stiffness: As for :func:`solve_ik`.
        settings: As for :func:`solve_ik`.
        **overrides: As for :func:`solve_ik`.

    Example::

        solve_ik_lanes(skel, frames, [PositionGoal("rhand", points)], settings=IKSettings(method="dls"))
        solve_ik_lanes(skel, frames, {"rhand": points}, method="dls")  # the same

    Raises:
        IKViewerError: Poses or targets of the wrong shape, targets that are not finite, or a goal
            that is not a position goal.
    """
    goals, cfg = from_keywords(targets, settings=settings, overrides=overrides)
    values = np.array(poses, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != skel.n_dofs:
        raise IKViewerError(f"poses must have shape (L, {skel.n_dofs}), got {values.shape}")
    L = values.shape[0]
    names, goal = lane_targets(goals, L)
    chain = build_chain(skel, names, start, locked, cfg.root_translation)
    w = effector_weights(skel, chain, weights)
    n = chain.n_columns
    Q0 = values[:, chain.var_dofs]
    evaluate = chain.lane_evaluator(values)
    if cfg.root_translation and chain.start == 0:
        within = np.ones(L, dtype=bool)  # what within_reach says, without the loop over lanes
    else:
        bases = evaluate.base_frames().tolist()
        within = np.array(
            [within_reach(chain, b, q.tolist(), gl.tolist(), cfg) for b, q, gl in zip(bases, Q0, goal, strict=True)],
            dtype=bool,
        )
    limits = Limits.widened(chain.lower, chain.upper, chain.mid_range(), Q0[:, :n]) if cfg.limits else None
    biased = limits is not None and cfg.limit_bias > 0.0 and bool(limits.biased.any())
    k = len(chain.effectors)
    policy = Policy.of(ARRAY_OPS, within, max(chain.reach), math.sqrt(k if w is None else float(w.sum())), biased)
    winv = inverse_stiffness(chain, cfg.spine_stiffness, stiffness)
    backend = LaneBackend(NumpyProblem(evaluate, n, goal, cfg.method, cfg.max_joint_step, w, limits))
    _, run = first_run(backend, Q0, cfg, policy, winv, np.full(L, cfg.max_iterations))
    moved = [m for _, m in run.trace]
    iterations = np.array(np.sum(moved, axis=0) if moved else np.zeros(L), dtype=np.int64)

    out = values.copy()
    out[:, chain.var_dofs] = run.ev.q
    return LaneResults(
        values=out,
        error=np.asarray(run.ev.err, dtype=np.float64),
        initial_error=np.asarray(run.err0, dtype=np.float64),
        iterations=iterations,
        reason=np.asarray(run.reason, dtype=np.int64),
        positions=np.asarray(run.ev.p).reshape(L, k, 3),
        history=tuple(run.trace),
        chain=chain,
    )


P = ParamSpec("P")
R = TypeVar("R")


def takes_the_arguments_of(f: Callable[P, object]) -> Callable[[Callable[..., R]], Callable[P, R]]:
    """A decorator: the function takes the arguments of ``f`` (for the type checker too), so that two
    public functions share one signature, written once."""

    def same(g: Callable[..., R]) -> Callable[P, R]:
        own = inspect.signature(g).return_annotation
        g.__signature__ = inspect.signature(f).replace(return_annotation=own)  # type: ignore[attr-defined]
        return g

    return same


@takes_the_arguments_of(solve_ik_lanes)
def solve_ik_batch(*args: Any, **kwargs: Any) -> list[IKResult]:
    """:func:`solve_ik_lanes` with one :class:`IKResult` per row of ``poses`` (``restarts`` always 0).

    Takes the arguments of :func:`solve_ik_lanes` (the same signature), with the same meaning.
    """
    lanes = solve_ik_lanes(*args, **kwargs)
    skel = lanes.chain.skeleton
    results = []
    for i in range(lanes.values.shape[0]):
        history = [float(e[i]) for e, moved in lanes.history if moved[i]]
        p = tuple(lanes.positions[i].reshape(-1).tolist())
        results.append(
            make_result(
                skel,
                lanes.chain,
                lanes.values[i],
                p,
                float(lanes.error[i]),
                history,
                REASONS[int(lanes.reason[i])],
                float(lanes.initial_error[i]),
                0,
            )
        )
    return results
