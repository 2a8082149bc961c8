"""Reader for Biovision Hierarchy (BVH) files.

The hierarchy is read line by line (LF, CRLF, CR or a mix; bounded line
length; no NUL bytes), so a file that is not BVH fails on its first lines
without being read into memory. Only the frame lines are read whole, and
converted by the vectorised :func:`~ik_viewer.formats.bvh._numbers.parse_numbers`.
Every problem is a :class:`~ik_viewer.errors.ParseError` with its line.
"""

from __future__ import annotations

import io
import math
import os
import re
import warnings
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import ParseError, shown_path
from ik_viewer.files import PathLike, open_text_source
from ik_viewer.formats._text import MAX_PREAMBLE_LINES, parse_float, split_tokens
from ik_viewer.model.skeleton import MAX_MAGNITUDE, Motion, Skeleton, beyond_magnitude

from ._hierarchy import CHANNEL_TOKENS, EndSite, Joint, PositionRuleWarning, Vec3, tree_pose
from ._numbers import PAD, line_breaks, parse_numbers, token_at

MAX_LINE_CHARS = 1 << 16
READ_BYTES = 1 << 16
FRAME_BLOCK_BYTES = 1 << 20  # the frame lines are read and checked in blocks of this size
_BREAK = re.compile(rb"\r\n?|\n")
_FRAMES = re.compile(r"frames\s*:?\s*(\S*)", re.IGNORECASE)
_FRAME_TIME = re.compile(r"frame\s*time\s*:?\s*(\S*)", re.IGNORECASE)
_KEYWORDS = {"HIERARCHY", "ROOT", "JOINT", "OFFSET", "CHANNELS", "END", "ENDSITE", "MOTION"}
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_CHANNEL_LIST = "Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation"


class MultipleRootsWarning(UserWarning):
    """A BVH file with several ROOTs (several figures): only the first is loaded."""


class _Source:
    """Numbered text lines of a binary file, and then the rest of it as bytes."""

    def __init__(self, f: BinaryIO, path: str) -> None:
        self.f, self.path = f, path
        self.buf = b""
        self.pos = 0
        self.eof = False
        self.line = 0

    def _more(self) -> bool:
        if self.eof:
            return False
        chunk = self.f.read(READ_BYTES)
        if not chunk:
            self.eof = True
            return False
        self.buf = self.buf[self.pos :] + chunk
        self.pos = 0
        return True

    def readline(self) -> str | None:
        """The next line without its ending, or None at the end of the file."""
        while True:
            m = _BREAK.search(self.buf, self.pos)
            if m is not None and (m.end() < len(self.buf) or m.group() != b"\r" or self.eof):
                raw, self.pos = self.buf[self.pos : m.start()], m.end()
                break
            if len(self.buf) - self.pos > MAX_LINE_CHARS:
                raise ParseError(
                    self.path, self.line + 1, f"line longer than {MAX_LINE_CHARS} characters; not BVH text"
                )
            if not self._more():
                if self.pos >= len(self.buf):
                    return None
                raw, self.pos = self.buf[self.pos :], len(self.buf)
                break
        self.line += 1
        if len(raw) > MAX_LINE_CHARS:
            raise ParseError(self.path, self.line, f"line longer than {MAX_LINE_CHARS} characters; not BVH text")
        if b"\0" in raw:
            raise ParseError(self.path, self.line, "binary data (NUL byte); not a BVH text file")
        return raw.decode("utf-8", errors="replace")

    def rest(self, pad: int) -> _Rest:
        """Everything after the last line read: the frame lines, to be read in blocks."""
        return _Rest(self, pad)


class _LongLine(Exception):
    """A frame line longer than any frame line of the hierarchy could be."""


