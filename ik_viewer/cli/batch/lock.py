"""The lock of a batch run on its ``--out-dir``: :class:`OutDirLock`.

``DIR/.ik-viewer.lock``, held (``flock``) for the whole run and holding its PID, so a second run into the
same folder refuses with one error naming the first's PID. The kernel lets go of a killed run's lock, so a
lock file left by a dead PID is simply taken over. Removed when the run ends.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from ik_viewer.errors import IKViewerError
from ik_viewer.files import not_regular

try:
    import fcntl
except ImportError:  # not POSIX: no lock
    fcntl = None  # type: ignore[assignment]

LOCK = ".ik-viewer.lock"
"""The lock's name in ``--out-dir`` (hidden: no walk of a folder takes it)."""


class OutDirLock:
    """The lock of one run on its ``--out-dir`` (see the module's text); a context manager."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / LOCK
        self._fd: int | None = None

    def __enter__(self) -> OutDirLock:
        self.acquire()
        return self

    def __exit__(self, *_: object) -> None:
        self.release()

    def acquire(self) -> None:
        """Take the lock and write this process's PID in it.

        Raises:
            IKViewerError: Another live run holds it (naming its PID), or it cannot be made.
        """
        if fcntl is None:
            return
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0), 0o666)
            except OSError as e:
                raise IKViewerError(f"cannot lock {self.path}: {e.strerror or e}") from None
            try:
                why = not_regular(os.fstat(fd))
                if why is not None:
                    raise IKViewerError(f"cannot lock {self.path}: it is {why}")
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise IKViewerError(
                        f"{self.path.parent}: another batch run (PID {_pid_in(fd)}) is writing there; "
                        "wait for it to end, or choose another --out-dir"
                    ) from None
                except OSError:  # a filesystem without locks: run unlocked
                    os.close(fd)
                    return
                if _same_file(fd, self.path):  # not removed by a run that ended meanwhile
                    os.ftruncate(fd, 0)
                    os.write(fd, f"{os.getpid()}\n".encode("ascii"))
                    self._fd = fd
                    return
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)

    def release(self) -> None:
        """Remove the lock file and let go of it (the file first: a run waiting on it then takes a new one)."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            if _same_file(self._fd, self.path):
                os.unlink(self.path)
        os.close(self._fd)
        self._fd = None


def _same_file(fd: int, path: Path) -> bool:
    try:
        st = os.stat(path, follow_symlinks=False)
    except OSError:
        return False
    mine = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (mine.st_dev, mine.st_ino)


def _pid_in(fd: int) -> str:
    """The PID written in a lock file held by another run ("unknown" when it has not written it yet)."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        text = ""
    return text if text.isdigit() else "unknown"
