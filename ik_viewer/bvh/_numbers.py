"""A vectorised reader of white-space separated decimal numbers (BVH frame lines).

:func:`parse_numbers` gives, for every token it accepts, the same float as
Python's ``float(token)``, without a Python-level loop over the tokens. A token
must be ``[+-]digits[.digits][(e|E)[+-]digits]``, with digits on at least one
side of the point.

Two paths, both exact:

* **Plain decimals** (``-25.4911``: a sign, at most 8 digits before the point
  and 8 after, 15 in all), the shape of nearly every BVH value. Tokens are
  found from a byte mask; the 8 bytes before each point and the 8 bytes that
  end each token are read as little-endian 64-bit words, and each word becomes
  its 8-digit integer in a few multiplications (the SWAR method of Lemire's
  "Quickly parsing eight digits"). The integer ``M`` of all the digits is then
  exact (below 2**53) and ``M / 10**k`` is one correctly rounded division: the
  same rounding as ``float``.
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

CHUNK_BYTES = 1 << 17  # bytes per piece: the arrays of a piece stay in cache
MAX_WIDTH = 24  # the matrix path takes tokens up to this length; longer ones go one by one
_SPACE = re.compile(rb"[\x00-\x20]")
_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_POW10 = np.array([10.0**k for k in range(23)])  # exact
_U = np.uint64
_LOW7 = _U(0x7F7F7F7F7F7F7F7F)
_ZEROS = _U(0x3030303030303030)
# _KEEP_HIGH[k] keeps the k bytes of a word that come last in memory (little-endian: the high ones).
_KEEP_HIGH = np.array([(~((1 << (8 * (8 - k))) - 1)) & (2**64 - 1) for k in range(9)], dtype=np.uint64)
_ZERO_FILL = np.array([0x3030303030303030 & ~int(m) for m in _KEEP_HIGH], dtype=np.uint64)
# Indexed by the byte j of a word that holds the point (8: none): the bytes above and below
# it, the factor that moves the bytes below up one place, whether a byte comes in from the
# word before, and 10 ** (number of decimals).
_ABOVE = np.array([(2**64 - 1) ^ ((1 << (8 * (j + 1))) - 1) for j in range(8)] + [2**64 - 1], dtype=np.uint64)
_BELOW = np.array([(1 << (8 * j)) - 1 for j in range(8)] + [0], dtype=np.uint64)
_SHIFT = np.array([256] * 8 + [1], dtype=np.uint64)
_CARRY = np.array([1] * 8 + [0], dtype=np.uint64)
_POW10_FRAC = np.array([10.0 ** (7 - j) for j in range(8)] + [1.0])


@dataclass(frozen=True)
class Numbers:
    """The tokens of a text block.

    Attributes:
        values: ``(n_tokens,)`` the value of each token (NaN where ``valid`` is False).
        valid: ``(n_tokens,)`` whether each token is a decimal number.
        starts, ends: ``(n_tokens,)`` byte range of each token in the block.
    """

    values: NDArray[np.float64]
    valid: NDArray[np.bool_]
    starts: NDArray[np.intp]
    ends: NDArray[np.intp]


def parse_numbers(data: bytes) -> Numbers:
    """Split ``data`` at white space (every byte up to 32 separates) and convert every token.

    Token offsets are into ``data``. The fast path wants ``data`` to start and
    end with PAD bytes of white space (see :func:`padded`); without them ``data``
    is copied once. The data goes through in pieces of about CHUNK_BYTES, so
    that every array of a piece stays in the processor's cache.
    """
    offset = 0
    if len(data) < 2 * PAD or data[:PAD].strip() or data[-PAD:].strip():
        offset, data = PAD, padded(data)
    b = np.frombuffer(data, dtype=np.uint8)
    words = np.ndarray((b.size - 7,), dtype="<u8", buffer=data, strides=(1,))  # words[i]: bytes i..i+7
    parts: list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.intp]]] = []
    lo = PAD - 1  # b[lo] is white space, and so is the byte at every piece's end
    while lo < b.size - 1:
        hi = b.size - 1
        if lo + CHUNK_BYTES < hi:
            found = _SPACE.search(data, lo + CHUNK_BYTES)
            hi = found.start() if found else hi
        m = b[lo : hi + 1] > 32
        edges = np.flatnonzero(m[1:] != m[:-1]) + (lo + 1)
        starts, ends = edges[0::2], edges[1::2]
        values = np.empty(starts.size)
        others = _plain_block(b, words, starts, ends, values) if starts.size else starts
        parts.append((starts, ends, values, others))
        lo = hi
    starts = np.concatenate([q[0] for q in parts])
    ends = np.concatenate([q[1] for q in parts])
    values = np.concatenate([q[2] for q in parts])
    first = np.cumsum([0] + [q[0].size for q in parts[:-1]])
    others = np.concatenate([q[3] + k for q, k in zip(parts, first)])
    valid = np.ones(starts.size, dtype=bool)
    if others.size:
        _general(data, b, starts[others], ends[others], values, valid, others)
    return Numbers(values, valid, starts - offset, ends - offset)


PAD = 16


def padded(data: bytes) -> bytes:
    """``data`` between PAD spaces on each side, the layout :func:`parse_numbers` reads fastest."""
    return b" " * PAD + data + b" " * PAD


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

    ``last`` is the 8 bytes that end a token: they hold its point when it has at
    most 7 decimals. Removing the point (the bytes before it move up one place,
    the byte before ``last`` comes in) leaves the digits right-aligned in one
    word, or two for tokens over 8 bytes. Every byte left must be a digit but the
    sign, which is the first byte; no other token is plain.
    """
    lengths = ends - starts
    first = b[starts]
    signed = (first == 45) | (first == 43)
    last = words[ends - 8]
    x = (last & _KEEP_HIGH[np.minimum(lengths, 8)]) ^ _U(0x2E2E2E2E2E2E2E2E)
    points = ~(((x & _LOW7) + _LOW7) | x | _LOW7)  # the high bit of every '.' in the token's last 8 bytes
    j = _first_marked_byte(points)
    n_digits = lengths - signed - (j < 8)
    k_low = np.clip(n_digits, 0, 8)
    low = (last & _ABOVE[j]) | ((last & _BELOW[j]) * _SHIFT[j])
    plain = (n_digits >= 1) & (n_digits <= 15) & ((points & (points - _U(1))) == 0)
    wide = lengths.max() > 8
    if wide:
        prev = words[ends - 16]
        low |= (prev >> _U(56)) * _CARRY[j]
        k_high = np.clip(n_digits - 8, 0, 8)
        high = (((prev * _SHIFT[j]) ^ _ZEROS) & _KEEP_HIGH[k_high]) ^ _ZEROS
        plain &= _all_digits(high)
    low = ((low ^ _ZEROS) & _KEEP_HIGH[k_low]) ^ _ZEROS  # bytes before the digits become '0'
    plain &= _all_digits(low)
    M = _parse8(low)
    if wide:
        M += _parse8(high) * _U(10**8)
    value = M.astype(np.float64)
    value *= 1.0 - 2.0 * (first == 45)  # exact, and "-0" gives -0.0 as float() does
    np.divide(value, _POW10_FRAC[j], out=out)
    return np.flatnonzero(~plain)


