"""Opening and saving files, screenshots, and quitting (:mod:`ik_viewer.viewer.controller.files`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LoadSkeleton:
    """Open an ASF file (the motion is dropped: it belongs to the old skeleton), or a BVH file
    (its skeleton and motion)."""

    path: str


@dataclass(frozen=True)
class LoadMotion:
    """Open an AMC file for the current skeleton (a BVH file: as :class:`LoadSkeleton`)."""

    path: str


@dataclass(frozen=True)
class LoadFiles:
    """Files dropped on the window: ASF files first, then AMC files."""

    paths: tuple[str, ...]


@dataclass(frozen=True)
class SavePose:
    """Write the current pose as a one-frame AMC or BVH (by the extension)."""

    path: str


@dataclass(frozen=True)
class SaveMotion:
    """Write the whole motion as AMC (frame numbers kept) or BVH (by the extension)."""

    path: str


@dataclass(frozen=True)
class Screenshot:
    """Write the next drawn frame as a PNG (done by the window, which owns GL)."""

    path: str


@dataclass(frozen=True)
class ScreenshotSaved:
    """The window wrote the requested screenshot."""

    path: str


@dataclass(frozen=True)
class ScreenshotFailed:
    """The window could not write the requested screenshot; ``message`` says why."""

    path: str
    message: str


@dataclass(frozen=True)
class Quit:
    """Close the viewer (asking first when that would drop unsaved edits)."""


UNSAVED_ANSWERS = ("save", "discard", "cancel")
"""The answers to "the edits are unsaved" before a load or a quit."""


@dataclass(frozen=True)
class AnswerUnsaved:
    """The answer to the unsaved-edits prompt: ``"save"`` the edits, then go on; ``"discard"``
    them and go on; ``"cancel"`` the load or the quit. A save with a ``path`` writes the whole
    motion there (Save as..., for a motion with no file to save edits beside) before it goes on."""

    choice: str
    path: str | None = None
