"""Writing files safely, and the checks on the paths given; core, the standard library only.

Every file ik-viewer writes (AMC, BVH, ASF, PNG, JSON) goes through
:func:`atomic_files` (or :func:`write_text_atomic`, :func:`write_bytes_atomic`,
:func:`write_chunks_atomic` on top of it):

* The data goes to a hidden temporary file beside the target,
  ``.NAME.tmp-XXXXXXXX``, which is then renamed over the target: a reader never
  sees half a file, and a failed write (a full disk, a missing folder) leaves
  the target as it was. The temporary file is removed on every error path
  (Ctrl-C too); only a killed process leaves one behind, and its name says
  whose it is.
* A new file gets the mode the umask gives (0644 under 022); a file that is
  replaced keeps its own mode.
* Several files are written together, both or neither: each is written to its
  temporary file first, and only then are they renamed, an old file restored
  when a later rename fails.
* A target that exists and is not a regular file (a device, a FIFO, a folder)
  is refused, so ``--out /dev/null`` never replaces the device.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
import tempfile
from collections.abc import Iterable, Iterator
from typing import BinaryIO

from ik_viewer.errors import IKViewerError, cannot_write

PathLike = str | os.PathLike[str]


def _umask() -> int:
    """The process's umask (read from /proc when it can be, so no thread ever sees it changed)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _mode_for(target: str) -> int:
    """The mode ``target`` should have once written: its own when it exists, else what the umask gives.

    Raises:
        IKViewerError: ``target`` exists and is not a regular file.
    """
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return 0o666 & ~_umask()
    except OSError as e:
        raise cannot_write(target, e) from None
    why = not_regular(st)
    if why is not None:
        raise IKViewerError(f"cannot write {target}: it is {why}")
    return stat.S_IMODE(st.st_mode)


def _temporary(target: str) -> tuple[BinaryIO, str]:
    """An open hidden temporary file beside ``target`` with ``target``'s future mode, and its path."""
    mode = _mode_for(target)
    folder, name = os.path.split(os.path.abspath(target))
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.tmp-", dir=folder)
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, mode)
        else:
            os.chmod(tmp, mode)
        return os.fdopen(fd, "wb"), tmp
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise


def _unlink(path: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


@contextlib.contextmanager
def atomic_files(*paths: PathLike) -> Iterator[list[BinaryIO]]:
    """Binary files to write ``paths`` through: all are renamed into place when the block ends without
    an error, and none when it raises (each old file kept as it was).

    Raises:
        IKViewerError: A file that cannot be written (an ``OSError`` of the block's writes too;
            the block's other errors pass through as they are).
    """
    targets = [os.fspath(p) for p in paths]
    opened: list[tuple[BinaryIO, str]] = []
    try:
        for target in targets:
            try:
                opened.append(_temporary(target))
            except OSError as e:
                raise cannot_write(target, e) from None
        try:
            yield [f for f, _ in opened]
        except OSError as e:  # a write of the block (a full disk)
            raise cannot_write(" and ".join(targets), e) from None
        for target, (f, _) in zip(targets, opened):
            try:
                f.flush()
                os.fsync(f.fileno())
                f.close()
            except OSError as e:
                raise cannot_write(target, e) from None
        try:
            _rename_all([tmp for _, tmp in opened], targets)
        except OSError as e:
            raise cannot_write(getattr(e, "ik_viewer_target", targets[0]), e) from None
        opened = []
    finally:
        for f, tmp in opened:
            with contextlib.suppress(OSError):
                f.close()
            _unlink(tmp)


def _rename_all(temporaries: list[str], targets: list[str]) -> None:
    """Rename each temporary file over its target; on a failure, undo the renames already made."""
    if len(targets) == 1:
        try:
            os.replace(temporaries[0], targets[0])
        except OSError as e:
            e.ik_viewer_target = targets[0]  # type: ignore[attr-defined]
            raise
        return
    backups: list[str | None] = []
    done = 0
    try:
        for target in targets:  # a hard link keeps each old file until every new one is in place
            backup = None
            if os.path.lexists(target):
                backup = _link_beside(target)
            backups.append(backup)
        for tmp, target in zip(temporaries, targets):
            try:
                os.replace(tmp, target)
            except OSError as e:
                e.ik_viewer_target = target  # type: ignore[attr-defined]
                raise
            done += 1
    except BaseException:
        for target, backup in zip(targets[:done], backups):
            if backup is None:
                _unlink(target)
            else:
                with contextlib.suppress(OSError):
                    os.replace(backup, target)
        raise
    finally:
        for backup in backups:
            if backup is not None:
                _unlink(backup)


def _link_beside(target: str) -> str:
    """A hidden hard link ``.NAME.old-XXXXXXXX`` to ``target``, in its folder; its path."""
    folder, name = os.path.split(os.path.abspath(target))
    while True:
        backup = os.path.join(folder, f".{name}.old-{secrets.token_hex(4)}")
        try:
            os.link(target, backup)
            return backup
        except FileExistsError:
            continue


def write_chunks_atomic(path: PathLike, chunks: Iterable[str]) -> None:
    """Write text given in pieces (UTF-8, as given: LF stays LF) atomically; see :func:`atomic_files`.

    Raises:
        IKViewerError: When the file cannot be written.
    """
    with atomic_files(path) as (f,):
        for chunk in chunks:
            f.write(chunk.encode("utf-8"))


def write_text_atomic(path: PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) atomically; see :func:`atomic_files`.

    Raises:
        IKViewerError: When the file cannot be written.
    """
    write_chunks_atomic(path, (text,))


def write_bytes_atomic(path: PathLike, data: bytes) -> None:
    """Write ``data`` atomically; see :func:`atomic_files`.

    Raises:
        IKViewerError: When the file cannot be written.
    """
    with atomic_files(path) as (f,):
        f.write(data)


def same_file(a: PathLike, b: PathLike) -> bool:
    """True when ``a`` and ``b`` name one file: :func:`os.path.samefile` when both exist, else the resolved paths."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a device"),
    (stat.S_ISBLK, "a device"),
    (stat.S_ISSOCK, "a socket"),
)


def not_regular(st: os.stat_result) -> str | None:
    """Why a file with status ``st`` is not something to read or replace, or None for a regular file."""
    if stat.S_ISREG(st.st_mode):
        return None
    kind = next((k for test, k in _KINDS if test(st.st_mode)), "something")
    return f"{kind}, not a regular file"
