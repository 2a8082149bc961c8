"""Inverse kinematics: exact-Jacobian pseudo-inverse solvers with limits and locks.

Conventions (see ``fk.py``): column vectors, radians, file length units.

A *chain* runs from one or more effector bones (their end points) up to a
start bone, inclusive. Its free DOFs are the rotation DOFs of the bones on
those paths (and, optionally, the root translation when the chain reaches the
root), minus the locked ones.

The Jacobian column of rotation token ``i`` of bone ``b`` is
``a_i × (p − start_b)`` with the exact axis
``a_i = R_pre · R_k ⋯ R_(i+1) · e_i`` (``R_pre = G_parent C_b``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ChainError, IKViewerError, SettingsError
from .fk import bone_frames
from .rotations import AXIS_INDEX, euler_matrix
from .skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Pose, Skeleton

METHODS = ("pinv", "dls", "sdls")
REASONS = ("converged", "max_iterations", "stalled", "singular")


@dataclass(frozen=True)
class IKSettings:
    """Solver settings; validated on construction.

    Attributes:
        method: ``"pinv"`` (``Jᵀ(JJᵀ)⁻¹``), ``"dls"`` (damped least squares, the
            default) or ``"sdls"`` (selectively damped least squares).
        step: Fraction of the computed update applied per iteration, in (0, 1].
        epsilon: Convergence tolerance on the largest effector distance, file units.
        max_iterations: Iteration budget (all restarts together), >= 1.
        damping: For ``dls``, the damping factor ``d``: ``λ = d · |e|`` where
            ``|e|`` is the (clamped) error norm in file units, so damping fades
            as the effector closes in and grows when the target is out of reach.
            Ignored by ``pinv`` and ``sdls``.
        limits: Honour the ASF joint limits.
        root_translation: Let the root translation move (chain must reach the root).
        max_joint_step: Largest change of any angle in one iteration, radians.
        restarts: How many times to re-seed after stalling short of a target that
            looks reachable.
        stall_tolerance: Relative error decrease per iteration below which an
            iteration counts as stalled.
        stall_iterations: Consecutive stalled iterations that end a solve.
        seed: Seed of the re-seeding random generator (solves are deterministic).
    """

    method: str = "dls"
    step: float = 1.0
    epsilon: float = 1e-3
    max_iterations: int = 200
    damping: float = 0.1
    limits: bool = True
    root_translation: bool = False
    max_joint_step: float = 0.5
    restarts: int = 3
    stall_tolerance: float = 1e-4
    stall_iterations: int = 4
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise SettingsError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        _check(0.0 < self.step <= 1.0, f"step must be in (0, 1], got {self.step}")
        _check(
            self.epsilon > 0.0 and math.isfinite(self.epsilon),
            f"epsilon must be > 0, got {self.epsilon}",
        )
        _check(
            isinstance(self.max_iterations, int) and self.max_iterations >= 1,
            f"max_iterations must be an integer >= 1, got {self.max_iterations}",
        )
        _check(
            self.damping >= 0.0 and math.isfinite(self.damping),
            f"damping must be >= 0, got {self.damping}",
        )
        _check(
            self.max_joint_step > 0.0,
            f"max_joint_step must be > 0 (radians), got {self.max_joint_step}",
        )
        _check(
            isinstance(self.restarts, int) and self.restarts >= 0,
            f"restarts must be an integer >= 0, got {self.restarts}",
        )
        _check(
            self.stall_tolerance >= 0.0, f"stall_tolerance must be >= 0, got {self.stall_tolerance}"
        )
        _check(
            isinstance(self.stall_iterations, int) and self.stall_iterations >= 1,
            f"stall_iterations must be an integer >= 1, got {self.stall_iterations}",
        )


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise SettingsError(message)


@dataclass(frozen=True)
class IKResult:
    """The outcome of one :func:`solve_ik` call.

    Attributes:
        converged: Every effector is within ``epsilon`` of its target (the
            original framework's "stable").
        iterations: Update steps taken (0 when the start pose already converged).
        error: Final largest effector distance, file units.
        pose: The solved pose (a new object; the input pose is untouched).
        history: Largest effector distance after each iteration, ``(iterations,)``.
        reason: ``"converged"``, ``"max_iterations"``, ``"stalled"`` or ``"singular"``.
        initial_error: Largest effector distance at the start pose.
        positions: Final end point of each effector, ``{bone: (x, y, z)}``.
        restarts: How many re-seeds were used.
    """

    converged: bool
    iterations: int
    error: float
    pose: Pose
    history: tuple[float, ...]
    reason: str
    initial_error: float
    positions: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    restarts: int = 0


# --------------------------------------------------------------------------- chain


def chain_start_bones(skel: Skeleton, effector: str | Sequence[str]) -> tuple[str, ...]:
    """Valid start bones for an effector (or for several effectors together).

    Args:
        skel: The skeleton.
        effector: One bone name, or several.

    Returns:
        Names from the effector itself up to the root (for several effectors,
        their common ancestors, nearest first).
    """
    names = [effector] if isinstance(effector, str) else list(effector)
    if not names:
        raise ChainError("at least one effector is needed")
    common: list[int] | None = None
    for n in names:
        anc = list(skel.ancestors(skel.index(n)))
        common = anc if common is None else [i for i in common if i in set(anc)]
    assert common is not None
    return tuple(skel.bones[i].name for i in common)


@dataclass(frozen=True, eq=False)
class Chain:
    """The DOFs an IK solve moves, fixed at construction.

    Attributes:
        effectors: Effector bone indices, ``(k,)``.
        start: Index of the start bone.
        bones: Bones whose DOFs are in the chain, root-most first.
        dofs: Pose-layout indices of the free DOFs, ``(n,)`` (locked ones excluded).
        affects: ``(k, n)`` True where DOF ``j`` moves effector ``e``.
    """

    skeleton: Skeleton
    effectors: tuple[int, ...]
    start: int
    bones: tuple[int, ...]
    dofs: NDArray[np.int64]
    affects: NDArray[np.bool_]


def build_chain(
    skel: Skeleton,
    effectors: Iterable[str],
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    root_translation: bool = False,
) -> Chain:
    """Resolve names into a :class:`Chain`.

    Raises:
        BoneNameError: Unknown bone or DOF token.
        ChainError: ``start`` is not an ancestor of every effector.
    """
    eff = tuple(skel.index(e) for e in effectors)
    if not eff:
        raise ChainError("at least one target is needed")
    if len(set(eff)) != len(eff):
        raise ChainError("each effector bone may have only one target")
    s = 0 if start is None else skel.index(start)
    for e in eff:
        if s not in skel.ancestors(e):
            valid = ", ".join(chain_start_bones(skel, skel.bones[e].name))
            raise ChainError(
                f"start bone {skel.bones[s].name!r} is not an ancestor of effector "
                f"{skel.bones[e].name!r}; valid start bones: {valid}"
            )
    if root_translation and s != 0:
        raise ChainError("root translation needs a chain that reaches the root (start at the root)")
    locked_idx: set[int] = set()
    for bone, tokens in (locked or {}).items():
        b = skel.bone(bone)
        toks = tuple(tokens)
        for t in toks or b.dofs:
            locked_idx.add(skel.dof_index(b.name, t))
    on_path: list[set[int]] = []
    for e in eff:
        anc = skel.ancestors(e)
        on_path.append(set(anc[: anc.index(s) + 1]))
    chain_bones = sorted(set().union(*on_path), key=lambda i: skel.fk_order.index(i))
    dofs: list[int] = []
    for i in chain_bones:
        b = skel.bones[i]
        for k, d in enumerate(b.dofs):
            j = b.dof_start + k
            if j in locked_idx:
                continue
            if d in ROTATION_DOFS or (i == 0 and root_translation and d in TRANSLATION_DOFS):
                dofs.append(j)
    bone_of = {
        j: i
        for i in chain_bones
        for j in range(skel.bones[i].dof_start, skel.bones[i].dof_slice.stop)
    }
    affects = np.array(
        [[bone_of[j] in path for j in dofs] for path in on_path], dtype=bool
    ).reshape(len(eff), len(dofs))
    return Chain(skel, eff, s, tuple(chain_bones), np.array(dofs, dtype=np.int64), affects)


# --------------------------------------------------------------------------- Jacobian


def effector_jacobian(
    chain: Chain, values: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Effector end points and the exact Jacobian of the chain's free DOFs.

    Args:
        chain: From :func:`build_chain`.
        values: Pose values, ``(n_dofs,)`` radians.

    Returns:
        ``(p, J)``: end points ``(k, 3)`` and ``J`` of shape ``(3k, n)``, d p / d θ
        per free DOF in ``chain.dofs`` order (file units per radian).
    """
    skel = chain.skeleton
    fr = bone_frames(skel, values)
    p = fr.end_world[list(chain.effectors)]
    n = len(chain.dofs)
    J = np.zeros((3 * len(chain.effectors), n))
    bone_of = np.empty(skel.n_dofs, dtype=np.int64)
    for b in skel.bones:
        bone_of[b.dof_slice] = b.index
    for col, j in enumerate(chain.dofs):
        b = skel.bones[int(bone_of[j])]
        tok = b.dofs[j - b.dof_start]
        if tok in TRANSLATION_DOFS:  # root translation: world axes
            a = np.zeros(3)
            a[TRANSLATION_DOFS.index(tok)] = 1.0
            for r in range(len(chain.effectors)):
                if chain.affects[r, col]:
                    J[3 * r : 3 * r + 3, col] = a
            continue
        rot = [k for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
        later = [k for k in rot if k > j - b.dof_start]
        R_after = euler_matrix(
            [b.dofs[k][1] for k in later], values[[b.dof_start + k for k in later]]
        )
        e_axis = np.zeros(3)
        e_axis[AXIS_INDEX[tok[1]]] = 1.0
        a = fr.R_world_pre[b.index] @ (R_after @ e_axis)
        for r, eff in enumerate(chain.effectors):
            if chain.affects[r, col]:
                J[3 * r : 3 * r + 3, col] = np.cross(a, fr.end_world[eff] - fr.start_world[b.index])
    return p, J


def ik_jacobian(
    skel: Skeleton,
    pose: Pose | ArrayLike,
    effectors: Iterable[str],
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    root_translation: bool = False,
) -> NDArray[np.float64]:
    """The IK Jacobian in the full pose layout.

    Returns:
        ``(3k, n_dofs)``: d(end point of each effector) / d(pose value), file units
        per radian; zero columns for DOFs outside the chain and for locked DOFs.
    """
    chain = build_chain(skel, effectors, start, locked, root_translation)
    values = _values(skel, pose)
    _, Jc = effector_jacobian(chain, values)
    J = np.zeros((Jc.shape[0], skel.n_dofs))
    J[:, chain.dofs] = Jc
    return J


def _values(skel: Skeleton, pose: Pose | ArrayLike) -> NDArray[np.float64]:
    values = np.array(pose.values if isinstance(pose, Pose) else pose, dtype=np.float64)
    if values.shape != (skel.n_dofs,):
        raise IKViewerError(f"pose must have shape ({skel.n_dofs},), got {values.shape}")
    return values


# --------------------------------------------------------------------------- step rules


def _pinv_step(J: NDArray[np.float64], e: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``Jᵀ(JJᵀ)⁻¹ e``, or None when ``JJᵀ`` is singular."""
    A = J @ J.T
    scale = float(np.max(np.abs(np.diag(A)))) if A.size else 0.0
    if scale <= 0.0:
        return None
    w = np.linalg.eigvalsh(A)
    if w[0] <= 1e-10 * scale:
        return None
    return J.T @ np.linalg.solve(A, e)


def _dls_step(J: NDArray[np.float64], e: NDArray[np.float64], lam: float) -> NDArray[np.float64]:
    A = J @ J.T
    A[np.diag_indices_from(A)] += lam * lam
    try:
        return J.T @ np.linalg.solve(A, e)
    except np.linalg.LinAlgError:
        return np.zeros(J.shape[1])


def _clamp_max_abs(w: NDArray[np.float64], d: float) -> NDArray[np.float64]:
    m = float(np.max(np.abs(w))) if w.size else 0.0
    return w if m <= d else w * (d / m)


def _sdls_step(
    J: NDArray[np.float64], e: NDArray[np.float64], gamma_max: float
) -> NDArray[np.float64]:
    """Selectively damped least squares (Buss and Kim, 2005), one update."""
    k = J.shape[0] // 3
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    # ||ρ_lj||: norm of effector l's 3-block of column j.
    rho = np.linalg.norm(J.reshape(k, 3, -1), axis=1)  # (k, n)
    rho_sum = rho.sum(axis=0)  # (n,)
    out = np.zeros(J.shape[1])
    tol = 1e-12 * (float(S[0]) if S.size else 0.0)
    for i, s in enumerate(S):
        if s <= tol:
            continue
        u, v = U[:, i], Vt[i]
        alpha = float(u @ e)
        N = float(np.linalg.norm(u.reshape(k, 3), axis=1).sum())
        M = float((np.abs(v) * rho_sum).sum()) / s
        gamma = min(1.0, N / M) * gamma_max if M > 0 else gamma_max
        out += _clamp_max_abs((alpha / s) * v, gamma)
    return _clamp_max_abs(out, gamma_max)


# --------------------------------------------------------------------------- solver


def _as_settings(settings: IKSettings | None, **overrides: object) -> IKSettings:
    base = settings or IKSettings()
    given = {k: v for k, v in overrides.items() if v is not None}
    if not given:
        return base
    from dataclasses import replace

    return replace(base, **given)  # type: ignore[arg-type]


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
    settings: IKSettings | None = None,
) -> IKResult:
    """Move the chain so that each effector's end point reaches its target.

    Args:
        skel: The skeleton.
        pose: Start pose (not modified).
        targets: ``{effector bone: (x, y, z)}``, world, file units.
        start: Last movable bone (default: the root).
        locked: ``{bone: {"rx", ...}}``; an empty set locks every DOF of the bone.
        method, step, epsilon, max_iterations, limits, damping, root_translation:
            Override the fields of ``settings`` (see :class:`IKSettings`).
        weights: ``{effector bone: weight}``, default 1 each.
        settings: Base settings (default ``IKSettings()``).

    Returns:
        An :class:`IKResult`.
    """
    cfg = _as_settings(
        settings,
        method=method,
        step=step,
        epsilon=epsilon,
        max_iterations=max_iterations,
        limits=limits,
        damping=damping,
        root_translation=root_translation,
    )
    names = list(targets)
    chain = build_chain(skel, names, start, locked, cfg.root_translation)
    goal = np.empty((len(names), 3))
    for r, n in enumerate(names):
        try:
            g = np.asarray(targets[n], dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise IKViewerError(
                f"target of {n!r} must be three numbers, got {targets[n]!r}"
            ) from None
        if not np.all(np.isfinite(g)):
            raise IKViewerError(f"target of {n!r} must be finite, got {g.tolist()}")
        goal[r] = g
    w = np.ones(len(names))
    for n, v in (weights or {}).items():
        i = skel.index(n)
        if i not in chain.effectors:
            raise IKViewerError(f"weight given for {n!r}, which has no target")
        if not (float(v) > 0.0 and math.isfinite(float(v))):
            raise SettingsError(f"weight of {n!r} must be > 0, got {v}")
        w[chain.effectors.index(i)] = float(v)
    values0 = _values(skel, pose)
    return _solve(chain, values0, goal, w, cfg)


def _solve(
    chain: Chain,
    values0: NDArray[np.float64],
    goal: NDArray[np.float64],
    w: NDArray[np.float64],
    cfg: IKSettings,
) -> IKResult:
    skel = chain.skeleton
    dofs = chain.dofs
    theta0 = values0[dofs]
    if cfg.limits:
        lo = np.minimum(skel.lower_limits()[dofs], theta0)
        hi = np.maximum(skel.upper_limits()[dofs], theta0)
    else:
        lo = np.full(len(dofs), -np.inf)
        hi = np.full(len(dofs), np.inf)
    sw = np.repeat(np.sqrt(w), 3)

    def evaluate(theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        v = values0.copy()
        v[dofs] = theta
        return effector_jacobian(chain, v)

    theta = theta0.copy()
    p, J = evaluate(theta)
    dist = np.linalg.norm(goal - p, axis=1)
    err0 = float(dist.max())
    err = err0
    merit = float((w * dist * dist).sum())
    history: list[float] = []
    reason = "max_iterations"
    stalled = 0
    it = 0
    while True:
        if err < cfg.epsilon:
            reason = "converged"
            break
        if it >= cfg.max_iterations:
            reason = "max_iterations"
            break
        e = (goal - p).reshape(-1) * sw
        Jw = J * sw[:, None]
        active = np.ones(len(dofs), dtype=bool)
        singular = False
        dtheta = np.zeros(len(dofs))
        for _ in range(len(dofs) + 1):
            Ja = Jw[:, active]
            if cfg.method == "pinv":
                d = _pinv_step(Ja, e)
                if d is None:
                    singular = True
                    break
            elif cfg.method == "dls":
                d = _dls_step(Ja, e, cfg.damping * float(np.linalg.norm(e)))
            else:
                d = _sdls_step(Ja, e, cfg.max_joint_step)
            d = _clamp_max_abs(d * cfg.step, cfg.max_joint_step)
            dtheta = np.zeros(len(dofs))
            dtheta[active] = d
            pushed = ((theta <= lo) & (dtheta < 0)) | ((theta >= hi) & (dtheta > 0))
            if not pushed.any():
                break
            active &= ~pushed
            if not active.any():
                dtheta = np.zeros(len(dofs))
                break
        if singular:
            reason = "singular"
            break
        accepted = False
        scale = 1.0
        for _ in range(8):
            cand = np.clip(theta + scale * dtheta, lo, hi)
            p_new, J_new = evaluate(cand)
            dist_new = np.linalg.norm(goal - p_new, axis=1)
            merit_new = float((w * dist_new * dist_new).sum())
            if merit_new < merit and float(dist_new.max()) <= err0:
                accepted = True
                break
            scale *= 0.5
        if not accepted:
            reason = "stalled"
            break
        it += 1
        improvement = (err - float(dist_new.max())) / err
        theta, p, J, merit = cand, p_new, J_new, merit_new
        err = float(dist_new.max())
        history.append(err)
        stalled = stalled + 1 if improvement < cfg.stall_tolerance else 0
        if stalled >= cfg.stall_iterations and err >= cfg.epsilon:
            reason = "stalled"
            break
    out = values0.copy()
    out[dofs] = theta
    positions = {
        skel.bones[i].name: (float(x), float(y), float(z))
        for i, (x, y, z) in zip(chain.effectors, p, strict=True)
    }
    return IKResult(
        converged=reason == "converged",
        iterations=it,
        error=err,
        pose=Pose(out),
        history=tuple(history),
        reason=reason,
        initial_error=err0,
        positions=positions,
    )
