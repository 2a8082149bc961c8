"""The IK solver: pinv, dls and sdls steps, joint limits as an active set, restarts.

One iteration, for any method:
    1. Evaluate the effector end points ``p`` and the exact Jacobian ``J``
       (rows weighted by ``√w`` per effector); ``e = target − p``.
    2. With limits on, a secondary task ``z = κ(θ_mid − θ)`` for each limited
       DOF, pulling it towards the middle of its range, is projected into the
       null space of ``J``: ``Δθ = z + J⁺(e − J z)``, where ``J⁺`` is the
       method's inverse (``pinv``: ``Jᵀ(JJᵀ)⁻¹``; ``dls``: ``Jᵀ(JJᵀ + λ²I)⁻¹``
       with ``λ = damping·|e|``; ``sdls``: Buss and Kim's per-singular-value
       damping). ``κ`` fades as the error falls below half the chain's reach.
       The pull is for targets within reach: out of reach it only fights the
       stretch, so it is off there. For a target out of reach, ``dls`` stops
       growing ``λ`` at ``damping·reach`` (see ``lam_cap`` in :func:`_solve`).
    3. Limits, as an active set: every DOF that sits at a limit and whose
       update pushes past it is removed (its column and its ``z`` zeroed) and
       the update is recomputed without it, until no such DOF is left.
    4. ``Δθ`` is scaled by ``step`` and capped at ``max_joint_step`` per DOF.
    5. Line search: take the update (a DOF that would cross a limit inside
       the step stops at it) only if it lowers ``Σ w|e|²`` and keeps every
       weighted distance ``√w|e|`` at or below the largest one at the start of
       the attempt (equal weights: the error never rises above where it
       started); otherwise halve it, up to 8 times. If none is acceptable
       with the pull ``z``, the update is recomputed without it and searched
       again; no acceptable update then means the attempt has stalled.
    6. Progress: an iteration is *slow* when it lowers the error by less than
       ``stall_tolerance · min(error, reach)`` (see :func:`_progress_scale`);
       ``stall_iterations`` slow iterations in a row end the attempt as
       stalled. Far from a reachable target and at an unreachable one the
       yardstick is the chain's reach, not the error, so a chain still
       stretching towards a target 1000 reaches away keeps going.

So the error never rises and the solver cannot oscillate: at an unreachable
target it stretches towards it and stops once progress stalls. A stalled
solve whose targets lie within the chain's reach is re-seeded (a random pose
around the middle of the joint ranges) up to ``restarts`` times; the best
attempt is returned. ``IKResult.history`` then holds the best error so far
after each iteration of all attempts, so it never rises and ends at the
returned error.

Two implementations of that iteration: :func:`_attempt_fast` over Python
floats for one effector with ``dls`` (the interactive case), and
:func:`_attempt_numpy` for everything else.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from functools import lru_cache
from operator import add, mul
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.skeleton import Pose, Skeleton

from .chain import Chain, build_chain, pose_values
from .settings import IKResult, IKSettings

_DEFAULT = IKSettings()
_BACKTRACKS = 8

Evaluate = Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]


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
    """``Jᵀ(JJᵀ)⁻¹ e``, or None when ``JJᵀ`` is singular (eigenvalue ratio < 1e-12)."""
    A = J @ J.T
    w = np.linalg.eigvalsh(A)
    if not (w[-1] > 0.0 and w[0] > 1e-12 * w[-1]):
        return None
    return J.T @ np.linalg.solve(A, e)


def _sdls_step(J: NDArray[np.float64], e: NDArray[np.float64], gamma_max: float) -> NDArray[np.float64]:
    """Selectively damped least squares (Buss and Kim, 2005), one update.

    Each singular direction ``i`` gets its own bound on the joint change,
    ``γ_i = min(1, N_i / M_i) · γ_max``, where ``N_i = Σ_l ||u_i,l||`` measures
    how far the effectors move along ``u_i`` and ``M_i = σ_i⁻¹ Σ_j |v_ji| Σ_l
    ||J_l,j||`` how far the joint change ``σ_i⁻¹ v_i`` may move them; the sum is
    clamped to ``γ_max`` as well.
    """
    k = J.shape[0] // 3
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    rho = np.linalg.norm(J.reshape(k, 3, -1), axis=1).sum(axis=0)  # Σ_l ||J_l,j||, (n,)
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


def _bias_gain(cfg: IKSettings, err: float, reach: float) -> float:
    """``κ`` while the error is large, fading linearly below half the chain's reach:
    it shapes big moves, not the final approach or small drags."""
    if reach <= 0.0:
        return cfg.limit_bias
    return cfg.limit_bias * min(1.0, 2.0 * err / reach)


def _progress_scale(err: float, reach: float) -> float:
    """The length an iteration's error decrease is compared with (times ``stall_tolerance``).

    ``min(err, reach)``: relative to the error near the target (a fast final
    approach is never "slow"), but never more than the chain's reach. With
    the error alone, a target far out of reach made every useful stretching
    step look negligible (1e-3 of a distance of 1000 is more than a whole
    iteration's progress), and the arm stopped before it had straightened.
    """
    return min(err, reach) if reach > 0.0 else err


# --------------------------------------------------------------------------- attempts


def _attempt_fast(
    kern: Callable[..., Any],
    base: tuple[float, ...],
    values: list[float],
    theta: list[float],
    fixed: list[float],
    lo: list[float] | None,
    hi: list[float] | None,
    mids: list[float] | None,
    goal: tuple[float, float, float],
    cfg: IKSettings,
    budget: int,
    reach: float,
    lam_cap: float,
) -> _Attempt:
    """One effector, ``dls``, plain Python floats: the interactive hot path.

    The iteration of the module docstring written out for a 3-row Jacobian:
    ``(JJᵀ + λ²I)`` is inverted by its adjugate. ``theta`` holds the columns'
    values, ``fixed`` the chain's other variables; ``mids`` is NaN where a DOF
    has no finite range; ``lam_cap`` caps the error in ``λ = damping·|e|``
    (see :func:`_solve`).
    """
    gx, gy, gz = goal
    eps, step, mjs = cfg.epsilon, cfg.step, cfg.max_joint_step
    damp2 = cfg.damping * cfg.damping
    cap2 = lam_cap * lam_cap
    tol, patience = cfg.stall_tolerance, cfg.stall_iterations
    limited = lo is not None and hi is not None
    lo_ = lo or []
    hi_ = hi or []
    p, rows = kern(theta + fixed, base, values, True)
    ex, ey, ez = gx - p[0], gy - p[1], gz - p[2]
    e2 = ex * ex + ey * ey + ez * ez
    err0 = err = math.sqrt(e2)
    history: list[float] = []
    slow = 0
    reason = "max_iterations"
    it = 0
    while True:
        if err < eps:
            reason = "converged"
            break
        if it >= budget:
            break
        lam2 = damp2 * min(e2, cap2)
        # With the mid-range pull first; if no update with it is acceptable (far from
        # the target the damped J⁺ hardly projects z out of the task), without it.
        for bias in (True, False) if mids is not None else (False,):
            jx, jy, jz = rows
            z: list[float] | None = None
            if bias and mids is not None:
                g = _bias_gain(cfg, err, reach)
                if g > 0.0:
                    z = [0.0 if m != m else g * (m - t) for m, t in zip(mids, theta, strict=True)]
            dropped = False
            d: list[float] | None = None
            while True:  # active set: drop DOFs pushed into their limits, recompute
                rx, ry, rz = ex, ey, ez
                if z is not None:
                    rx -= sum(map(mul, jx, z))
                    ry -= sum(map(mul, jy, z))
                    rz -= sum(map(mul, jz, z))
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
                if not det > 1e-12 * (a00 + a11 + a22) ** 3:
                    d = None
                    break
                c11 = a00 * a22 - a02 * a02
                c12 = a01 * a02 - a00 * a12
                c22 = a00 * a11 - a01 * a01
                y0 = (c00 * rx + c01 * ry + c02 * rz) / det
                y1 = (c01 * rx + c11 * ry + c12 * rz) / det
                y2 = (c02 * rx + c12 * ry + c22 * rz) / det
                d = [x * y0 + y * y1 + w * y2 for x, y, w in zip(jx, jy, jz, strict=True)]
                if z is not None:
                    d = list(map(add, d, z))
                if not limited:
                    break
                pushed = [
                    j
                    for j, (dj, t, a, b) in enumerate(zip(d, theta, lo_, hi_, strict=True))
                    if (dj < 0.0 and t <= a) or (dj > 0.0 and t >= b)
                ]
                if not pushed:
                    break
                if not dropped:
                    jx, jy, jz, dropped = list(jx), list(jy), list(jz), True
                    z = None if z is None else list(z)
                for j in pushed:
                    jx[j] = jy[j] = jz[j] = 0.0
                    if z is not None:
                        z[j] = 0.0
            accepted = False
            if d is not None:
                m = max(map(abs, d)) if d else 0.0
                scale = step if m * step <= mjs else mjs / m
                for _ in range(_BACKTRACKS):
                    if limited:
                        tn = [min(max(t + scale * dj, a), b) for t, dj, a, b in zip(theta, d, lo_, hi_, strict=True)]
                    else:
                        tn = [t + scale * dj for t, dj in zip(theta, d, strict=True)]
                    pn, rn = kern(tn + fixed, base, values, True)
                    fx, fy, fz = gx - pn[0], gy - pn[1], gz - pn[2]
                    f2 = fx * fx + fy * fy + fz * fz
                    if f2 < e2 and f2 <= err0 * err0:
                        accepted = True
                        break
                    scale *= 0.5
            if accepted or z is None:
                break
        if d is None:
            reason = "stalled" if dropped else "singular"
            break
        if not accepted:
            reason = "stalled"
            break
        it += 1
        new_err = math.sqrt(f2)
        slow = slow + 1 if err - new_err < tol * _progress_scale(err, reach) else 0
        theta, p, rows, ex, ey, ez, e2, err = tn, pn, rn, fx, fy, fz, f2, new_err
        history.append(err)
        if slow >= patience and err >= eps:
            reason = "stalled"
            break
    return _Attempt(theta + fixed, tuple(p), err, history, reason, err0)


def _attempt_numpy(
    evaluate: Evaluate,
    q: NDArray[np.float64],
    n: int,
    lo: NDArray[np.float64] | None,
    hi: NDArray[np.float64] | None,
    mids: NDArray[np.float64] | None,
    goal: NDArray[np.float64],
    w: NDArray[np.float64] | None,
    cfg: IKSettings,
    budget: int,
    reach: float,
    lam_cap: float,
) -> _Attempt:
    """Any method, any number of effectors: numpy linear algebra.

    ``evaluate(q) -> (p (3k,), J (3k, n))``; ``q[:n]`` are the columns' values;
    ``mids`` is NaN where a DOF has no finite range; ``w`` None means unit weights;
    ``lam_cap`` as for :func:`_attempt_fast`.
    """
    k = goal.shape[0]
    g_flat = goal.reshape(-1)
    wk = np.ones(k) if w is None else w
    sw = None if w is None else np.repeat(np.sqrt(w), 3)
    bias_mask = np.ones(n) if mids is None else np.isfinite(mids).astype(np.float64)
    mid0 = None if mids is None else np.where(bias_mask > 0.0, mids, 0.0)
    method = cfg.method
    p, J = evaluate(q)
    diff = (g_flat - p).reshape(k, 3)
    dist = np.sqrt((diff * diff).sum(axis=1))
    err0 = err = float(dist.max())
    merit = float(wk @ (dist * dist))
    # No effector's weighted distance may end above the largest one at the start
    # (with equal weights: the error never rises above where it started).
    root_w = np.sqrt(wk)
    bound = float((root_w * dist).max()) * (1.0 + 1e-12)
    sum_w = math.sqrt(float(wk.sum()))
    reach_w = reach * sum_w  # the reach in the units of √merit
    cap_w = lam_cap * sum_w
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
        e = g_flat - p
        if sw is None:
            Jw0 = J
        else:
            e = e * sw
            Jw0 = J * sw[:, None]
        theta = q[:n]
        lam = cfg.damping * min(math.sqrt(float(e @ e)), cap_w)
        at_lo = at_hi = None
        if lo is not None and hi is not None:
            at_lo, at_hi = theta <= lo, theta >= hi
            if not (at_lo.any() or at_hi.any()):
                at_lo = at_hi = None
        # With the mid-range pull first; if no update with it is acceptable, without it
        # (see _attempt_fast).
        for bias in (True, False) if mid0 is not None else (False,):
            Jw = Jw0
            z = None
            if bias and mid0 is not None:
                gain = _bias_gain(cfg, err, reach)
                if gain > 0.0:
                    z = (mid0 - theta) * (bias_mask * gain)
            d: NDArray[np.float64] | None = None
            dropped = False
            for _ in range(n + 1):
                r = e if z is None else e - Jw @ z
                if method == "dls" and lam > 0.0:
                    A = Jw @ Jw.T
                    A.flat[:: A.shape[0] + 1] += lam * lam
                    d = Jw.T @ np.linalg.solve(A, r)
                elif method == "sdls":
                    d = _sdls_step(Jw, r, cfg.max_joint_step)
                else:
                    d = _pinv_step(Jw, r)
                if d is not None and z is not None:
                    d = d + z
                if d is None or at_lo is None or at_hi is None:
                    break
                pushed = ((d < 0.0) & at_lo) | ((d > 0.0) & at_hi)
                if not pushed.any():
                    break
                Jw = Jw if dropped else Jw.copy()
                Jw[:, pushed] = 0.0
                if z is not None:
                    z = np.where(pushed, 0.0, z)
                dropped = True
            accepted = False
            if d is not None:
                m = float(np.abs(d).max()) if d.size else 0.0
                scale = cfg.step if m * cfg.step <= cfg.max_joint_step else cfg.max_joint_step / m
                for _ in range(_BACKTRACKS):
                    cand = theta + scale * d
                    if lo is not None and hi is not None:
                        cand = np.minimum(np.maximum(cand, lo), hi)
                    qn = q.copy()
                    qn[:n] = cand
                    pn, Jn = evaluate(qn)
                    diff = (g_flat - pn).reshape(k, 3)
                    dn = np.sqrt((diff * diff).sum(axis=1))
                    merit_n = float(wk @ (dn * dn))
                    if merit_n < merit and float((root_w * dn).max()) <= bound:
                        accepted = True
                        break
                    scale *= 0.5
            if accepted or z is None:
                break
        if d is None:
            reason = "stalled" if dropped else "singular"
            break
        if not accepted:
            reason = "stalled"
            break
        it += 1
        gain = math.sqrt(merit) - math.sqrt(merit_n)
        slow = slow + 1 if gain < cfg.stall_tolerance * _progress_scale(math.sqrt(merit), reach_w) else 0
        q, p, J, merit, err = qn, pn, Jn, merit_n, float(dn.max())
        history.append(err)
        if slow >= cfg.stall_iterations and err >= cfg.epsilon:
            reason = "stalled"
            break
    return _Attempt(q.tolist(), tuple(p.tolist()), err, history, reason, err0)


# --------------------------------------------------------------------------- entry point


def _settings(settings: IKSettings | None, overrides: dict[str, Any]) -> IKSettings:
    base = _DEFAULT if settings is None else settings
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
            Override those fields of ``settings`` (see :class:`IKSettings`);
            None keeps the setting.
        weights: ``{effector bone: weight > 0}``, default 1: the solver
            minimises ``Σ w_r |target_r − p_r|²``.
        settings: Base settings (default ``IKSettings()``).
        restarts: Override ``settings.restarts`` (0: no re-seeding).
        backend: Force the evaluator, ``"python"`` or ``"numpy"`` (one effector
            only); None chooses by chain size. For tests and benchmarks.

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
    chain = build_chain(skel, targets, start, locked, cfg.root_translation)
    goal = [_target(n, v) for n, v in targets.items()]
    w: list[float] | None = None
    if weights:
        w = [1.0] * len(goal)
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
    if backend not in (None, "python", "numpy"):
        raise SettingsError(f"backend must be 'python', 'numpy' or None, got {backend!r}")
    if backend == "numpy" and not chain.serial:
        raise SettingsError("the numpy backend takes a single effector")
    return _solve(chain, pose_values(skel, pose), goal, w, cfg, backend)


def _solve(
    chain: Chain,
    values: NDArray[np.float64],
    goal: list[tuple[float, float, float]],
    w: list[float] | None,
    cfg: IKSettings,
    backend: str | None,
) -> IKResult:
    skel = chain.skeleton
    lst = values.tolist()
    q0 = [lst[j] for j in chain.var_dofs]
    n = chain.n_columns
    lo: list[float] | None = None
    hi: list[float] | None = None
    mids: list[float] | None = None
    base = chain.base_frame(lst)
    within = _within_reach(chain, base, q0, goal, cfg)
    if cfg.limits:
        lo, hi = list(chain.lower), list(chain.upper)
        for j in range(n):  # a DOF that starts outside may stay there, not go further
            if q0[j] < lo[j]:
                lo[j] = q0[j]
            elif q0[j] > hi[j]:
                hi[j] = q0[j]
        if cfg.limit_bias > 0.0 and within:  # out of reach, the pull only fights the stretch
            mids = [
                0.5 * (a + b) if math.isfinite(a) and math.isfinite(b) else math.nan
                for a, b in zip(chain.lower, chain.upper, strict=True)
            ]
            if all(m != m for m in mids):
                mids = None
    use_np = chain.use_numpy() if backend is None else backend == "numpy"
    reach = max(chain.reach)
    # Out of reach, damping scaled by the whole error (λ = damping·|e|, far above
    # every singular value of J) turns the step into a tiny gradient step and the
    # arm takes hundreds of iterations to straighten; there λ stops growing at
    # damping·reach. Within reach it is the plain error-scaled damping.
    lam_cap = math.inf if within or reach <= 0.0 else reach

    attempt: Callable[[list[float], int], _Attempt]
    if not use_np and chain.serial and cfg.method == "dls":
        kern = chain.python_kernel()
        g3 = goal[0]

        def attempt(q: list[float], budget: int) -> _Attempt:
            return _attempt_fast(kern, base, lst, q[:n], q[n:], lo, hi, mids, g3, cfg, budget, reach, lam_cap)

    else:
        evaluate: Evaluate
        if use_np:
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

        goal_a = np.array(goal)
        w_a = None if w is None else np.array(w)
        lo_a = None if lo is None else np.array(lo)
        hi_a = None if hi is None else np.array(hi)
        mids_a = None if mids is None else np.array(mids)

        def attempt(q: list[float], budget: int) -> _Attempt:
            return _attempt_numpy(
                evaluate, np.array(q), n, lo_a, hi_a, mids_a, goal_a, w_a, cfg, budget, reach, lam_cap
            )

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
    p = best.p
    names = skel.bone_names
    positions = {names[e]: (p[3 * r], p[3 * r + 1], p[3 * r + 2]) for r, e in enumerate(chain.effectors)}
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
    chain: Chain,
    base: tuple[float, ...],
    q0: list[float],
    goal: list[tuple[float, float, float]],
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
