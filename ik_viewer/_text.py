"""Line reading shared by the ASF and AMC readers.

Files are read line by line with a bounded line length, so a huge file that
is not ASF/AMC fails on its first lines without being read into memory.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from typing import BinaryIO

from .errors import ParseError

MAX_LINE_BYTES = 1 << 16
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
    lineno = 0
    while True:
        raw = f.readline(MAX_LINE_BYTES + 1)
        if not raw:
            return
        if len(raw) > MAX_LINE_BYTES and not raw.endswith(b"\n"):
            raise ParseError(path, lineno + 1, f"line longer than {MAX_LINE_BYTES} bytes; not an ASF/AMC text file")
        if b"\0" in raw:
            raise ParseError(path, lineno + 1, "binary data (NUL byte); not an ASF/AMC text file")
        text = raw.decode("utf-8", errors="replace").rstrip("\n")
        if text.endswith("\r"):
            text = text[:-1]
        for part in text.split("\r"):  # bare-CR line endings
            lineno += 1
            yield lineno, part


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
