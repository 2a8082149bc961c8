"""An orbit camera and the projection maths, numpy only (no GL).

Conventions:
    * Column vectors, right-handed world with +Y up (the Acclaim convention).
    * The camera works in *display* units (metres); callers scale file units by
      the display scale before projecting.
    * Screen coordinates are window pixels with the origin at the top-left, as
      GLFW reports the cursor. A :class:`Viewport` is a rectangle in those
      coordinates; GL's bottom-left origin is converted only in the renderer.
    * Matrices are OpenGL style: clip = P @ V @ [p, 1], NDC z in [-1, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Vec3 = NDArray[np.float64]
Mat4 = NDArray[np.float64]

DEFAULT_YAW = math.radians(25.0)
DEFAULT_PITCH = math.radians(12.0)
MIN_PITCH = math.radians(-89.0)
MAX_PITCH = math.radians(89.0)


@dataclass(frozen=True)
class Viewport:
    """A rectangle of the window in pixels, origin top-left.

    Attributes:
        x: Left edge.
        y: Top edge.
        width: Width, > 0.
        height: Height, > 0.
    """

    x: float
    y: float
    width: float
    height: float

    @property
    def aspect(self) -> float:
        """Width over height."""
        return self.width / max(self.height, 1e-9)

    def contains(self, px: float, py: float) -> bool:
        """True when the pixel lies inside the rectangle."""
        return self.x <= px < self.x + self.width and self.y <= py < self.y + self.height


def look_at(eye: ArrayLike, center: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> Mat4:
    """World-to-camera matrix ``V`` (camera looks down its -Z), shape (4, 4)."""
    eye_w = np.asarray(eye, dtype=np.float64)
    f = np.asarray(center, dtype=np.float64) - eye_w
    f /= np.linalg.norm(f)
    s = np.cross(f, np.asarray(up, dtype=np.float64))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = s, u, -f
    V[:3, 3] = -V[:3, :3] @ eye_w
    return V


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> Mat4:
    """OpenGL perspective projection ``P``, shape (4, 4)."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    P = np.zeros((4, 4))
    P[0, 0] = f / aspect
    P[1, 1] = f
    P[2, 2] = (far + near) / (near - far)
    P[2, 3] = 2.0 * far * near / (near - far)
    P[3, 2] = -1.0
    return P


