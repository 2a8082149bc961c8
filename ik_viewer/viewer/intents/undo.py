"""Undo, redo and the gestures that make one undo step (:mod:`ik_viewer.viewer.controller.undo`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BeginDrag:
    """The user pressed on the target (playback pauses; each :class:`SetTarget` then solves).

    The whole drag, to :class:`EndDrag`, is one undo step."""


@dataclass(frozen=True)
class EndDrag:
    """The target was released: the drag becomes one undo step (if it changed anything)."""


@dataclass(frozen=True)
class BeginEdit:
    """A panel widget that sends intents while held (the frame slider) was pressed: until
    :class:`EndEdit`, everything it sends is one undo step."""


@dataclass(frozen=True)
class EndEdit:
    """The widget of :class:`BeginEdit` was released."""


@dataclass(frozen=True)
class Undo:
    """Give back the pose, target, chain, locks, pins and frame before the last user action."""


@dataclass(frozen=True)
class Redo:
    """Give back what the last :class:`Undo` undid."""
