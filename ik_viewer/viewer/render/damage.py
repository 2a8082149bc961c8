"""Which pixels of the window changed since the last frame: numpy only, no GL, no imgui.

The window redraws only those (issue 10: "no work for pixels that did not
change") when its back buffer still holds the last frame after a swap, as with
Mesa's software rasteriser under X (see ``app.Viewer``). Everything else
draws the whole window.

A change is found by comparing what is drawn, not by guessing from the state:

* the scene: the instance rows (:class:`SceneData` capsules, spheres, lines)
  against last frame's, row by row; a changed row damages its old and its new
  screen rectangle. A different camera, viewport, grid or number of rows damages
  the whole scene. A character's mesh is compared by its matrices: when they
  changed, the rectangles of its bounding spheres then and now are damaged.
* the panel: imgui's triangles (:class:`Triangles`, keyed by their vertices,
  clip rectangle and texture) against last frame's. The triangles both frames
  share must come in the same order, so every pixel outside the damage sees the
  same triangles blended in the same order; otherwise the whole window is damaged.

Rectangles are ``(x0, y0, x1, y1)`` floats in window pixels, origin top-left,
as imgui's clip rectangles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.viewer.camera import OrbitCamera, Viewport

from .scene import SceneData

Box = tuple[float, float, float, float]
"""``(x0, y0, x1, y1)``, window pixels, origin top-left."""

MARGIN_PX = 3.0
"""Added around each instance's rectangle: the anti-aliased fringe and rounding."""
MAX_RECTS = 4
"""The damage is merged into at most this many rectangles (each is one scissored pass)."""
MERGE_SLACK_PX2 = 64.0 * 64.0
"""Two rectangles merge when their union is no larger than both plus this many pixels."""
MERGE_TILE_PX = 16.0
"""Boxes closer than about this (their cells touch) are one group."""


@dataclass(frozen=True)
class Triangles:
    """The triangles of one imgui frame.

    Attributes:
        keys: ``(n,)`` uint64, one per triangle in drawing order: a hash of its
            vertices, clip rectangle, texture, and how many identical triangles came before.
        boxes: ``(n, 4)`` float32 screen rectangles of the triangles, clipped to their clip rectangles.
    """

    keys: NDArray[np.uint64]
    boxes: NDArray[np.float32]


_RNG = np.random.default_rng(0x1D10)
HASH_COEFFS = _RNG.integers(1, 2**63, size=16, dtype=np.uint64) | np.uint64(1)
"""Odd random multipliers of the hashes (a linear hash of 32-bit words, modulo 2^64)."""