@dataclass
class OrbitCamera:
    """A camera orbiting ``center`` at ``distance``, by ``yaw`` about +Y and ``pitch`` up.

    Attributes:
        center: Point looked at, display units, shape (3,).
        distance: Eye distance from ``center``, display units, > 0.
        yaw: Radians about +Y; 0 puts the eye on the +Z side of ``center``.
        pitch: Radians above the horizontal plane, clamped to +-89 degrees.
        fov_y: Vertical field of view in degrees.
    """

    center: Vec3
    distance: float = 4.0
    yaw: float = DEFAULT_YAW
    pitch: float = DEFAULT_PITCH
    fov_y: float = 40.0

    def __post_init__(self) -> None:
        self.center = np.array(self.center, dtype=np.float64).reshape(3)
        self._home = (self.center.copy(), self.distance, self.yaw, self.pitch)

    # -- matrices -----------------------------------------------------------
    @property
    def eye(self) -> Vec3:
        """Eye position, display units, shape (3,)."""
        cp = math.cos(self.pitch)
        offset = np.array([cp * math.sin(self.yaw), math.sin(self.pitch), cp * math.cos(self.yaw)])
        return self.center + self.distance * offset

    @property
    def forward(self) -> Vec3:
        """Unit viewing direction (from the eye towards ``center``)."""
        d = self.center - self.eye
        return d / np.linalg.norm(d)

    @property
    def near(self) -> float:
        """Near clip distance, scaled with the orbit distance."""
        return max(self.distance * 0.01, 1e-4)

    @property
    def far(self) -> float:
        """Far clip distance: far enough for the ground grid."""
        return self.distance * 10.0 + 100.0

    def view_matrix(self) -> Mat4:
        """World-to-camera ``V``."""
        return look_at(self.eye, self.center)

    def projection_matrix(self, aspect: float) -> Mat4:
        """Camera-to-clip ``P`` for a viewport of the given aspect ratio."""
        return perspective(self.fov_y, aspect, self.near, self.far)

    def view_projection(self, viewport: Viewport) -> Mat4:
        """``P @ V`` for a viewport."""
        return self.projection_matrix(viewport.aspect) @ self.view_matrix()

    # -- projection ---------------------------------------------------------
    def project(self, p_world: ArrayLike, viewport: Viewport) -> NDArray[np.float64]:
        """Window pixels (origin top-left) of world points.

        Args:
            p_world: ``(..., 3)`` display-unit points.
            viewport: The rectangle the scene is drawn in.

        Returns:
            ``(..., 3)``: pixel x, pixel y and NDC depth in [-1, 1]. Points behind
            the eye get NaN.
        """
        p = np.asarray(p_world, dtype=np.float64)
        ph = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
        clip = ph @ self.view_projection(viewport).T
        w = clip[..., 3:4]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = np.where(w > 1e-12, clip[..., :3] / w, np.nan)
        px = viewport.x + (ndc[..., 0] + 1.0) * 0.5 * viewport.width
        py = viewport.y + (1.0 - ndc[..., 1]) * 0.5 * viewport.height
        return np.stack([px, py, ndc[..., 2]], axis=-1)

    def sees(self, points: ArrayLike, viewport: Viewport) -> bool:
        """True when every point (``(..., 3)``, display units) is in front of the eye and inside the viewport."""
        px = self.project(points, viewport).reshape(-1, 3)
        x, y, z = px[:, 0], px[:, 1], px[:, 2]
        with np.errstate(invalid="ignore"):
            inside = (
                (x >= viewport.x)
                & (x <= viewport.x + viewport.width)
                & (y >= viewport.y)
                & (y <= viewport.y + viewport.height)
                & (z >= -1.0)
                & (z <= 1.0)
            )
        return bool(np.all(inside))

    def ray(self, px: float, py: float, viewport: Viewport) -> tuple[Vec3, Vec3]:
        """The world ray through a window pixel: ``(origin, unit direction)``."""
        ndc_x = 2.0 * (px - viewport.x) / viewport.width - 1.0
        ndc_y = 1.0 - 2.0 * (py - viewport.y) / viewport.height
        inv = np.linalg.inv(self.view_projection(viewport))
        a = inv @ np.array([ndc_x, ndc_y, -1.0, 1.0])
        b = inv @ np.array([ndc_x, ndc_y, 1.0, 1.0])
        a = a[:3] / a[3]
        b = b[:3] / b[3]
        d = b - a
        return self.eye.copy(), d / np.linalg.norm(d)

    def pixels_per_unit(self, depth: float, viewport: Viewport) -> float:
        """Screen pixels per display unit for an object ``depth`` in front of the eye."""
        return viewport.height / (2.0 * depth * math.tan(math.radians(self.fov_y) / 2.0))

    # -- interaction --------------------------------------------------------
    def orbit(self, dx_px: float, dy_px: float, radians_per_px: float = 0.008, *, ground: float | None = None) -> None:
        """Turn around ``center`` by a mouse motion in pixels (drag right turns the scene right).

        With ``ground`` (its height, display units) the turn stops where the eye would go below it
        (:meth:`lowest_pitch`): the view never looks up through the floor.
        """
        self.yaw -= dx_px * radians_per_px
        low = MIN_PITCH if ground is None else self.lowest_pitch(ground)
        pitch = self.pitch + dy_px * radians_per_px
        if pitch < self.pitch:  # going down: stop at the ground (going up is always allowed)
            pitch = max(pitch, min(low, self.pitch))
        self.pitch = float(np.clip(pitch, MIN_PITCH, MAX_PITCH))

    def lowest_pitch(self, ground: float) -> float:
        """The lowest pitch that keeps the eye a little above the ground at height ``ground`` (display units)."""
        margin = 0.02 * self.distance
        s = (ground + margin - float(self.center[1])) / max(self.distance, 1e-9)
        return float(np.clip(math.asin(float(np.clip(s, -1.0, 1.0))), MIN_PITCH, MAX_PITCH))

    def look_from(self, yaw: float, pitch: float) -> None:
        """Look at ``center`` from the direction ``yaw``, ``pitch`` (radians; pitch clamped to +-89 degrees)."""
        self.yaw = float(yaw)
        self.pitch = float(np.clip(pitch, MIN_PITCH, MAX_PITCH))

    def pan(self, dx_px: float, dy_px: float, viewport: Viewport) -> None:
        """Slide ``center`` so the point under the cursor follows the mouse."""
        scale = 1.0 / self.pixels_per_unit(self.distance, viewport)
        V = self.view_matrix()
        right, up = V[0, :3], V[1, :3]
        self.center = self.center - right * dx_px * scale + up * dy_px * scale

    def zoom(self, steps: float, factor: float = 0.85, *, toward: ArrayLike | None = None) -> None:
        """Move closer (``steps`` > 0, scroll up) or farther away; with ``toward`` (a point, display
        units: the one under the cursor), towards it, so that it stays under the cursor."""
        before = self.distance
        self.distance = float(np.clip(self.distance * factor**steps, 1e-3, 1e5))
        if toward is not None:
            p = np.asarray(toward, dtype=np.float64).reshape(3)
            # Eye and centre both scale about p: p stays on the same ray, the direction of view is kept.
            self.center = p + (self.center - p) * (self.distance / before)

    def point_under(self, px: float, py: float, viewport: Viewport) -> Vec3:
        """The point under a window pixel at the depth of ``center`` (display units)."""
        origin, direction = self.ray(px, py, viewport)
        along = float(direction @ self.forward)
        return origin + direction * (self.distance / max(along, 1e-6))

    def frame(self, points: ArrayLike, viewport: Viewport, margin: float = 1.12, *, home: bool = True) -> None:
        """Aim at the centre of ``points`` (``(n, 3)``, display units) and move in until they fit.

        Keeps the direction of view and picks the smallest distance at which
        every point lies inside the viewport with ``margin`` to spare. With
        ``home``, the fitted view becomes the one :meth:`reset` returns to.
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if pts.size == 0:
            return
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        center = (lo + hi) / 2.0
        self.center = center
        V = self.view_matrix()
        right, up, back = V[0, :3], V[1, :3], V[2, :3]  # back points from the centre to the eye
        rel = pts - center
        x, y, z = rel @ right, rel @ up, rel @ back
        tan_v = math.tan(math.radians(self.fov_y) / 2.0) / margin
        tan_h = tan_v * viewport.aspect
        # A point at camera depth (d - z) fits when |x| <= (d - z) tan_h and |y| <= (d - z) tan_v.
        need = np.maximum(z + np.abs(x) / tan_h, z + np.abs(y) / tan_v)
        radius = float(np.linalg.norm(rel, axis=1).max())
        self.distance = max(float(need.max()), radius * 1.05, 1e-3)
        if home:
            self._home = (self.center.copy(), self.distance, self.yaw, self.pitch)

    def reset(self) -> None:
        """Back to the home view, exactly: the last one framed with ``home`` (or the initial one)."""
        center, self.distance, self.yaw, self.pitch = self._home
        self.center = center.copy()


def view_angles(view: ArrayLike) -> tuple[float, float]:
    """``(yaw, pitch)`` of an :class:`OrbitCamera` that looks along the view matrix ``view`` (4x4, world to camera).

    The camera's backward axis (row 2 of the rotation) points from ``center`` to the eye.
    """
    back = np.asarray(view, dtype=np.float64)[2, :3]
    back = back / np.linalg.norm(back)
    return math.atan2(back[0], back[2]), math.asin(float(np.clip(back[1], -1.0, 1.0)))
