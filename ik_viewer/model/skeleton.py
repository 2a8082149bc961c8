"""The skeleton model: frozen bones, a frozen skeleton, poses and motions.

Units, written once:
    * Lengths and positions are in the file's own length units, never scaled.
    * Angles are radians inside the model; readers and writers convert at the
      file boundary. Rotation limits are radians too.
    * A :class:`Pose` is one flat vector of DOF values in the *skeleton layout*:
      bones in ``skeleton.bones`` order (root first), and within a bone its
      ``dofs`` tokens in file order. ``bone.dof_start`` is the bone's offset.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import BoneNameError, IKViewerError, SettingsError

ROTATION_DOFS = ("rx", "ry", "rz")
TRANSLATION_DOFS = ("tx", "ty", "tz")
DOF_TOKENS = ROTATION_DOFS + TRANSLATION_DOFS + ("l",)
DEFAULT_FPS = 120.0

MAX_MAGNITUDE = 1e12
"""The largest magnitude a reader accepts for a length, offset, translation, scale or angle (file units, or the
file's angle unit). FK sums and multiplies such numbers: bounded by 1e12, a skeleton of millions of bones stays
finite in float64 and its positions within float32's range (3.4e38) for the GPU and glTF; no real capture
comes near it (the CMU skeleton's bones are under 10 units long)."""


def beyond_magnitude(what: str, token: str) -> str:
    """The message for a number ``token`` (of ``what``) beyond :data:`MAX_MAGNITUDE`, one wording for every reader."""
    return f"{what} {token} is beyond ±{MAX_MAGNITUDE:g}, the largest magnitude ik-viewer reads (FK must stay finite)"


"""Frames per second of a motion whose file gives no rate (an AMC read without one): the one default
of every reader, writer and edit (:attr:`Motion.fps`)."""


def frame_time_of(fps: float) -> float:
    """The ``Frame Time`` of a rate: ``1/fps``, checked to be a finite number of seconds > 0.

    Raises:
        SettingsError: ``fps`` is not a number > 0, or so small that ``1/fps``
            overflows (``1e-320``: a Frame Time of inf).
    """
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        raise SettingsError(f"fps must be a number > 0, got {fps!r}") from None
    frame_time = 1.0 / rate if math.isfinite(rate) and rate > 0 else math.nan
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise SettingsError(f"fps must be a number > 0 with a finite frame time 1/fps, got {fps!r}")
    return frame_time


def check_fps(fps: float) -> float:
    """``fps`` as a float, checked to be a finite number > 0 (with a finite ``1/fps``).

    Raises:
        SettingsError: Not such a number.
    """
    frame_time_of(fps)
    return float(fps)


def _frozen_array(values: ArrayLike, shape: tuple[int, ...] | None = None) -> NDArray[np.float64]:
    out = np.array(values, dtype=np.float64)
    if shape is not None and out.shape != shape:
        raise ValueError(f"expected shape {shape}, got {out.shape}")
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class Bone:
    """One bone, as read from the ASF.

    Attributes:
        name: The name as written in the file.
        index: Position in ``Skeleton.bones``.
        parent: Index of the parent bone, ``-1`` for the root.
        direction_world: Unit direction at rest in world coordinates, shape (3,).
        length: Bone length in file units (0 for the root).
        C_world_axis: The bone's local axis frame from ``axis``, shape (3, 3).
        dofs: Lower-case DOF tokens in file (and AMC value) order.
        limits: ``(len(dofs), 2)`` low/high in radians for rotations, file units
            otherwise; ``-inf``/``inf`` when unlimited.
        dof_start: Offset of this bone's values in a :class:`Pose`.
        line: Line of the file where the bone is defined (for messages).
        helper: ``""`` for a bone of the file (an ASF bone, a BVH joint). The BVH
            reader adds zero-DOF helper bones where a joint's children sit at
            different offsets: ``"offset"`` for one from a branching joint to one
            child joint, ``"end"`` for one to an End Site. The BVH writer folds
            them back into OFFSETs and End Sites; FK and IK treat them as bones.
    """

    name: str
    index: int
    parent: int
    direction_world: NDArray[np.float64]
    length: float
    C_world_axis: NDArray[np.float64]
    dofs: tuple[str, ...]
    limits: NDArray[np.float64]
    dof_start: int
    line: int = 0
    helper: str = ""

    @property
    def offset_world(self) -> NDArray[np.float64]:
        """Rest offset from start to end, ``direction_world * length``, shape (3,)."""
        return self.direction_world * self.length

    @property
    def dof_slice(self) -> slice:
        """Slice of this bone's values in a pose vector."""
        return slice(self.dof_start, self.dof_start + len(self.dofs))


@dataclass(frozen=True, eq=False)
class Pose:
    """DOF values for one skeleton, shape ``(skeleton.n_dofs,)``, in the skeleton layout."""

    values: NDArray[np.float64]

    def __post_init__(self) -> None:
        values = _frozen_array(self.values)
        if values.ndim != 1:
            raise ValueError(f"Pose values must be 1-D, got shape {values.shape}")
        object.__setattr__(self, "values", values)

    def __len__(self) -> int:
        return int(self.values.shape[0])


@dataclass(frozen=True, eq=False)
class Motion:
    """A sequence of poses.

    Attributes:
        values: ``(n_frames, n_dofs)`` in the skeleton layout.
        frame_numbers: ``(n_frames,)`` frame numbers as written in the AMC
            (BVH: 1 to n_frames in file order).
        frame_time: Seconds per frame: the file's own (BVH ``Frame Time``), the rate an AMC
            was read with (``load_amc(..., fps=)``), or None when none was given (an AMC).
    """

    values: NDArray[np.float64]
    frame_numbers: NDArray[np.int64]
    frame_time: float | None = None

    def __post_init__(self) -> None:
        values = _frozen_array(self.values)
        numbers = np.array(self.frame_numbers, dtype=np.int64)
        numbers.flags.writeable = False
        if values.ndim != 2 or numbers.shape != values.shape[:1]:
            raise ValueError(
                f"Motion needs values (frames, dofs) and frame_numbers (frames,), "
                f"got {values.shape} and {numbers.shape}"
            )
        if self.frame_time is not None and not (math.isfinite(self.frame_time) and self.frame_time > 0):
            raise ValueError(f"frame_time must be a finite number of seconds > 0, got {self.frame_time}")
        if self.frame_time is not None:
            object.__setattr__(self, "frame_time", float(self.frame_time))
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "frame_numbers", numbers)

    def __len__(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        """Frames per second: ``1 / frame_time``, else :data:`DEFAULT_FPS` (a motion without a rate of its own).
        Every ``fps=None`` of the edits means this."""
        return 1.0 / self.frame_time if self.frame_time is not None else DEFAULT_FPS

    def __getitem__(self, i: int) -> Pose:
        return Pose(self.values[i])

    def __iter__(self) -> Iterator[Pose]:
        return (Pose(row) for row in self.values)

    def index_of_frame(self, frame_number: int) -> int:
        """The 0-based index of the frame numbered ``frame_number`` in the file."""
        hits = np.flatnonzero(self.frame_numbers == frame_number)
        if hits.size == 0:
            lo, hi = int(self.frame_numbers.min()), int(self.frame_numbers.max())
            raise IKViewerError(f"no frame {frame_number} in the motion (frames {lo}..{hi})")
        return int(hits[0])


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A frozen skeleton: the root (index 0) and then the bones in file order.

    Attributes:
        bones: Root first, then bones in the order the ASF defines them.
        root_position: ``:root position``, file units, shape (3,).
        name: ``:name`` from the file.
        path: The file it was read from ("" when built in code).
        length_unit: ``:units length`` when numeric, else ``None``.
        angle_unit: ``"deg"`` or ``"rad"``: how the file writes angles.
        fk_order: Bone indices with every parent before its children (derived).
        depths: Per bone, the number of bones above it: 0 for the root (derived).
    """

    bones: tuple[Bone, ...]
    root_position: NDArray[np.float64] = field(default_factory=lambda: _frozen_array(np.zeros(3)))
    name: str = ""
    path: str = ""
    length_unit: float | None = None
    angle_unit: str = "deg"
    fk_order: tuple[int, ...] = field(init=False)
    depths: tuple[int, ...] = field(init=False, repr=False)
    _by_name: Mapping[str, int] = field(init=False, repr=False)
    _children: tuple[tuple[int, ...], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "root_position", _frozen_array(self.root_position, (3,)))
        object.__setattr__(self, "_by_name", {b.name.lower(): b.index for b in self.bones})
        n = len(self.bones)
        children: list[list[int]] = [[] for _ in self.bones]
        for b in self.bones[1:]:
            if not 0 <= b.parent < n:
                raise ValueError(f"bone {b.name!r} has parent {b.parent}, not a bone")
            children[b.parent].append(b.index)
        order, stack = [], [0]
        while stack:
            i = stack.pop()
            order.append(i)
            stack.extend(reversed(children[i]))
        if len(order) != n:
            raise ValueError("bones do not form a tree rooted at bone 0")
        object.__setattr__(self, "fk_order", tuple(order))
        depths = [0] * n
        for i in order[1:]:  # parents first
            depths[i] = depths[self.bones[i].parent] + 1
        object.__setattr__(self, "depths", tuple(depths))
        object.__setattr__(self, "_children", tuple(tuple(c) for c in children))

    @property
    def bone_names(self) -> tuple[str, ...]:
        """Names as written: the root first (``"root"`` in an ASF), then bones in file order."""
        return tuple(b.name for b in self.bones)

    @property
    def n_dofs(self) -> int:
        """Length of a pose vector."""
        last = self.bones[-1]
        return last.dof_start + len(last.dofs)

    @property
    def parents(self) -> NDArray[np.int64]:
        """Parent index per bone, ``-1`` for the root, shape (n_bones,)."""
        return np.array([b.parent for b in self.bones], dtype=np.int64)

    def find(self, name: str) -> int | None:
        """Bone index by name, case-insensitively, or None."""
        return self._by_name.get(name.lower())

    def index(self, name: str) -> int:
        """Bone index by name, case-insensitively; the error lists the valid names."""
        i = self.find(name)
        if i is None:
            valid = ", ".join(self.bone_names)
            raise BoneNameError(f"unknown bone {name!r}; valid bones: {valid}")
        return i

    def bone(self, name: str) -> Bone:
        """Bone by name, case-insensitively."""
        return self.bones[self.index(name)]

    def children(self, index: int) -> tuple[int, ...]:
        """Indices of the direct children of a bone, in file order (kept, not searched for)."""
        return self._children[index]

    def ancestors(self, index: int) -> tuple[int, ...]:
        """The bone itself, its parent, ... up to and including the root."""
        out = [index]
        while self.bones[out[-1]].parent >= 0:
            out.append(self.bones[out[-1]].parent)
        return tuple(out)

    def subtree(self, index: int) -> list[int]:
        """The bone itself and every bone below it (without recursion: a chain may be thousands deep)."""
        out, stack = [], [index]
        while stack:
            i = stack.pop()
            out.append(i)
            stack.extend(self._children[i])
        return out

    def dof_index(self, bone: str, token: str) -> int:
        """Index in a pose vector of one DOF of one bone."""
        b = self.bone(bone)
        try:
            return b.dof_start + b.dofs.index(token.lower())
        except ValueError:
            raise BoneNameError(f"bone {b.name!r} has no dof {token!r}; it has: {' '.join(b.dofs) or 'none'}") from None

    def rest_pose(self) -> Pose:
        """The all-zero pose."""
        return Pose(np.zeros(self.n_dofs))

    def lower_limits(self) -> NDArray[np.float64]:
        """Per-DOF lower limits in the pose layout, shape (n_dofs,)."""
        return np.concatenate([b.limits[:, 0] for b in self.bones])

    def upper_limits(self) -> NDArray[np.float64]:
        """Per-DOF upper limits in the pose layout, shape (n_dofs,)."""
        return np.concatenate([b.limits[:, 1] for b in self.bones])

    def rotation_mask(self) -> NDArray[np.bool_]:
        """True for rotation DOFs in the pose layout, shape (n_dofs,)."""
        return np.array([d in ROTATION_DOFS for b in self.bones for d in b.dofs], dtype=bool)

    def pose_to_dict(self, pose: Pose) -> dict[str, dict[str, float]]:
        """Pose as ``{bone: {token: value}}``, rotations in degrees, bones with DOFs only."""
        out: dict[str, dict[str, float]] = {}
        for b in self.bones:
            if b.dofs:
                vals = pose.values[b.dof_slice]
                out[b.name] = {
                    d: float(math.degrees(v)) if d in ROTATION_DOFS else float(v) for d, v in zip(b.dofs, vals)
                }
        return out

    def pose_from_dict(self, values: Mapping[str, Mapping[str, float]]) -> Pose:
        """Inverse of :meth:`pose_to_dict` (degrees in); DOFs not given are zero."""
        out = np.zeros(self.n_dofs)
        for bone, dofs in values.items():
            for token, v in dofs.items():
                i = self.dof_index(bone, token)
                out[i] = math.radians(v) if token.lower() in ROTATION_DOFS else float(v)
        return Pose(out)
