"""Typed IK goals: small frozen objects added into a solve, and the goals resolved on a chain.

A solve's goals (:func:`~ik_viewer.ik.solve.solve_ik`) are a sequence of:

* :class:`PositionGoal`: the end point of a bone at a world point;
* :class:`OrientationGoal`: a bone's frame ``G_b·C_b`` at a world rotation;
* :class:`PoleGoal`: the joint at a bone's start (an elbow, a knee) bent towards a point.

Each checks its values on construction (three finite numbers; a rotation matrix)
and holds them as plain floats, so a goal is hashable and can be kept and reused.
The keyword arguments of ``solve_ik`` (``targets``, ``orientations``, ``poles``)
are a front that builds these (:func:`~ik_viewer.ik.front.from_keywords`, the one adapter).

:func:`resolve` places the goals on the chain their bones make
(:class:`ChainGoals`): position targets in the chain's effector order, orientation
rows, and each pole's elbow and root as slots of the kernel.

Conventions: world coordinates in file units; rotations as 9 floats, row-major;
radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from operator import mul
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import ChainError, IKViewerError
from ik_viewer.model.skeleton import Skeleton

from .chain import Chain
from .layout import PLAIN, KernelOutputs, Mat9, Vec3

MAX_COORDINATE = 1e150
"""The largest target coordinate a solve takes, in file units. Beyond it squared distances (the
solver's error, ~1e300) overflow float64, and no chain in any unit reaches that far."""


def far_coordinate(values: ArrayLike) -> float | None:
    """The first coordinate of ``values`` beyond ±:data:`MAX_COORDINATE`, or None (``values`` finite)."""
    a = np.abs(np.asarray(values, dtype=np.float64))
    far = np.flatnonzero(a > MAX_COORDINATE)
    return float(np.asarray(values, dtype=np.float64).reshape(-1)[far[0]]) if far.size else None


def point3(name: str, value: object) -> Vec3:
    """``value`` as three finite floats within ±:data:`MAX_COORDINATE`, or an :class:`IKViewerError` naming ``name``."""
    try:
        if type(value) is np.ndarray and value.shape == (3,) and value.dtype.kind == "f":
            x, y, z = value.tolist()  # the same floats, without a numpy scalar each (a drag: every frame)
            x, y, z = float(x), float(y), float(z)
        else:
            x, y, z = (float(c) for c in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise IKViewerError(f"target of {name!r} must be three numbers, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise IKViewerError(f"target of {name!r} must be finite, got {[x, y, z]}")
    if max(abs(x), abs(y), abs(z)) > MAX_COORDINATE:
        raise IKViewerError(f"target of {name!r} must be within ±{MAX_COORDINATE:g} file units, got {[x, y, z]}")
    return x, y, z


def rotation9(name: str, value: object) -> Mat9:
    """An orientation target as 9 floats, row-major, checked to be a rotation (plain
    Python: a drag passes one every frame)."""
    if isinstance(value, tuple) and len(value) == 9:  # already checked (an OrientationGoal's)
        rows = [list(value[0:3]), list(value[3:6]), list(value[6:9])]
    else:
        try:
            if isinstance(value, np.ndarray) and value.shape == (3, 3):
                rows = value.astype(np.float64).tolist()
            else:
                rows = [[float(x) for x in row] for row in value]  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            raise IKViewerError(f"orientation of {name!r} must be a 3x3 rotation matrix, got {value!r}") from None
    if len(rows) != 3 or any(len(r) != 3 for r in rows):
        raise IKViewerError(f"orientation of {name!r} must be a 3x3 rotation matrix, got {value!r}")
    R = [float(x) for row in rows for x in row]
    if not all(map(math.isfinite, R)):
        raise IKViewerError(f"orientation of {name!r} must be finite, got {rows}")
    a, b, c = rows
    gram = [sum(map(mul, u, v)) - (1.0 if u is v else 0.0) for u, v in ((a, a), (b, b), (c, c), (a, b), (a, c), (b, c))]
    det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    if max(map(abs, gram)) > 1e-6 or det < 0.0:
        raise IKViewerError(f"orientation of {name!r} is not a rotation (RRᵀ ≠ I or det < 0): {rows}")
    return tuple(R)  # type: ignore[return-value]


# --------------------------------------------------------------------------- the goals


def lane_points(name: str, value: object) -> tuple[Vec3, ...] | None:
    """``value`` as ``(L, 3)`` finite floats within ±:data:`MAX_COORDINATE` (one point per lane), or None
    when it is not an ``(L, 3)`` array of numbers.

    Raises:
        IKViewerError: An ``(L, 3)`` array that is not finite or lies too far, naming ``name``.
    """
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if a.ndim != 2 or a.shape[1] != 3:
        return None
    if not np.all(np.isfinite(a)):
        raise IKViewerError(f"targets of {name!r} must be finite")
    far = far_coordinate(a)
    if far is not None:
        raise IKViewerError(f"targets of {name!r} must be within ±{MAX_COORDINATE:g} file units, got {far:g}")
    return tuple(map(tuple, a.tolist()))


@dataclass(frozen=True, init=False)
class PositionGoal:
    """The end point of ``bone`` at ``target``: one point, or one per lane of a batched solve.

    Attributes:
        bone: The effector bone's name.
        target: ``(x, y, z)``, world, file units (any three finite numbers; held as floats); for
            :func:`~ik_viewer.ik.batch.solve_ik_lanes` also ``(L, 3)``, a point per lane (held as
            ``L`` tuples of floats; :attr:`lanes` is ``L``).
    """

    bone: str
    target: Vec3 | tuple[Vec3, ...]

    def __init__(self, bone: str, target: ArrayLike) -> None:
        object.__setattr__(self, "bone", bone)
        try:
            object.__setattr__(self, "target", point3(bone, target))
        except IKViewerError:
            lanes = lane_points(bone, target)
            if lanes is None:
                raise
            object.__setattr__(self, "target", lanes)

    @property
    def lanes(self) -> int | None:
        """The number of per-lane points, or None for one point."""
        t = self.target
        return len(t) if not t or type(t[0]) is tuple else None

    @property
    def point(self) -> Vec3:
        """The one point of a goal that is not per lane.

        Raises:
            IKViewerError: A per-lane goal (those go to :func:`~ik_viewer.ik.batch.solve_ik_lanes`).
        """
        t = self.target
        if not t or type(t[0]) is tuple:
            raise IKViewerError(
                f"target of {self.bone!r} must be three numbers, got {len(t)} points (per-lane targets: solve_ik_lanes)"
            )
        return t  # type: ignore[return-value]


@dataclass(frozen=True, init=False)
class OrientationGoal:
    """The frame of ``bone`` (``G_b·C_b``; at rest ``C_b``, its ASF axis frame) at ``rotation``.

    The error is the axis-angle vector ``log(R_world_target·(G_b C_b)ᵀ)``, weighted by
    ``IKSettings.orientation_weight``. A bone may have a position goal too.

    Attributes:
        bone: The effector bone's name.
        rotation: ``R_world_target``: a ``(3, 3)`` rotation matrix (nested sequences or an
            array), held as 9 floats, row-major.
    """

    bone: str
    rotation: Mat9

    def __init__(self, bone: str, rotation: ArrayLike) -> None:
        object.__setattr__(self, "bone", bone)
        object.__setattr__(self, "rotation", rotation9(bone, rotation))

    @property
    def matrix(self) -> NDArray[np.float64]:
        """``rotation`` as a new ``(3, 3)`` array."""
        return np.array(self.rotation, dtype=np.float64).reshape(3, 3)


@dataclass(frozen=True, init=False)
class PoleGoal:
    """The joint at the start of ``bone`` (an elbow or a knee: ``"rradius"``, ``"ltibia"``) bends
    towards ``point``.

    The joint comes to lie in the plane through the limb's root (the start of the
    bone's parent: shoulder or hip), the target of the effector below it and the pole,
    on the pole's side. A secondary objective, in the null space of the effectors'
    Jacobian: it never costs an effector its target. Needs a :class:`PositionGoal` on
    the bone or below it.

    Attributes:
        bone: The bone whose start joint bends.
        point: The pole ``(x, y, z)``, world, file units.
    """

    bone: str
    point: Vec3

    def __init__(self, bone: str, point: ArrayLike) -> None:
        object.__setattr__(self, "bone", bone)
        object.__setattr__(self, "point", point3(f"pole {bone}", point))


Goal = PositionGoal | OrientationGoal | PoleGoal
"""One goal of a solve."""


# --------------------------------------------------------------------------- on a chain


class FrameGoal(NamedTuple):
    """An orientation goal on the chain.

    Attributes:
        row: The effector's row (its index in ``Chain.effectors``).
        rotation: ``R_world_target``, 9 floats, row-major.
    """

    row: int
    rotation: Mat9


class ChainPole(NamedTuple):
    """A pole goal on the chain.

    Attributes:
        bone: The pole bone's index (its start joint is the elbow).
        elbow: Chain slot of the bone's parent (whose end point is the elbow).
        root: Chain slot of the grandparent (whose end point is the limb's root), or -1
            when that is the chain's base point (fixed during a solve).
        row: The row of the first position target on the bone or below it.
        point: The pole, world, file units.
    """

    bone: int
    elbow: int
    root: int
    row: int
    point: Vec3


class ChainGoals(NamedTuple):
    """One problem's goals on its chain, in the chain's effector order (position targets first).
    (A named tuple, like :class:`FrameGoal` and :class:`ChainPole`: built every solve.)

    Attributes:
        position: Per position target, ``(x, y, z)`` (the first effectors).
        frames: The orientation goals.
        poles: The pole goals.
        outputs: What the kernel must compute for them.
        bones: The position goals' bone names, in order.
    """

    position: list[Vec3]
    frames: list[FrameGoal]
    poles: list[ChainPole]
    outputs: KernelOutputs
    bones: tuple[str, ...]


def effector_names(skel: Skeleton, goals: Sequence[Goal]) -> list[str]:
    """The chain's effectors: the position goals' bones, then the bones with an orientation only."""
    if len(goals) == 1 and type(goals[0]) is PositionGoal:  # a drag: one goal a frame
        return [goals[0].bone]
    names = [g.bone for g in goals if type(g) is PositionGoal]
    have = {skel.index(n) for n in names}
    for g in goals:
        if type(g) is OrientationGoal and skel.index(g.bone) not in have:
            names.append(g.bone)
            have.add(skel.index(g.bone))
    return names


def resolve(skel: Skeleton, chain: Chain, goals: Sequence[Goal]) -> ChainGoals:
    """The goals on ``chain`` (built from :func:`effector_names`).

    Raises:
        ChainError: Two orientation or pole goals on one bone; a pole whose joint the
            chain does not move, or with no position target on its bone or below it.
    """
    if len(goals) == 1 and type(goals[0]) is PositionGoal:  # a drag: one goal a frame
        return ChainGoals([goals[0].point], [], [], PLAIN, (goals[0].bone,))
    position = [g.point for g in goals if type(g) is PositionGoal]
    bones = tuple(g.bone for g in goals if type(g) is PositionGoal)
    if len(position) == len(goals):
        return ChainGoals(position, [], [], PLAIN, bones)
    effectors = chain.effectors
    frames = []
    seen: set[tuple[type, int]] = set()
    for g in goals:
        if type(g) is PositionGoal:
            continue
        key = (type(g), skel.index(g.bone))
        if key in seen:
            raise ChainError(f"each bone may have only one {type(g).__name__}; {g.bone!r} has two")
        seen.add(key)
        if isinstance(g, OrientationGoal):
            frames.append(FrameGoal(effectors.index(skel.index(g.bone)), g.rotation))
    pole_list = []
    slot_of = {b: k for k, b in enumerate(chain.bones)}
    for g in goals:
        if not isinstance(g, PoleGoal):
            continue
        bone = skel.bone(g.bone)
        parent = bone.parent
        if parent <= 0 or parent not in slot_of:
            raise ChainError(
                f"pole on {bone.name!r}: its joint (the start of {bone.name!r}) must be moved by the chain; "
                f"pick a bone whose parent is in the chain (start {skel.bones[chain.start].name!r})"
            )
        rows = [r for r in range(len(position)) if bone.index in skel.ancestors(chain.effectors[r])]
        if not rows:
            raise ChainError(f"pole on {bone.name!r} needs a position target on {bone.name!r} or a bone below it")
        grand = skel.bones[parent].parent
        pole_list.append(ChainPole(bone.index, slot_of[parent], slot_of.get(grand, -1), rows[0], g.point))
    points = tuple(dict.fromkeys(k for p in pole_list for k in (p.elbow, p.root) if k >= 0))
    outputs = KernelOutputs(points=points, frames=tuple(f.row for f in frames))
    return ChainGoals(position, frames, pole_list, PLAIN if outputs.plain else outputs, bones)
