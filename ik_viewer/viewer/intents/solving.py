"""The solver's settings and runs (:mod:`ik_viewer.viewer.controller.solving`)."""

from __future__ import annotations

from dataclasses import dataclass

from ik_viewer.ik import IKSettings


@dataclass(frozen=True)
class SetSolver:
    """Use these solver settings (valid by construction: :class:`IKSettings` checks itself)."""

    settings: IKSettings


@dataclass(frozen=True)
class SetSolveContinuously:
    """Solve every frame in which something changed."""

    on: bool


@dataclass(frozen=True)
class StepSolver:
    """Run one solver iteration."""


@dataclass(frozen=True)
class Solve:
    """Run the solver to convergence (or its iteration budget)."""
