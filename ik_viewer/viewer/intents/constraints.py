"""Orientation goals, the pole, stiffness and locks (:mod:`ik_viewer.viewer.controller.constraints`)."""

from __future__ import annotations

from dataclasses import dataclass

from ik_viewer.formats.start import LockSpec


@dataclass(frozen=True)
class SetOrientationTarget:
    """Give the effector ``bone`` an orientation target (its frame ``G_b·C_b`` as it is now), or remove it."""

    bone: str
    on: bool


@dataclass(frozen=True)
class SetOrientation:
    """The orientation target of ``bone``: a world rotation, 9 floats row-major (the rotate gizmo)."""

    bone: str
    rotation_world: tuple[float, ...]


@dataclass(frozen=True)
class SetPole:
    """A pole target for the joint at ``bone``'s start (an elbow, a knee), world, file units; None removes it."""

    bone: str
    position: tuple[float, float, float] | None


@dataclass(frozen=True)
class SetStiffness:
    """The stiffness of ``bone``'s DOFs (1: as free as any, larger: moves less); None: the skeleton's default."""

    bone: str
    value: float | None


@dataclass(frozen=True)
class SetLock:
    """Lock (``locked=True``) or free one DOF of one bone."""

    bone: str
    dof: str
    locked: bool


@dataclass(frozen=True)
class AddLocks:
    """Lock these DOFs as well (``--lock``): ``((bone, (dof, ...)), ...)``; no DOFs locks the whole bone."""

    locks: tuple[LockSpec, ...]


@dataclass(frozen=True)
class LockAll:
    """Lock every DOF of every bone."""


@dataclass(frozen=True)
class UnlockAll:
    """Free every DOF."""
