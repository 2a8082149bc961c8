"""The ``--dump-state`` JSON, numpy only (no GL)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ik_viewer.files import write_text_atomic

from .camera import Viewport
from .controller import goal_error
from .state import ViewerState


def _median(values: Sequence[float]) -> float:
    if not values:
        return 0.0
    return float(np.median(np.asarray(values, dtype=np.float64)))


def converged(state: ViewerState) -> bool:
    """The solver's criterion on the state as it is: every target of the solve (effector, moved pins) within epsilon.

    Pins the chain cannot move are held, not solved for (see
    :func:`~ik_viewer.viewer.controller.solve_problem`).
    """
    return goal_error(state) < state.solver.epsilon


def state_json(state: ViewerState, viewport: Viewport, frame_ms: Sequence[float]) -> dict[str, Any]:
    """The object ``--dump-state`` writes.

    World coordinates are file units; ``target_screen`` is the target's centre
    in window pixels with the origin at the top-left.

    Args:
        state: The viewer state at exit.
        viewport: Where the scene was drawn.
        frame_ms: Frame times in milliseconds (the median goes in ``frame_ms_median``).
    """
    px = state.camera.project(state.target * state.scale, viewport)
    screen = [float(px[0]), float(px[1])] if math.isfinite(px[0]) and math.isfinite(px[1]) else None
    return {
        "skeleton": state.skeleton_path,
        "end_bone": state.end_bone,
        "start_bone": state.start_bone,
        "target": [float(v) for v in state.target],
        "target_screen": screen,
        "effector": [float(v) for v in state.effector_position],
        "converged": converged(state),
        "locked": {
            b: [d for d in state.skeleton.bone(b).dofs if d in dofs] for b, dofs in state.locked.items() if dofs
        },
        "pose": state.skeleton.pose_to_dict(state.pose),
        "frame_ms_median": _median(frame_ms),
        "undo_depth": state.undo_depth,
    }


def write_state(path: str | Path, data: dict[str, Any]) -> None:
    """Write the JSON atomically (:func:`~ik_viewer.files.write_text_atomic`): a reader never sees half of it.

    Raises:
        IKViewerError: When the file cannot be written.
    """
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")
