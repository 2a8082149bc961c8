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
from operator import mul
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import ChainError, IKViewerError, SettingsError
from ik_viewer.model.fk import bone_frames, rest_height
from ik_viewer.model.skeleton import Pose, Skeleton, metres_per_unit

from .backends import ArrayBackend, FloatBackend, LaneBackend, Limits, NumpyProblem
from .chain import Chain, build_chain
from .jacobian import pose_values
from .layout import PLAIN, KernelOutputs
from .loop import iterate
from .pose_tasks import PoleTask, PoseTasks, orientation_error, swivel, swivel_angle
from .settings import REASONS, IKResult, IKSettings, positive_value
from .stiffness import faded, faded_scales, inverse_stiffness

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
        w[chain.effectors.index(i)] = positive_value("weight", n, v)
    return None if chain.serial else np.array(w)


def _rotation(name: str, value: object) -> tuple[float, ...]:
    """An orientation target as 9 floats, row-major, checked to be a rotation (plain
    Python: a drag passes one every frame)."""
    try:
        if isinstance(value, np.ndarray) and value.shape == (3, 3):
            rows = value.astype(np.float64).tolist()
        else:
            rows = [[float(x) for x in row] for row in value]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise IKViewerError(f"orientation of {name!r} must be a 3x3 rotation matrix, got {value!r}") from None
    if len(rows) != 3 or any(len(r) != 3 for r in rows):
        raise IKViewerError(f"orientation of {name!r} must be a 3x3 rotation matrix, got {value!r}")
    R = [x for row in rows for x in row]
    if not all(map(math.isfinite, R)):
        raise IKViewerError(f"orientation of {name!r} must be finite, got {rows}")
    a, b, c = rows
    gram = [sum(map(mul, u, v)) - (1.0 if u is v else 0.0) for u, v in ((a, a), (b, b), (c, c), (a, b), (a, c), (b, c))]
    det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    if max(map(abs, gram)) > 1e-6 or det < 0.0:
        raise IKViewerError(f"orientation of {name!r} is not a rotation (RRᵀ ≠ I or det < 0): {rows}")
    return tuple(R)


@dataclass(frozen=True)
class _Goals:
    """One problem's targets, in the chain's effector order (position targets first).

    Attributes:
        position: Per position target, ``(x, y, z)`` (the first effectors).
        frames: Per orientation target, ``(effector row, R_world_target as 9 floats)``.
        poles: Per pole, ``(pole bone, elbow slot, root slot or -1, effector row, pole point)``.
        outputs: What the kernel must compute for them.
    """

    position: list[tuple[float, float, float]]
    frames: list[tuple[int, tuple[float, ...]]]
    poles: list[tuple[int, int, int, int, tuple[float, float, float]]]
    outputs: KernelOutputs


def _effector_names(
    skel: Skeleton, targets: Mapping[str, ArrayLike], orientations: Mapping[str, ArrayLike] | None
) -> list[str]:
    """The chain's effectors: the position targets, then the bones with an orientation only."""
    names = list(targets)
    have = {skel.index(n) for n in names}
    for n in orientations or {}:
        if skel.index(n) not in have:
            names.append(n)
            have.add(skel.index(n))
    return names


def _goals(
    skel: Skeleton,
    chain: Chain,
    targets: Mapping[str, ArrayLike],
    orientations: Mapping[str, ArrayLike] | None,
    poles: Mapping[str, ArrayLike] | None,
) -> _Goals:
    position = [_target(n, v) for n, v in targets.items()]
    if not orientations and not poles:
        return _Goals(position, [], [], PLAIN)
    effectors = chain.effectors
    frames = [(effectors.index(skel.index(n)), _rotation(n, R)) for n, R in (orientations or {}).items()]
    pole_list = []
    slot_of = {b: k for k, b in enumerate(chain.bones)} if poles else {}
    for name, point in (poles or {}).items():
        bone = skel.bone(name)
        parent = bone.parent
        if parent <= 0 or parent not in slot_of:
            raise ChainError(
                f"pole on {bone.name!r}: its joint (the start of {bone.name!r}) must be moved by the chain; "
                f"pick a bone whose parent is in the chain (start {skel.bones[chain.start].name!r})"
            )
        rows = [r for r in range(len(position)) if bone.index in skel.ancestors(chain.effectors[r])]
        if not rows:
            raise ChainError(f"pole on {bone.name!r} needs a position target on {bone.name!r} or a bone below it")
        grand = skel.bones[parent].parent
        pole_list.append((bone.index, slot_of[parent], slot_of.get(grand, -1), rows[0], _target(f"pole {name}", point)))
    points = tuple(dict.fromkeys(k for _, e, g, _, _ in pole_list for k in (e, g) if k >= 0))
    outputs = KernelOutputs(points=points, frames=tuple(r for r, _ in frames))
    return _Goals(position, frames, pole_list, PLAIN if outputs.plain else outputs)


