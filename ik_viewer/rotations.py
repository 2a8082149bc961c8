"""Rotation matrices for the Acclaim conventions (column vectors, radians).

Conventions, written once:
    * Rotations act on column vectors: ``v_world = R @ v_local``.
    * An Euler sequence ``("x", "y", "z")`` applies x first, about fixed axes,
      so the matrix is ``Rz @ Ry @ Rx``; in general ``R_k ... R_2 R_1``.
"""

from __future__ import annotations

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


def rotation_vector(R: ArrayLike) -> NDArray[np.float64]:
    """The axis-angle vector ``angle · unit axis`` (radians, angle in [0, π]) of a rotation matrix ``(3, 3)``."""
    M = np.asarray(R, dtype=np.float64)
    w = np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    s = 0.5 * float(np.linalg.norm(w))  # sin(angle)
    c = 0.5 * (float(np.trace(M)) - 1.0)  # cos(angle)
    angle = float(np.arctan2(s, c))
    if s > 1e-7:
        return w * (angle / (2.0 * s))
    if c > 0:  # near the identity: the first-order term is exact enough
        return 0.5 * w
    # near a half turn: the axis from the symmetric part, R + I = 2 a aᵀ
    B = 0.5 * (M + np.eye(3))
    k = int(np.argmax(np.diag(B)))
    axis = B[:, k] / np.sqrt(max(B[k, k], 1e-300))
    return axis / np.linalg.norm(axis) * angle
