"""Applies intents to the :class:`~ik_viewer.viewer.state.ViewerState`; no GL, no window.

Every error a user can cause (a bad file, a bad name, a bad setting, a file
that cannot be written) lands in ``state.error`` for the panel to show, and the
state stays as it was: nothing raises out of :meth:`Controller.apply`, unless
the caller asks for ``strict=True`` (the command line, which turns the error
into its one ``error: ...`` line).

Modules:
    apply: :class:`Controller`: each intent to its area's ``apply``, undo steps, the per-frame tick.
    host: What an area's ``apply`` is given (:class:`~ik_viewer.viewer.controller.host.Host`).
    undo: Which intents are undo steps; the state to and from a snapshot.
    build: A fresh state for loaded files (:func:`build_state`), the default chain, start-up options.
    problem: What a solve is asked (:func:`solve_problem`) and the error of the pose.
    files, posing, constraints, solving, playback, edits, view: the areas, each an
        ``apply`` that handles its own intents (a ``match``) and returns False for the others.
"""

from .apply import AREAS, Controller
from .build import (
    POLE_ROLES,
    PREFERRED_EFFECTORS,
    PREFERRED_STARTS,
    build_state,
    default_effector,
    default_pole_bone,
    default_pole_position,
    default_start,
    load_said,
    option_intents,
    state_from_inputs,
    status_message,
)
from .problem import SolveProblem, goal_error, problem_key, solve_problem
from .undo import UNDOABLE
from .view import frame_camera, skeleton_in_view

__all__ = [
    "AREAS",
    "POLE_ROLES",
    "PREFERRED_EFFECTORS",
    "PREFERRED_STARTS",
    "UNDOABLE",
    "Controller",
    "SolveProblem",
    "build_state",
    "default_effector",
    "default_pole_bone",
    "default_pole_position",
    "default_start",
    "frame_camera",
    "goal_error",
    "option_intents",
    "problem_key",
    "skeleton_in_view",
    "solve_problem",
    "load_said",
    "state_from_inputs",
    "status_message",
]