def solve_ik(
    skel: Skeleton,
    pose: Pose | ArrayLike,
    targets: Mapping[str, ArrayLike],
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
        targets: ``{effector bone: (x, y, z)}``, world coordinates in file units.
            Several effectors are solved together (stacked Jacobian). May be
            empty when ``orientations`` are given.
        orientations: ``{effector bone: R_world_target (3, 3)}``: the wanted world
            rotation of the bone's frame ``G_b·C_b`` (at rest ``C_b``, its ASF axis
            frame), with or without a position target for the same bone. The
            error is the axis-angle vector ``log(R_world_target·(G_b C_b)ᵀ)``,
            weighted by ``IKSettings.orientation_weight``.
        poles: ``{bone: (x, y, z)}``: the joint at the bone's start (an elbow or a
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

    Returns:
        An :class:`IKResult` (``orientation_errors`` and ``pole_errors`` in radians).

    Raises:
        BoneNameError: An unknown bone or DOF (the message lists valid names).
        ChainError: ``start`` is not an ancestor of every effector; a pole whose
            joint the chain does not move, or with no position target below it.
        SettingsError: A setting, weight, stiffness or backend out of range.
        IKViewerError: A target that is not three finite numbers, an
            orientation that is not a rotation, or a pose of the wrong length.
    """
    cfg = _settings(settings, overrides)
    chain = build_chain(skel, _effector_names(skel, targets, orientations), start, locked, cfg.root_translation)
    goals = _goals(skel, chain, targets, orientations, poles)
    w = _weights(skel, chain, weights)
    winv = inverse_stiffness(chain, cfg.spine_stiffness, stiffness)
    kind = _backend_kind(chain, cfg, backend, goals)
    values = pose_values(skel, pose)
    result = _solve(chain, values, goals, w, winv, cfg, kind)
    if not goals.poles or not result.converged or not _elbows_on_planes(skel, result.pose.values, goals, cfg):
        return result
    # The limits trapped an elbow short of its pole's plane on the way there. Rotate the
    # arm about the root-target axis onto the plane (a null-space motion: the elbows are
    # pulled there as targets, with the effectors') from the start pose, then from the
    # trapped one, and solve again from there; the best that meets the targets is kept.
    spent = [result]
    best = result
    for seed_from in (values, result.pose.values):
        elbows = _elbows_on_planes(skel, seed_from, goals, cfg)
        budget = cfg.max_iterations - sum(r.iterations for r in spent)
        if not elbows or any(n in targets for n in elbows) or budget < 2:
            continue
        seed = solve_ik(
            skel,
            seed_from,
            {**targets, **elbows},
            orientations=orientations,
            stiffness=stiffness,
            start=start,
            locked=locked,
            weights=weights,
            settings=cfg,
            backend=backend,
            max_iterations=min(budget - 1, POLE_SEED_ITERATIONS),
            restarts=0,
        )
        spent.append(seed)
        again_cfg = _replaced(cfg, (("max_iterations", budget - seed.iterations),))
        again = _solve(chain, seed.pose.values, goals, w, winv, again_cfg, kind)
        spent.append(again)
        if again.converged and _worst_pole(again) < _worst_pole(best):
            best = again
        if _worst_pole(best) * _limb_size(skel, best, goals) <= POLE_TRAPPED * cfg.epsilon:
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


#: Iterations of the seed solve that pulls the elbows onto their planes: it turns the arm, then
#: the pole's own solve finishes (the seed need not meet its elbow targets, which the limits may forbid).
POLE_SEED_ITERATIONS = 10
#: A pole whose elbow ends farther than this many ``epsilon`` (arc length) from its plane while
#: the effectors are met was trapped by the limits (the loop met the plane elsewhere to ``epsilon``).
POLE_TRAPPED = 1.0


def _elbows_on_planes(skel: Skeleton, values: NDArray[np.float64], goals: _Goals, cfg: IKSettings) -> dict[str, Any]:
    """``{elbow's bone (the pole bone's parent): the elbow rotated onto the pole's plane}``
    for each pole whose elbow is off its plane at ``values`` (by more than
    :data:`POLE_TRAPPED` ``epsilon`` of arc): the elbow ``e`` turned by ``−φ`` about the
    axis from the limb's root ``s`` to the effector's target ``t``, so that its distances
    to both are kept (with the effector at ``t``, a motion in the null space)."""
    out: dict[str, Any] = {}
    fr = bone_frames(skel, values)
    for bone, _, _, r, c in goals.poles:
        parent = skel.bones[bone].parent
        s, e, t = fr.start_world[parent], fr.start_world[bone], np.array(goals.position[r])
        sw = swivel(tuple(s), tuple(t), c, tuple(e))
        if sw is None or sw.arc <= POLE_TRAPPED * cfg.epsilon:
            continue
        u = (t - s) / np.linalg.norm(t - s)
        d = e - s
        a = -sw.phi
        turned = d * math.cos(a) + np.cross(u, d) * math.sin(a) + u * (u @ d) * (1.0 - math.cos(a))
        out[skel.bones[parent].name] = s + turned
    return out


def _limb_size(skel: Skeleton, result: IKResult, goals: _Goals) -> float:
    """The largest pole bone's parent length (the elbow's lever about the swivel axis, at most)."""
    return max(skel.bones[skel.bones[bone].parent].length for bone, *_ in goals.poles)


def _worst_pole(result: IKResult) -> float:
    """The largest swivel error of a result's poles (an undefined one counts as π)."""
    return max((math.pi if math.isnan(v) else v for v in result.pole_errors.values()), default=0.0)


