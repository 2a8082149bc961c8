"""Reader and writer for Acclaim motion (AMC) files.

Each value maps to the bone's ``dof`` token (the root's to ``:root order``),
never to a fixed position. Large files take a vectorised path; any file it
cannot take whole is read line by line, which also produces the error
messages with their line numbers.
"""

from __future__ import annotations

import io
import math
import os
import warnings
from collections.abc import Iterable, Iterator
from typing import BinaryIO, TypeVar

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import ParseError
from ik_viewer.files import PathLike, open_text_source, write_chunks_atomic
from ik_viewer.model.skeleton import MAX_MAGNITUDE, Motion, Pose, Skeleton, beyond_magnitude, frame_time_of

from ._text import (
    MAX_LINE_CHARS,
    MAX_PREAMBLE_LINES,
    iter_lines,
    parse_float,
    split_tokens,
    strip_ascii,
)

HEAD_BYTES = 1 << 16  # read line by line, as a check, before the rest is read
BLOCK_BYTES = 1 << 20  # the fast path reads and checks the file in blocks of this size
MAX_FRAME_DIGITS = 18  # frame numbers fit an int64
FRAMES_PER_CHUNK = 512  # the writer formats and writes this many frames at a time
_BOM = b"\xef\xbb\xbf"


class _NotFast(Exception):
    """The file is not in the fast path's shape: the line reader reads it, or says what is wrong."""


def _angle_scale(header: Iterable[str], skeleton: Skeleton) -> float:
    unit = skeleton.angle_unit
    for key in header:
        if key == ":degrees":
            unit = "deg"
        elif key == ":radians":
            unit = "rad"
    return math.pi / 180.0 if unit == "deg" else 1.0


def _to_internal(values: NDArray[np.float64], skeleton: Skeleton, scale: float) -> NDArray[np.float64]:
    if scale != 1.0:
        values[:, skeleton.rotation_mask()] *= scale
    return values


def load_amc(path: PathLike, skeleton: Skeleton, fps: float | None = None) -> Motion:
    """Read an AMC motion for a skeleton.

    Args:
        path: The ``.amc`` file (a UTF-8 byte order mark is allowed).
        skeleton: The skeleton it animates.
        fps: Its frame rate (an AMC states none): the motion's ``frame_time`` is ``1/fps``; None: no
            ``frame_time``, and :attr:`Motion.fps <ik_viewer.model.skeleton.Motion.fps>` is the default.

    Returns:
        A :class:`Motion`; rotations converted to radians (``:DEGREES``, or the
        ASF's ``angle`` unit when the AMC names none).

    Raises:
        ParseError: On any malformed input, naming the file and the line.
        SettingsError: A bad ``fps``.
    """
    frame_time = None if fps is None else frame_time_of(fps)
    motion = _load_amc(path, skeleton)
    return motion if frame_time is None else Motion(motion.values, motion.frame_numbers, frame_time)


def _load_amc(path: PathLike, skeleton: Skeleton) -> Motion:
    p = str(path)
    with open_text_source(path) as f:
        head = f.read(HEAD_BYTES)
        # The start of the file goes through the line reader first, so a file that
        # is not an AMC fails on its first lines, before the rest is read.
        cut = max(head.rfind(b"\n"), head.rfind(b"\r")) + 1 if len(head) == HEAD_BYTES else len(head)
        _read_lines(io.BytesIO(head[: cut or len(head)]), p, skeleton, partial=True)
        try:
            size = os.fstat(f.fileno()).st_size
            return _read_fast(_blocks(f, head), skeleton, size)
        except _NotFast:
            pass
        f.seek(0)
        motion = _read_lines(f, p, skeleton)
        assert motion is not None
        return motion


def _is_frame_number(token: str) -> bool:
    return token.isascii() and token.isdigit()


