"""The :class:`Controller`: applies each intent through its area's ``apply``, keeps the undo steps, ticks."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import Inputs
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.history import History, Snapshot
from ik_viewer.viewer.recent import load_recent
from ik_viewer.viewer.state import ViewerState

from . import constraints, edits, files, playback, posing, retarget, solving, view
from .host import Apply
from .problem import solve_problem
from .undo import UNDOABLE, gesture_label, restore, snapshot, step_label

AREAS: tuple[Apply, ...] = (
    view.apply,  # first: a frame time comes every frame
    posing.apply,
    constraints.apply,
    solving.apply,
    playback.apply,
    edits.apply,
    files.apply,
    retarget.apply,
)
"""Each area's ``apply``; every intent but undo, redo and the gestures is one area's (and only one's)."""

KEEP_MESSAGE = (
    it.FrameTimed,
    it.ScreenshotSaved,
    it.ScreenshotFailed,
    it.EndDrag,
    it.EndEdit,
    it.Orbit,
    it.Pan,
    it.Zoom,
    it.SetViewAngles,
    it.FrameAll,
    it.ResetCamera,
    it.ToggleHelp,
    it.ShowHelp,
)
"""Intents that leave the status bar's message as it is: what the window reports, the end of a
gesture, looking around. Any other is the user's next action, and clears the message and the error."""


class Controller:
    """The only code that changes a :class:`ViewerState`.

    Attributes:
        state: The state being driven.
        viewport: Where the scene is drawn (for camera framing); the window
            updates it when it resizes.
        recent_file: Where the recent-files list is read from at the start and
            saved to after each load (:func:`~ik_viewer.viewer.recent.recent_path`
            in the viewer), or None.
    """

    def __init__(self, state: ViewerState, viewport: Viewport | None = None, recent_file: Path | None = None) -> None:
        self.state = state
        self.viewport = viewport or Viewport(0, 0, 1280, 720)
        self.recent_file = recent_file
        self.history = History()
        self._gesture: Snapshot | None = None  # the state at the press of a drag or a held widget
        self._gesture_last: it.Intent | None = None  # the last change within it (names the step)
        if recent_file is not None:
            state.recent = load_recent(recent_file)
        solving.refresh_status(self.state)

    # -- intents --------------------------------------------------------------
    def apply_all(self, intents: Iterable[it.Intent], *, strict: bool = False) -> None:
        """Apply intents in order (``strict``: as for :meth:`apply`; the first failure stops)."""
        for intent in intents:
            self.apply(intent, strict=strict)

    def apply(self, intent: it.Intent, *, strict: bool = False) -> None:
        """Apply one intent.

        Args:
            intent: What to do.
            strict: Raise the failure instead of showing it in ``state.error``
                (for the command line).

        Raises:
            IKViewerError: With ``strict``, a bad name, value or file (and
                ``OSError`` for a file that cannot be read).
        """
        if not isinstance(intent, KEEP_MESSAGE):
            self.state.message = self.state.error = None
        try:
            if strict:
                self._apply_recorded(intent)
                return
            try:
                self._apply_recorded(intent)
            except IKViewerError as e:
                self.state.error = str(e)
            except OSError as e:
                self.state.error = str(e)
            except Exception as e:  # the window must never die on a user action
                self.state.error = f"{type(e).__name__}: {e}"
        finally:
            solving.refresh_status(self.state)
            self.state.undo_depth, self.state.redo_depth = self.history.undo_depth, self.history.redo_depth

    def _apply(self, intent: it.Intent) -> None:
        match intent:
            case it.Undo():
                self._undo_or_redo(redo=False)
            case it.Redo():
                self._undo_or_redo(redo=True)
            case it.BeginDrag():
                self.state.playing = False
            case it.EndDrag() | it.BeginEdit() | it.EndEdit():
                pass  # undo steps: see _apply_recorded
            case _:
                if not any(area(self, intent) for area in AREAS):
                    raise IKViewerError(f"unknown request {intent!r}")

    # -- undo ----------------------------------------------------------------------
    def _apply_recorded(self, intent: it.Intent) -> None:
        """Apply an intent and keep an undo step when it is a user action that changed something."""
        if isinstance(intent, it.BeginDrag | it.BeginEdit):
            self._gesture, self._gesture_last = snapshot(self.state), None
        before = snapshot(self.state) if isinstance(intent, UNDOABLE) and self._gesture is None else None
        self._apply(intent)
        label = step_label(intent, self.state)
        if self._gesture is not None and isinstance(intent, UNDOABLE):
            self._gesture_last = intent
        if isinstance(intent, it.EndDrag | it.EndEdit) and self._gesture is not None:
            before, self._gesture = self._gesture, None
            label = gesture_label(self._gesture_last, self.state)
        if before is not None:
            self.history.record(before, snapshot(self.state), label)

    def _undo_or_redo(self, redo: bool) -> None:
        if self._gesture is not None:  # Ctrl+Z in the middle of a drag: the drag so far is a step
            self.history.record(self._gesture, snapshot(self.state), gesture_label(self._gesture_last, self.state))
            self._gesture = None
        now = snapshot(self.state)
        snap = self.history.redo(now) if redo else self.history.undo(now)
        if snap is None:
            self.state.message = "nothing to redo" if redo else "nothing to undo"
            return
        restore(self.state, snap)
        self.state.message = f"{'redid' if redo else 'undid'}: {snap.label or 'the last action'}"

    def forget_history(self) -> None:
        """A file was loaded: a new history."""
        self.history.clear()
        self._gesture = None

    # -- for the command line and the tests -------------------------------------------
    def remember(self, inputs: Inputs) -> None:
        """Add files loaded outside the panel (the command line's) to the recent files."""
        files.remember(self, inputs)

    def solve_targets(self) -> tuple[dict[str, NDArray[np.float64]], str]:
        """The solver's targets (the effector's and the pins the chain moves) and its start bone."""
        problem = solve_problem(self.state)
        return problem.targets, problem.start

    # -- per frame ------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        """Advance playback and solve when something changed; ``dt`` in seconds."""
        s = self.state
        try:
            if s.playing and s.motion is not None:
                playback.advance(s, dt)
            elif s.needs_solve and s.solve_continuously:
                solving.solve(s, s.solver)
        except IKViewerError as e:
            s.error = str(e)
            s.needs_solve = False
        except Exception as e:
            s.error = f"{type(e).__name__}: {e}"
            s.needs_solve = False
        finally:
            solving.refresh_status(s)
