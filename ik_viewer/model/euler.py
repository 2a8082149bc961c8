"""Euler angles of rotation matrices in BVH channel orders, continuous from frame to frame (BVH, ASF axes, glTF in).

Convention, written once: an order such as ``"ZYX"`` lists the axes as a BVH
file lists its rotation channels, the first outermost, so the angles
``(a, b, c)`` of ``"ZYX"`` give ``R = Rz(a)·Ry(b)·Rx(c)`` (column vectors,
radians). Only the six orders with three different axes exist in BVH.

Every rotation has two triples (and their 2π shifts): ``(a, b, c)`` with
``|b| <= π/2`` and ``(a + π, π - b, c + π)``. Over a motion, each frame takes
the triple nearest the previous frame's, so angles never jump by 2π and never
flip branch. At gimbal lock (``cos b = 0``, where only ``a ± c`` is defined)
the outer angle keeps its previous value and the inner one takes the rest.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import SettingsError
from ik_viewer.model.rotations import euler_matrix

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
#: ``cos b`` below this is gimbal lock: the outer angle is then not defined by the matrix.
LOCK_COS = 1e-12


def check_order(order: str) -> str:
    """``order`` in upper case; SettingsError unless it is one of :data:`ORDERS`."""
    up = str(order).upper()
    if up not in ORDERS:
        raise SettingsError(f"rotation order must be one of {', '.join(ORDERS)}, got {order!r}")
    return up


def matrix_from_angles(order: str, angles_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """``R`` of angles ``(..., 3)`` in a BVH order (the first axis outermost), shape ``(..., 3, 3)``."""
    axes = check_order(order).lower()
    return euler_matrix(axes[::-1], np.asarray(angles_rad, dtype=np.float64)[..., ::-1])


def _wrap(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return (x + math.pi) % (2 * math.pi) - math.pi


def _turn_rows(M: NDArray[np.float64], axis: int, angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``R_axis(angle) @ M`` for matrices ``(..., 3, 3)``: only two rows change."""
    p, q = (axis + 1) % 3, (axis + 2) % 3
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    out = M.copy()
    out[..., p, :] = c * M[..., p, :] - s * M[..., q, :]
    out[..., q, :] = s * M[..., p, :] + c * M[..., q, :]
    return out


def _inner(
    R: NDArray[np.float64], i: str, j: str, k: int, a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The inner angle c of ``R = R_i(a) R_j(b) R_k(c)``, from ``R_j(b)ᵀ R_i(a)ᵀ R``."""
    Q = _turn_rows(_turn_rows(R, "xyz".index(i), -a), "xyz".index(j), -b)
    p, q = (k + 1) % 3, (k + 2) % 3
    return np.arctan2(Q[..., q, p] - Q[..., p, q], Q[..., p, p] + Q[..., q, q])


def euler_angles(R: NDArray[np.float64], order: str) -> NDArray[np.float64]:
    """Angles of rotations in a BVH order, continuous along the first axis.

    Args:
        R: ``(n_frames, ..., 3, 3)`` rotation matrices: frames first, then any
            number of independent sequences (joints, for example).
        order: One of :data:`ORDERS`, e.g. ``"ZYX"`` for ``Rz·Ry·Rx``.

    Returns:
        ``(n_frames, ..., 3)`` radians in the order's axis order. The first frame
        has ``|b| <= π/2`` and ``a, c`` in ``(-π, π]``; each later frame is the
        triple (of the two, shifted by multiples of 2π) nearest the frame before.
        ``matrix_from_angles(order, angles)`` gives ``R`` back to rounding.
    """
    axes = check_order(order).lower()
    R = np.asarray(R, dtype=np.float64)
    i, j, k = ("xyz".index(a) for a in axes)
    s = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    # R e_k = s sin(b) e_i + cos(b) (cos(a) e_k - s sin(a) e_j)
    cos_b = np.hypot(R[..., j, k], R[..., k, k])
    b = np.arctan2(s * R[..., i, k], cos_b)
    a = np.arctan2(-s * R[..., j, k], R[..., k, k])
    lock = cos_b < LOCK_COS
    a = np.where(lock, 0.0, a)
    c = _inner(R, axes[0], axes[1], k, a, b)
    first = np.stack([a, b, c], axis=-1)
    second = first + np.stack([np.full_like(b, math.pi), math.pi - 2 * b, np.full_like(b, math.pi)], axis=-1)
    # Switching triples between two frames is the same decision from either triple of the
    # frame before (the two distances swap with it), so it is one vector comparison.
    same = (_wrap(first[1:] - first[:-1]) ** 2).sum(axis=-1)
    cross = (_wrap(second[1:] - first[:-1]) ** 2).sum(axis=-1)
    odd = np.concatenate([np.zeros((1,) + b.shape[1:], dtype=bool), np.cumsum(cross < same, axis=0) % 2 == 1])
    out = np.unwrap(np.where(odd[..., None], second, first), axis=0)
    locked = lock[1:].any(axis=0).reshape(-1)
    if locked.any():  # sequences that pass through gimbal lock: frame by frame
        n = lock.shape[0]
        flat_out = out.reshape(n, -1, 3)
        flat_R, flat_first, flat_lock = R.reshape(n, -1, 3, 3), first.reshape(n, -1, 3), lock.reshape(n, -1)
        for q in np.flatnonzero(locked).tolist():
            flat_out[:, q] = _sequential(flat_R[:, q], axes, k, flat_first[:, q], flat_lock[:, q])
        out = flat_out.reshape(out.shape)
    return out


def _sequential(
    R: NDArray[np.float64], axes: str, k: int, first: NDArray[np.float64], lock: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """:func:`euler_angles` frame by frame, for motions that pass through gimbal lock."""
    out = np.empty_like(first)
    prev: NDArray[np.float64] | None = None
    for f in range(first.shape[0]):
        x = first[f]
        if prev is None:
            out[f] = prev = x
            continue
        if lock[f]:
            a, b = prev[0], x[1]
            c = float(_inner(R[f], axes[0], axes[1], k, np.float64(a), np.float64(b)))
            candidates = [np.array([a, b, c])]
        else:
            candidates = [x, x + np.array([math.pi, math.pi - 2 * x[1], math.pi])]
        best = None
        for cand in candidates:
            near = prev + _wrap(cand - prev)
            d = float(((near - prev) ** 2).sum())
            if best is None or d < best[0]:
                best = (d, near)
        assert best is not None
        out[f] = prev = best[1]
    return out
