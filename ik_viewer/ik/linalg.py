"""The solver's linear algebra: the methods' steps (``pinv``, ``dls``, ``sdls``), weighted by
stiffness, small systems in Python floats, and batched SPD solves over lanes.

Shapes: ``J`` is ``(m, n)`` (rows: 3 per effector, point or frame; columns: the
chain's free DOFs), ``e``/``r`` ``(m,)``, a step ``(n,)``; lane arrays add a
leading ``(L,)`` axis.
"""

from __future__ import annotations

from operator import mul

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def clamp_max_abs(w: Array, d: float) -> Array:
    m = float(np.max(np.abs(w))) if w.size else 0.0
    return w if m <= d else w * (d / m)


def pinv_step(J: Array, e: Array) -> Array | None:
    """``Jᵀ(JJᵀ)⁻¹ e``, or None when ``JJᵀ`` is singular (eigenvalue ratio < 1e-12)."""
    A = J @ J.T
    w = np.linalg.eigvalsh(A)
    if not (w[-1] > 0.0 and w[0] > 1e-12 * w[-1]):
        return None
    return J.T @ np.linalg.solve(A, e)


#: ``dls``'s ``λ²`` is at least this fraction of the mean diagonal of ``JJᵀ``. A ``λ`` negligible
#: against ``JJᵀ`` (a lane at its target, ``|e|`` ~ 1e-12, still solved with the live ones; a
#: tiny ``damping``) left a rank-deficient ``JJᵀ + λ²I`` singular in floating point, and its
#: solve raised. With the floor the system is positive definite with room to spare (its
#: condition number at most ``m/SINGULAR_DAMPING``): a singular solve is a damped step. The
#: floor is a continuous ``max``, far below ``λ`` in an ordinary solve (``λ = damping·|e|``,
#: ``|e| >= epsilon``), where the step is the same to the last bit.
SINGULAR_DAMPING = 1e-12


def dls_damping(lam: float, diagonal_sum: float, m: int) -> float:
    """``λ²`` for a system ``JJᵀ`` of ``m`` rows whose diagonal sums to ``diagonal_sum``,
    floored at :data:`SINGULAR_DAMPING` of its mean diagonal."""
    return max(lam * lam, SINGULAR_DAMPING * diagonal_sum / m) if m else lam * lam


def dls_step(J: Array, e: Array, lam: float) -> Array:
    """``Jᵀ(JJᵀ + λ²I)⁻¹ e`` (``λ > 0``, ``λ²`` floored by :func:`dls_damping`: a
    rank-deficient ``J`` with a negligible ``λ`` gives a finite damped step)."""
    A = J @ J.T
    diagonal = A.flat[:: A.shape[0] + 1]
    A.flat[:: A.shape[0] + 1] = diagonal + dls_damping(lam, float(diagonal.sum()), A.shape[0])
    return J.T @ np.linalg.solve(A, e)


def sdls_step(J: Array, e: Array, gamma_max: float) -> Array:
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
        out += clamp_max_abs((alpha / s) * v, gamma)
    return clamp_max_abs(out, gamma_max)


def method_step(method: str, J: Array, r: Array, lam: float, gamma_max: float) -> Array | None:
    """The method's ``J⁺ r`` for one problem (None: ``pinv`` on a singular ``JJᵀ``)."""
    if method == "dls" and lam > 0.0:
        return dls_step(J, r, lam)
    if method == "sdls":
        return sdls_step(J, r, gamma_max)
    return pinv_step(J, r)


#: From this many lanes on, :func:`lane_solve` factors the systems itself (below it, numpy's
#: per-matrix LAPACK calls cost less than the factorisation's numpy calls).
CHOLESKY_LANES = 64