def _blocks(f: BinaryIO, head: bytes) -> Iterator[tuple[int, list[str]]]:
    """``(bytes read so far, lines)`` for each block of about BLOCK_BYTES: the lines stripped,
    without blank lines and comments, every block ending at a line break.

    Raises:
        _NotFast: A line longer than MAX_LINE_CHARS (the line reader names it).
    """
    carry = head.removeprefix(_BOM)
    done = len(head)
    while True:
        chunk = f.read(BLOCK_BYTES)
        done += len(chunk)
        data = carry + chunk
        if not chunk:
            if data.strip():
                yield done, _clean_lines(data)
            return
        cut = max(data.rfind(b"\n"), data.rfind(b"\r")) + 1
        if cut == 0 and len(data) > MAX_LINE_CHARS:
            raise _NotFast
        carry = data[cut:]
        if cut:
            yield done, _clean_lines(data[:cut])


def _clean_lines(data: bytes) -> list[str]:
    text = data.decode("utf-8", errors="replace")
    # Only ASCII white space is stripped: a no-break space glued to a number stays, and the line reader refuses it.
    strip = str.strip if data.isascii() else strip_ascii
    return [s for s in map(strip, text.replace("\r", "\n").split("\n")) if s and s[0] != "#"]


def _pull(blocks: Iterator[tuple[int, list[str]]], lines: list[str], done: int) -> tuple[bool, int]:
    """Add the next block's lines to ``lines``: ``(at the end, bytes read so far)``."""
    item = next(blocks, None)
    if item is None:
        return True, done
    lines += item[1]
    return False, item[0]