def _backend_kind(chain: Chain, cfg: IKSettings, backend: str | None, goals: _Goals) -> str:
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
    """File length units per metre of the chain's skeleton (:func:`~ik_viewer.metres_per_unit` of its rest height)."""
    skel = chain.skeleton
    return chain.memo(("units_per_metre",), lambda: 1.0 / metres_per_unit(skel, rest_height(skel)))


def _solve(
    chain: Chain,
    values: NDArray[np.float64],
    goals: _Goals,
    w: NDArray[np.float64] | None,
    winv: NDArray[np.float64] | None,
    cfg: IKSettings,
    kind: str,
) -> IKResult:
    skel = chain.skeleton
    goal = goals.position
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
    w_eff = [1.0] * len(chain.effectors) if w is None else w.tolist()
    sqrt_sum_w = math.sqrt(sum(w_eff[: len(goal)]) + sum(w_eff[r] for r, _ in goals.frames))
    w_o = cfg.orientation_weight * units_per_metre(chain) if goals.frames else 0.0
    outputs = goals.outputs

    to_q: Callable[[list[float]], Any]
    if kind == "float":
        limits = None if lo is None or hi is None else (lo, hi, mids)
        R_t = goals.frames[0][1] if goals.frames else None
        kernel = chain.python_kernel(outputs)

        def make(with_poles: bool, k: NDArray[np.float64] | None) -> FloatBackend | ArrayBackend:
            return FloatBackend(
                kernel=kernel,
                base=base,
                values=lst,
                fixed=q0[n:],
                goal=goal[0] if goal else None,
                limits=limits,
                R_world_target=R_t,
                w_orientation=w_o,
                inverse_stiffness=None if k is None else k.tolist(),
            )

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

        def make(with_poles: bool, k: NDArray[np.float64] | None) -> FloatBackend | ArrayBackend:
            if outputs.plain:
                return ArrayBackend(replace(problem, inverse_stiffness=k))
            frame_w = np.array([w_eff[r] for r, _ in goals.frames])
            pole_tasks = tuple(
                PoleTask(
                    outputs.points.index(e),
                    outputs.points.index(g) if g >= 0 else -1,
                    (base[9], base[10], base[11]),
                    goal[r],
                    c,
                )
                for _, e, g, r, c in (goals.poles if with_poles else [])
            )
            tasks = PoseTasks(
                k_pos,
                len(chain.effectors),
                len(outputs.points),
                np.array([R for _, R in goals.frames]).reshape(-1, 3, 3),
                frame_w,
                w_o,
                pole_tasks,
            )
            return ArrayBackend(replace(problem, inverse_stiffness=k), tasks)

        to_q = np.array

    # Stiffness is in the backends' columns (one weighted least-squares solve), set from the start
    # error (an evaluation does not depend on it); the poles, which are secondary, get a second
    # backend without them to finish an attempt they keep from converging.
    backend = make(True, None)
    ev0 = None
    if winv is not None:
        ev0 = backend.evaluate(to_q(q0))  # type: ignore[arg-type]
        if isinstance(backend, FloatBackend):
            backend.stiffen(faded_scales(winv, ev0.err, reach))
        else:
            winv = faded(winv, ev0.err, reach)
            backend = make(True, winv)
    backends = (backend, make(False, winv) if goals.poles else backend)

    def attempt(b: FloatBackend | ArrayBackend, q: list[float], budget: int, start: Any = None) -> _Attempt:
        run = iterate(
            b,
            to_q(q),
            cfg,
            budget=budget,
            reach=reach,
            sqrt_sum_w=sqrt_sum_w,
            lam_cap=lam_cap,
            bias_on=bias_on,
            start=start,
        )
        q_vars, p = b.finish(run.ev)
        history = [e for e, moved in run.trace if moved]
        return _Attempt(q_vars, p, run.ev.err, history, REASONS[run.reason], run.err0)

    best = attempt(backend, q0, cfg.max_iterations, ev0)
    initial_error = best.err0
    history = best.history
    if best.reason != "converged" and backends[1] is not backend and len(history) < cfg.max_iterations:
        # An attempt with the poles that does not converge is finished without them.
        last = attempt(backends[1], best.q, cfg.max_iterations - len(history))
        history = history + last.history
        if last.err <= best.err:
            best = last
    backend = backends[1]
    used = 0
    if best.reason == "stalled" and cfg.restarts > 0 and within:
        history = list(history)
        rng = np.random.default_rng(cfg.seed)
        last = best
        while last.reason == "stalled" and used < cfg.restarts and len(history) < cfg.max_iterations:
            last = attempt(backend, _reseed(best.q, n, lo, hi, rng), cfg.max_iterations - len(history))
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
    return _result(skel, chain, out, best.p, best.err, history, best.reason, initial_error, used, goals, base)


