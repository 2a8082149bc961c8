"""Line reading and number parsing shared by the ASF, AMC and BVH readers (private to ``formats``).

Files are read line by line with a bounded line length, so a huge file that
is not ASF/AMC fails on its first lines without being read into memory.
"""

from __future__ import annotations

import io
import itertools
import math
import re
from collections.abc import Iterator
from typing import BinaryIO

from ik_viewer.errors import ParseError

MAX_LINE_CHARS = 1 << 16
# Lines of comments and blanks allowed before the first keyword (ASF) or frame (AMC):
# past that a file is not ASF/AMC, and it fails without being read to the end.
MAX_PREAMBLE_LINES = 10_000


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


ASCII_WHITE = " \t\n\v\f\r\x1c\x1d\x1e\x1f"
WHITE = re.compile(r"[ \t\n\v\f\r\x1c-\x1f]+")  # ASCII white space: where str.split() splits ASCII text


def split_tokens(text: str) -> list[str]:
    """``text`` split at ASCII white space only (:data:`WHITE`), so that a no-break space (or
    another Unicode space) stays inside its token, as in a BVH, and a number glued to one is refused."""
    if text.isascii():
        return text.split()  # the same split, at C speed
    return [t for t in WHITE.split(text) if t]


def strip_ascii(text: str) -> str:
    """``text`` without the ASCII white space at its ends (a no-break space is kept)."""
    return text.strip(ASCII_WHITE)


def parse_float(token: str, path: str, line: int, what: str, allow_inf: bool = False) -> float:
    """The value of a decimal ``token`` or a ParseError saying what number was expected.

    A number is ASCII ``[+-]digits[.digits][(e|E)[+-]digits]``, as the BVH frame reader
    takes them (``bvh._numbers``). ``float()`` takes more, which no writer of our formats
    means as a number: ``1_000``, other scripts' digits (Arabic-Indic, full-width), and
    ``nan``. NaN is never accepted; infinities (``inf``, ``-inf``, any case) only with
    ``allow_inf`` (joint limits).
    """
    try:
        value = float(token)
    except ValueError:
        raise ParseError(path, line, f"expected a number for {what}, got {token!r}") from None
    # On ASCII text without '_', float() reads the decimals above, and inf, infinity and nan.
    if not token.isascii() or "_" in token:
        raise ParseError(path, line, f"expected a number in ASCII decimal digits for {what}, got {token!r}")
    if not math.isfinite(value) and not (allow_inf and math.isinf(value)):
        raise ParseError(path, line, f"expected a finite number for {what}, got {token!r}")
    return value
