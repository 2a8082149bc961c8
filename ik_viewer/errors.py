"""The project's one error hierarchy.

Every error a user can cause (a bad file, an unknown bone name, a bad setting)
is an :class:`IKViewerError`, so the CLI and the viewer can catch one type and
show its message instead of a traceback.
"""

from __future__ import annotations

import os


class IKViewerError(Exception):
    """Root of all errors raised by ik_viewer on bad input."""


class ParseError(IKViewerError):
    """A malformed file (ASF, AMC, BVH, glTF).

    Attributes:
        path: The file being read (as given by the caller).
        line: 1-based line number where the problem was found (0 in a JSON file).
        message: What was wrong and what was expected.
        pointer: In a JSON file (glTF), where instead of a line: the JSON Pointer
            (RFC 6901) of the value at fault, ``/nodes/12/children/3``; else None.
    """

    def __init__(self, path: str, line: int, message: str, *, pointer: str | None = None) -> None:
        self.path = str(path)
        self.line = int(line)
        self.message = message
        self.pointer = pointer
        super().__init__(f"{shown_path(self.path)}:{self.line if pointer is None else pointer or '/'}: {message}")


class BoneNameError(IKViewerError, KeyError):
    """A bone name that the skeleton does not have; the message lists valid names."""

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class ChainError(IKViewerError, ValueError):
    """An IK chain that cannot be built (for example a start bone that is not an ancestor)."""


class SettingsError(IKViewerError, ValueError):
    """A solver or viewer setting outside its valid range."""


def cannot_write(path: object, error: OSError) -> IKViewerError:
    """The error for a file that could not be written (one message for every writer)."""
    return IKViewerError(f"cannot write {shown_path(path)}: {error.strerror or error}")


def shown_path(path: object) -> str:
    """A file name as every message shows it: as it is when each character is printable, else
    quoted with Python's escapes (``'a\\nb.bvh'``; a byte that is not UTF-8 as ``\\udcXX``), so the
    message stays one line and the name can be read back exactly."""
    text = os.fsdecode(path) if isinstance(path, (bytes, os.PathLike)) else str(path)
    return text if text.isprintable() else repr(text)


def one_line(text: str) -> str:
    """``text`` with each character that is not printable (a line break, a tab, a terminal
    escape) written as its Python escape: what the command line prints is one line, whatever
    a message holds."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
