"""Many IK problems on one chain at once (the frames of a clip): arrays out, or one result each.

Each problem is a *lane* of :class:`~ik_viewer.ik.backends.LaneBackend`: the
loop (:mod:`ik_viewer.ik.loop`) and the attempt policy
(:func:`~ik_viewer.ik.attempts.first_run`) are those of one problem, run over
numpy arrays; lanes never re-seed (a re-seeded frame would jump away from its
neighbours).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.model.skeleton import Skeleton

from .attempts import Policy, first_run, within_reach
from .backends import LaneBackend, Limits, NumpyProblem
from .chain import build_chain
from .inputs import effector_weights, settings_with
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
    """

    values: NDArray[np.float64]
    error: NDArray[np.float64]
    initial_error: NDArray[np.float64]
    iterations: NDArray[np.int64]
    reason: NDArray[np.int64]
    positions: NDArray[np.float64]
    history: tuple[tuple[NDArray[np.float64], NDArray[np.bool_]], ...] = field(repr=False)

    @property
    def converged(self) -> NDArray[np.bool_]:
        """``(L,)``: every effector within ``epsilon`` of its target."""
        return self.reason == REASONS.index("converged")


def solve_ik_lanes(
    skel: Skeleton,
    poses: ArrayLike,
    targets: Mapping[str, ArrayLike],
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
        targets: ``{effector bone: (L, 3) or (3,)}``, world, file units.
        start, locked, weights, stiffness, settings, **overrides: As for :func:`solve_ik`
            (position targets only: no orientation or pole targets here).

    Raises:
        IKViewerError: Poses or targets of the wrong shape, or targets that are not finite.
    """
    cfg = settings_with(settings, overrides)
    values = np.array(poses, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != skel.n_dofs:
        raise IKViewerError(f"poses must have shape (L, {skel.n_dofs}), got {values.shape}")
    L = values.shape[0]
    chain = build_chain(skel, targets, start, locked, cfg.root_translation)
    goal = np.empty((L, len(chain.effectors), 3))
    for r, (name, t) in enumerate(targets.items()):
        ta = np.broadcast_to(np.asarray(t, dtype=np.float64), (L, 3)) if np.ndim(t) < 2 else np.asarray(t, float)
        if ta.shape != (L, 3):
            raise IKViewerError(f"targets of {name!r} must have shape ({L}, 3) or (3,), got {ta.shape}")
        if not np.all(np.isfinite(ta)):
            raise IKViewerError(f"targets of {name!r} must be finite")
        goal[:, r] = ta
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
    )


# solve_ik_batch repeats solve_ik_lanes's keyword list on purpose: both are public and typed, and Python 3.10
# has no typed **kwargs without typing_extensions, which the core does not import.
def solve_ik_batch(
    skel: Skeleton,
    poses: ArrayLike,
    targets: Mapping[str, ArrayLike],
    *,
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    weights: Mapping[str, float] | None = None,
    stiffness: Mapping[str, float] | None = None,
    settings: IKSettings | None = None,
    **overrides: Any,
) -> list[IKResult]:
    """:func:`solve_ik_lanes` with one :class:`IKResult` per row of ``poses`` (``restarts`` always 0).

    Args:
        skel, poses, targets, start, locked, weights, stiffness, settings, **overrides: As for
            :func:`solve_ik_lanes`.
    """
    lanes = solve_ik_lanes(
        skel,
        poses,
        targets,
        start=start,
        locked=locked,
        weights=weights,
        stiffness=stiffness,
        settings=settings,
        **overrides,
    )
    chain = build_chain(skel, targets, start, locked, settings_with(settings, overrides).root_translation)
    results = []
    for i in range(lanes.values.shape[0]):
        history = [float(e[i]) for e, moved in lanes.history if moved[i]]
        p = tuple(lanes.positions[i].reshape(-1).tolist())
        results.append(
            make_result(
                skel,
                chain,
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
