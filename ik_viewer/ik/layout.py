"""The shapes the chain's evaluators share: a chain's slots, what a kernel outputs, and the
chain as the evaluators read it (:class:`ChainLayout`; :class:`~ik_viewer.ik.chain.Chain` is one).

Conventions: matrices as 9 floats, row-major; column vectors; world axes; pose
values in radians (file units for translation and ``l``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.skeleton import Skeleton

Vec3 = tuple[float, float, float]
Mat9 = tuple[float, float, float, float, float, float, float, float, float]
"""A 3x3 matrix as 9 floats, row-major."""

IDENTITY9: Mat9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class KernelOutputs:
    """What a generated kernel computes besides the effector end points and their rows.

    Attributes:
        points: Chain slot indices whose end points are added, each with 3
            position rows (for example the elbow of a pole target).
        frames: Effector rows ``r`` whose frame ``F = G_b·C_b`` (9 floats,
            row-major) is added, each with 3 angular rows: column ``j`` is the
            world rotation axis ``a_j`` of a rotation DOF that moves the bone, 0
            for the others.
    """

    points: tuple[int, ...] = ()
    frames: tuple[int, ...] = ()

    @property
    def plain(self) -> bool:
        """True when only the effector end points are asked for."""
        return not self.points and not self.frames


PLAIN = KernelOutputs()


def snap(x: float) -> float:
    """Round float noise such as cos(90°) = 6e-17 to an exact 0 or ±1."""
    for exact in (0.0, 1.0, -1.0):
        if abs(x - exact) < 1e-14:
            return exact
    return float(x)


@dataclass(frozen=True)
class Slot:
    """One bone of a chain (or of the fixed prefix above its start)."""

    bone: int
    parent: int  # slot index in the same list, -1 for the base frame
    K: Mat9  # C_parent^T C_b (root: C_root)
    v_axis: Vec3  # C_b^T unit(direction): the rest direction in the bone's axis frame
    length: float
    l_dof: int  # pose index of the bone's "l" value, or -1
    t_dofs: tuple[int, int, int]  # pose indices of tx, ty, tz (-1: absent)
    rot_dofs: tuple[int, ...]  # pose indices of the rotation tokens, file order
    rot_axes: tuple[int, ...]  # 0, 1, 2 for x, y, z, same order
    rot_vars: tuple[int, ...]  # chain variable of each rotation token (chain slots only)
    t_vars: tuple[int, int, int]  # root in a chain: chain variable of tx, ty, tz (-1: absent)

    @property
    def is_root(self) -> bool:
        return self.bone == 0

    def offsets(self, values: Sequence[float]) -> tuple[Vec3, Vec3]:
        """``(t_b, v_b)``: the bone's translation values and its end offset in its axis frame."""
        t = tuple(values[j] if j >= 0 else 0.0 for j in self.t_dofs)
        length = self.length + (values[self.l_dof] if self.l_dof >= 0 else 0.0)
        v = (self.v_axis[0] * length, self.v_axis[1] * length, self.v_axis[2] * length)
        return t, v  # type: ignore[return-value]


class ChainLayout(Protocol):
    """A chain as its evaluators read it (:class:`~ik_viewer.ik.chain.Chain`).

    Attributes (read only):
        skeleton: The skeleton.
        effectors: Effector bone indices, ``(k,)``.
        slots: The chain's bones, parents before children; ``Slot.parent`` indexes this tuple.
        prefix: The fixed bones above the start bone, root first.
        eff_slots: Per effector, its slot index, ``(k,)``.
        n_columns: Jacobian columns ``n`` (the free chain variables come first).
        col_translation: ``(n,)`` bools: True for a root translation column.
        serial: One effector.
    """

    @property
    def skeleton(self) -> Skeleton: ...
    @property
    def effectors(self) -> tuple[int, ...]: ...
    @property
    def slots(self) -> tuple[Slot, ...]: ...
    @property
    def prefix(self) -> tuple[Slot, ...]: ...
    @property
    def eff_slots(self) -> tuple[int, ...]: ...
    @property
    def n_columns(self) -> int: ...
    @property
    def col_translation(self) -> NDArray[np.bool_]: ...
    @property
    def serial(self) -> bool: ...

    def n_rows(self, outputs: KernelOutputs = ...) -> int:
        """Rows of the kernel's Jacobian: 3 per effector, extra point and frame."""
        ...

    def base_frame(self, values: Sequence[float]) -> tuple[float, ...]:
        """12 floats: ``F`` of the start bone's parent (row-major), then its end point."""
        ...

    def lane_base_frames(self, values_T: NDArray[np.float64]) -> tuple[Any, ...]:
        """:meth:`base_frame` of every lane (12 entries, each ``(L,)`` or a shared float)."""
        ...

    def jacobian_index(self, outputs: KernelOutputs = ...) -> NDArray[np.int64]:
        """Several effectors: the flat ``(n_rows, n)`` positions of the kernel's Jacobian values."""
        ...
