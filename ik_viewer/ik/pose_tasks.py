"""Orientation and pole targets: their errors and Jacobian rows, pure functions.

Conventions (column vectors, world axes, radians):

* An orientation target ``R_world_target`` is the wanted world rotation of an
  effector bone's local frame ``F_b = G_b·C_b`` (at rest ``C_b``, the ASF axis
  frame). Its error is the rotation vector ``ω = log(R_world_target·F_bᵀ)``, the
  world rotation that would carry the bone onto its target; its Jacobian rows
  are the world rotation axes ``a_i`` (``∂ω/∂θ_i = a_i``, 0 for translation).
  The solver weighs ``ω`` by the orientation weight ``w_o`` (file units per
  radian), so ``w_o·|ω|`` is compared with position errors and ``epsilon``.
* A pole target ``c`` on bone ``B`` bends the joint at ``B``'s start (the elbow
  ``e``): ``e`` should lie in the plane through the limb's root ``s`` (the start
  of ``B``'s parent, the shoulder), the effector's target ``t`` and ``c``, on
  ``c``'s side. Its error is the *swivel* ``φ``, the signed angle about the axis
  ``u = (t − s)/|t − s|`` from the pole's offset ``c⊥`` to the elbow's offset
  ``e⊥`` (both perpendicular to ``u``); 0 is met. It is a secondary objective:
  the solver moves it only in the null space of the effectors' Jacobian.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.rotations import rotation_log9

Vec3 = tuple[float, float, float]

#: Below this fraction of the limb's size an offset from the swivel axis has no direction.
SWIVEL_MIN_OFFSET = 1e-6


def orientation_error(R_world_target: Sequence[float], F_world_bone: Sequence[float]) -> Vec3:
    """``ω = log(R_world_target·F_world_boneᵀ)``, radians; both 9 floats, row-major."""
    t0, t1, t2, t3, t4, t5, t6, t7, t8 = R_world_target
    f0, f1, f2, f3, f4, f5, f6, f7, f8 = F_world_bone
    return rotation_log9(
        (
            t0 * f0 + t1 * f1 + t2 * f2,
            t0 * f3 + t1 * f4 + t2 * f5,
            t0 * f6 + t1 * f7 + t2 * f8,
            t3 * f0 + t4 * f1 + t5 * f2,
            t3 * f3 + t4 * f4 + t5 * f5,
            t3 * f6 + t4 * f7 + t5 * f8,
            t6 * f0 + t7 * f1 + t8 * f2,
            t6 * f3 + t7 * f4 + t8 * f5,
            t6 * f6 + t7 * f7 + t8 * f8,
        )
    )


def _sub(a: Sequence[float], b: Sequence[float]) -> Vec3:
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Sequence[float], b: Sequence[float]) -> Vec3:
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def _offset(x: Sequence[float], s: Sequence[float], u: Sequence[float]) -> Vec3:
    """The part of ``x − s`` perpendicular to the unit axis ``u``."""
    d = _sub(x, s)
    k = _dot(d, u)
    return d[0] - k * u[0], d[1] - k * u[1], d[2] - k * u[2]


def swivel_angle(s: Sequence[float], t: Sequence[float], c: Sequence[float], e: Sequence[float]) -> float | None:
    """``φ``, radians in ``(−π, π]``: the elbow ``e``'s angle about the axis ``s → t``
    from the pole ``c``; None when the axis, the pole or the elbow has no direction."""
    axis = _sub(t, s)
    size = math.sqrt(_dot(axis, axis))
    if size <= 0.0:
        return None
    u = (axis[0] / size, axis[1] / size, axis[2] / size)
    cp, ep = _offset(c, s, u), _offset(e, s, u)
    tiny = SWIVEL_MIN_OFFSET * size
    if _dot(cp, cp) <= tiny * tiny or _dot(ep, ep) <= tiny * tiny:
        return None
    return math.atan2(_dot(u, _cross(cp, ep)), _dot(cp, ep))


@dataclass(frozen=True)
class Swivel:
    """The pole's error at one pose.

    Attributes:
        phi: The swivel angle ``φ``, radians (0: the elbow is in the pole's plane,
            on its side).
        arc: ``|φ|·|e⊥|``: how far the elbow is from the plane along its circle,
            file units (the pole's residual in the solver's merit).
        grad_e, grad_s: ``∂φ/∂e`` and ``∂φ/∂s``, per file unit, ``(3,)``.
    """

    phi: float
    arc: float
    grad_e: Vec3
    grad_s: Vec3


def swivel(s: Sequence[float], t: Sequence[float], c: Sequence[float], e: Sequence[float]) -> Swivel | None:
    """The pole's error and its gradient in the elbow and the limb's root (None: undefined).

    ``∂φ/∂e = (u × e⊥)/|e⊥|²`` (moving the elbow around the axis); ``∂φ/∂s``
    by central differences (the root moves the axis, the pole's and the
    elbow's offsets at once).
    """
    phi = swivel_angle(s, t, c, e)
    if phi is None:
        return None
    axis = _sub(t, s)
    size = math.sqrt(_dot(axis, axis))
    u = (axis[0] / size, axis[1] / size, axis[2] / size)
    ep = _offset(e, s, u)
    r2 = _dot(ep, ep)
    g_e = _cross(u, ep)
    grad_e = (g_e[0] / r2, g_e[1] / r2, g_e[2] / r2)
    h = 1e-6 * size
    grad_s = [0.0, 0.0, 0.0]
    for i in range(3):
        up, down = list(s), list(s)
        up[i] += h
        down[i] -= h
        a, b = swivel_angle(up, t, c, e), swivel_angle(down, t, c, e)
        if a is not None and b is not None:
            grad_s[i] = math.remainder(a - b, math.tau) / (2.0 * h)
    return Swivel(phi, abs(phi) * math.sqrt(r2), grad_e, (grad_s[0], grad_s[1], grad_s[2]))


@dataclass(frozen=True)
class PoleTask:
    """One pole target, as the numpy backend reads the kernel's outputs.

    Attributes:
        elbow: Index of the elbow among the kernel's extra points.
        root: Index of the limb's root among the extra points, or -1 when it is
            the chain's base point (fixed during the solve).
        root_fixed: The base point, world, file units (read when ``root`` is -1).
        target: The effector's target ``t``, world, file units.
        pole: The pole ``c``, world, file units.
    """

    elbow: int
    root: int
    root_fixed: Vec3
    target: Vec3
    pole: Vec3


@dataclass(frozen=True)
class PoseTasks:
    """The targets of one problem besides the effector positions, for :class:`~ik_viewer.ik.backends.ArrayBackend`.

    The kernel's effectors are the position-target bones first (``n_position``
    of them), then the orientation-only ones (``n_effectors`` in all); its
    outputs are the effector end points, the extra points, then the frames.

    Attributes:
        n_position: Effectors with a position target (the first ones).
        n_effectors: All effectors of the chain.
        n_points: Extra points of the kernel (pole elbows and roots).
        R_world_target: ``(n_frames, 3, 3)``: the orientation targets, in the
            order of the kernel's frames.
        frame_weights: ``(n_frames,)``: the effector weight of each orientation.
        w_orientation: File units per radian.
        poles: The pole targets.
    """

    n_position: int
    n_effectors: int
    n_points: int
    R_world_target: NDArray[np.float64]
    frame_weights: NDArray[np.float64]
    w_orientation: float
    poles: tuple[PoleTask, ...] = ()

    def orientation_rows(
        self, p: NDArray[np.float64], J: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(w_o·ω (3f,), w_o·angular rows (3f, n), angles (f,))`` from the kernel's outputs."""
        top = 3 * (self.n_effectors + self.n_points)
        frames = p[top:].reshape(-1, 9).tolist()
        omega = np.array(
            [orientation_error(R, F) for R, F in zip(self.R_world_target.reshape(-1, 9).tolist(), frames, strict=True)]
        ).reshape(-1)
        angles = np.sqrt((omega.reshape(-1, 3) ** 2).sum(axis=1))
        w = self.w_orientation
        return w * omega, w * J[top:], angles

    def swivels(
        self, p: NDArray[np.float64], J: NDArray[np.float64]
    ) -> tuple[list[Swivel | None], NDArray[np.float64]]:
        """Per pole its :class:`Swivel` (None: undefined here), and the rows ``∂φ/∂θ`` ``(n_poles, n)``."""
        base = 3 * self.n_effectors
        pts = p[base : base + 3 * self.n_points].reshape(-1, 3).tolist()
        G = np.zeros((len(self.poles), J.shape[1]))
        out: list[Swivel | None] = []
        for i, pole in enumerate(self.poles):
            s = pts[pole.root] if pole.root >= 0 else pole.root_fixed
            sw = swivel(s, pole.target, pole.pole, pts[pole.elbow])
            out.append(sw)
            if sw is None:
                continue
            G[i] = np.array(sw.grad_e) @ J[base + 3 * pole.elbow : base + 3 * pole.elbow + 3]
            if pole.root >= 0:
                G[i] += np.array(sw.grad_s) @ J[base + 3 * pole.root : base + 3 * pole.root + 3]
        return out, G
