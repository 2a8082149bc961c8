"""Line reading shared by the ASF and AMC readers.

Files are read line by line with a bounded line length, so a huge file that
is not ASF/AMC fails on its first lines without being read into memory.
"""

from __future__ import annotations

import io
import itertools
import math
import os
import tempfile
from collections.abc import Iterator
from typing import BinaryIO

from .errors import ParseError, cannot_write

MAX_LINE_CHARS = 1 << 16
# Lines of comments and blanks allowed before the first keyword (ASF) or frame (AMC):
# past that a file is not ASF/AMC, and it fails without being read to the end.
MAX_PREAMBLE_LINES = 10_000
PathLike = str | os.PathLike[str]


def open_text_source(path: PathLike) -> BinaryIO:
    """Open a file for reading, turning OS errors into a ParseError at line 0."""
    try:
        return open(path, "rb")  # noqa: SIM115 - the caller closes it
    except OSError as e:
        raise ParseError(str(path), 0, f"cannot open file: {e.strerror or e}") from None


def iter_lines(f: BinaryIO, path: str) -> Iterator[tuple[int, str]]:
    """Yield ``(line_number, text)`` with line endings removed.

    Handles LF, CRLF and bare CR. Bytes that are not UTF-8 (in comments, for
    example) are replaced, never fatal. NUL bytes and over-long lines raise
    :class:`ParseError`, because no ASF or AMC file has them.
    """
    text = io.TextIOWrapper(f, encoding="utf-8", errors="replace", newline=None)
    for lineno in itertools.count(1):
        line = text.readline(MAX_LINE_CHARS + 1)
        if not line:
            return
        if len(line) > MAX_LINE_CHARS and not line.endswith("\n"):
            raise ParseError(path, lineno, f"line longer than {MAX_LINE_CHARS} characters; not an ASF/AMC text file")
        if "\0" in line:
            raise ParseError(path, lineno, "binary data (NUL byte); not an ASF/AMC text file")
        yield lineno, line.rstrip("\n")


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


def write_text_atomic(path: PathLike, text: str) -> None:
    """Write ``text`` (UTF-8, LF) to a temporary file beside ``path``, then rename it
    over ``path``: a failed write never leaves half a file.

    Raises:
        IKViewerError: When the file cannot be written.
    """
    target = os.fspath(path)
    suffix = os.path.splitext(target)[1] + ".tmp"
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(target)), suffix=suffix)
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, target)
        tmp = None
    except OSError as e:
        raise cannot_write(target, e) from None
    finally:
        if tmp is not None:
            os.unlink(tmp)
