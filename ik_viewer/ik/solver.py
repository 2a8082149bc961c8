"""The IK solver: pinv, dls and sdls steps, joint limits as an active set, restarts.

One iteration, for any method:
    1. Evaluate the effector end points ``p`` and the exact Jacobian ``J``
       (rows weighted by ``√w`` per effector).
    2. Compute the update ``Δθ`` from ``J`` and the error ``e = target − p``,
       scale it by ``step`` and cap its largest entry at ``max_joint_step``.
    3. Limits: every column whose DOF sits at a limit and whose update pushes
       past it is removed (its column zeroed) and the update is recomputed
       without it, until no such DOF is left.
    4. Line search: take the update (DOFs that would cross a limit inside the
       step stop at it) only if it lowers the weighted squared error and does
       not take the largest distance above where the attempt started;
       otherwise halve it, up to 8 times. No acceptable update = stalled.

So the error never rises and the solver cannot oscillate: at an unreachable
target it stretches towards it and stops once progress stalls. A stalled
solve whose targets lie within the chain's reach is re-seeded (a random pose
around the best one, within limits) up to ``restarts`` times; the best
attempt is returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from operator import mul
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.skeleton import Pose, Skeleton

from .chain import Chain, base_frame, build_chain, pose_values, slot_offsets
from .settings import IKResult, IKSettings

_DEFAULT = IKSettings()
_BACKTRACKS = 8
_RESEED_SIGMA = 0.6  # radians: spread of a re-seed around the best pose


@dataclass
class _Attempt:
    q: list[float]
    p: tuple[float, ...]
    err: float
    history: list[float]
    reason: str
    err0: float


# --------------------------------------------------------------------------- step rules


def _clamp_max_abs(w: NDArray[np.float64], d: float) -> NDArray[np.float64]:
    m = float(np.max(np.abs(w))) if w.size else 0.0
    return w if m <= d else w * (d / m)


def _pinv_step(J: NDArray[np.float64], e: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``Jᵀ(JJᵀ)⁻¹ e``, or None when ``JJᵀ`` is singular (relative eigenvalue < 1e-12)."""
    A = J @ J.T
    w = np.linalg.eigvalsh(A)
    if not (w[-1] > 0.0 and w[0] > 1e-12 * w[-1]):
        return None
    return J.T @ np.linalg.solve(A, e)


def _dls_step(J: NDArray[np.float64], e: NDArray[np.float64], lam: float) -> NDArray[np.float64] | None:
    """``Jᵀ(JJᵀ + λ²I)⁻¹ e``; None only if that matrix is singular (``λ = 0``)."""
    A = J @ J.T
    A[np.diag_indices_from(A)] += lam * lam
    if lam == 0.0:
        return _pinv_step(J, e)
    return J.T @ np.linalg.solve(A, e)


def _sdls_step(J: NDArray[np.float64], e: NDArray[np.float64], gamma_max: float) -> NDArray[np.float64]:
    """Selectively damped least squares (Buss and Kim, 2005), one update.

    Each singular direction ``i`` gets its own bound on the joint change,
    ``γ_i = min(1, N_i / M_i) · γ_max``, where ``N_i`` is how far the effectors
    move for a unit ``u_i`` and ``M_i`` how far the joints' update would move
    them; the sum is clamped to ``γ_max`` as well.
    """
    k = J.shape[0] // 3
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    rho = np.linalg.norm(J.reshape(k, 3, -1), axis=1).sum(axis=0)  # Σ_l ||ρ_lj||, (n,)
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


# --------------------------------------------------------------------------- attempts


