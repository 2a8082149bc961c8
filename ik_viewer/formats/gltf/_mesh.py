"""The simple skinned body of a glTF file: a box per bone, rigidly weighted to its joint.

Every node below a joint node is the end of one of that joint's bones, so each
(joint, child node) pair with a non-zero rest offset is a box from the joint to
the child, in the bind (rest) pose, weighted 1 to the joint. A box is square in
section, its half-width a tenth of its length, kept between 0.4 % and 2.5 % of
the skeleton's size so that finger bones show and a long spine does not swell.
Each face has its own four vertices and its normal (flat shading), wound
counter-clockwise seen from outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._rig import Rig

WIDTH_OF_LENGTH = 0.1
MIN_WIDTH_OF_SIZE = 0.004
MAX_WIDTH_OF_SIZE = 0.025


@dataclass(frozen=True, eq=False)
class Body:
    """Triangles of the body, in metres, in the bind pose.

    Attributes:
        positions: ``(n_vertices, 3)``.
        normals: ``(n_vertices, 3)`` unit normals.
        joints: ``(n_vertices,)`` the index *in the skin's joints* each vertex follows.
        indices: ``(n_triangles * 3,)`` vertex indices, counter-clockwise from outside.
    """

    positions: NDArray[np.float64]
    normals: NDArray[np.float64]
    joints: NDArray[np.int64]
    indices: NDArray[np.int64]


def _unit_box() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """24 corners of the box ``[-1, 1]³`` (four per face, counter-clockwise from outside) and their normals."""
    corners, normals = [], []
    square = ((-1, -1), (1, -1), (1, 1), (-1, 1))  # counter-clockwise about e_k, seen from +e_k
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3  # e_i × e_j = e_k
        for sign in (1, -1):
            ring = square if sign > 0 else square[::-1]
            for a, b in ring:
                p = [0.0, 0.0, 0.0]
                p[i], p[j], p[k] = a, b, sign
                corners.append(p)
                n = [0.0, 0.0, 0.0]
                n[k] = sign
                normals.append(n)
    return np.array(corners), np.array(normals)


_CORNERS, _NORMALS = _unit_box()
_FACE = np.array([0, 1, 2, 0, 2, 3])
_TRIANGLES = (np.arange(6)[:, None] * 4 + _FACE).reshape(-1)  # 36 indices into the 24 corners


def body(rig: Rig, joint_of_node: dict[int, int]) -> Body:
    """The boxes of a rig (see the module notes).

    Args:
        rig: The nodes and their rest positions.
        joint_of_node: For each node, its index in the skin's joints.
    """
    size = float(np.ptp(rig.rest_world_m, axis=0).max()) if len(rig.nodes) > 1 else 0.0
    seen: set[tuple[int, tuple[float, float, float]]] = set()
    starts, ends, owners = [], [], []
    for k, n in enumerate(rig.nodes):
        if n.parent < 0:
            continue
        offset = rig.rest_local_m[k]
        key = (n.parent, (float(offset[0]), float(offset[1]), float(offset[2])))
        if not np.linalg.norm(offset) > 1e-9 * max(size, 1e-300) or key in seen:
            continue
        seen.add(key)
        starts.append(rig.rest_world_m[n.parent])
        ends.append(rig.rest_world_m[k])
        owners.append(joint_of_node[n.parent])
    if not starts:
        empty = np.zeros((0, 3))
        return Body(empty, empty, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    start, end = np.array(starts), np.array(ends)
    axis = end - start
    length = np.linalg.norm(axis, axis=1)
    d = axis / length[:, None]
    # u: perpendicular to d, from the world axis least along it; v = d × u, so (u, v, d) is right-handed
    helper = np.eye(3)[np.argmin(np.abs(d), axis=1)]
    u = np.cross(helper, d)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(d, u)
    w = np.clip(WIDTH_OF_LENGTH * length, MIN_WIDTH_OF_SIZE * size, MAX_WIDTH_OF_SIZE * size)
    cx, cy, cz = (_CORNERS[None, :, c, None] for c in range(3))  # (1, 24, 1)
    positions = (
        start[:, None, :]
        + cx * (w[:, None, None] * u[:, None, :])
        + cy * (w[:, None, None] * v[:, None, :])
        + (cz + 1.0) / 2.0 * axis[:, None, :]
    )
    nx, ny, nz = (_NORMALS[None, :, c, None] for c in range(3))
    normals = nx * u[:, None, :] + ny * v[:, None, :] + nz * d[:, None, :]
    n_boxes = len(starts)
    indices = (np.arange(n_boxes)[:, None] * 24 + _TRIANGLES[None, :]).reshape(-1)
    joints = np.repeat(np.array(owners, dtype=np.int64), 24)
    return Body(positions.reshape(-1, 3), normals.reshape(-1, 3), joints, indices)