def _general(
    data: bytes,
    b: NDArray[np.uint8],
    starts: NDArray[np.intp],
    ends: NDArray[np.intp],
    values: NDArray[np.float64],
    valid: NDArray[np.bool_],
    where: NDArray[np.intp],
) -> None:
    """Fill ``values`` and ``valid`` at ``where`` for the tokens ``starts``/``ends``."""
    lengths = ends - starts
    short = np.flatnonzero(lengths <= MAX_WIDTH)
    sub_values = np.full(starts.size, np.nan)
    sub_valid = np.zeros(starts.size, dtype=bool)
    if short.size:
        v, ok = _matrix(b, starts[short], lengths[short])
        sub_values[short], sub_valid[short] = v, ok
    checked = np.flatnonzero(sub_valid & np.isnan(sub_values))  # valid, beyond the exact fast path
    if checked.size:
        sub_values[checked] = [float(data[i:k]) for i, k in zip(starts[checked].tolist(), ends[checked].tolist())]
    for i in np.flatnonzero(lengths > MAX_WIDTH).tolist():
        token = data[starts[i] : ends[i]]
        if _NUMBER.fullmatch(token):
            sub_values[i], sub_valid[i] = float(token), True
    values[where], valid[where] = sub_values, sub_valid


def _matrix(
    b: NDArray[np.uint8], starts: NDArray[np.intp], lengths: NDArray[np.intp]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Values and validity of tokens of at most MAX_WIDTH bytes, as a byte matrix.

    A valid token whose value needs more than ``M * 10**E`` with exact operands
    is valid with a NaN value, for the caller to convert with ``float``.
    """
    width = int(lengths.max())
    padded = np.concatenate([b, np.full(width, 32, dtype=np.uint8)])
    T = np.ascontiguousarray(sliding_window_view(padded, width)[starts].T)  # (width, n)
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