def _attempt_fast(
    kern: Callable[..., Any],
    base: tuple[float, ...],
    offs: object,
    q: list[float],
    cols: list[int],
    lo: list[float] | None,
    hi: list[float] | None,
    goal: tuple[float, float, float],
    cfg: IKSettings,
    budget: int,
) -> _Attempt:
    """One effector, ``dls``, plain Python floats: the interactive hot path."""
    gx, gy, gz = goal
    eps, step, mjs = cfg.epsilon, cfg.step, cfg.max_joint_step
    damp2 = cfg.damping * cfg.damping
    tol, patience = cfg.stall_tolerance, cfg.stall_iterations
    p, rows = kern(q, base, offs, True)
    ex, ey, ez = gx - p[0], gy - p[1], gz - p[2]
    e2 = ex * ex + ey * ey + ez * ez
    err0 = math.sqrt(e2)
    err = err0
    history: list[float] = []
    n = len(cols)
    slow = 0
    reason = "max_iterations"
    it = 0
    while True:
        if err < eps:
            reason = "converged"
            break
        if it >= budget:
            break
        jx, jy, jz = rows
        lam2 = damp2 * e2
        copied = False
        while True:  # active set: drop DOFs pushed into their limits, recompute
            a00 = sum(map(mul, jx, jx)) + lam2
            a11 = sum(map(mul, jy, jy)) + lam2
            a22 = sum(map(mul, jz, jz)) + lam2
            a01 = sum(map(mul, jx, jy))
            a02 = sum(map(mul, jx, jz))
            a12 = sum(map(mul, jy, jz))
            c00 = a11 * a22 - a12 * a12
            c01 = a02 * a12 - a01 * a22
            c02 = a01 * a12 - a02 * a11
            det = a00 * c00 + a01 * c01 + a02 * c02
            if not det > 1e-13 * (a00 + a11 + a22) ** 3:
                d = None
                break
            c11 = a00 * a22 - a02 * a02
            c12 = a01 * a02 - a00 * a12
            c22 = a00 * a11 - a01 * a01
            y0 = (c00 * ex + c01 * ey + c02 * ez) / det
            y1 = (c01 * ex + c11 * ey + c12 * ez) / det
            y2 = (c02 * ex + c12 * ey + c22 * ez) / det
            d = [x * y0 + y * y1 + z * y2 for x, y, z in zip(jx, jy, jz, strict=True)]
            if lo is None or hi is None:
                break
            pushed = [
                j for j in range(n) if (d[j] < 0.0 and q[cols[j]] <= lo[j]) or (d[j] > 0.0 and q[cols[j]] >= hi[j])
            ]
            if not pushed:
                break
            if not copied:
                jx, jy, jz, copied = list(jx), list(jy), list(jz), True
            for j in pushed:
                jx[j] = jy[j] = jz[j] = 0.0
        if d is None:
            reason = "singular" if not copied else "stalled"
            break
        m = max(map(abs, d)) if d else 0.0
        scale = step if m * step <= mjs else mjs / m
        accepted = False
        for _ in range(_BACKTRACKS):
            qn = list(q)
            for j in range(n):
                c = cols[j]
                v = q[c] + scale * d[j]
                if lo is not None and hi is not None:
                    if v < lo[j]:
                        v = lo[j]
                    elif v > hi[j]:
                        v = hi[j]
                qn[c] = v
            pn, rn = kern(qn, base, offs, True)
            fx, fy, fz = gx - pn[0], gy - pn[1], gz - pn[2]
            f2 = fx * fx + fy * fy + fz * fz
            if f2 < e2 and f2 <= err0 * err0:
                accepted = True
                break
            scale *= 0.5
        if not accepted:
            reason = "stalled"
            break
        it += 1
        new_err = math.sqrt(f2)
        slow = slow + 1 if err - new_err < tol * err else 0
        q, p, rows, ex, ey, ez, e2, err = qn, pn, rn, fx, fy, fz, f2, new_err
        history.append(err)
        if slow >= patience and err >= eps:
            reason = "stalled"
            break
    return _Attempt(q, tuple(p), err, history, reason, err0)


def _attempt_numpy(
    evaluate: Callable[[NDArray[np.float64], bool], tuple[NDArray[np.float64], Any]],
    q: NDArray[np.float64],
    cols: NDArray[np.int64],
    lo: NDArray[np.float64] | None,
    hi: NDArray[np.float64] | None,
    goal: NDArray[np.float64],
    w: NDArray[np.float64],
    cfg: IKSettings,
    budget: int,
) -> _Attempt:
    """Any method, any number of effectors: numpy linear algebra."""
    k = goal.shape[0]
    sw = np.repeat(np.sqrt(w), 3)
    p, J = evaluate(q, True)
    dist = np.linalg.norm(goal - p.reshape(k, 3), axis=1)
    err0 = err = float(dist.max())
    merit = float(w @ (dist * dist))
    history: list[float] = []
    slow = 0
    reason = "max_iterations"
    it = 0
    while True:
        if err < cfg.epsilon:
            reason = "converged"
            break
        if it >= budget:
            break
        e = (goal.reshape(-1) - p) * sw
        Jw = J * sw[:, None]
        theta = q[cols]
        d: NDArray[np.float64] | None = None
        dropped = False
        for _ in range(len(cols) + 1):
            if cfg.method == "pinv":
                d = _pinv_step(Jw, e)
            elif cfg.method == "dls":
                d = _dls_step(Jw, e, cfg.damping * float(np.linalg.norm(e)))
            else:
                d = _sdls_step(Jw, e, cfg.max_joint_step)
            if d is None or lo is None or hi is None:
                break
            pushed = ((d < 0.0) & (theta <= lo)) | ((d > 0.0) & (theta >= hi))
            if not pushed.any():
                break
            Jw[:, pushed] = 0.0
            dropped = True
        if d is None:
            reason = "stalled" if dropped else "singular"
            break
        m = float(np.max(np.abs(d))) if d.size else 0.0
        scale = cfg.step if m * cfg.step <= cfg.max_joint_step else cfg.max_joint_step / m
        accepted = False
        for _ in range(_BACKTRACKS):
            cand = theta + scale * d
            if lo is not None and hi is not None:
                cand = np.minimum(np.maximum(cand, lo), hi)
            qn = q.copy()
            qn[cols] = cand
            pn, Jn = evaluate(qn, True)
            dn = np.linalg.norm(goal - pn.reshape(k, 3), axis=1)
            merit_n = float(w @ (dn * dn))
            if merit_n < merit and float(dn.max()) <= err0:
                accepted = True
                break
            scale *= 0.5
        if not accepted:
            reason = "stalled"
            break
        it += 1
        slow = slow + 1 if math.sqrt(merit) - math.sqrt(merit_n) < cfg.stall_tolerance * math.sqrt(merit) else 0
        q, p, J, merit, err = qn, pn, Jn, merit_n, float(dn.max())
        history.append(err)
        if slow >= cfg.stall_iterations and err >= cfg.epsilon:
            reason = "stalled"
            break
    return _Attempt(q.tolist(), tuple(p.tolist()), err, history, reason, err0)


