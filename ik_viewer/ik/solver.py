"""The IK solver: pinv, dls and sdls steps, joint limits as an active set, restarts.

The iteration (termination, line search, active set, limit bias, stall rule)
is written once, in :func:`ik_viewer.ik.loop.iterate`, and runs on one of the
backends of :mod:`ik_viewer.ik.backends`:

* ``"float"``: one effector with ``dls``, in Python floats (the interactive
  drag);
* ``"python"``: numpy linear algebra over the chain's generated evaluator
  (any method, several effectors);
* ``"numpy"``: numpy linear algebra over the numpy evaluator (long serial
  chains);
* :func:`solve_ik_lanes` / :func:`solve_ik_batch`: many problems on one chain at
  once, numpy lanes (arrays out / one ``IKResult`` per problem).

The error never rises and the solver cannot oscillate: at an unreachable
target it stretches towards it and stops once progress stalls. A stalled
solve whose targets lie within the chain's reach is re-seeded (a random pose
around the middle of the joint ranges) up to ``restarts`` times; the best
attempt is returned. ``IKResult.history`` then holds the best error so far
after each iteration of all attempts, so it never rises and ends at the
returned error. Batched solves never re-seed: a re-seeded frame would jump
away from its neighbours.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.skeleton import Pose, Skeleton

from .backends import ArrayBackend, FloatBackend, LaneBackend, Limits
from .chain import Chain, build_chain, pose_values
from .loop import iterate
from .settings import REASONS, IKResult, IKSettings

_DEFAULT = IKSettings()
_FIELDS = frozenset(f.name for f in fields(IKSettings))
BACKENDS = ("float", "python", "numpy")


@dataclass
class _Attempt:
    q: list[float]
    p: tuple[float, ...]
    err: float
    history: list[float]
    reason: str
    err0: float


# --------------------------------------------------------------------------- entry point


def _settings(settings: IKSettings | None, overrides: Mapping[str, Any]) -> IKSettings:
    """``settings`` (default ``IKSettings()``) with the overrides that are not None."""
    base = _DEFAULT if settings is None else settings
    if not overrides:
        return base
    unknown = sorted(set(overrides) - _FIELDS)
    if unknown:
        raise SettingsError(
            f"unknown solver setting {unknown[0]!r}; settings are: {', '.join(f.name for f in fields(IKSettings))}"
        )
    given = tuple((k, v) for k, v in overrides.items() if v is not None and getattr(base, k) != v)
    if not given:
        return base
    try:
        return _replaced(base, given)
    except TypeError:  # an unhashable value: let validation report it
        return replace(base, **dict(given))


@lru_cache(maxsize=64)
def _replaced(base: IKSettings, given: tuple[tuple[str, Any], ...]) -> IKSettings:
    """``replace(base, **given)``, cached: a viewer passes the same overrides every frame."""
    return replace(base, **dict(given))


def _target(name: str, value: object) -> tuple[float, float, float]:
    try:
        x, y, z = (float(c) for c in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise IKViewerError(f"target of {name!r} must be three numbers, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise IKViewerError(f"target of {name!r} must be finite, got {[x, y, z]}")
    return x, y, z


def _weights(skel: Skeleton, chain: Chain, weights: Mapping[str, float] | None) -> NDArray[np.float64] | None:
    """Per effector, in the chain's order; None for unit weights and for one effector
    (where a weight scales every term alike and changes nothing)."""
    if not weights:
        return None
    w = [1.0] * len(chain.effectors)
    for n, v in weights.items():
        i = skel.index(n)
        if i not in chain.effectors:
            raise IKViewerError(f"weight given for {n!r}, which has no target")
        try:
            fv = float(v)
        except (TypeError, ValueError):
            raise SettingsError(f"weight of {n!r} must be a number > 0, got {v!r}") from None
        if not (fv > 0.0 and math.isfinite(fv)):
            raise SettingsError(f"weight of {n!r} must be > 0, got {v}")
        w[chain.effectors.index(i)] = fv
    return None if chain.serial else np.array(w)


def solve_ik(
    skel: Skeleton,
    pose: Pose | ArrayLike,
    targets: Mapping[str, ArrayLike],
    *,
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    weights: Mapping[str, float] | None = None,
    settings: IKSettings | None = None,
    backend: str | None = None,
    **overrides: Any,
) -> IKResult:
    """Move the chain so that each effector's end point reaches its target.

    Pure: the input pose is not changed; the result holds a new pose.

    Args:
        skel: The skeleton.
        pose: Start pose (a :class:`Pose` or ``(n_dofs,)`` radians), for
            example the last solved pose when dragging.
        targets: ``{effector bone: (x, y, z)}``, world coordinates in file units.
            Several effectors are solved together (stacked Jacobian).
        start: The last movable bone, an ancestor of every effector (default:
            the root). See :func:`chain_start_bones`.
        locked: ``{bone: {"rx", ...}}``: DOFs that must not move; an empty set
            locks every DOF of the bone.
        weights: ``{effector bone: weight > 0}``, default 1: the solver
            minimises ``Σ w_r |target_r − p_r|²``.
        settings: Base settings (default ``IKSettings()``).
        backend: Force the backend, one of :data:`BACKENDS` (``"float"``: one
            effector with ``dls``; ``"numpy"``: one effector); None chooses by
            chain size and method. For tests and benchmarks.
        **overrides: :class:`IKSettings` fields (``method``, ``step``,
            ``epsilon``, ``max_iterations``, ``limits``, ``damping``,
            ``root_translation``, ``restarts``, ...) that replace those of
            ``settings``; None keeps the setting.

    Returns:
        An :class:`IKResult`.

    Raises:
        BoneNameError: An unknown bone or DOF (the message lists valid names).
        ChainError: ``start`` is not an ancestor of every effector.
        SettingsError: A setting, weight or backend out of range.
        IKViewerError: A target that is not three finite numbers, or a pose of
            the wrong length.
    """
    cfg = _settings(settings, overrides)
    chain = build_chain(skel, targets, start, locked, cfg.root_translation)
    goal = [_target(n, v) for n, v in targets.items()]
    w = _weights(skel, chain, weights)
    kind = _backend_kind(chain, cfg, backend)
    return _solve(chain, pose_values(skel, pose), goal, w, cfg, kind)


def _backend_kind(chain: Chain, cfg: IKSettings, backend: str | None) -> str:
    if backend is None:
        if chain.use_numpy():
            return "numpy"
        return "float" if chain.serial and cfg.method == "dls" else "python"
    if backend not in BACKENDS:
        raise SettingsError(f"backend must be one of {', '.join(BACKENDS)} or None, got {backend!r}")
    if backend != "python" and not chain.serial:
        raise SettingsError(f"the {backend} backend takes a single effector")
    if backend == "float" and cfg.method != "dls":
        raise SettingsError(f"the float backend takes method 'dls', got {cfg.method!r}")
    return backend


def _solve(
    chain: Chain,
    values: NDArray[np.float64],
    goal: list[tuple[float, float, float]],
    w: NDArray[np.float64] | None,
    cfg: IKSettings,
    kind: str,
) -> IKResult:
    skel = chain.skeleton
    lst = values.tolist()
    q0 = [lst[j] for j in chain.var_dofs]
    n = chain.n_columns
    base = chain.base_frame(lst)
    within = _within_reach(chain, base, q0, goal, cfg)
    mids = chain.mid_range()
    lo = hi = None
    if cfg.limits:  # a DOF that starts outside its limits may stay there, not go further
        lo, hi = list(map(min, chain.lower, q0)), list(map(max, chain.upper, q0))
    # Out of reach, the mid-range pull only fights the stretch.
    bias_on = lo is not None and cfg.limit_bias > 0.0 and within and chain.any_mid_range
    reach = max(chain.reach)
    # Out of reach, damping scaled by the whole error (λ = damping·|e|, far above
    # every singular value of J) turns the step into a tiny gradient step and the
    # arm takes hundreds of iterations to straighten; there λ stops growing at
    # damping·reach. Within reach it is the plain error-scaled damping.
    lam_cap = math.inf if within or reach <= 0.0 else reach
    sqrt_sum_w = math.sqrt(len(goal) if w is None else float(w.sum()))

    backend: FloatBackend | ArrayBackend
    to_q: Callable[[list[float]], Any]
    if kind == "float":
        limits = None if lo is None or hi is None else (lo, hi, mids)
        backend = FloatBackend(chain.python_kernel(), base, lst, q0[n:], goal[0], limits)

        def to_q(q: list[float]) -> Any:
            return q[:n]

    else:
        evaluate: Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]
        if kind == "numpy":
            plan = chain.serial_plan()
            consts = plan.constants(lst)

            def evaluate(q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
                p, J = plan.evaluate(q, consts)
                return p, J  # type: ignore[return-value]

        else:
            kern = chain.python_kernel()
            dense = chain.dense_jacobian

            def evaluate(q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
                p, jac = kern(q.tolist(), base, lst, True)
                return np.array(p), dense(jac)  # type: ignore[return-value]

        limits_a = None if lo is None else Limits.widened(lo, hi, mids, np.array(q0[:n]))  # type: ignore[arg-type]
        backend = ArrayBackend(evaluate, n, np.array(goal), w, limits_a, cfg.method, cfg.max_joint_step)
        to_q = np.array

    def attempt(q: list[float], budget: int) -> _Attempt:
        run = iterate(
            backend, to_q(q), cfg, budget=budget, reach=reach, sqrt_sum_w=sqrt_sum_w, lam_cap=lam_cap, bias_on=bias_on
        )
        q_vars, p = backend.finish(run.ev)
        history = [e for e, moved in run.trace if moved]
        return _Attempt(q_vars, p, run.ev.err, history, REASONS[run.reason], run.err0)

    best = attempt(q0, cfg.max_iterations)
    initial_error = best.err0
    history = best.history
    used = 0
    if best.reason == "stalled" and cfg.restarts > 0 and within:
        history = list(history)
        rng = np.random.default_rng(cfg.seed)
        last = best
        while last.reason == "stalled" and used < cfg.restarts and len(history) < cfg.max_iterations:
            last = attempt(_reseed(best.q, n, lo, hi, rng), cfg.max_iterations - len(history))
            used += 1
            # history holds the best error so far, so it never rises and ends at the
            # returned error; a re-seed that takes no step is not a solve to return.
            running = best.err
            for e in last.history:
                running = min(running, e)
                history.append(running)
            if last.history and last.err < best.err:
                best = last
    out = values.copy()
    out[chain.var_dofs] = best.q
    return _result(skel, chain, out, best.p, best.err, history, best.reason, initial_error, used)


def _result(
    skel: Skeleton,
    chain: Chain,
    values: NDArray[np.float64],
    p: tuple[float, ...],
    err: float,
    history: list[float],
    reason: str,
    initial_error: float,
    restarts: int,
) -> IKResult:
    names = skel.bone_names
    positions = {names[e]: (p[3 * r], p[3 * r + 1], p[3 * r + 2]) for r, e in enumerate(chain.effectors)}
    return IKResult(
        converged=reason == "converged",
        iterations=len(history),
        error=err,
        pose=Pose(values),
        history=tuple(history),
        reason=reason,
        initial_error=initial_error,
        positions=positions,
        restarts=restarts,
    )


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
        start, locked, weights, settings, **overrides: As for :func:`solve_ik`.

    Raises:
        IKViewerError: Poses or targets of the wrong shape, or targets that are not finite.
    """
    cfg = _settings(settings, overrides)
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
    w = _weights(skel, chain, weights)
    n = chain.n_columns
    Q0 = values[:, chain.var_dofs]
    evaluate = chain.lane_evaluator(values)
    if cfg.root_translation and chain.start == 0:
        within = np.ones(L, dtype=bool)  # what _within_reach says, without the loop over lanes
    else:
        bases = evaluate.base_frames().tolist()
        within = np.array(
            [_within_reach(chain, b, q.tolist(), gl.tolist(), cfg) for b, q, gl in zip(bases, Q0, goal, strict=True)],
            dtype=bool,
        )
    limits = Limits.widened(chain.lower, chain.upper, chain.mid_range(), Q0[:, :n]) if cfg.limits else None
    bias = limits is not None and cfg.limit_bias > 0.0 and bool(limits.biased.any())
    reach = max(chain.reach)
    k = len(chain.effectors)
    backend = LaneBackend(evaluate, n, goal, w, limits, cfg.method, cfg.max_joint_step)
    run = iterate(
        backend,
        Q0,
        cfg,
        budget=np.full(L, cfg.max_iterations),
        reach=reach,
        sqrt_sum_w=math.sqrt(k if w is None else float(w.sum())),
        lam_cap=np.where(within | (reach <= 0.0), math.inf, reach),  # as in _solve
        bias_on=within & bias,
    )
    out = values.copy()
    out[:, chain.var_dofs] = run.ev.q
    moved = [m for _, m in run.trace]
    iterations = np.array(np.sum(moved, axis=0) if moved else np.zeros(L), dtype=np.int64)
    return LaneResults(
        values=out,
        error=np.asarray(run.ev.err, dtype=np.float64),
        initial_error=np.asarray(run.err0, dtype=np.float64),
        iterations=iterations,
        reason=np.asarray(run.reason, dtype=np.int64),
        positions=run.ev.p.reshape(L, k, 3),
        history=tuple(run.trace),
    )