class _Rest:
    """The bytes after the last line of a :class:`_Source`, in blocks of whole lines.

    Each block is about FRAME_BLOCK_BYTES, between ``pad`` spaces on each side
    (as :func:`~ik_viewer.formats.bvh._numbers.parse_numbers` reads it), so the frame
    lines are checked as they are read and a bad line fails without the rest
    of the file being read.
    """

    def __init__(self, src: _Source, pad: int) -> None:
        self.src, self.pad = src, pad

    def size(self) -> int:
        """The bytes left (those buffered and the rest of the file), or -1 when unknown."""
        try:
            left = os.fstat(self.src.f.fileno()).st_size - self.src.f.tell()
        except (OSError, AttributeError, ValueError):
            return -1
        return len(self.src.buf) - self.src.pos + max(left, 0)

    def blocks(self, max_line: int) -> Iterator[NDArray[np.uint8]]:
        """Padded blocks, each ending at a line break (the last: at the end of the file).

        Raises:
            _LongLine: More than ``max_line`` bytes without a line break.
        """
        src = self.src
        carry = src.buf[src.pos :]
        src.buf, src.pos = b"", 0
        while True:
            chunk = b"" if src.eof else src.f.read(FRAME_BLOCK_BYTES)
            data = carry + chunk
            if not chunk:
                src.eof = True
                if data:
                    yield self._padded(data)
                return
            cut = max(data.rfind(b"\n"), data.rfind(b"\r", 0, len(data) - 1)) + 1  # a CR last may start a CRLF
            if not cut:
                if len(data) > max_line:
                    raise _LongLine
                carry = data
                continue
            carry = data[cut:]
            yield self._padded(data[:cut])

    def _padded(self, data: bytes) -> NDArray[np.uint8]:
        out = np.full(len(data) + 2 * self.pad, 32, dtype=np.uint8)
        out[self.pad : self.pad + len(data)] = np.frombuffer(data, dtype=np.uint8)
        return out


class _Tokens:
    """White-space separated tokens with their lines; braces are tokens of their own."""

    def __init__(self, src: _Source) -> None:
        self.src = src
        self.items: deque[tuple[int, str]] = deque()
        self.blank_run = 0

    def _fill(self) -> bool:
        while not self.items:
            text = self.src.readline()
            if text is None:
                return False
            if self.src.line == 1:
                text = text.lstrip("\ufeff")
            toks = split_tokens(text.replace("{", " { ").replace("}", " } "))
            self.blank_run = 0 if toks else self.blank_run + 1
            if self.blank_run > MAX_PREAMBLE_LINES:
                raise ParseError(
                    self.src.path, self.src.line, f"more than {MAX_PREAMBLE_LINES} blank lines; not a BVH file"
                )
            self.items.extend((self.src.line, t) for t in toks)
        return True

    def peek(self) -> tuple[int, str] | None:
        return self.items[0] if self._fill() else None

    def take(self, expected: str) -> tuple[int, str]:
        if not self._fill():
            raise ParseError(self.src.path, max(self.src.line, 1), f"unexpected end of file; expected {expected}")
        return self.items.popleft()

    def rest_of_line(self) -> list[str]:
        """The tokens left on the line of the last token taken (never reads another line)."""
        out = [t for _, t in self.items]
        self.items.clear()
        return out


