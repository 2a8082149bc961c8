"""The chain, the target, the bones turned by hand and the pins (:mod:`ik_viewer.viewer.controller.posing`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SetEffector:
    """Make a bone the effector (the target jumps to its end point)."""

    bone: str


@dataclass(frozen=True)
class SetStart:
    """Choose the last movable bone of the chain."""

    bone: str


@dataclass(frozen=True)
class SetTarget:
    """Move the target; world, file units."""

    position: tuple[float, float, float]


@dataclass(frozen=True)
class RotateBone:
    """Turn a bone by ``rotvec_world`` (axis times angle, radians, world axes), as far as its free
    DOFs can (least squares over their axes) and within its limits: FK posing with the gizmo."""

    bone: str
    rotvec_world: tuple[float, float, float]


@dataclass(frozen=True)
class ResetPose:
    """Back to the motion frame (or the rest pose); the target returns to the effector."""


@dataclass(frozen=True)
class AddPin:
    """Pin the current effector at its current position."""


@dataclass(frozen=True)
class RemovePin:
    """Remove the pin on a bone."""

    bone: str


@dataclass(frozen=True)
class ClearPins:
    """Remove every pin."""