# --------------------------------------------------------------------------- entry point


def _settings(settings: IKSettings | None, overrides: dict[str, Any]) -> IKSettings:
    base = _DEFAULT if settings is None else settings
    given = {k: v for k, v in overrides.items() if v is not None and getattr(base, k) != v}
    return replace(base, **given) if given else base


def solve_ik(
    skel: Skeleton,
    pose: Pose | ArrayLike,
    targets: Mapping[str, ArrayLike],
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    method: str | None = None,
    step: float | None = None,
    epsilon: float | None = None,
    max_iterations: int | None = None,
    limits: bool | None = None,
    damping: float | None = None,
    weights: Mapping[str, float] | None = None,
    root_translation: bool | None = None,
    *,
    settings: IKSettings | None = None,
    restarts: int | None = None,
    backend: str | None = None,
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
        method, step, epsilon, max_iterations, limits, damping, root_translation:
            Override those fields of ``settings`` (see :class:`IKSettings`).
        weights: ``{effector bone: weight > 0}``, default 1: the solver
            minimises ``Σ w_r |target_r − p_r|²``.
        settings: Base settings (default ``IKSettings()``).
        restarts: Override ``settings.restarts`` (0 for no re-seeding).
        backend: Force the evaluator, ``"python"`` or ``"numpy"`` (testing and
            benchmarks); None chooses by chain size.

    Returns:
        An :class:`IKResult`.

    Raises:
        BoneNameError: An unknown bone or DOF (the message lists valid names).
        ChainError: ``start`` is not an ancestor of every effector.
        SettingsError: A setting or weight out of range.
        IKViewerError: A target that is not three finite numbers, or a pose of
            the wrong length.
    """
    cfg = _settings(
        settings,
        {
            "method": method,
            "step": step,
            "epsilon": epsilon,
            "max_iterations": max_iterations,
            "limits": limits,
            "damping": damping,
            "root_translation": root_translation,
            "restarts": restarts,
        },
    )
    names = list(targets)
    chain = build_chain(skel, names, start, locked, cfg.root_translation)
    goal = np.empty((len(names), 3))
    for r, n in enumerate(names):
        try:
            g = np.asarray(targets[n], dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise IKViewerError(f"target of {n!r} must be three numbers, got {targets[n]!r}") from None
        if not np.all(np.isfinite(g)):
            raise IKViewerError(f"target of {n!r} must be finite, got {g.tolist()}")
        goal[r] = g
    w = np.ones(len(names))
    for n, v in (weights or {}).items():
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
    if backend not in (None, "python", "numpy"):
        raise SettingsError(f"backend must be 'python', 'numpy' or None, got {backend!r}")
    if backend == "numpy" and not chain.serial:
        raise SettingsError("the numpy backend takes a single effector")
    return _solve(chain, pose_values(skel, pose), goal, w, cfg, backend)


def _limits_for(chain: Chain, q: list[float], cols: list[int]) -> tuple[list[float], list[float]]:
    """Per column ``(lo, hi)``, widened to include the start value (no DOF is forced
    back inside a limit it started outside of; it just cannot go further out)."""
    lims = chain._compiled.get("limits")
    if lims is None:
        skel = chain.skeleton
        lims = (skel.lower_limits()[chain.dofs].tolist(), skel.upper_limits()[chain.dofs].tolist())
        chain._compiled["limits"] = lims
    lo0: list[float]
    hi0: list[float]
    lo0, hi0 = lims  # type: ignore[misc]
    lo = [min(a, q[c]) for a, c in zip(lo0, cols, strict=True)]
    hi = [max(b, q[c]) for b, c in zip(hi0, cols, strict=True)]
    return lo, hi


def _solve(
    chain: Chain,
    values: NDArray[np.float64],
    goal: NDArray[np.float64],
    w: NDArray[np.float64],
    cfg: IKSettings,
    backend: str | None,
) -> IKResult:
    skel = chain.skeleton
    lst = values.tolist()
    q0 = [lst[j] for j in chain.var_dofs]
    cols = chain.col_vars.tolist()
    lo, hi = _limits_for(chain, q0, cols) if cfg.limits else (None, None)
    use_np = chain.use_numpy() if backend is None else backend == "numpy"
    base = base_frame(chain, lst)

    attempt: Callable[[list[float], int], _Attempt]
    if use_np:
        plan = chain.serial_plan()
        consts = plan.constants(lst)

        def evaluate(q: NDArray[np.float64], jac: bool) -> tuple[NDArray[np.float64], Any]:
            return plan.evaluate(q, consts, jac)

    else:
        kern = chain.python_kernel()
        offs = slot_offsets(chain, lst) if chain.has_offsets else None
        if chain.serial and cfg.method == "dls":
            g3 = (float(goal[0, 0]), float(goal[0, 1]), float(goal[0, 2]))

            def attempt(q: list[float], budget: int) -> _Attempt:
                return _attempt_fast(kern, base, offs, q, cols, lo, hi, g3, cfg, budget)

        def evaluate(q: NDArray[np.float64], jac: bool) -> tuple[NDArray[np.float64], Any]:
            p, rows = kern(q.tolist(), base, offs, jac)
            return np.array(p), None if rows is None else np.array(rows)

    if use_np or not (chain.serial and cfg.method == "dls"):
        cols_a = chain.col_vars
        lo_a = None if lo is None else np.array(lo)
        hi_a = None if hi is None else np.array(hi)

        def attempt(q: list[float], budget: int) -> _Attempt:
            return _attempt_numpy(evaluate, np.array(q), cols_a, lo_a, hi_a, goal, w, cfg, budget)

    best = attempt(q0, cfg.max_iterations)
    initial_error = best.err0
    history = list(best.history)
    used = 0
    last = best
    if last.reason == "stalled" and cfg.restarts > 0 and _within_reach(chain, base, q0, goal, cfg):
        rng = np.random.default_rng(cfg.seed)
        while last.reason == "stalled" and used < cfg.restarts and len(history) < cfg.max_iterations:
            seed = _reseed(best.q, cols, lo, hi, rng)
            last = attempt(seed, cfg.max_iterations - len(history))
            history.extend(last.history)
            used += 1
            if last.err < best.err:
                best = last
    out = values.copy()
    out[chain.var_dofs] = best.q
    p = best.p
    positions = {skel.bones[e].name: (p[3 * r], p[3 * r + 1], p[3 * r + 2]) for r, e in enumerate(chain.effectors)}
    return IKResult(
        converged=best.reason == "converged",
        iterations=len(history),
        error=best.err,
        pose=Pose(out),
        history=tuple(history),
        reason=best.reason,
        initial_error=initial_error,
        positions=positions,
        restarts=used,
    )


def _within_reach(
    chain: Chain, base: tuple[float, ...], q0: list[float], goal: NDArray[np.float64], cfg: IKSettings
) -> bool:
    """Whether every target is within the summed bone lengths of its chain (necessary
    for reachability, so a failure there is worth a re-seed)."""
    if cfg.root_translation and chain.start == 0:
        return True
    pivot = np.array(base[9:12])
    root = chain.slots[0]
    if root.is_root:
        pivot = pivot + np.array([q0[v] if v >= 0 else 0.0 for v in root.t_vars])
    dist = np.linalg.norm(goal - pivot, axis=1)
    return bool(np.all(dist <= np.array(chain.reach) * (1.0 + 1e-9)))


def _reseed(
    q: list[float],
    cols: list[int],
    lo: list[float] | None,
    hi: list[float] | None,
    rng: np.random.Generator,
) -> list[float]:
    out = list(q)
    noise = rng.normal(0.0, _RESEED_SIGMA, len(cols))
    for j, c in enumerate(cols):
        v = q[c] + float(noise[j])
        if lo is not None and hi is not None:
            v = min(max(v, lo[j]), hi[j])
        out[c] = v
    return out