def _task_errors(
    skel: Skeleton, chain: Chain, p: tuple[float, ...], goals: _Goals, base: tuple[float, ...]
) -> tuple[dict[str, float], dict[str, float]]:
    """``(orientation angle per bone, pole swivel |φ| per bone)``, radians, from the kernel's final outputs."""
    names = skel.bone_names
    k, pts = len(chain.effectors), goals.outputs.points
    top = 3 * (k + len(pts))
    orient = {}
    for f, (r, R) in enumerate(goals.frames):
        w = orientation_error(R, p[top + 9 * f : top + 9 * f + 9])
        orient[names[chain.effectors[r]]] = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    poles = {}
    for bone, e, g, r, c in goals.poles:

        def point(i: int) -> tuple[float, ...]:
            return p[3 * (k + pts.index(i)) : 3 * (k + pts.index(i)) + 3]

        phi = swivel_angle(point(g) if g >= 0 else base[9:12], goals.position[r], c, point(e))
        poles[names[bone]] = math.nan if phi is None else abs(phi)
    return orient, poles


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
    goals: _Goals | None = None,
    base: tuple[float, ...] = (),
) -> IKResult:
    names = skel.bone_names
    positions = {names[e]: (p[3 * r], p[3 * r + 1], p[3 * r + 2]) for r, e in enumerate(chain.effectors)}
    orient, poles = ({}, {}) if goals is None or goals.outputs.plain else _task_errors(skel, chain, p, goals, base)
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
        orientation_errors=orient,
        pole_errors=poles,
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
    winv = inverse_stiffness(chain, cfg.spine_stiffness, stiffness)
    problem = NumpyProblem(evaluate, n, goal, cfg.method, cfg.max_joint_step, w, limits)
    backend = LaneBackend(problem)
    ev0 = None
    if winv is not None:  # each lane's stiffness from its start error, as in _solve
        ev0 = backend.evaluate(Q0)
        backend = LaneBackend(replace(problem, inverse_stiffness=faded(winv, ev0.err, reach)))
    run = iterate(
        backend,
        Q0,
        cfg,
        budget=np.full(L, cfg.max_iterations),
        reach=reach,
        sqrt_sum_w=math.sqrt(k if w is None else float(w.sum())),
        lam_cap=np.where(within | (reach <= 0.0), math.inf, reach),  # as in _solve
        bias_on=within & bias,
        start=ev0,
    )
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
    reaches = chain.reach[: len(goal)]  # the position targets come first
    return all(math.dist(g, pivot) <= reach * (1.0 + 1e-9) for g, reach in zip(goal, reaches, strict=True))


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
