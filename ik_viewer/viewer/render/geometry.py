"""Meshes for the instanced draws, numpy only (no GL).

Every mesh is ``(vertices, indices)``: ``vertices`` float32 rows, ``indices``
uint32 triangles with counter-clockwise front faces.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def capsule_mesh(segments: int = 16, rings: int = 4) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A unit capsule template whose length and radius are set per instance.

    Each vertex is ``(ox, oy, oz, end)``: ``o`` is a unit offset in the bone
    frame where +Z runs along the bone, and ``end`` is 0 for vertices on the
    start cap and 1 on the end cap. The shader places a vertex at
    ``mix(start, end, end) + radius * R o`` and uses ``o`` as its normal, so a
    zero-length instance is a sphere.

    Args:
        segments: Divisions around the axis.
        rings: Latitude rings per hemisphere (excluding the pole).
    """
    rows: list[tuple[float, float, float, float]] = []
    # Latitudes from the start pole (-Z) to the end pole (+Z); the two equator
    # rows are duplicated, one per cap, which forms the cylinder between them.
    lats = [(-math.pi / 2 + (math.pi / 2) * k / rings, 0.0) for k in range(rings + 1)]
    lats += [((math.pi / 2) * k / rings, 1.0) for k in range(rings + 1)]
    for lat, end in lats:
        z, r = math.sin(lat), math.cos(lat)
        for j in range(segments + 1):
            a = 2 * math.pi * j / segments
            rows.append((r * math.cos(a), r * math.sin(a), z, end))
    verts = np.array(rows, dtype=np.float32)
    idx: list[int] = []
    n = segments + 1
    for i in range(len(lats) - 1):
        for j in range(segments):
            a, b = i * n + j, i * n + j + 1
            c, d = a + n, b + n
            idx += [a, b, d, a, d, c]
    return verts, np.array(idx, dtype=np.uint32)


def box_mesh() -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """The box around a unit capsule, for the ray-cast impostors (``impostor.glsl``).

    Rows ``(ox, oy, oz, end)`` as in :func:`capsule_mesh`: the 8 corners of the
    cube ``[-1, 1]^3``, the ``oz = -1`` face on the start cap (``end`` 0) and
    the ``oz = +1`` face on the end cap (``end`` 1). 12 triangles, counter-clockwise
    seen from outside.
    """
    corners = [(x, y, z) for z in (-1.0, 1.0) for y in (-1.0, 1.0) for x in (-1.0, 1.0)]
    verts = np.array([(x, y, z, (z + 1.0) / 2.0) for x, y, z in corners], dtype=np.float32)
    # Corner index = x + 2 y + 4 z (each 0 for -1, 1 for +1); faces as quads, CCW from outside.
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    idx = [i for a, b, c, d in quads for i in (a, b, c, a, c, d)]
    return verts, np.array(idx, dtype=np.uint32)


def sphere_mesh(segments: int = 20, rings: int = 12) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A unit sphere: rows ``(x, y, z)``, which are also the normals."""
    rows = []
    for i in range(rings + 1):
        lat = -math.pi / 2 + math.pi * i / rings
        z, r = math.sin(lat), math.cos(lat)
        for j in range(segments + 1):
            a = 2 * math.pi * j / segments
            rows.append((r * math.cos(a), r * math.sin(a), z))
    verts = np.array(rows, dtype=np.float32)
    idx: list[int] = []
    n = segments + 1
    for i in range(rings):
        for j in range(segments):
            a, b = i * n + j, i * n + j + 1
            c, d = a + n, b + n
            idx += [a, b, d, a, d, c]
    return verts, np.array(idx, dtype=np.uint32)


def grid_lines(half_extent: float, spacing: float) -> NDArray[np.float32]:
    """Line-list vertices ``(x, z)`` of a square grid on the ground, centred at 0."""
    n = max(1, int(round(half_extent / spacing)))
    ticks = np.arange(-n, n + 1, dtype=np.float64) * spacing
    e = n * spacing
    rows = []
    for t in ticks:
        rows += [(t, -e), (t, e), (-e, t), (e, t)]
    return np.array(rows, dtype=np.float32)