def _read_fast(blocks: Iterator[tuple[int, list[str]]], skeleton: Skeleton, size: int) -> Motion:
    """The fast path for well-formed files (the same bone lines in every frame), a block at a time.

    Each block is checked as it is read, so a bad line stops the read there;
    the values go into one array sized from the first block (grown if needed).

    Raises:
        _NotFast: The file is not in that shape; the line reader then either
            reads it or says exactly what is wrong.
    """
    lines: list[str] = []
    header: list[str] | None = None
    k = 0
    done = 0
    eof = False
    while not k:  # the header, and the lines of the first frame
        eof, done = _pull(blocks, lines, done)
        if header is None:
            first = next((i for i, s in enumerate(lines) if s[0] != ":"), None)
            if first is None:
                if eof:
                    raise _NotFast
                continue
            if not _is_frame_number(lines[first]):
                raise _NotFast
            header = [s.split("#", 1)[0].split()[0].lower() for s in lines[:first]]
            del lines[:first]
        k = next((j for j in range(1, len(lines)) if _is_frame_number(lines[j])), len(lines) if eof else 0)
    columns = _columns(lines[1:k], skeleton)
    values = np.zeros((0, skeleton.n_dofs))
    numbers = np.zeros(0, dtype=np.int64)
    n = 0
    while True:
        m = len(lines) // k
        if m:
            block, block_numbers = _parse_frames(lines[: m * k], k, columns, skeleton)  # checked before kept
            if n + m > len(values):  # sized from the bytes per frame so far, grown by half when short
                want = max(n + m, int(size / max(done, 1) * (n + m) * 1.02) + 16, len(values) * 3 // 2)
                values, numbers = _grown(values, n, want), _grown(numbers, n, want)
            values[n : n + m] = block
            numbers[n : n + m] = block_numbers
            del lines[: m * k]
            n += m
        if eof:
            break
        eof, done = _pull(blocks, lines, done)
    if lines:
        raise _NotFast
    assert header is not None
    return Motion(_to_internal(values[:n], skeleton, _angle_scale(header, skeleton)), numbers[:n])


def _columns(bone_lines: list[str], skeleton: Skeleton) -> list[tuple[str, int]]:
    """``(name as written, bone index)`` of each line of a frame, as the first frame gives them."""
    out: list[tuple[str, int]] = []
    seen: set[int] = set()
    for text in bone_lines:
        name = text.split(None, 1)[0]
        bone = skeleton.find(name)
        if bone is None or bone in seen:
            raise _NotFast
        seen.add(bone)
        out.append((name, bone))
    return out


_A = TypeVar("_A", bound=np.generic)


def _grown(a: NDArray[_A], n: int, rows: int) -> NDArray[_A]:
    """``a`` with room for ``rows`` rows, its first ``n`` kept (the rest not yet written)."""
    out = np.empty((rows, *a.shape[1:]), dtype=a.dtype)
    out[:n] = a[:n]
    return out


def _parse_frames(
    body: list[str], k: int, columns: list[tuple[str, int]], skeleton: Skeleton
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Values and frame numbers of whole frames of ``k`` lines, checked at C speed."""
    n_frames = len(body) // k
    if not all(_is_frame_number(s) and len(s) <= MAX_FRAME_DIGITS for s in body[::k]):
        raise _NotFast
    values = np.zeros((n_frames, skeleton.n_dofs))
    for j, (name, bone) in enumerate(columns, start=1):
        b = skeleton.bones[bone]
        col = body[j::k]
        n_values = len(b.dofs)
        if n_values == 0:
            if col.count(name) != n_frames:
                raise _NotFast
            continue
        # Every line must start with "name " (a string count checks that at C speed).
        # The name becomes a NaN marker, so each parsed row must be [nan, v1 .. vn]:
        # a line with one value too many or too few shifts every marker after it.
        joined = "\n" + "\n".join(col)
        prefix = "\n" + name + " "
        if joined.count(prefix) != n_frames:
            raise _NotFast
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                flat = np.fromstring(joined.replace(prefix, " nan "), sep=" ")
            except (ValueError, DeprecationWarning):
                raise _NotFast from None
        if flat.size != n_frames * (n_values + 1):
            raise _NotFast
        rows = flat.reshape(n_frames, n_values + 1)
        if not (np.isnan(rows[:, 0]).all() and (np.abs(rows[:, 1:]) <= MAX_MAGNITUDE).all()):  # else: said by line
            raise _NotFast
        values[:, b.dof_slice] = rows[:, 1:]
    return values, np.array([int(s) for s in body[::k]], dtype=np.int64)


def _read_lines(f: BinaryIO, path: str, skeleton: Skeleton, partial: bool = False) -> Motion | None:
    """Read an AMC line by line; every problem is reported with its line.

    With ``partial``, read only up to the second frame (the file's start, to
    check it), with no end-of-file checks, and return None.
    """
    header: list[str] = []
    rows: list[NDArray[np.float64]] = []
    numbers: list[int] = []
    frame_lines: list[int] = []
    present: list[set[int]] = []
    row: NDArray[np.float64] | None = None
    last = 0
    for line, text in iter_lines(f, path):
        last = line
        toks = split_tokens(text.split("#", 1)[0])
        if not toks:
            if row is None and line > MAX_PREAMBLE_LINES:
                raise ParseError(path, line, f"no frame in the first {MAX_PREAMBLE_LINES} lines; not an AMC file")
            continue
        if len(toks) == 1 and _is_frame_number(toks[0]):
            if len(toks[0]) > MAX_FRAME_DIGITS:
                raise ParseError(path, line, f"frame number {toks[0][:30]}... is too large")
            if partial and len(rows) == 2:
                return None
            row = np.zeros(skeleton.n_dofs)
            rows.append(row)
            numbers.append(int(toks[0]))
            frame_lines.append(line)
            present.append(set())
            continue
        if row is None:
            if toks[0].startswith(":"):
                header.append(toks[0].lower())
                continue
            raise ParseError(
                path, line, f"expected a ':' keyword or a frame number before the first frame, got {toks[0][:40]!r}"
            )
        if toks[0].startswith(":"):
            raise ParseError(path, line, f"keyword {toks[0]!r} inside frame {numbers[-1]}; expected a bone line")
        name = toks[0]
        i = skeleton.find(name)
        if i is None:
            valid = ", ".join(b.name for b in skeleton.bones if b.dofs)
            raise ParseError(path, line, f"unknown bone {name!r}; the skeleton's bones with dofs are: {valid}")
        b = skeleton.bones[i]
        if i in present[-1]:
            raise ParseError(path, line, f"bone {name!r} appears twice in frame {numbers[-1]}")
        present[-1].add(i)
        vals = toks[1:]
        if len(vals) != len(b.dofs):
            raise ParseError(
                path,
                line,
                f"bone {b.name!r} has {len(b.dofs)} dofs ({' '.join(b.dofs) or 'none'}) "
                f"but the line gives {len(vals)} values",
            )
        row[b.dof_slice] = [_bounded(v, path, line, f"{b.name} {d}") for v, d in zip(vals, b.dofs)]
    if partial:
        return None
    if not rows:
        if last == 0:
            raise ParseError(path, 1, "empty file; expected an AMC motion")
        raise ParseError(path, last, "no frames: expected a frame number line followed by bone lines")
    expected = present[0]
    for n, bones, line in zip(numbers, present, frame_lines[1:] + [last]):
        missing = expected - bones
        if missing:
            names = ", ".join(skeleton.bones[i].name for i in sorted(missing))
            raise ParseError(path, line, f"frame {n} has no line for bone(s) {names} (given in the first frame)")
    values = _to_internal(np.array(rows), skeleton, _angle_scale(header, skeleton))
    return Motion(values, np.array(numbers, dtype=np.int64))


def _bounded(token: str, path: str, line: int, what: str) -> float:
    """The finite number ``token`` within ±:data:`MAX_MAGNITUDE`, or a ParseError naming it."""
    value = parse_float(token, path, line, what)
    if abs(value) > MAX_MAGNITUDE:
        raise ParseError(path, line, beyond_magnitude(what, token))
    return value


def format_amc(skeleton: Skeleton, motion: Motion | Pose, first_frame: int = 1) -> str:
    """AMC text (``:FULLY-SPECIFIED``, ``:DEGREES``) for a motion or a single pose.

    A motion keeps its own frame numbers; a pose is written as frame ``first_frame``.
    Values are written with 17 significant digits, so reading them back gives the
    same numbers to the last bit of the degree value.
    """
    return "".join(iter_amc(skeleton, motion, first_frame))


def iter_amc(
    skeleton: Skeleton, motion: Motion | Pose, first_frame: int = 1, frames: int = FRAMES_PER_CHUNK
) -> Iterator[str]:
    """The text of :func:`format_amc` in pieces of ``frames`` frames (the header first), so
    that a long motion is never held as one text."""
    if isinstance(motion, Pose):
        values, numbers = motion.values[None, :], np.array([first_frame])
    else:
        values, numbers = motion.values, motion.frame_numbers
    deg = np.where(skeleton.rotation_mask(), 180.0 / math.pi, 1.0)
    bones = [b for b in skeleton.bones if b.dofs]
    yield "# written by ik-viewer\n:FULLY-SPECIFIED\n:DEGREES\n"
    for start in range(0, len(values), frames):
        lines: list[str] = []
        for n, row in zip(numbers[start : start + frames].tolist(), (values[start : start + frames] * deg).tolist()):
            lines.append(str(n))
            for b in bones:
                lines.append(b.name + " " + " ".join(f"{v:.17g}" for v in row[b.dof_slice]))
        lines.append("")
        yield "\n".join(lines)


def write_amc(path: PathLike, skeleton: Skeleton, motion: Motion | Pose, first_frame: int = 1) -> None:
    """Write a motion or a single pose as an AMC file (see :func:`format_amc`), a chunk of frames at a time.

    The file is written to a hidden temporary file beside it and then renamed,
    so a failed write never leaves half a file (see :mod:`ik_viewer.files`).

    Raises:
        IKViewerError: When the file cannot be written.
    """
    write_chunks_atomic(path, iter_amc(skeleton, motion, first_frame))
