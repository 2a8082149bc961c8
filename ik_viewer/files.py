"""Writing files safely, opening files to read, and the checks on the paths given; core, the standard library only.

The public file API of ik-viewer: every module that writes a file (the formats, the viewer, the editor,
the command line) does it through this module.

Every file ik-viewer writes (AMC, BVH, ASF, PNG, JSON) goes through
:func:`atomic_files` (or :func:`write_text_atomic`, :func:`write_bytes_atomic`,
:func:`write_chunks_atomic` on top of it):

* The data goes to a hidden temporary file beside the target,
  ``.NAME.tmp-XXXXXXXX``, which is then renamed over the target: a reader never
  sees half a file, and a failed write (a full disk, a missing folder) leaves
  the target as it was. The temporary file is removed on every error path
  (Ctrl-C too); only a killed process leaves one behind, and its name says
  whose it is. A name too long to take those 14 bytes more (over 241 bytes where
  names have at most 255) gets the short ``.ikv-XXXXXXXX.tmp`` instead, so every
  name the folder allows can be written.
* A new file gets the mode the umask gives (0644 under 022); a file that is
  replaced keeps its own mode.
* Several files are written together, both or neither: each is written to its
  temporary file first, and only then are they renamed, an old file restored
  when a later rename fails.
* A target that exists and is not a regular file (a device, a FIFO, a folder)
  is refused, so ``--out /dev/null`` never replaces the device.
* The files of one command are written all or none: inside :func:`written_together`
  every :func:`atomic_files` block defers its renames to the end of the outer block
  (``retarget --out O.bvh --save-map M.json``). :func:`check_writable` finds a missing
  or read-only folder before any work is done.
* A temporary file is held (``flock``) by the process writing it until it is renamed:
  :func:`remove_leftovers` removes only those that no live process holds (a killed
  writer's), never another run's file being written.
* A file is read through :func:`open_text_source`, which refuses anything but a regular file
  (a FIFO never blocks, a device never streams forever).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import secrets
import stat
import tempfile
from collections.abc import Iterable, Iterator
from typing import BinaryIO

from ik_viewer.errors import IKViewerError, ParseError, cannot_write, shown_path

try:
    import fcntl
except ImportError:  # not POSIX: temporary files are not held, and leftovers are not removed
    fcntl = None  # type: ignore[assignment]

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
        raise IKViewerError(f"cannot write {shown_path(target)}: it is {why}")
    return stat.S_IMODE(st.st_mode)


SHORT_PREFIX = ".ikv-"
"""The start of the hidden names used beside a target whose own name is too long to carry
(``.ikv-XXXXXXXX.tmp``, ``.ikv-XXXXXXXX.old``)."""
_RANDOM_CHARS = 8  # mkstemp's and token_hex(4)'s


def _name_max(folder: str) -> int:
    """The longest file name ``folder`` allows, in bytes (255 where it cannot be asked)."""
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def _hidden_parts(folder: str, name: str, kind: str) -> tuple[str, str]:
    """``(prefix, suffix)`` of a hidden file beside ``name`` (``kind``: ``"tmp"`` or ``"old"``)
    around 8 random characters: ``.NAME.tmp-`` when that fits the folder's names, else the
    short ``.ikv-`` and ``.tmp``, which fit wherever a name of 17 bytes does."""
    prefix = f".{name}.{kind}-"
    if len(os.fsencode(prefix)) + _RANDOM_CHARS <= _name_max(folder):
        return prefix, ""
    return SHORT_PREFIX, f".{kind}"


def _temporary(target: str) -> tuple[BinaryIO, str, int | None]:
    """An open hidden temporary file beside ``target`` with ``target``'s future mode, its path, and a
    descriptor that holds it (:func:`_hold`) until closed after the rename."""
    mode = _mode_for(target)
    folder, name = os.path.split(os.path.abspath(target))
    prefix, suffix = _hidden_parts(folder, name, "tmp")
    while True:
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=folder)
        try:
            held = _hold(fd, tmp)
            break
        except FileNotFoundError:  # removed by a clean-up between its creation and its lock: take another
            os.close(fd)
        except BaseException:
            os.close(fd)
            _unlink(tmp)
            raise
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, mode)
        else:
            os.chmod(tmp, mode)
        return os.fdopen(fd, "wb"), tmp, held
    except BaseException:
        os.close(fd)
        _close(held)
        os.unlink(tmp)
        raise


def _hold(fd: int, path: str) -> int | None:
    """Lock the new file ``path``, open as ``fd``, for as long as the duplicate descriptor returned is open
    (None where a filesystem or the system has no such locks).

    Raises:
        FileNotFoundError: ``path`` is no longer that file.
    """
    if fcntl is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:  # a filesystem without locks: written as before, and never cleaned up by another
        return None
    if os.stat(path).st_ino != os.fstat(fd).st_ino:
        raise FileNotFoundError(path)
    return os.dup(fd)


def _close(fd: int | None) -> None:
    if fd is not None:
        with contextlib.suppress(OSError):
            os.close(fd)


def _unlink(path: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


_Staged = tuple[str, str, int | None]
"""A file written and not yet renamed: its temporary path, its target, the descriptor holding it."""

_GROUP: contextvars.ContextVar[list[_Staged] | None] = contextvars.ContextVar("ik_viewer_files_group", default=None)


@contextlib.contextmanager
def atomic_files(*paths: PathLike) -> Iterator[list[BinaryIO]]:
    """Binary files to write ``paths`` through: all are renamed into place when the block ends without
    an error, and none when it raises (each old file kept as it was). Inside :func:`written_together`,
    the renames wait for the end of that block.

    Raises:
        IKViewerError: A file that cannot be written (an ``OSError`` of the block's writes too;
            the block's other errors pass through as they are).
    """
    targets = [os.fspath(p) for p in paths]
    opened: list[tuple[BinaryIO, str, int | None]] = []
    try:
        for target in targets:
            try:
                opened.append(_temporary(target))
            except OSError as e:
                raise cannot_write(target, e) from None
        try:
            yield [f for f, _, _ in opened]
        except OSError as e:  # a write of the block (a full disk)
            raise cannot_write(" and ".join(targets), e) from None
        for target, (f, _, _) in zip(targets, opened):
            try:
                f.flush()
                os.fsync(f.fileno())
                f.close()
            except OSError as e:
                raise cannot_write(target, e) from None
        staged = [(tmp, target, held) for target, (_, tmp, held) in zip(targets, opened)]
        group = _GROUP.get()
        if group is not None:  # renamed with the others at the end of written_together
            group.extend(staged)
            opened = []
            return
        _commit(staged)
        opened = []
    finally:
        for f, tmp, held in opened:
            with contextlib.suppress(OSError):
                f.close()
            _unlink(tmp)
            _close(held)


def _commit(staged: list[_Staged]) -> None:
    """Rename every staged file over its target (all or none), then let go of them; on a failure the
    caller removes the temporary files and lets go of them."""
    try:
        _rename_all([tmp for tmp, _, _ in staged], [target for _, target, _ in staged])
    except OSError as e:
        raise cannot_write(getattr(e, "ik_viewer_target", staged[0][1]), e) from None
    for _, _, held in staged:
        _close(held)


@contextlib.contextmanager
def written_together() -> Iterator[None]:
    """A block whose files (every :func:`atomic_files` in it, in any writer) are renamed into place together
    when it ends without an error, and none of them when it raises; nested blocks join the outer one.

    Raises:
        IKViewerError: A file that cannot be written, or one file written twice in the block.
    """
    if _GROUP.get() is not None:
        yield
        return
    staged: list[_Staged] = []
    token = _GROUP.set(staged)
    try:
        try:
            yield
        finally:
            _GROUP.reset(token)
        targets = [os.path.abspath(t) for _, t, _ in staged]
        if len(set(targets)) < len(targets):
            twice = next(t for t in targets if targets.count(t) > 1)
            raise IKViewerError(f"{twice}: would be written twice; refusing to lose one of them")
        if staged:
            _commit(staged)
            staged = []
    finally:
        for tmp, _, held in staged:
            _unlink(tmp)
            _close(held)


def check_writable(*paths: PathLike | None) -> None:
    """Refuse, before any work, an output whose folder is missing or cannot take a new file, or that
    exists and is not a regular file (a probe file is made in each folder and removed at once).
    ``None`` entries (an option not given) are left out.

    Raises:
        IKViewerError: ``cannot write PATH: why``.
    """
    for p in paths:
        if p is None:
            continue
        target = os.fspath(p)
        _mode_for(target)
        try:
            fd, probe = tempfile.mkstemp(prefix=".ik-viewer-probe-", dir=os.path.dirname(os.path.abspath(target)))
        except OSError as e:
            raise cannot_write(target, e) from None
        os.close(fd)
        _unlink(probe)


def is_temporary_of(entry: str, names: set[str] | frozenset[str]) -> bool:
    """True when ``entry`` (a name in a folder) is the hidden temporary file of one of ``names`` there, or a
    short ``.ikv-XXXXXXXX.tmp`` one (of a name too long to carry in it: whose, its name does not say)."""
    if entry.startswith(SHORT_PREFIX) and entry.endswith(".tmp"):
        return True
    return entry.startswith(".") and ".tmp-" in entry and entry[1 : entry.rfind(".tmp-")] in names


def remove_leftovers(outputs: Iterable[PathLike]) -> list[str]:
    """Remove the hidden temporary files beside ``outputs`` that a killed writer left (one listing per
    folder); a temporary file that a live process holds (another run writing it) is left alone.

    Returns:
        The paths removed.
    """
    if fcntl is None:
        return []
    by_folder: dict[str, set[str]] = {}
    for out in outputs:
        folder, name = os.path.split(os.path.abspath(os.fspath(out)))
        by_folder.setdefault(folder, set()).add(name)
    removed = []
    for folder, names in by_folder.items():
        try:
            entries = os.listdir(folder)
        except OSError:
            continue
        for entry in entries:
            path = os.path.join(folder, entry)
            if is_temporary_of(entry, names) and _remove_unheld(path):
                removed.append(path)
    return removed


def _remove_unheld(path: str) -> bool:
    """Remove ``path`` unless a live process holds it (see :func:`_hold`); removed while locked, so a
    writer that has just made it finds it gone when it gets the lock, and takes another. True if removed."""
    assert fcntl is not None
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.unlink(path)
    except OSError:
        return False
    finally:
        os.close(fd)  # the lock goes with it
    return True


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
    """A hidden hard link ``.NAME.old-XXXXXXXX`` (or ``.ikv-XXXXXXXX.old``) to ``target``, in its folder; its path."""
    folder, name = os.path.split(os.path.abspath(target))
    prefix, suffix = _hidden_parts(folder, name, "old")
    while True:
        backup = os.path.join(folder, f"{prefix}{secrets.token_hex(_RANDOM_CHARS // 2)}{suffix}")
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


def open_text_source(path: PathLike) -> BinaryIO:
    """Open a regular file for reading, turning OS errors into a ParseError at line 0.

    Anything else (a FIFO, a device, a folder) is refused before it is read: it
    could block forever or never end. The file is opened without blocking and
    checked with ``fstat``, so a FIFO never waits for a writer.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as e:
        raise ParseError(str(path), 0, f"cannot open file: {e.strerror or e}") from None
    try:
        why = not_regular(os.fstat(fd))
        if why is not None:
            raise ParseError(str(path), 0, f"cannot read {why}")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
