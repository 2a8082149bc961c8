"""One IK problem: :func:`solve_ik`, its goals, backend choice and pole re-seeding.

The iteration (termination, line search, active set, limit bias, stall rule)
is written once, in :func:`ik_viewer.ik.loop.iterate`, and runs on one of the
backends of :mod:`ik_viewer.ik.backends`:

* ``"float"``: :class:`~ik_viewer.ik.backends.float.FloatBackend`, one effector with ``dls``,
  in Python floats (the interactive drag);
* ``"python"``: :class:`~ik_viewer.ik.backends.array.ArrayBackend` over the chain's generated
  evaluator (:mod:`ik_viewer.ik.kernels.codegen`; any method, several effectors);
* ``"numpy"``: :class:`~ik_viewer.ik.backends.array.ArrayBackend` over the numpy evaluator
  (:class:`~ik_viewer.ik.kernels.serial.SerialPlan`; long serial chains);
* :func:`~ik_viewer.ik.batch.solve_ik_lanes` / :func:`~ik_viewer.ik.batch.solve_ik_batch`:
  :class:`~ik_viewer.ik.backends.lane.LaneBackend`, many problems on one chain at once, numpy
  lanes (arrays out / one ``IKResult`` per problem).

The backend names (``backend=``) name the evaluator a backend runs over; each backend module is
named for its class (``backends/float.py``: ``FloatBackend``, ``array.py``: ``ArrayBackend``,
``lane.py``: ``LaneBackend``).

The error never rises and the solver cannot oscillate: at an unreachable
target it stretches towards it and stops once progress stalls. A stalled
solve whose targets lie within the chain's reach is re-seeded (a random pose
around the middle of the joint ranges) up to ``restarts`` times; the best
attempt is returned (:mod:`ik_viewer.ik.attempts`). ``IKResult.history`` then holds the best error so far
after each iteration of all attempts, so it never rises and ends at the
returned error. Batched solves never re-seed: a re-seeded frame would jump
away from its neighbours.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import SettingsError
from ik_viewer.model.humanoid import metres_per_unit
from ik_viewer.model.skeleton import Pose, Skeleton

from .attempts import Policy, ProblemBackend, attempts, reseed, within_reach
from .backends import ArrayBackend, FloatBackend, Limits, NumpyProblem
from .chain import Chain, build_chain
from .front import from_keywords, replaced, settings_with
from .goals import ChainGoals, Goal, PoleGoal, PositionGoal, effector_names, resolve
from .inputs import effector_weights
from .jacobian import pose_values
from .loop import SCALAR_OPS
from .poles import POLE_SEED_ITERATIONS, POLE_TRAPPED, elbows_on_planes, limb_size, worst_pole
from .pose_tasks import PoleTask, PoseTasks
from .results import make_result
from .settings import IKResult, IKSettings
from .stiffness import inverse_stiffness

BACKENDS = ("float", "python", "numpy")


def solve_ik(
    skel: Skeleton,
    pose: Pose | ArrayLike,
    targets: Mapping[str, ArrayLike] | Iterable[Goal],
    *,
    orientations: Mapping[str, ArrayLike] | None = None,
    poles: Mapping[str, ArrayLike] | None = None,
    stiffness: Mapping[str, float] | None = None,
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    weights: Mapping[str, float] | None = None,
    settings: IKSettings | None = None,
    backend: str | None = None,
    **overrides: Any,
) -> IKResult:
    """Move the chain so that each effector reaches its position and orientation targets.

    Pure: the input pose is not changed; the result holds a new pose.

    Args:
        skel: The skeleton.
        pose: Start pose (a :class:`Pose` or ``(n_dofs,)`` radians), for
            example the last solved pose when dragging.
        targets: The goals: :class:`~ik_viewer.ik.goals.PositionGoal`,
            :class:`~ik_viewer.ik.goals.OrientationGoal` and
            :class:`~ik_viewer.ik.goals.PoleGoal` objects (a sequence), or
            ``{effector bone: (x, y, z)}`` (position goals), world coordinates in
            file units. Several effectors are solved together (stacked Jacobian).
            May be empty when ``orientations`` are given.
        orientations: ``{effector bone: R_world_target (3, 3)}``, orientation goals
            added after ``targets``: the wanted world
            rotation of the bone's frame ``G_b·C_b`` (at rest ``C_b``, its ASF axis
            frame), with or without a position target for the same bone. The
            error is the axis-angle vector ``log(R_world_target·(G_b C_b)ᵀ)``,
            weighted by ``IKSettings.orientation_weight``.
        poles: ``{bone: (x, y, z)}``, pole goals added after ``targets``: the joint at the bone's start (an elbow or a
            knee: ``"rradius"``, ``"ltibia"``) bends towards the point; it comes to
            lie in the plane through the limb's root (the start of the bone's
            parent: shoulder or hip), the target of the effector below it and the
            pole, on the pole's side. A secondary objective, in the null space of
            the effectors' Jacobian: it never costs an effector its target. Needs
            a position target on the bone or below it. An elbow the limits trap
            off its plane is pulled onto it (a deterministic seed) and solved again.
        stiffness: ``{bone: k > 0}``: each DOF of the bone gets ``1/k`` of the
            motion (weighted least squares); replaces the default of those bones
            (:func:`~ik_viewer.ik.stiffness.default_stiffness`: the spine bones
            ``IKSettings.spine_stiffness``, the others 1).
        start: The last movable bone, an ancestor of every effector (default:
            the root). See :func:`chain_start_bones`.
        locked: ``{bone: {"rx", ...}}``: DOFs that must not move; an empty set
            locks every DOF of the bone.
        weights: ``{effector bone: weight > 0}``, default 1: the solver
            minimises ``Σ w_r (|target_r − p_r|² + w_o²|ω_r|²)``. Effector
            weights, not DOF weights (those are ``stiffness``).
        settings: Base settings (default ``IKSettings()``).
        backend: Force the backend, one of :data:`BACKENDS` (``"float"``: one
            effector with ``dls``, no poles; ``"numpy"``: one effector, positions
            only); None chooses by chain size, method and targets. For tests and
            benchmarks.
        **overrides: :class:`IKSettings` fields (``method``, ``step``,
            ``epsilon``, ``max_iterations``, ``limits``, ``damping``,
            ``root_translation``, ``orientation_weight``, ``spine_stiffness``,
            ``restarts``, ...) that replace those of ``settings``; None keeps
            the setting.

    Example::

        solve_ik(skel, pose, [PositionGoal("rhand", (10, 20, 5)), PoleGoal("rradius", (10, 15, -20))])
        solve_ik(skel, pose, {"rhand": (10, 20, 5)}, poles={"rradius": (10, 15, -20)})  # the same

    Returns:
        An :class:`IKResult` (``orientation_errors`` and ``pole_errors`` in radians).

    Raises:
        BoneNameError: An unknown bone or DOF (the message lists valid names).
        ChainError: ``start`` is not an ancestor of every effector; two goals of one
            kind on one bone; a pole whose joint the chain does not move, or with
            no position target below it.
        SettingsError: A setting, weight, stiffness or backend out of range.
        IKViewerError: A target that is not three finite numbers, an
            orientation that is not a rotation, a goal of another type, or a
            pose of the wrong length.
    """
    goals, cfg = from_keywords(targets, orientations, poles, settings, overrides)
    return _solve_goals(skel, pose, goals, stiffness, start, locked, weights, cfg, backend)


def _solve_goals(
    skel: Skeleton,
    pose: Pose | ArrayLike,
    goals: tuple[Goal, ...],
    stiffness: Mapping[str, float] | None,
    start: str | None,
    locked: Mapping[str, Iterable[str]] | None,
    weights: Mapping[str, float] | None,
    cfg: IKSettings,
    backend: str | None,
) -> IKResult:
    """:func:`solve_ik` of checked goals and settings."""
    chain = build_chain(skel, effector_names(skel, goals), start, locked, cfg.root_translation)
    on_chain = resolve(skel, chain, goals)
    w = effector_weights(skel, chain, weights)
    winv = inverse_stiffness(chain, cfg.spine_stiffness, stiffness)
    kind = backend_kind(chain, cfg, backend, on_chain)
    values = pose_values(skel, pose)
    result = _solve(chain, values, on_chain, w, winv, cfg, kind)
    if not on_chain.poles or not result.converged or not elbows_on_planes(skel, result.pose.values, on_chain, cfg):
        return result
    # The limits trapped an elbow short of its pole's plane on the way there. Rotate the
    # arm about the root-target axis onto the plane (a null-space motion: the elbows are
    # pulled there as targets, with the effectors') from the start pose, then from the
    # trapped one, and solve again from there; the best that meets the targets is kept.
    spent = [result]
    best = result
    unpoled = tuple(g for g in goals if not isinstance(g, PoleGoal))
    for seed_from in (values, result.pose.values):
        elbows = elbows_on_planes(skel, seed_from, on_chain, cfg)
        budget = cfg.max_iterations - sum(r.iterations for r in spent)
        if not elbows or any(n in on_chain.bones for n in elbows) or budget < 2:
            continue
        seed_cfg = settings_with(cfg, {"max_iterations": min(budget - 1, POLE_SEED_ITERATIONS), "restarts": 0})
        seed_goals = unpoled + tuple(PositionGoal(n, e) for n, e in elbows.items())
        seed = _solve_goals(skel, seed_from, seed_goals, stiffness, start, locked, weights, seed_cfg, backend)
        spent.append(seed)
        again_cfg = replaced(cfg, (("max_iterations", budget - seed.iterations),))
        again = _solve(chain, seed.pose.values, on_chain, w, winv, again_cfg, kind)
        spent.append(again)
        if again.converged and worst_pole(again) < worst_pole(best):
            best = again
        if worst_pole(best) * limb_size(skel, on_chain) <= POLE_TRAPPED * cfg.epsilon:
            break
    if best is result:
        return result
    running, history = math.inf, []
    for e in (x for r in spent for x in r.history):
        running = min(running, e)
        history.append(max(running, best.error))  # never rises, ends at the returned error
    return replace(
        best,
        iterations=len(history),
        history=tuple(history),
        initial_error=result.initial_error,
        restarts=sum(r.restarts for r in spent),
    )


def backend_kind(chain: Chain, cfg: IKSettings, backend: str | None, goals: ChainGoals) -> str:
    """The backend of one of :data:`BACKENDS` a solve runs on (``backend``: forced, None: chosen).

    Raises:
        SettingsError: An unknown backend, or one that cannot take the problem.
    """
    plain = goals.outputs.plain
    if backend is None:
        if chain.use_numpy() and plain:
            return "numpy"
        return "float" if chain.serial and cfg.method == "dls" and not goals.poles else "python"
    if backend not in BACKENDS:
        raise SettingsError(f"backend must be one of {', '.join(BACKENDS)} or None, got {backend!r}")
    if backend != "python" and not chain.serial:
        raise SettingsError(f"the {backend} backend takes a single effector")
    if backend == "float" and cfg.method != "dls":
        raise SettingsError(f"the float backend takes method 'dls', got {cfg.method!r}")
    if backend == "float" and goals.poles:
        raise SettingsError("the float backend takes no pole targets")
    if backend == "numpy" and not plain:
        raise SettingsError("the numpy backend takes position targets only")
    return backend


def units_per_metre(chain: Chain) -> float:
    """File length units per metre of the chain's skeleton (:func:`~ik_viewer.model.humanoid.metres_per_unit`)."""
    skel = chain.skeleton
    return chain.memo(("units_per_metre",), lambda: 1.0 / metres_per_unit(skel))


