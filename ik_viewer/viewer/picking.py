"""Ray picking and the target's drag plane, numpy only (no GL).

All inputs are display units; rays come from :meth:`OrbitCamera.ray`. A character's mesh is
picked on its triangles as posed (skinned on the CPU as the vertex shader skins them), and a
click on it picks the bone that weighs most at the point hit (:func:`pick_mesh_bone`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .character import CharacterPose, posed_vertices

Vec3 = NDArray[np.float64]


def ray_sphere(origin: ArrayLike, direction: ArrayLike, center: ArrayLike, radius: float) -> float | None:
    """Distance along the ray to the first hit of a sphere, or ``None``.

    A ray starting inside the sphere hits at 0. ``direction`` must be unit length.
    """
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    oc = o - np.asarray(center, dtype=np.float64)
    b = float(oc @ d)
    c = float(oc @ oc) - radius * radius
    if c <= 0.0:
        return 0.0
    disc = b * b - c
    if disc < 0.0 or b > 0.0:
        return None
    return -b - float(np.sqrt(disc))


def ray_segments_distance(
    origin: ArrayLike, direction: ArrayLike, a: ArrayLike, b: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closest approach between a ray and many segments.

    Args:
        origin: Ray origin, shape (3,).
        direction: Unit ray direction, shape (3,).
        a: Segment starts, shape (n, 3).
        b: Segment ends, shape (n, 3).

    Returns:
        ``(distance, t)``: the shortest distance from each segment to the ray,
        and the ray parameter (>= 0) of the closest point, both shape (n,).
    """
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    A = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    B = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    e = B - A  # segment directions
    w = A - o
    ee = np.einsum("ij,ij->i", e, e)
    de = e @ d
    dw = w @ d
    ew = np.einsum("ij,ij->i", e, w)
    # Minimise |o + t d - (A + s e)|^2 over t >= 0, s in [0, 1].
    denom = ee - de * de  # |d| = 1
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12, (de * dw - ew) / denom, 0.0)
    s = np.clip(np.nan_to_num(s), 0.0, 1.0)
    t = np.maximum(dw + s * de, 0.0)
    # Re-project s for the clamped t, then t for that s.
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(ee > 1e-12, (t * de - ew) / ee, 0.0)
    s = np.clip(np.nan_to_num(s), 0.0, 1.0)
    t = np.maximum(dw + s * de, 0.0)
    gap = o + t[:, None] * d - (A + s[:, None] * e)
    return np.linalg.norm(gap, axis=1), t


def pick_segment(
    origin: ArrayLike,
    direction: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    radius: ArrayLike,
) -> int | None:
    """Index of the capsule the ray passes through most centrally among the nearest, or ``None``.

    Capsules are segments ``a[i]``-``b[i]`` with radius ``radius[i]`` (scalar or (n,)).
    Of the capsules hit, those whose closest point lies within two of their radii
    behind the nearest hit's compete, and the one whose axis passes closest to the
    ray wins (then the nearer): small bones whose capsules overlap at a joint (a
    hand's, a thumb's, the fingers') go to the one the cursor is on, not the
    nearest sliver of another.
    """
    dist, t = ray_segments_distance(origin, direction, a, b)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), dist.shape)
    hit = np.flatnonzero(dist <= r)
    if hit.size == 0:
        return None
    first = hit[np.argmin(t[hit])]
    near = hit[t[hit] <= t[first] + 2.0 * r[first]]
    return int(near[np.lexsort((t[near], dist[near]))[0]])


def ray_triangles(
    origin: ArrayLike, direction: ArrayLike, a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Where a ray meets each of many triangles (Möller–Trumbore), both faces.

    Args:
        origin, direction: The ray, shape (3,) each (``direction`` unit length).
        a, b, c: The triangles' corners, ``(n, 3)`` each.

    Returns:
        ``(t, u, v)``, shape (n,) each: the distance along the ray (``inf`` for a miss or a hit behind
        the origin) and the hit's barycentric coordinates (the point is ``(1-u-v)·a + u·b + v·c``).
    """
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    s = o - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 0.0)
    return np.where(hit, t, np.inf), u, v


def pick_mesh_bone(origin: ArrayLike, direction: ArrayLike, pose: CharacterPose) -> tuple[int, float] | None:
    """The bone that weighs most where the ray first meets the character's posed mesh, and the distance.

    The weights at the point are its triangle's vertices' weights blended by its barycentric
    coordinates, summed per joint; a part without a skin gives the bone it follows. None when the ray
    misses the mesh (or hits a part that follows no bone).
    """
    character = pose.character
    best: tuple[float, int, int, float, float] | None = None  # t, part, triangle, u, v
    for k, part in enumerate(character.parts):
        tri = part.primitive.triangles
        if not len(tri):
            continue
        x = posed_vertices(pose, k)
        t, u, v = ray_triangles(origin, direction, x[tri[:, 0]], x[tri[:, 1]], x[tri[:, 2]])
        i = int(np.argmin(t))
        if np.isfinite(t[i]) and (best is None or t[i] < best[0]):
            best = (float(t[i]), k, i, float(u[i]), float(v[i]))
    if best is None:
        return None
    t_hit, k, i, bu, bv = best
    prim = character.parts[k].primitive
    binding = character.binding
    if prim.skin is None or prim.joints is None or prim.weights is None:
        row = int(binding.follows[k])
        return (int(binding.bones[row]), t_hit) if row >= 0 else None
    corners = prim.triangles[i]
    blend = np.array([1.0 - bu - bv, bu, bv])
    per_joint = np.zeros(len(binding.skins[prim.skin]))
    np.add.at(per_joint, prim.joints[corners].ravel(), (prim.weights[corners] * blend[:, None]).ravel())
    return int(binding.bones[binding.skins[prim.skin][int(np.argmax(per_joint))]]), t_hit


def ray_plane(origin: ArrayLike, direction: ArrayLike, point: ArrayLike, normal: ArrayLike) -> Vec3 | None:
    """Where a ray meets a plane, or ``None`` when parallel or behind the origin."""
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    denom = float(d @ n)
    if abs(denom) < 1e-9:
        return None
    t = float((np.asarray(point, dtype=np.float64) - o) @ n) / denom
    if t < 0.0:
        return None
    return o + t * d


@dataclass(frozen=True)
class DragPlane:
    """The plane a dragged target moves in: through the target, facing the camera.

    Attributes:
        point: A point of the plane (the target when the drag began), shape (3,).
        normal: Unit normal (the camera's viewing direction), shape (3,).
        grab_offset: Target minus the point first hit, so the target does not
            jump to the cursor when grabbed off-centre, shape (3,).
    """

    point: Vec3
    normal: Vec3
    grab_offset: Vec3

    @classmethod
    def start(cls, target: ArrayLike, view_forward: ArrayLike, origin: ArrayLike, direction: ArrayLike) -> DragPlane:
        """Begin a drag of ``target`` with the pointer ray ``origin``, ``direction``."""
        p = np.array(target, dtype=np.float64)
        n = np.array(view_forward, dtype=np.float64)
        n /= np.linalg.norm(n)
        hit = ray_plane(origin, direction, p, n)
        offset = np.zeros(3) if hit is None else p - hit
        return cls(p, n, offset)

    def target_for(self, origin: ArrayLike, direction: ArrayLike) -> Vec3 | None:
        """The target position for a pointer ray, or ``None`` if the ray misses the plane."""
        hit = ray_plane(origin, direction, self.point, self.normal)
        return None if hit is None else hit + self.grab_offset