class _Reader:
    def __init__(self, path: str, tokens: _Tokens) -> None:
        self.path = path
        self.tok = tokens

    def error(self, line: int, message: str) -> ParseError:
        return ParseError(self.path, line, message)

    def numbers(self, n: int, line: int, what: str) -> Vec3:
        out = []
        for _ in range(n):
            at, t = self.tok.take(f"{n} numbers after {what}")
            if t in ("{", "}") or t.upper() in _KEYWORDS:
                raise self.error(at, f"expected {n} numbers after {what}, got {t!r}")
            value = parse_float(t, self.path, at, what)
            if abs(value) > MAX_MAGNITUDE:
                raise self.error(at, beyond_magnitude(what, t))
            out.append(value)
        return (out[0], out[1], out[2])

    def hierarchy(self) -> list[Joint]:
        if self.tok.peek() is None:
            raise self.error(1, "empty file; expected a BVH file starting with HIERARCHY")
        line, t = self.tok.take("HIERARCHY")
        if t.upper() != "HIERARCHY":
            raise self.error(line, f"expected HIERARCHY at the start of a BVH file, got {t[:40]!r}")
        roots: list[Joint] = []
        while True:
            item = self.tok.peek()
            if item is None:
                what = "MOTION" if roots else "ROOT"
                raise self.error(
                    max(self.tok.src.line, 1), f"unexpected end of file; expected {what} (no MOTION section)"
                )
            line, t = self.tok.take("ROOT or MOTION")
            key = t.upper()
            if key == "ROOT":
                roots.append(self.joint(line, "ROOT"))
            elif key == "MOTION":
                if not roots:
                    raise self.error(line, "MOTION before any ROOT; expected ROOT name { ... }")
                extra = self.tok.rest_of_line()
                if extra:
                    raise self.error(line, f"unexpected {extra[0][:40]!r} after MOTION; expected 'Frames: N' next")
                return roots
            elif t == "}":
                raise self.error(line, "unbalanced braces: this '}' closes no joint")
            else:
                raise self.error(line, f"expected ROOT or MOTION, got {t[:40]!r}")

    def open_joint(self, line: int, keyword: str) -> tuple[Joint, int]:
        parts = []
        while (item := self.tok.peek()) is not None and item[0] == line and item[1] not in ("{", "}"):
            parts.append(self.tok.take("a joint name")[1])
        if not parts:
            raise self.error(line, f"expected a joint name after {keyword}")
        name = " ".join(parts)
        at, t = self.tok.take(f"'{{' after {keyword} {name}")
        if t != "{":
            raise self.error(at, f"expected '{{' after {keyword} {name}, got {t[:40]!r}")
        return Joint(name=name, line=line), at

    def joint(self, line: int, keyword: str) -> Joint:
        """A ROOT or JOINT block and everything in it (iteratively: any depth)."""
        root, brace = self.open_joint(line, keyword)
        # (joint, its keyword, line of its '{', whether OFFSET was seen, whether CHANNELS was)
        stack: list[tuple[Joint, str, int, list[bool]]] = [(root, keyword, brace, [False, False])]
        while stack:
            j, kw, brace, seen = stack[-1]
            if self.tok.peek() is None:
                raise self.error(
                    self.tok.src.line,
                    f"unbalanced braces: the '{{' of {kw} {j.name} (line {brace}) is never closed (file truncated?)",
                )
            at, t = self.tok.take("'}'")
            key = t.upper()
            if t == "}":
                if not seen[0]:
                    raise self.error(j.line, f"{kw} {j.name} has no OFFSET")
                stack.pop()
            elif key == "OFFSET":
                if seen[0]:
                    raise self.error(at, f"second OFFSET in {kw} {j.name}")
                j.offset, seen[0] = self.numbers(3, at, "OFFSET"), True
            elif key == "CHANNELS":
                if seen[1]:
                    raise self.error(at, f"second CHANNELS in {kw} {j.name}")
                j.channels, seen[1] = self.channels(at), True
            elif key == "JOINT":
                child, child_brace = self.open_joint(at, "JOINT")
                j.children.append(child)
                stack.append((child, "JOINT", child_brace, [False, False]))
            elif key in ("END", "ENDSITE"):
                j.children.append(self.end_site(at, key))
            elif key in ("ROOT", "MOTION", "HIERARCHY"):
                raise self.error(
                    at, f"unbalanced braces: {t} inside {kw} {j.name}, whose '{{' at line {brace} is not closed"
                )
            else:
                raise self.error(
                    at, f"unexpected {t[:40]!r} in {kw} {j.name}; expected OFFSET, CHANNELS, JOINT, End Site or '}}'"
                )
        return root

    def channels(self, line: int) -> tuple[str, ...]:
        at, count = self.tok.take("a channel count after CHANNELS")
        if not (count.isascii() and count.isdigit()):
            raise self.error(at, f"expected a channel count after CHANNELS, got {count[:40]!r}")
        names: list[str] = []
        while (item := self.tok.peek()) is not None and item[1].lower() in CHANNEL_TOKENS:
            names.append(self.tok.take("a channel name")[1])
        n = int(count) if len(count) < 4 else 10**4
        if len(names) != n:
            item = self.tok.peek()
            if item is not None and item[0] == line and item[1] not in ("{", "}") and item[1].upper() not in _KEYWORDS:
                raise self.error(item[0], f"unknown channel name {item[1][:40]!r}; expected {_CHANNEL_LIST}")
            raise self.error(line, f"CHANNELS says {count} but {len(names)} channel names follow")
        tokens = tuple(CHANNEL_TOKENS[c.lower()] for c in names)
        for i, c in enumerate(tokens):
            if c in tokens[:i]:
                raise self.error(line, f"channel {names[i]} listed twice")
        return tokens

    def end_site(self, line: int, key: str) -> EndSite:
        if key == "END":
            item = self.tok.peek()
            if item is not None and item[1].upper() == "SITE":
                self.tok.take("Site")
        at, t = self.tok.take("'{' after End Site")
        if t != "{":
            raise self.error(at, f"expected '{{' after End Site, got {t[:40]!r}")
        at, t = self.tok.take("OFFSET in End Site")
        if t.upper() != "OFFSET":
            raise self.error(at, f"expected OFFSET in End Site (an End Site has no channels or joints), got {t[:40]!r}")
        offset = self.numbers(3, at, "OFFSET")
        at, t = self.tok.take("'}' closing End Site")
        if t != "}":
            raise self.error(at, f"expected '}}' closing the End Site of line {line}, got {t[:40]!r}")
        return EndSite(offset, line)

    def header_line(self, pattern: re.Pattern[str], what: str) -> tuple[int, str]:
        line, first = self.tok.take(what)
        text = " ".join([first] + self.tok.rest_of_line())
        m = pattern.fullmatch(text)
        if m is None or not m.group(1):
            raise self.error(line, f"expected {what}, got {text[:60]!r}")
        return line, m.group(1)

    def motion_header(self) -> tuple[int, float]:
        line, count = self.header_line(_FRAMES, "'Frames: N'")
        if not (count.isascii() and count.isdigit()) or len(count) > 12:
            raise self.error(line, f"expected a whole number of frames after 'Frames:', got {count[:40]!r}")
        line, text = self.header_line(_FRAME_TIME, "'Frame Time: seconds'")
        try:
            frame_time = float(text)
        except ValueError:
            raise self.error(line, f"expected a number of seconds after 'Frame Time:', got {text[:40]!r}") from None
        if not (math.isfinite(frame_time) and frame_time > 0):
            raise self.error(line, f"Frame Time must be a number of seconds > 0, got {text[:40]!r}")
        return int(count), frame_time


