"""A vectorised reader of white-space separated decimal numbers (BVH frame lines).

:func:`parse_numbers` gives, for every token it accepts, the same float as
Python's ``float(token)``, without a Python-level loop over the tokens. A token
must be ``[+-]digits[.digits][(e|E)[+-]digits]``, with digits on at least one
side of the point. It also counts the tokens of every line, which is what a
BVH reader checks; where a token is, and its text, are found again only for an
error message (:func:`token_at`).

The bytes go through in pieces of CHUNK_BYTES, so that every array of a piece
stays in the processor's cache and no large temporary array is allocated. Two
paths, both exact:

* **Plain decimals** (``-25.4911``: a sign, at most 6 digits after the point,
  13 in all), the shape of nearly every BVH value. The last 7 bytes of each
  token and the white space after it are read as one little-endian 64-bit
  word (and the 8 bytes before, for longer tokens); the point is taken out and
  each word becomes its 8-digit integer in a few multiplications (the SWAR
  method of Lemire's "Quickly parsing eight digits"). That integer is exact
  (below 2**53), and over a power of ten it is one correctly rounded division:
  the same rounding as ``float``.
* **Everything else** (exponents, more digits, invalid tokens): each token
  becomes a column of a ``(width, n)`` byte matrix, checked and accumulated row
  by row; ``M * 10**E`` or ``M / 10**-E`` for ``|E| <= 22`` (exact powers of
  ten), and ``float`` one token at a time beyond that (17-digit values).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

CHUNK_BYTES = 1 << 16  # bytes per piece: the arrays of a piece stay in cache
MAX_WIDTH = 24  # the matrix path takes tokens up to this length; longer ones go one by one
_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_POW10 = np.array([10.0**k for k in range(23)])  # exact
_U = np.uint64
_LOW7 = _U(0x7F7F7F7F7F7F7F7F)
_ZEROS = _U(0x3030303030303030)
# _KEEP_HIGH[k] keeps the k bytes of a word that come last in memory (little-endian: the high ones).
_KEEP_HIGH = np.array([(~((1 << (8 * (8 - k))) - 1)) & (2**64 - 1) for k in range(9)], dtype=np.uint64)
# _KEEP_LAST7[k] keeps bytes 7-k..6 of a word: a token's last k bytes before the white space.
_KEEP_LAST7 = np.array([(((1 << (8 * k)) - 1) << (8 * (7 - k))) for k in range(8)], dtype=np.uint64)
_POW256 = np.array([1 << (8 * j) for j in range(8)], dtype=np.uint64)
# 10 ** (8 - j) for a point at byte j (the digits read as M·10**(8 - j - n_decimals)).
_DIVISOR = np.array([10.0 ** (8 - j) for j in range(8)])


@dataclass(frozen=True)
class Numbers:
    """The tokens of a block of text.

    Attributes:
        values: ``(n_tokens,)`` the value of each token, in order.
        bad: Indices of the tokens that are not finite decimal numbers, in order.
        per_line: ``(n_lines,)`` the number of tokens on each line.
        breaks: ``(n_lines - 1,)`` the position of each line break (LF, CR or CRLF: its last byte).
    """

    values: NDArray[np.float64]
    bad: NDArray[np.intp]
    per_line: NDArray[np.intp]
    breaks: NDArray[np.intp]


PAD = 32  # white space the buffer must start and end with (at least MAX_WIDTH bytes)


def padded(data: bytes) -> NDArray[np.uint8]:
    """``data`` between PAD spaces on each side, as the byte array :func:`parse_numbers` reads."""
    out = np.full(len(data) + 2 * PAD, 32, dtype=np.uint8)
    out[PAD : PAD + len(data)] = np.frombuffer(data, dtype=np.uint8)
    return out


def line_breaks(b: NDArray[np.uint8], offset: int = 0, has_cr: bool = True) -> NDArray[np.intp]:
    """Positions (plus ``offset``) of the line breaks of bytes: every LF, and every CR not followed by LF.

    A CR as the last byte counts as a break (the caller's pieces end in white space, so a
    CR there is followed by the next piece, which this cannot see: see :func:`parse_numbers`).
    ``has_cr=False``: the caller knows there is no CR.
    """
    breaks = np.flatnonzero(b == 10)
    if not has_cr:
        return breaks + offset if offset else breaks
    cr = np.flatnonzero(b == 13)
    if cr.size:
        follows = cr + 1
        lone = cr[(follows >= b.size) | (b[np.minimum(follows, b.size - 1)] != 10)]
        if lone.size:
            breaks = np.union1d(breaks, lone)
    return breaks + offset if offset else breaks


def parse_numbers(b: NDArray[np.uint8]) -> Numbers:
    """Split the bytes ``b`` at white space (every byte up to 32) and convert every token.

    Args:
        b: ``(n,)`` uint8, starting and ending with at least PAD bytes of white
            space (see :func:`padded`).
    """
    if b.size < 2 * PAD or (b[:PAD] > 32).any() or (b[-PAD:] > 32).any():
        raise ValueError(f"parse_numbers needs {PAD} bytes of white space at each end")
    b = np.ascontiguousarray(b)
    words = np.ndarray((b.size - 7,), dtype="<u8", buffer=b, strides=(1,))  # words[i]: bytes i..i+7
    values = np.empty(b.size // 2 + 1)  # at most one token in two bytes; pages are touched as filled
    n = 0
    bad: list[NDArray[np.intp]] = []
    breaks: list[NDArray[np.intp]] = []
    before: list[NDArray[np.intp]] = []  # for each line break, the number of tokens before it
    lo, end = PAD - 1, b.size - PAD  # b[lo] is white space, and so is b[end]
    has_cr = bool((b == 13).any())
    while lo < end:
        hi = _next_space(b, min(lo + CHUNK_BYTES, end))
        if b[hi] == 13 and b[hi + 1] == 10:  # keep a CRLF in one piece
            hi += 1
        piece = b[lo + 1 : hi + 1]
        m = piece > 32
        edges = np.flatnonzero(m[1:] != m[:-1])
        edges += lo + 2
        if m[0]:  # a token right at the piece's start (b[lo] is white space)
            edges = np.concatenate([[lo + 1], edges])
        starts, ends = edges[0::2], edges[1::2]
        k = starts.size
        if k:
            out = values[n : n + k]
            others = _plain_block(b, words, starts, ends, out)
            if others.size:
                general = _general(b, starts[others], ends[others])
                out[others] = general
                bad.append(others[np.isnan(general)] + n)
        here = line_breaks(piece, lo + 1, has_cr)
        breaks.append(here)
        before.append(np.searchsorted(starts, here) + n)
        n += k
        lo = hi
    counts = np.concatenate([[0], *before, [n]])
    return Numbers(
        values=values[:n],
        bad=np.concatenate(bad) if bad else np.zeros(0, dtype=np.intp),
        per_line=np.diff(counts),
        breaks=np.concatenate(breaks) if breaks else np.zeros(0, dtype=np.intp),
    )


def _next_space(b: NDArray[np.uint8], i: int) -> int:
    """The first position at or after ``i`` holding white space (the buffer ends with some)."""
    width = 64
    while True:
        found = np.flatnonzero(b[i : i + width] <= 32)
        if found.size:
            return i + int(found[0])
        i, width = i + width, width * 2


def token_at(b: NDArray[np.uint8], numbers: Numbers, index: int) -> tuple[int, str]:
    """The 0-based line and the text of token ``index`` (for error messages)."""
    lines_before = np.cumsum(numbers.per_line)
    line = int(np.searchsorted(lines_before, index, side="right"))
    first = int(lines_before[line - 1]) if line else 0
    lo = int(numbers.breaks[line - 1]) + 1 if line else 0
    hi = int(numbers.breaks[line]) if line < numbers.breaks.size else b.size
    text = b[lo:hi].tobytes().split()[index - first]
    return line, text.decode("utf-8", errors="replace")


def _parse8(x: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """The 8-digit integer of 8 ASCII digits in a little-endian word (first byte most significant)."""
    x = (x & _U(0x0F0F0F0F0F0F0F0F)) * _U(2561) >> _U(8)
    x = (x & _U(0x00FF00FF00FF00FF)) * _U(6553601) >> _U(16)
    return (x & _U(0x0000FFFF0000FFFF)) * _U(42949672960001) >> _U(32)


def _first_marked_byte(points: NDArray[np.uint64]) -> NDArray[np.intp]:
    """The byte whose high bit is set in each word (0..7), or 8 for none; for words with at most one."""
    if hasattr(np, "bitwise_count"):  # numpy >= 2: popcount of the bits below the first mark
        return (np.bitwise_count(points - _U(1)) >> 3).astype(np.intp)
    lowest = (points & (_U(0) - points)).astype(np.float64)  # that bit alone: a power of two, exact
    return np.where(points == 0, 8, (np.frexp(lowest)[1] - 1) >> 3).astype(np.intp)


def _all_digits(x: NDArray[np.uint64]) -> NDArray[np.bool_]:
    """Whether all 8 bytes of each word are ASCII digits."""
    high = _U(0xF0F0F0F0F0F0F0F0)
    return ((x & high) | (((x + _U(0x0606060606060606)) & high) >> _U(4))) == _U(0x3333333333333333)


def _plain_block(
    b: NDArray[np.uint8],
    words: NDArray[np.uint64],
    starts: NDArray[np.intp],
    ends: NDArray[np.intp],
    out: NDArray[np.float64],
) -> NDArray[np.intp]:
    """Fill ``out`` for the plain-decimal tokens of one block; return the indices (in the
    block) of the other tokens, whose ``out`` entries are left to the caller.

    ``last`` is the word of a token's last 7 bytes and the white space after it.
    The sign, the bytes before the token and that white space become '0'; a
    point among the 7 bytes is taken out (the bytes after it move down one
    place, so a token without one has its "point" in the white space). The digits
    then read as ``M·10`` or ``M·100`` in one word (and the word before, for
    tokens over 7 digits), and the value is that over ``10**(8 - j)``, j the
    point's byte: one correctly rounded division. Every byte left must be a
    digit, so no other token is plain. Files mostly write every number with the
    same decimals: the tokens whose point is where the block's first point is
    take one j for all; the others are done token by token.
    """
    lengths = ends - starts
    first = b[starts]
    minus = first == 45
    n_chars = lengths - (minus | (first == 43))  # digits and the point
    low = ((words[ends - 7] ^ _ZEROS) & _KEEP_LAST7[np.minimum(n_chars, 7)]) ^ _ZEROS
    x = low ^ _U(0x2E2E2E2E2E2E2E2E)
    points = ~(((x & _LOW7) + _LOW7) | x | _LOW7)  # the high bit of every '.'
    high = None
    if n_chars.max() > 7:
        k_high = np.clip(n_chars - 7, 0, 8)  # the token's bytes in the word before
        high = ((words[ends - 15] ^ _ZEROS) & _KEEP_HIGH[k_high]) ^ _ZEROS
    common = points[int(np.argmax(points != 0))]  # the first token with a point (0 if none has one)
    if common and common & (common - _U(1)):  # two points in the block's first token with one
        common = _U(0)
    same = points == common
    if same.all():
        j = 7 if not common else int(_first_marked_byte(np.array([common]))[0])
        return np.flatnonzero(~_finish(low, high, j, minus, n_chars, out))
    plain = np.zeros(starts.size, dtype=bool)
    for subset, scalar in ((np.flatnonzero(same), True), (np.flatnonzero(~same), False)):
        if not subset.size:
            continue
        if scalar:
            j_: int | NDArray[np.intp] = 7 if not common else int(_first_marked_byte(np.array([common]))[0])
        else:
            p = points[subset]
            j_ = np.minimum(_first_marked_byte(p), 7)  # 7: no point, the white space after the token
        sub_out = np.empty(subset.size)
        ok = _finish(low[subset], None if high is None else high[subset], j_, minus[subset], n_chars[subset], sub_out)
        if not scalar:
            ok &= (p & (p - _U(1))) == 0
        out[subset] = sub_out
        plain[subset] = ok
    return np.flatnonzero(~plain)


def _finish(
    low: NDArray[np.uint64],
    high: NDArray[np.uint64] | None,
    j: int | NDArray[np.intp],
    minus: NDArray[np.bool_],
    n_chars: NDArray[np.intp],
    out: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Take out the point at byte ``j`` (one for all, or per token), read the digits into
    ``out``; return which tokens are plain."""
    if isinstance(j, int):
        below: NDArray[np.uint64] | np.uint64 = _U((1 << (8 * j)) - 1)
        has_point: int | NDArray[np.bool_] = int(j < 7)
        divisor: float | NDArray[np.float64] = 10.0 ** (8 - j)
    else:
        below = _POW256[j] - _U(1)
        has_point = j < 7
        divisor = _DIVISOR[j]
    low = (low & below) | ((low >> _U(8)) & ~below) | _U(0x30 << 56)
    plain = _all_digits(low)
    if not (isinstance(j, int) and j < 6):  # a point before byte 6 has a digit after it
        plain &= n_chars > has_point  # "-", "." and "-." are no numbers
    M = _parse8(low)
    if high is not None:
        plain &= _all_digits(high) & (n_chars - has_point <= 13)  # M·100 stays below 2**53
        M += _parse8(high) * _U(10**8)
    np.divide(M.astype(np.float64), divisor, out=out)
    out.view(np.uint64)[...] |= minus.astype(np.uint64) << _U(63)  # the sign bit: "-0" gives -0.0, as float()
    return plain


