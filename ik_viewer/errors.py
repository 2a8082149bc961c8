"""The project's one error hierarchy.

Every error a user can cause (a bad file, an unknown bone name, a bad setting)
is an :class:`IKViewerError`, so the CLI and the viewer can catch one type and
show its message instead of a traceback.
"""

from __future__ import annotations


class IKViewerError(Exception):
    """Root of all errors raised by ik_viewer on bad input."""


class ParseError(IKViewerError):
    """A malformed ASF or AMC file.

    Attributes:
        path: The file being read (as given by the caller).
        line: 1-based line number where the problem was found.
        message: What was wrong and what was expected.
    """

    def __init__(self, path: str, line: int, message: str) -> None:
        self.path = str(path)
        self.line = int(line)
        self.message = message
        super().__init__(f"{self.path}:{self.line}: {message}")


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
    return IKViewerError(f"cannot write {path}: {error.strerror or error}")