def _check_names(path: str, root: Joint) -> None:
    seen: dict[str, Joint] = {}
    for j in root.walk():
        first = seen.setdefault(j.name.lower(), j)
        if first is not j:
            raise ParseError(path, j.line, f"duplicate joint name {j.name!r} (first at line {first.line})")


def _frame_values(path: str, rest: _Rest, first_line: int, n_frames: int, n_values: int) -> NDArray[np.float64]:
    """``(n_frames, n_values)`` from the frame lines, read and checked a block at a time; a problem names its line.

    The array is sized by ``Frames:``, but never larger than the bytes left
    could fill (a value takes at least two), so a false ``Frames:`` costs nothing.
    """
    left = rest.size()
    rows = n_frames if n_values == 0 or left < 0 else min(n_frames, left // (2 * n_values - 1) + 1)
    values = np.empty((rows, n_values))
    got = 0  # frame lines read so far
    line0 = first_line  # the file's line number of the block's first line
    last_byte = 10
    # A frame line holds at most n_values tokens of at most a few hundred bytes each.
    max_line = max(MAX_LINE_CHARS, 512 * n_values)
    blocks = rest.blocks(max_line)
    while True:
        try:
            b = next(blocks, None)
        except _LongLine:
            raise ParseError(
                path, line0, f"frame line longer than {max_line} bytes; expected {n_values} values"
            ) from None
        if b is None:
            break
        if not b.all():
            nul = int(np.flatnonzero(b == 0)[0])
            line = line0 + int(np.searchsorted(line_breaks(b), nul))
            raise ParseError(path, line, "binary data (NUL byte); not a BVH text file")
        nums = parse_numbers(b)
        lines = np.flatnonzero(nums.per_line)
        filled = nums.per_line[lines]
        problems: list[tuple[int, str]] = []
        if nums.bad.size:
            line, token = token_at(b, nums, int(nums.bad[0]))
            kind = "a finite number" if _NUMBER.fullmatch(token) else "a number"
            problems.append((line, f"expected {kind} in frame line, got {token[:40]!r}"))
        big = np.flatnonzero(np.abs(nums.values) > MAX_MAGNITUDE)  # (NaN, a bad token's value, compares False)
        if big.size:
            line, token = token_at(b, nums, int(big[0]))
            problems.append((line, beyond_magnitude("frame value", token[:40])))
        wrong = np.flatnonzero(filled != n_values)
        if wrong.size:
            k = int(wrong[0])
            message = f"frame {got + k + 1} has {int(filled[k])} values; expected {n_values}"
            message += " (one per channel of the hierarchy)"
            problems.append((int(lines[k]), message))
        if got + filled.size > n_frames:
            problems.append((int(lines[n_frames - got]), f"'Frames: {n_frames}' but here is frame line {n_frames + 1}"))
        if problems:
            line, message = min(problems)
            raise ParseError(path, line0 + line, message)
        if n_values and filled.size:
            values[got : got + filled.size] = nums.values[: filled.size * n_values].reshape(-1, n_values)
        got += filled.size
        line0 += nums.breaks.size
        last_byte = int(b[-rest.pad - 1])
    if got == n_frames or n_values == 0:
        return values  # (no channels: the frame lines are blank)
    # Too few lines: name the file's last line (a final line break ends it, it starts none).
    last = line0 - 1 + (0 if last_byte in (10, 13) else 1)
    raise ParseError(path, last, f"'Frames: {n_frames}' but the file has {got} frame lines")


def frame_time_line(path: PathLike, frame_time: float) -> int | None:
    """The line of ``path``'s ``Frame Time``, if it reads as ``frame_time`` (for a message that
    blames it; the hierarchy is read again, line by line), else None."""
    try:
        with open_text_source(path) as f:
            text = io.TextIOWrapper(f, encoding="utf-8", errors="replace", newline=None)
            for number, line in enumerate(text, 1):
                m = _FRAME_TIME.fullmatch(" ".join(split_tokens(line)))
                if m is not None:
                    try:
                        return number if float(m.group(1)) == frame_time else None
                    except ValueError:
                        return None
    except (ParseError, OSError):
        pass
    return None


def load_bvh(path: PathLike) -> tuple[Skeleton, Motion]:
    """Read a BVH file.

    Args:
        path: The ``.bvh`` file.

    Returns:
        ``(skeleton, motion)``. The skeleton follows the mapping of
        :func:`~ik_viewer.formats.bvh._hierarchy.skeleton_from_joint` (a bone per joint,
        zero-DOF helper bones at branches, names as written); the motion's
        rotations are radians, its frames are numbered 1 to N in file order, and
        ``motion.frame_time`` is the ``Frame Time`` as written.

    Position channels replace OFFSET's components, as Blender reads them, unless the
    file was plainly written by the additive rule (see :func:`position_rule`). The
    motion's translation values are moves from the rest position (the channel minus
    OFFSET), as an ASF bone's ``tx ty tz`` are, so FK and IK work unchanged.

    Warns:
        MultipleRootsWarning: The file has several ROOTs; the first is loaded.
        PositionRuleWarning: The two position rules would place a joint differently;
            the message names the one chosen.

    Raises:
        ParseError: On any malformed input, naming the file and the line.
    """
    p = str(path)
    with open_text_source(path) as f:
        src = _Source(f, p)
        reader = _Reader(p, _Tokens(src))
        roots = reader.hierarchy()
        n_frames, frame_time = reader.motion_header()
        _check_names(p, roots[0])
        first_line = src.line + 1
        n_values = sum(len(j.channels) for r in roots for j in r.walk())
        values = _frame_values(p, src.rest(PAD), first_line, n_frames, n_values)
    if len(roots) > 1:
        warnings.warn(
            f"{shown_path(p)}: {len(roots)} ROOTs ({', '.join(r.name for r in roots)}); "
            f"loaded only the first, {roots[0].name}",
            MultipleRootsWarning,
            stacklevel=2,
        )
    skel, pose, why = tree_pose(roots[0], values, name=Path(p).stem, path=p)
    if why is not None:
        warnings.warn(f"{shown_path(p)}: {why}", PositionRuleWarning, stacklevel=2)
    return skel, Motion(pose, np.arange(1, n_frames + 1), frame_time=frame_time)
