"""Line reading shared by the ASF and AMC readers.

Files are read line by line with a bounded line length, so a huge file that
is not ASF/AMC fails on its first lines without being read into memory.
"""

from __future__ import annotations

import io
import itertools
import math
import os
from collections.abc import Iterator
from typing import BinaryIO

from ik_viewer.errors import ParseError

from ._files import PathLike, not_regular, write_text_atomic

__all__ = ["PathLike", "write_text_atomic"]  # re-exported: every writer's one helper is _files'

MAX_LINE_CHARS = 1 << 16
# Lines of comments and blanks allowed before the first keyword (ASF) or frame (AMC):
# past that a file is not ASF/AMC, and it fails without being read to the end.
MAX_PREAMBLE_LINES = 10_000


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


def iter_lines(f: BinaryIO, path: str) -> Iterator[tuple[int, str]]:
    """Yield ``(line_number, text)`` with line endings removed.

    Handles LF, CRLF and bare CR, and a UTF-8 byte order mark at the start. Bytes that are not UTF-8 (in comments, for
    example) are replaced, never fatal. NUL bytes and over-long lines raise
    :class:`ParseError`, because no ASF or AMC file has them.
    """
    text = io.TextIOWrapper(f, encoding="utf-8-sig", errors="replace", newline=None)
    try:
        for lineno in itertools.count(1):
            line = text.readline(MAX_LINE_CHARS + 1)
            if not line:
                return
            if len(line) > MAX_LINE_CHARS and not line.endswith("\n"):
                raise ParseError(
                    path, lineno, f"line longer than {MAX_LINE_CHARS} characters; not an ASF/AMC text file"
                )
            if "\0" in line:
                raise ParseError(path, lineno, "binary data (NUL byte); not an ASF/AMC text file")
            yield lineno, line.rstrip("\n")
    finally:
        if not f.closed:
            text.detach()  # the caller owns and closes ``f``; the wrapper must not (nor warn that it did not)


def parse_float(token: str, path: str, line: int, what: str, allow_inf: bool = False) -> float:
    """``float(token)`` or a ParseError saying what number was expected.

    NaN is never accepted; infinities only with ``allow_inf`` (joint limits).
    """
    try:
        value = float(token)
    except ValueError:
        raise ParseError(path, line, f"expected a number for {what}, got {token!r}") from None
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise ParseError(path, line, f"expected a finite number for {what}, got {token!r}")
    return value