def _general(b: NDArray[np.uint8], starts: NDArray[np.intp], ends: NDArray[np.intp]) -> NDArray[np.float64]:
    """The values of the tokens ``starts``/``ends``, NaN for each that is not a finite decimal number."""
    lengths = ends - starts
    short = np.flatnonzero(lengths <= MAX_WIDTH)
    values = np.full(starts.size, np.nan)
    valid = np.zeros(starts.size, dtype=bool)
    if short.size:
        values[short], valid[short] = _matrix(b, starts[short], lengths[short])
    checked = np.flatnonzero(valid & np.isnan(values))  # valid, beyond the exact fast path
    for i in checked.tolist():
        values[i] = float(b[starts[i] : ends[i]].tobytes())
    for i in np.flatnonzero(lengths > MAX_WIDTH).tolist():
        token = b[starts[i] : ends[i]].tobytes()
        if _NUMBER.fullmatch(token):
            values[i], valid[i] = float(token), True
    valid &= np.isfinite(values)
    return np.where(valid, values, np.nan)


def _matrix(
    b: NDArray[np.uint8], starts: NDArray[np.intp], lengths: NDArray[np.intp]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Values and validity of tokens of at most MAX_WIDTH bytes, as a byte matrix.

    A valid token whose value needs more than ``M * 10**E`` with exact operands
    is valid with a NaN value, for the caller to convert with ``float``.
    """
    width = int(lengths.max())
    T = np.ascontiguousarray(sliding_window_view(b, width)[starts].T)  # (width, n); b ends with PAD spaces
    row = np.arange(width)[:, None]
    T[row >= lengths] = 32  # bytes past a token's end become padding
    digit = T - np.uint8(48)
    is_digit = digit < 10
    is_dot = T == 46
    is_e = (T | 32) == 101
    is_sign = (T == 43) | (T == 45)
    has_e = is_e.any(axis=0)
    has_dot = is_dot.any(axis=0)
    e_pos = np.where(has_e, is_e.argmax(axis=0), lengths)
    dot_pos = np.where(has_dot, is_dot.argmax(axis=0), e_pos)
    mantissa = is_digit & (row < e_pos)
    exponent = is_digit & (row > e_pos)
    n_mantissa = mantissa.sum(axis=0)
    n_exponent = exponent.sum(axis=0)
    stray = ~(is_digit | is_dot | is_e | is_sign | (T == 32)) | (is_sign & (row != 0) & (row != e_pos + 1))
    ok = ~stray.any(axis=0)
    ok &= (is_dot.sum(axis=0) <= 1) & (is_e.sum(axis=0) <= 1) & (dot_pos <= e_pos) & (n_mantissa >= 1)
    ok &= ~has_e | (n_exponent >= 1)
    M = np.zeros(T.shape[1])  # Horner over rows, exact below 2**53
    e_value = np.zeros(T.shape[1], dtype=np.int64)
    for r in range(width):
        M = np.where(mantissa[r], M * 10.0 + digit[r], M)
        e_value = np.where(exponent[r] & (e_value < 10**6), e_value * 10 + digit[r], e_value)
    e_negative = T[np.minimum(e_pos + 1, width - 1), np.arange(T.shape[1])] == 45
    n_fraction = np.where(has_dot, e_pos - dot_pos - 1, 0)
    E = np.where(e_negative, -e_value, e_value) - n_fraction
    fast = ok & (n_mantissa <= 15) & (np.abs(E) <= 22)
    k = np.clip(np.abs(E), 0, 22)
    out = np.where(E >= 0, M * _POW10[k], M / _POW10[k])
    out = np.where(T[0] == 45, -out, out)
    return np.where(fast, out, np.nan), ok
