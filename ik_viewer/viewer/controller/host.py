"""What an intent handler is given and what it is: the controller, seen from its handlers.

Each area (``files``, ``posing``, ``view``, ...) has ``INTENTS``, the intent types
it handles, and ``apply(host, intent)``; :class:`~.apply.Controller` files each
type under its area's ``apply`` and calls that one.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from ik_viewer.errors import IKViewerError
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.state import ViewerState


class Host(Protocol):
    """The controller's part a handler uses: the state (a load replaces it), the viewport, the recent files."""

    state: ViewerState
    viewport: Viewport
    recent_file: Path | None

    def forget_history(self) -> None:
        """A file was loaded: start a new undo history."""


Apply = Callable[[Host, it.Intent], None]
"""An area's ``apply``: applies one of the area's ``INTENTS`` to the host's state; raises on a bad request."""


def not_mine(intent: object) -> IKViewerError:
    """The error for an intent an area's ``apply`` was given but does not handle (the tables disagree)."""
    return IKViewerError(f"unknown request {intent!r}")
