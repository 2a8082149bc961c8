"""Rotation matrices for the Acclaim conventions (column vectors, radians).

Conventions, written once:
    * Rotations act on column vectors: ``v_world = R @ v_local``.
    * An Euler sequence ``("x", "y", "z")`` applies x first, about fixed axes,
      so the matrix is ``Rz @ Ry @ Rx``; in general ``R_k ... R_2 R_1``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def axis_rotation(axis: str, angle_rad: ArrayLike) -> NDArray[np.float64]:
    """Rotation about a principal axis.

    Args:
        axis: ``"x"``, ``"y"`` or ``"z"``.
        angle_rad: Angle(s) in radians, any shape ``S``.

    Returns:
        Array of shape ``S + (3, 3)``.
    """
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i = AXIS_INDEX[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    return out


def euler_matrix(axes: Sequence[str], angles_rad: ArrayLike) -> NDArray[np.float64]:
    """Compose fixed-axis rotations, the first axis applied first.

    Args:
        axes: Axis letters in application order, e.g. ``"xyz"`` or ``("z", "x")``.
        angles_rad: Shape ``S + (len(axes),)``, radians.

    Returns:
        ``R_k @ ... @ R_1``, shape ``S + (3, 3)``; the identity when ``axes`` is empty.
    """
    angles = np.asarray(angles_rad, dtype=np.float64)
    out = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for n, axis in enumerate(axes):
        out = axis_rotation(axis, angles[..., n]) @ out
    return out


def rotation_log9(R: Sequence[float]) -> tuple[float, float, float]:
    """The rotation vector ``ω`` (axis times angle, ``|ω|`` in ``[0, π]``) of a rotation matrix.

    ``exp([ω]×) = R``. Pure Python: the solver's float path calls it every iteration.

    Args:
        R: The matrix as 9 floats, row-major.

    Returns:
        ``(ωx, ωy, ωz)``, radians. Near ``π`` the axis comes from the symmetric part
        of ``R`` (the antisymmetric part vanishes there).
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    vx, vy, vz = r21 - r12, r02 - r20, r10 - r01  # 2 sin θ · axis
    s = 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    theta = math.atan2(s, c)
    if s > 1e-6 or c > 0.0:  # away from π: the antisymmetric part is accurate
        f = 0.5 * (1.0 + theta * theta / 6.0) if s < 1e-6 else 0.5 * theta / s
        return vx * f, vy * f, vz * f
    # θ near π: (R + Rᵀ)/2 − cos θ·I = (1 − cos θ) n nᵀ; take the largest diagonal's column
    s01, s02, s12 = 0.5 * (r01 + r10), 0.5 * (r02 + r20), 0.5 * (r12 + r21)
    sym = ((r00 - c, s01, s02), (s01, r11 - c, s12), (s02, s12, r22 - c))
    col = sym[max(range(3), key=lambda k: sym[k][k])]
    norm = math.sqrt(col[0] ** 2 + col[1] ** 2 + col[2] ** 2)
    n = [x / norm for x in col]
    if n[0] * vx + n[1] * vy + n[2] * vz < 0.0:  # the sign the antisymmetric part still holds
        n = [-x for x in n]
    return n[0] * theta, n[1] * theta, n[2] * theta


def rotation_log(R: ArrayLike) -> NDArray[np.float64]:
    """The rotation vector ``(3,)`` of a ``(3, 3)`` rotation matrix (see :func:`rotation_log9`)."""
    return np.array(rotation_log9(np.asarray(R, dtype=np.float64).reshape(9).tolist()))