def lane_solve(A: Array, b: Array) -> Array:
    """``(L, m)``: the solutions of the symmetric positive definite systems ``A x = b``
    (``(L, m, m)``, ``(L, m)``).

    For many lanes, a Cholesky factorisation vectorised over the lanes (the lane axis
    last, one step per column): numpy's batched ``solve`` runs one LAPACK call per
    small matrix, which costs more. A lane whose factorisation breaks down (not
    positive definite in floating point) is solved by the pseudo-inverse (the
    minimum-norm least-squares solution: a singular system has a defined one, and
    a regular indefinite one its inverse's); a lane with a non-finite entry gets
    NaN. The solver's systems are floored (:func:`dls_damping`) and never break down.
    """
    L, m = b.shape
    if L < CHOLESKY_LANES:
        try:
            return np.asarray(np.linalg.solve(A, b[..., None])[..., 0], dtype=np.float64)
        except np.linalg.LinAlgError:  # a lane singular to the last bit
            return _pinv_solve(A, b, np.ones(L, dtype=bool))
    # Right-looking: column j of the factor, then the rank-one update of the trailing
    # block's lower triangle in place, row by row (long vector operations into one
    # scratch array, no reductions over a middle axis); the forward substitution rides
    # along on b's copy.
    W = np.ascontiguousarray(A.transpose(1, 2, 0))  # (m, m, L), its lower triangle overwritten by the factor
    y = np.array(b.T)  # (m, L)
    tmp = np.empty((m, L))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # a breakdown: NaN, solved below
        for j in range(m):
            np.sqrt(W[j, j], out=W[j, j])
            piv = W[j, j]
            col = W[j + 1 :, j]
            col /= piv
            y[j] /= piv
            if j + 1 < m:
                y[j + 1 :] -= col * y[j]
                for i in range(j + 1, m):
                    t = tmp[: i - j]
                    np.multiply(col[: i - j], W[i, j], out=t)
                    W[i, j + 1 : i + 1] -= t
        for j in range(m - 1, -1, -1):  # back substitution, column by column
            y[j] /= W[j, j]
            if j:
                y[:j] -= W[j, :j] * y[j]
    out = y.T
    bad = ~np.all(np.isfinite(out), axis=1)
    if bad.any():
        out = out.copy()
        out[bad] = _pinv_solve(A[bad], b[bad], np.ones(int(bad.sum()), dtype=bool))
    return out


def _pinv_solve(A: Array, b: Array, lanes: NDArray[np.bool_]) -> Array:
    """``A⁺b`` per lane (symmetric ``A``, by its eigenvalues), NaN for a lane with a non-finite entry."""
    out = np.full(b.shape, np.nan)
    finite = np.all(np.isfinite(A.reshape(len(A), -1)), axis=1) & np.all(np.isfinite(b), axis=1) & lanes
    if finite.any():
        out[finite] = (np.linalg.pinv(A[finite], hermitian=True) @ b[finite][..., None])[..., 0]
    return out


def solve3(
    a00: float, a01: float, a02: float, a11: float, a12: float, a22: float, r0: float, r1: float, r2: float
) -> tuple[float, float, float] | None:
    """``A⁻¹r`` for the 3x3 symmetric positive definite ``A`` of upper triangle ``a00 … a22``, by the
    adjugate (``A⁻¹ = adj(A)/det A``, its rows times ``r``); None when ``det A ≤ 1e-12·(trace A)³``
    (singular for the solver)."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not det > 1e-12 * (a00 + a11 + a22) ** 3:
        return None
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    return (
        c00 / det * r0 + c01 / det * r1 + c02 / det * r2,
        c01 / det * r0 + c11 / det * r1 + c12 / det * r2,
        c02 / det * r0 + c12 / det * r1 + c22 / det * r2,
    )


def solve_normal(rows: list[list[float]], r: list[float], lam2: float) -> list[float] | None:
    """``Jᵀ(JJᵀ + λ²I)⁻¹r`` for 3 rows (Python floats, the adjugate) or 6
    (position and orientation: numpy, cheaper at that size than 21 Python dot
    products); None when the system is singular (only possible with ``λ = 0``)."""
    if len(rows) != 3:
        J = np.array(rows)
        A = J @ J.T
        diagonal = A.flat[:: A.shape[0] + 1]
        if lam2 > 0.0:  # floored (dls_damping): A is regular, a singular J gives a damped step
            lam2 = max(lam2, SINGULAR_DAMPING * float(diagonal.sum()) / A.shape[0])
        A.flat[:: A.shape[0] + 1] = diagonal + lam2
        if lam2 <= 0.0 and not np.linalg.det(A) > 1e-12 * float(np.trace(A)) ** A.shape[0]:
            return None
        return (np.linalg.solve(A, np.array(r)) @ J).tolist()
    jx, jy, jz = rows
    y = solve3(
        sum(map(mul, jx, jx)) + lam2,
        sum(map(mul, jx, jy)),
        sum(map(mul, jx, jz)),
        sum(map(mul, jy, jy)) + lam2,
        sum(map(mul, jy, jz)),
        sum(map(mul, jz, jz)) + lam2,
        *r,
    )
    if y is None:
        return None
    y0, y1, y2 = y
    return [x * y0 + v * y1 + w * y2 for x, v, w in zip(jx, jy, jz, strict=True)]


def weighted_step(method: str, J: Array, r: Array, lam: float, gamma_max: float, sc: Array | None) -> Array | None:
    """:func:`method_step` with per-column scales ``sc = 1/√stiffness`` (None: 1): the method's
    ``J⁺`` of ``J·diag(sc)``, scaled back, so a stiff DOF moves less (for ``dls``,
    ``W⁻¹Jᵀ(JW⁻¹Jᵀ + λ²I)⁻¹r``)."""
    if sc is None:
        return method_step(method, J, r, lam, gamma_max)
    d = method_step(method, J * sc, r, lam, gamma_max)
    return None if d is None else d * sc
