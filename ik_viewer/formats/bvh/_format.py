"""Vectorised formatting of the frame lines of a BVH file.

Python formats one float in about a microsecond, so a 3000-frame file of 93
channels would spend most of a second in ``"%.15g" %``. Here every value of a
channel (a column) gets the same number of decimals ``D``, and ``round(|v|·10**D)``
is split into an integer part and a fraction, whose digits come four at a time
from a table of ``"0000"`` ... ``"9999"``. Each value is laid out in a fixed
row of bytes (sign, 16 integer digits, point, 18 decimals, separator); its
leading and trailing zeros are counted from the same four-digit groups, and one
byte mask keeps what is written.

* Default: the fewest decimals that keep every value of the column within a
  unit of the 15th significant digit of its largest (and at most 18: tiny
  values, such as the rounding noise of a zero angle, are written to 1e-18), so
  a BVH re-written keeps the numbers it was read with; trailing zeros are dropped.
* ``decimals=k``: ``D = k`` and zeros kept, like ``"%.{k}f"``.

Columns the integer path cannot hold (values of 1e15 or more) are written with
``"%.15g"`` one by one.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError

_GROUPS = np.frombuffer(b"".join(b"%04d" % i for i in range(10000)), dtype="<u4")  # "0000".."9999"
_LEADING = np.array([4 - len(str(i)) if i else 4 for i in range(10000)], dtype=np.int64)  # zeros before
_TRAILING = np.array([len(str(i)) - len(str(i).rstrip("0")) if i else 4 for i in range(10000)], dtype=np.int64)
_MAX_DECIMALS = 18
_SAMPLE_ROWS = 64
BLOCK_ROWS = 512  # rows formatted at a time: the byte arrays of a block stay small (a few MB)


def _decimals(values: NDArray[np.float64], decimals: int | None) -> NDArray[np.int64]:
    """``D`` per column; -1 for a column that needs the one-by-one path.

    Without ``decimals``: the fewest decimals that keep every value of the column
    within ``10**-D15`` of itself, where ``D15`` gives the column's largest value
    15 significant digits (found on the first rows, checked on all).
    """
    magnitude = np.zeros(values.shape[1])
    for a in range(0, len(values), BLOCK_ROWS):
        np.maximum(magnitude, np.abs(values[a : a + BLOCK_ROWS]).max(axis=0), out=magnitude)
    scale = lambda D: 10.0 ** np.clip(D, 0, 22).astype(np.float64)  # noqa: E731
    if decimals is not None:
        D = np.full(magnitude.shape, decimals, dtype=np.int64)
    else:
        exponent = np.floor(np.log10(np.where(magnitude > 0, magnitude, 1.0)))
        D = (14 - exponent).astype(np.int64)
        D[magnitude == 0] = 0
        D[np.rint(magnitude * scale(D)) >= 1e15] -= 1  # log10 may be off by one at powers of ten
        tolerance = np.power(10.0, -D.astype(np.float64))  # a unit of the 15th digit
        short = np.minimum(D, 0)
        sample = values[:_SAMPLE_ROWS]
        settled = np.zeros(D.shape, dtype=bool)
        for d in range(int(np.clip(D.max(), 0, _MAX_DECIMALS)) + 1):
            ok = ~settled & (d <= D) & (np.abs(np.rint(sample * 10.0**d) / 10.0**d - sample) <= tolerance).all(axis=0)
            short[ok] = d
            settled |= ok
        close = np.ones(D.shape, dtype=bool)
        for a in range(0, len(values), BLOCK_ROWS):  # row blocks: no temporary array the size of the motion
            part = values[a : a + BLOCK_ROWS]
            close &= (np.abs(np.rint(part * scale(short)) / scale(short) - part) <= tolerance).all(axis=0)
        D = np.where(settled & close, short, D)
    D = np.minimum(D, _MAX_DECIMALS)  # tiny values (rounding noise of a zero angle): 18 decimals
    fits = (D >= 0) & (np.rint(magnitude * scale(D)) < 1e16)
    return np.where(fits, D, -1)


def _digits(x: NDArray[np.int64], n_groups: int) -> tuple[list[NDArray[np.uint32]], list[NDArray[np.int64]]]:
    """The four-digit groups of non-negative integers, most significant first, as text and as numbers."""
    text, numbers = [], []
    for _ in range(n_groups):
        high = x // 10000
        low = x - high * 10000
        text.append(_GROUPS[low])
        numbers.append(low)
        x = high
    return text[::-1], numbers[::-1]


def format_rows(values: NDArray[np.float64], decimals: int | None = None) -> list[str]:
    """One text line per row of ``values`` ``(n_rows, n_columns)``, values separated by spaces."""
    return format_block(values, decimals).split("\n") if len(values) else []


def format_block(values: NDArray[np.float64], decimals: int | None = None) -> str:
    """The lines of :func:`format_rows` as one text, joined by line feeds (none after the last).

    Raises:
        IKViewerError: A value that is not finite (BVH has no NaN or infinity).
    """
    return "\n".join(_blocks(values, decimals, max(len(values), 1)))


def iter_blocks(values: NDArray[np.float64], decimals: int | None = None, rows: int = BLOCK_ROWS) -> Iterator[str]:
    """The text of :func:`format_block` in pieces of ``rows`` lines, each line ending in a line feed.

    Every piece has the decimals of the whole column, so the pieces are the
    text of :func:`format_block` cut at line breaks; no piece holds more than
    ``rows`` lines, so a long motion is never one text or one byte array.

    Raises:
        IKViewerError: A value that is not finite (before any piece).
    """
    for text in _blocks(values, decimals, rows):
        yield text + "\n"


def _blocks(values: NDArray[np.float64], decimals: int | None, rows: int) -> Iterator[str]:
    values = np.asarray(values, dtype=np.float64)
    n_rows, n_cols = values.shape
    if n_rows == 0:
        return
    if n_cols == 0:
        for a in range(0, n_rows, rows):
            yield "\n" * (min(rows, n_rows - a) - 1)
        return
    finite = np.ones(n_rows, dtype=bool)
    for a in range(0, n_rows, BLOCK_ROWS):
        finite[a : a + BLOCK_ROWS] = np.isfinite(values[a : a + BLOCK_ROWS]).all(axis=1)
    if not finite.all():
        r = int(np.flatnonzero(~finite)[0])
        c = int(np.flatnonzero(~np.isfinite(values[r]))[0])
        raise IKViewerError(f"frame {r + 1}, channel {c + 1} is {values[r, c]}: BVH needs finite numbers")
    D_all = _decimals(values, decimals)
    for a in range(0, n_rows, rows):
        yield _format_part(values[a : a + rows], D_all, decimals)


def _format_part(values: NDArray[np.float64], D_all: NDArray[np.int64], decimals: int | None) -> str:
    """The lines of ``values`` (finite), each column with its decimals ``D_all`` (-1: one by one)."""
    n_rows = len(values)
    D = D_all
    slow = np.flatnonzero(D < 0)
    D = np.maximum(D, 0)
    magnitudes = np.abs(values)
    if slow.size:
        magnitudes[:, slow] = 0.0  # written one by one below
    q = np.rint(magnitudes * 10.0 ** D.astype(np.float64)).astype(np.int64)  # below 10**16
    unit = 10**D
    integer = q // unit
    n_int = max(1, len(str(int(integer.max()))))  # integer digits and decimals of the widest value
    n_frac = int(D.max())
    int_text, int_groups = _digits(integer, -(-n_int // 4))
    shape = values.shape
    width = 1 + n_int + 1 + n_frac + 1  # a byte for the sign, the digits and the point, the separator
    point = 1 + n_int
    out = np.empty(shape + (width,), dtype=np.uint8)
    out[..., 1:point] = np.stack(int_text, axis=-1).view(np.uint8).reshape(shape + (-1,))[..., -n_int:]
    out[..., point] = 46
    if n_frac:
        frac_groups = -(-n_frac // 4)
        fraction = (q - integer * unit) * 10 ** (n_frac - D)  # the decimals, left-aligned: below 10**18
        frac_text, frac_numbers = _digits(fraction, frac_groups)
        digits = np.stack(frac_text, axis=-1).view(np.uint8).reshape(shape + (-1,))
        out[..., point + 1 : point + 1 + n_frac] = digits[..., -n_frac:]
        if decimals is None:  # zeros after the last decimal go
            trail = np.zeros(shape, dtype=np.int64)
            still = np.ones(shape, dtype=bool)
            for g in frac_numbers[::-1]:
                trail += np.where(still, _TRAILING[g], 0)
                still &= g == 0
            kept = np.maximum(n_frac - trail, 0)
        else:
            kept = np.broadcast_to(D, shape)
    else:
        kept = np.zeros(shape, dtype=np.int64)
    lead = np.zeros(shape, dtype=np.int64)  # zeros before the first integer digit (one is kept)
    still = np.ones(shape, dtype=bool)
    for g in int_groups:
        lead += np.where(still, _LEADING[g], 0)
        still &= g == 0
    lead = np.minimum(lead - (4 * len(int_groups) - n_int), n_int - 1)
    out[..., -1] = 32
    out[:, -1, -1] = 10
    negative = (values < 0) & (q != 0)  # no "-0"
    first = 1 + lead - negative  # the sign takes the byte before the first digit kept
    flat = out.reshape(-1, width)
    where = np.flatnonzero(negative)
    flat[where, first.reshape(-1)[where]] = 45
    last = point + kept - (kept == 0)  # the point only with decimals
    # which bytes of a value's row are written: a row of this table per (first, last)
    position = np.arange(width)
    table = (position >= np.arange(width)[:, None, None]) & (position <= np.arange(width)[None, :, None])
    table[..., -1] = True
    keep = np.take(table.reshape(width * width, width), (first * width + last).reshape(-1), axis=0)
    text = np.compress(keep.reshape(-1), out.reshape(-1)).tobytes().decode("ascii")[:-1]
    if slow.size:
        rows = [line.split(" ") for line in text.split("\n")]
        for c in slow.tolist():
            for r in range(n_rows):
                rows[r][c] = f"{values[r, c] + 0.0:.15g}"  # + 0.0: no "-0"
        text = "\n".join(" ".join(row) for row in rows)
    return text