def word_hash(words: NDArray[np.uint32]) -> NDArray[np.uint64]:
    """A hash per row of ``words`` (``(n, k)`` uint32, k <= 16)."""
    h = np.zeros(len(words), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for j in range(words.shape[1]):
            h += words[:, j].astype(np.uint64) * HASH_COEFFS[j]
    return h


def unique_keys(h: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """``h`` with each repeat of a value made different (the second equal value gets another key)."""
    order = np.argsort(h, kind="stable")
    sorted_h = h[order]
    starts = np.r_[True, sorted_h[1:] != sorted_h[:-1]] if h.size else np.zeros(0, dtype=bool)
    run_start = np.maximum.accumulate(np.where(starts, np.arange(h.size), 0))
    repeat = np.empty(h.size, dtype=np.uint64)
    repeat[order] = (np.arange(h.size) - run_start).astype(np.uint64)
    with np.errstate(over="ignore"):
        return h + repeat * np.uint64(0x9E3779B97F4A7C15)


def _member(a: NDArray[np.uint64], b: NDArray[np.uint64]) -> NDArray[np.bool_]:
    """Which values of ``a`` are in ``b`` (as ``np.isin``, several times faster on these sizes)."""
    if not b.size:
        return np.zeros(a.shape, dtype=bool)
    s = np.sort(b)
    i = np.minimum(np.searchsorted(s, a), s.size - 1)
    return s[i] == a


def triangle_damage(prev: Triangles, cur: Triangles) -> list[Box] | None:
    """Rectangles of the triangles that appeared or went away, or None when the order changed."""
    in_cur = _member(prev.keys, cur.keys)
    in_prev = _member(cur.keys, prev.keys)
    if not np.array_equal(prev.keys[in_cur], cur.keys[in_prev]):
        return None
    return [tuple(b) for b in np.concatenate([prev.boxes[~in_cur], cur.boxes[~in_prev]]).tolist()]


def instance_boxes(scene: SceneData, camera: OrbitCamera, viewport: Viewport) -> NDArray[np.float64] | None:
    """Screen rectangles ``(n, 4)`` of the scene's capsules, spheres, then line segments (in that order).

    None when a point is behind the eye (its rectangle is unbounded).
    """
    caps, sph, lines = scene.capsules, scene.spheres, scene.lines
    a = np.concatenate([caps[:, 0:3], sph[:, 0:3], lines[0::2, 0:3]]).astype(np.float64)
    b = np.concatenate([caps[:, 3:6], sph[:, 0:3], lines[1::2, 0:3]]).astype(np.float64)
    radius = np.concatenate([caps[:, 6], sph[:, 3], np.zeros(len(lines) // 2, dtype=np.float32)]).astype(np.float64)
    pa, pb = camera.project(a, viewport), camera.project(b, viewport)
    if not (np.all(np.isfinite(pa)) and np.all(np.isfinite(pb))):
        return None
    eye, fwd = camera.eye, camera.forward
    depth = np.minimum((a - eye) @ fwd, (b - eye) @ fwd) - radius
    if np.any(depth <= camera.near):
        return None
    r_px = radius * camera.pixels_per_unit(1.0, viewport) / depth + MARGIN_PX
    x0 = np.minimum(pa[:, 0], pb[:, 0]) - r_px
    x1 = np.maximum(pa[:, 0], pb[:, 0]) + r_px
    y0 = np.minimum(pa[:, 1], pb[:, 1]) - r_px
    y1 = np.maximum(pa[:, 1], pb[:, 1]) + r_px
    return np.stack([x0, y0, x1, y1], axis=1)


def mesh_box(scene: SceneData, camera: OrbitCamera, viewport: Viewport) -> Box | None:
    """The screen rectangle of the character's posed bounding spheres (every vertex is inside one:
    :mod:`~ik_viewer.viewer.character`), or None when one is behind the eye."""
    assert scene.mesh is not None
    sph = scene.mesh.spheres
    if not len(sph):
        return (0.0, 0.0, 0.0, 0.0)
    p = camera.project(sph[:, :3], viewport)
    depth = (sph[:, :3] - camera.eye) @ camera.forward - sph[:, 3]
    if not np.all(np.isfinite(p)) or np.any(depth <= camera.near):
        return None
    r_px = sph[:, 3] * camera.pixels_per_unit(1.0, viewport) / depth + MARGIN_PX
    return (
        float((p[:, 0] - r_px).min()),
        float((p[:, 1] - r_px).min()),
        float((p[:, 0] + r_px).max()),
        float((p[:, 1] + r_px).max()),
    )


@dataclass(frozen=True)
class _SceneFrame:
    rows: NDArray[np.float32]
    boxes: NDArray[np.float64]
    view: tuple[object, ...]
    mesh: bytes = b""  # the character's matrices at this pose (empty: none drawn)
    mesh_box: Box = (0.0, 0.0, 0.0, 0.0)


def _scene_frame(scene: SceneData, camera: OrbitCamera, viewport: Viewport) -> _SceneFrame | None:
    boxes = instance_boxes(scene, camera, viewport)
    if boxes is None:
        return None
    caps, sph, lines = scene.capsules, scene.spheres, scene.lines
    rows = np.zeros((len(boxes), 12), dtype=np.float32)
    rows[: len(caps), :11] = caps
    rows[len(caps) : len(caps) + len(sph), :8] = sph
    rows[len(caps) + len(sph) :, :12] = lines.reshape(-1, 12)
    view = (camera.view_projection(viewport).tobytes(), viewport, scene.ground_y, len(caps), len(sph), len(lines))
    if scene.mesh is None:
        return _SceneFrame(rows, boxes, view)
    box = mesh_box(scene, camera, viewport)
    if box is None:
        return None
    key = scene.mesh.joints.tobytes() + scene.mesh.meshes.tobytes()
    return _SceneFrame(rows, boxes, view + (id(scene.mesh.character),), key, box)


def scene_damage(prev: _SceneFrame | None, cur: _SceneFrame | None) -> list[Box] | None:
    """Rectangles of the instances that changed, or None for the whole scene (the view or the rows' layout changed)."""
    if prev is None or cur is None or prev.view != cur.view:
        return None
    changed = np.any(prev.rows != cur.rows, axis=1)
    out = [tuple(b) for b in np.concatenate([prev.boxes[changed], cur.boxes[changed]]).tolist()]
    if prev.mesh != cur.mesh:  # the character moved: where it was and where it is
        out += [prev.mesh_box, cur.mesh_box]
    return out


def _components(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """A label per cell of ``mask`` (-1 outside): cells that touch (8 neighbours) share one.

    Each row's runs of cells are joined with the runs they touch in the next row (union-find over runs).
    """
    h, w = mask.shape
    edges = np.diff(np.pad(mask, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    rows, x0 = np.nonzero(edges == 1)
    _, x1 = np.nonzero(edges == -1)  # row-major order: the i-th end closes the i-th start; x1 is exclusive
    parent = list(range(len(rows)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    row_start = np.searchsorted(rows, np.arange(h + 1))
    for r in range(h - 1):
        a, a_end, b, b_end = row_start[r], row_start[r + 1], row_start[r + 1], row_start[r + 2]
        while a < a_end and b < b_end:  # two pointers over two sorted rows of runs
            if x0[a] <= x1[b] and x0[b] <= x1[a]:  # touching, diagonals included
                parent[root(int(a))] = root(int(b))
            if x1[a] < x1[b]:
                a += 1
            else:
                b += 1
    labels = np.full((h, w), -1, dtype=np.int64)
    for i in range(len(rows)):
        labels[rows[i], x0[i] : x1[i]] = root(i)
    return labels


def merge_boxes(
    boxes: list[Box], max_rects: int = MAX_RECTS, slack: float = MERGE_SLACK_PX2, tile: float = MERGE_TILE_PX
) -> list[Box]:
    """Fewer, larger rectangles covering ``boxes``: at most ``max_rects``.

    Boxes whose ``tile``-pixel cells touch form one group, its bounding box; then
    the two groups whose union adds least merge, while more than ``max_rects``
    remain or a union adds no more than ``slack`` pixels.
    """
    b = np.array([x for x in boxes if x[2] > x[0] and x[3] > x[1]], dtype=np.float64).reshape(-1, 4)
    if not len(b):
        return []
    origin = b[:, :2].min(axis=0)
    cells = np.floor((b - np.tile(origin, 2)) / tile).astype(np.int64)
    w, h = int(cells[:, 2].max()) + 1, int(cells[:, 3].max()) + 1
    # Corner counts, summed into the cells each box covers.
    ys = np.concatenate([cells[:, 1], cells[:, 1], cells[:, 3] + 1, cells[:, 3] + 1])
    xs = np.concatenate([cells[:, 0], cells[:, 2] + 1, cells[:, 0], cells[:, 2] + 1])
    signs = np.repeat([1.0, -1.0, -1.0, 1.0], len(cells))
    cover = np.bincount(ys * (w + 1) + xs, weights=signs, minlength=(h + 1) * (w + 1)).reshape(h + 1, w + 1)
    labels = _components(np.cumsum(np.cumsum(cover, axis=0), axis=1)[:h, :w] > 0.5)
    group = labels[cells[:, 1], cells[:, 0]]
    order = np.argsort(group, kind="stable")
    g, b = group[order], b[order]
    first = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    rects = np.concatenate([np.minimum.reduceat(b[:, :2], first), np.maximum.reduceat(b[:, 2:], first)], axis=1)
    while len(rects) > 1:
        lo = np.minimum(rects[:, None, :2], rects[None, :, :2])
        hi = np.maximum(rects[:, None, 2:], rects[None, :, 2:])
        area = np.prod(rects[:, 2:] - rects[:, :2], axis=1)
        cost = np.prod(hi - lo, axis=2) - area[:, None] - area[None, :]
        cost[np.tril_indices(len(rects))] = np.inf
        i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
        if cost[i, j] > slack and len(rects) <= max_rects:
            break
        merged = np.concatenate([lo[i, j], hi[i, j]])
        rects = np.vstack([np.delete(rects, [i, j], axis=0), merged])
    return [(float(r[0]), float(r[1]), float(r[2]), float(r[3])) for r in rects]


class Damage:
    """What changed between the frames drawn, frame after frame.

    Call :meth:`frame` once per frame with what is about to be drawn; it
    returns the rectangles to redraw (window pixels, top-left origin, merged),
    or None for the whole window. :meth:`reset` forgets the last frame (the
    back buffer no longer holds it).
    """

    def __init__(self) -> None:
        self._scene: _SceneFrame | None = None
        self._panel: Triangles | None = None
        self._size: tuple[int, int] | None = None

    def reset(self) -> None:
        self._scene = self._panel = self._size = None

    def frame(
        self,
        scene: SceneData,
        camera: OrbitCamera,
        viewport: Viewport,
        panel: Triangles | None,
        size: tuple[int, int],
    ) -> list[Box] | None:
        """The damage of this frame against the last one.

        Args:
            scene: The scene about to be drawn.
            camera: Its camera.
            viewport: Its rectangle, window pixels.
            panel: imgui's triangles about to be drawn, or None when they
                cannot be compared (a texture is changing).
            size: The window's size now (a resize damages everything).
        """
        cur_scene = _scene_frame(scene, camera, viewport)
        prev_scene, prev_panel, prev_size = self._scene, self._panel, self._size
        self._scene, self._panel, self._size = cur_scene, panel, size
        if prev_size != size or prev_panel is None or panel is None:
            return None
        in_panel = triangle_damage(prev_panel, panel)
        if in_panel is None:
            return None
        vx0, vy0 = viewport.x, viewport.y
        vx1, vy1 = vx0 + viewport.width, vy0 + viewport.height
        in_scene = scene_damage(prev_scene, cur_scene)
        if in_scene is None:  # the whole scene (the camera moved, say); the panel may still be partial
            in_scene = [(vx0, vy0, vx1, vy1)]
        clipped = [(max(b[0], vx0), max(b[1], vy0), min(b[2], vx1), min(b[3], vy1)) for b in in_scene]
        return merge_boxes(clipped + in_panel)