def solve_ik_batch(
    skel: Skeleton,
    poses: ArrayLike,
    targets: Mapping[str, ArrayLike],
    *,
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    weights: Mapping[str, float] | None = None,
    settings: IKSettings | None = None,
    **overrides: Any,
) -> list[IKResult]:
    """:func:`solve_ik_lanes` with one :class:`IKResult` per row of ``poses`` (``restarts`` always 0).

    Args:
        skel, poses, targets, start, locked, weights, settings, **overrides: As for :func:`solve_ik_lanes`.
    """
    lanes = solve_ik_lanes(
        skel, poses, targets, start=start, locked=locked, weights=weights, settings=settings, **overrides
    )
    chain = build_chain(skel, targets, start, locked, _settings(settings, overrides).root_translation)
    results = []
    for i in range(lanes.values.shape[0]):
        history = [float(e[i]) for e, moved in lanes.history if moved[i]]
        p = tuple(lanes.positions[i].reshape(-1).tolist())
        results.append(
            _result(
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


def _within_reach(
    chain: Chain,
    base: tuple[float, ...],
    q0: list[float],
    goal: Sequence[Sequence[float]],
    cfg: IKSettings,
) -> bool:
    """Whether every target is within the summed bone lengths of its chain: necessary
    for it to be reachable, so a stall there is worth a re-seed."""
    if cfg.root_translation and chain.start == 0:
        return True
    pivot = list(base[9:12])
    root = chain.slots[0]
    if root.is_root:
        pivot = [c + (q0[v] if v >= 0 else 0.0) for c, v in zip(pivot, root.t_vars, strict=True)]
    return all(math.dist(g, pivot) <= reach * (1.0 + 1e-9) for g, reach in zip(goal, chain.reach, strict=True))


def _reseed(
    q: list[float],
    n: int,
    lo: list[float] | None,
    hi: list[float] | None,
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