def _solve(
    chain: Chain,
    values: NDArray[np.float64],
    goals: ChainGoals,
    w: NDArray[np.float64] | None,
    winv: NDArray[np.float64] | None,
    cfg: IKSettings,
    kind: str,
) -> IKResult:
    """One problem on the backend ``kind``: the attempts of :func:`~ik_viewer.ik.attempts.attempts`."""
    skel = chain.skeleton
    goal = goals.position
    lst = values.tolist()
    q0 = [lst[j] for j in chain.var_list()]
    n = chain.n_columns
    base = chain.base_frame(lst)
    within = within_reach(chain, base, q0, goal, cfg)
    mids = chain.mid_range()
    lo = hi = None
    if cfg.limits:  # a DOF that starts outside its limits may stay there, not go further
        # (min(a, t) and max(b, t) as expressions: the same floats, without a call per column)
        lo = [t if t < a else a for a, t in zip(chain.lower, q0)]
        hi = [t if t > b else b for b, t in zip(chain.upper, q0)]
    w_eff = [1.0] * len(chain.effectors) if w is None else w.tolist()
    sqrt_sum_w = math.sqrt(sum(w_eff[: len(goal)]) + sum(w_eff[f.row] for f in goals.frames))
    biased = lo is not None and cfg.limit_bias > 0.0 and chain.any_mid_range
    policy = Policy.of(SCALAR_OPS, within, max(chain.reach), sqrt_sum_w, biased)
    w_o = cfg.orientation_weight * units_per_metre(chain) if goals.frames else 0.0
    outputs = goals.outputs

    make: Callable[[bool], ProblemBackend]
    to_q: Callable[[list[float]], Any]
    if kind == "float":
        limits = None if lo is None or hi is None else (lo, hi, mids)
        R_t = goals.frames[0].rotation if goals.frames else None
        kernel = chain.python_kernel(outputs)

        def make(with_poles: bool) -> ProblemBackend:
            return FloatBackend(
                kernel=kernel,
                base=base,
                values=lst,
                fixed=q0[n:],
                goal=goal[0] if goal else None,
                limits=limits,
                R_world_target=R_t,
                w_orientation=w_o,
                normal=chain.normal_kernel if outputs.plain else None,
                epsilon=cfg.epsilon,
            )

        def to_q(q: list[float]) -> Any:
            return q[:n]

    else:
        evaluate: Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]
        if kind == "numpy":
            plan = chain.serial_plan()
            consts = plan.constants(lst, base)

            def evaluate(q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
                p, J = plan.evaluate(q, consts)
                return p, J  # type: ignore[return-value]

        else:
            kern = chain.python_kernel(outputs)
            dense = chain.dense_jacobian

            def evaluate(q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
                p, jac = kern(q.tolist(), base, lst, True)
                return np.array(p), dense(jac, outputs)  # type: ignore[return-value]

        limits_a = None if lo is None else Limits.widened(lo, hi, mids, np.array(q0[:n]))  # type: ignore[arg-type]
        k_pos = len(goal)
        w_pos = None if w is None else w[:k_pos]
        goal_a = np.array(goal, dtype=np.float64).reshape(k_pos, 3)
        problem = NumpyProblem(evaluate, n, goal_a, cfg.method, cfg.max_joint_step, w_pos, limits_a)

        def make(with_poles: bool) -> ProblemBackend:
            if outputs.plain:
                return ArrayBackend(problem)
            pole_tasks = tuple(
                PoleTask(
                    outputs.points.index(pole.elbow),
                    outputs.points.index(pole.root) if pole.root >= 0 else -1,
                    (base[9], base[10], base[11]),
                    goal[pole.row],
                    pole.point,
                )
                for pole in (goals.poles if with_poles else [])
            )
            tasks = PoseTasks(
                k_pos,
                len(chain.effectors),
                len(outputs.points),
                np.array([f.rotation for f in goals.frames]).reshape(-1, 3, 3),
                np.array([w_eff[f.row] for f in goals.frames]),
                w_o,
                pole_tasks,
            )
            return ArrayBackend(problem, tasks)

        to_q = np.array

    # The poles, which are secondary, get a second backend without them to finish an attempt
    # they keep from converging.
    out = attempts(
        make(True),
        (lambda: make(False)) if goals.poles else None,
        to_q(q0),
        to_q,
        cfg,
        policy,
        winv,
        (lambda q, rng: reseed(q, n, lo, hi, rng)) if within else None,
    )
    best = out.best
    solved = values.copy()
    solved[chain.var_dofs] = best.q
    return make_result(
        skel, chain, solved, best.p, best.err, out.history, best.reason, out.initial_error, out.restarts, goals, base
    )
