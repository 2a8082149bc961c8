"""What an area's ``apply`` is given: the controller as its areas see it (:class:`Host`), and how
the areas read a path the user typed (:func:`typed_path`).

Each area (``files``, ``posing``, ``view``, ...) has ``apply(host, intent)``, a
``match`` over the intents it handles that returns False for any other;
:class:`~ik_viewer.viewer.controller.Controller` offers an intent to the areas in turn.
"""

from __future__ import annotations

import os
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


Apply = Callable[[Host, it.Intent], bool]
"""An area's ``apply``: applies the intent if it is the area's (raising on a bad request), False if it is not."""


def typed_path(path: str, missing: str) -> str:
    """A path as the user typed it, without the blanks around it and with ``~`` expanded.

    Raises:
        IKViewerError: ``missing`` (what to give), when nothing was typed.
    """
    path = os.path.expanduser(path.strip())
    if not path:
        raise IKViewerError(missing)
    return path
