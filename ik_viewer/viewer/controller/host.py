"""What an area's ``apply`` is given: the controller as its areas see it (:class:`Host`).

Each area (``files``, ``posing``, ``view``, ...) has ``apply(host, intent)``, a
``match`` over the intents it handles that returns False for any other;
:class:`~ik_viewer.viewer.controller.Controller` offers an intent to the areas in turn.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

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


Apply = Callable[[Host, it.Intent], bool]
"""An area's ``apply``: applies the intent if it is the area's (raising on a bad request), False if it is not."""
