"""Decoding PNG images to RGBA pixels (core: numpy and the standard library only).

* :func:`decode_png` decodes every PNG a character's textures use: 8- and 16-bit grey, grey with
  alpha, RGB, RGBA and 8-bit palette images (with ``tRNS``), not interlaced, with ``zlib`` and
  numpy. PNG's row filters that read the pixel to the left (Sub, Average, Paeth) are undone on
  the image's anti-diagonals (every pixel of one diagonal depends only on the two before it), a
  numpy step per diagonal: ``width + height`` steps, not one per pixel.
* :func:`image_kind` tells a PNG, a JPEG and a WebP apart by their bytes (the viewer decodes the
  last two through Pillow, which the core does not import: ``viewer.character.decode_texture``).

Bounded: at most :data:`MAX_PIXELS` pixels, and the compressed stream is never inflated past
what the header's size needs (a zlib bomb stops there).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_PIXELS = 8192 * 8192
"""The most pixels an image may have (a character's largest textures are 4096 x 4096)."""
_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}  # PNG colour type -> samples per pixel


class ImageError(IKViewerError):
    """An image that cannot be decoded (malformed, or a kind this build cannot read)."""


def image_kind(data: bytes) -> str:
    """``"png"``, ``"jpeg"``, ``"webp"``, or ``""`` by the bytes' signature."""
    if data.startswith(PNG_SIGNATURE):
        return "png"
    if data.startswith(b"\xff\xd8\xff"):
        return "jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "webp"
    return ""


def _chunks(data: bytes, name: str) -> dict[bytes, list[bytes]]:
    out: dict[bytes, list[bytes]] = {}
    pos = len(PNG_SIGNATURE)
    while pos + 8 <= len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        if pos + 12 + n > len(data):
            raise ImageError(f"{name}: the PNG is truncated (chunk {kind!r} runs past the end)")
        out.setdefault(kind, []).append(data[pos + 8 : pos + 8 + n])
        pos += 12 + n
        if kind == b"IEND":
            break
    return out


def decode_png(data: bytes, name: str = "image") -> NDArray[np.uint8]:
    """``(h, w, 4)`` RGBA pixels of a PNG (see the module's note for the kinds read).

    Raises:
        ImageError: Not a PNG, truncated, interlaced, a bit depth below 8, or too large.
    """
    if not data.startswith(PNG_SIGNATURE):
        raise ImageError(f"{name}: not a PNG file")
    chunks = _chunks(data, name)
    if b"IHDR" not in chunks or len(chunks[b"IHDR"][0]) != 13:
        raise ImageError(f"{name}: the PNG has no IHDR chunk")
    w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", chunks[b"IHDR"][0])
    if ctype not in _CHANNELS or depth not in ((8,) if ctype == 3 else (8, 16)):
        raise ImageError(f"{name}: a PNG of colour type {ctype} and bit depth {depth} is not read (8 or 16 bits)")
    if interlace:
        raise ImageError(f"{name}: an interlaced PNG is not read")
    if w == 0 or h == 0 or w * h > MAX_PIXELS:
        raise ImageError(f"{name}: {w} x {h} pixels (at most {MAX_PIXELS})")
    samples = _CHANNELS[ctype]
    bpp = samples * depth // 8  # bytes per pixel: the filters' unit
    stride = w * bpp
    need = h * (1 + stride)
    inflate = zlib.decompressobj()
    try:
        raw = inflate.decompress(b"".join(chunks.get(b"IDAT", [])), need)
    except zlib.error as e:
        raise ImageError(f"{name}: the PNG's image data is corrupt ({e})") from None
    if len(raw) < need:
        raise ImageError(f"{name}: the PNG's image data is truncated ({len(raw)} of {need} bytes)")
    rows = np.frombuffer(raw, dtype=np.uint8, count=need).reshape(h, 1 + stride)
    filters = rows[:, 0]
    if filters.max() > 4:
        raise ImageError(f"{name}: unknown PNG row filter {int(filters.max())}")
    pixels = _unfilter(rows[:, 1:].reshape(h, w, bpp), filters)
    if depth == 16:
        pixels = pixels.reshape(h, w, samples, 2)[..., 0]  # the high byte of each big-endian sample
    return _rgba(pixels, ctype, chunks, name)


def _unfilter(filtered: NDArray[np.uint8], filters: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The bytes before PNG's row filters, ``(h, w, bpp)``.

    Rows of None and Up alone need no pixel to their left: they are undone row by row, whole.
    Sub, Average and Paeth read the decoded pixel to the left, above and above-left, so
    every pixel of anti-diagonal ``d = row + column`` depends only on diagonals ``d - 1``
    and ``d - 2``: the image is skewed so that diagonal ``d`` is one contiguous slice,
    and each diagonal is one numpy step over all its rows.
    """
    h, w, bpp = filtered.shape
    f = filters.astype(np.int64)
    if not np.isin(f, (1, 3, 4)).any():  # None and Up only
        out = filtered.astype(np.uint8).copy()
        for r in range(1, h):
            if f[r] == 2:
                out[r] += out[r - 1]  # uint8 wraps: mod 256 (Up on the first row adds zeros)
        return out
    # z[d, r + 1] is pixel (row r, column d - r); row 0 of every diagonal is the zero row above the image.
    n_diag = w + h - 1
    r_idx, c_idx = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    diagonal, row = (r_idx + c_idx).ravel(), (r_idx + 1).ravel()
    skew = np.zeros((n_diag, h + 1, bpp), dtype=np.int16)
    skew[diagonal, row] = filtered.reshape(-1, bpp)
    z = np.zeros((n_diag + 1, h + 1, bpp), dtype=np.int16)  # z[d + 1]: diagonal d decoded; z[0]: zeros
    ftype = np.broadcast_to(np.concatenate([[0], f])[:, None], (h + 1, bpp))  # per row of a diagonal
    masks = [np.ascontiguousarray(ftype == k) for k in range(5)]
    p, q, t, pred = (np.empty((h + 1, bpp), dtype=np.int16) for _ in range(4))
    m1, m2 = np.empty((h + 1, bpp), dtype=bool), np.empty((h + 1, bpp), dtype=bool)
    for d in range(n_diag):
        lo, hi = max(0, d - w + 1) + 1, min(h - 1, d) + 2  # rows r + 1 of this diagonal
        n = hi - lo
        a = z[d, lo:hi]  # left: (r, c - 1) is on diagonal d - 1, same row
        b = z[d, lo - 1 : hi - 1]  # above: (r - 1, c) is on diagonal d - 1, the row before
        c = z[d - 1, lo - 1 : hi - 1] if d >= 1 else z[0, :n]  # above-left: diagonal d - 2 (zeros before)
        pp, qq, tt, out, k1, k2 = p[:n], q[:n], t[:n], pred[:n], m1[:n], m2[:n]
        # Paeth: with p = a - c and q = b - c, its distances are |q| (to a), |p| (to b) and |p + q| (to c).
        np.subtract(a, c, out=pp)
        np.subtract(b, c, out=qq)
        np.add(pp, qq, out=tt)
        np.abs(pp, out=pp)
        np.abs(qq, out=qq)
        np.abs(tt, out=tt)
        np.less_equal(pp, tt, out=k2)
        np.copyto(out, c)
        np.copyto(out, b, where=k2)
        np.less_equal(qq, pp, out=k1)
        np.less_equal(qq, tt, out=k2)
        np.logical_and(k1, k2, out=k1)
        np.copyto(out, a, where=k1)  # out: the Paeth predictor of every row
        np.add(a, b, out=tt)
        np.right_shift(tt, 1, out=tt)
        np.copyto(out, tt, where=masks[3][lo:hi])  # Average
        np.copyto(out, a, where=masks[1][lo:hi])  # Sub
        np.copyto(out, b, where=masks[2][lo:hi])  # Up
        out[masks[0][lo:hi]] = 0  # None
        np.add(out, skew[d, lo:hi], out=out)
        np.bitwise_and(out, 0xFF, out=z[d + 1, lo:hi])
    # Out of the skew: pixel (r, c) is z[r + c + 1, r + 1]; the left and above of an edge pixel read zeros,
    # which the skew's unused cells are (a cell of row r on a diagonal it does not reach stays 0).
    return z[diagonal + 1, row].reshape(h, w, bpp).astype(np.uint8)


def _rgba(pixels: NDArray[np.uint8], ctype: int, chunks: dict[bytes, list[bytes]], name: str) -> NDArray[np.uint8]:
    h, w = pixels.shape[:2]
    out = np.empty((h, w, 4), dtype=np.uint8)
    if ctype == 3:
        palette = np.frombuffer(b"".join(chunks.get(b"PLTE", [])), dtype=np.uint8)
        if palette.size == 0 or palette.size % 3:
            raise ImageError(f"{name}: a palette PNG without a valid PLTE chunk")
        table = np.full((256, 4), 255, dtype=np.uint8)
        table[: palette.size // 3, :3] = palette.reshape(-1, 3)
        alpha = np.frombuffer(b"".join(chunks.get(b"tRNS", [])), dtype=np.uint8)[:256]
        table[: alpha.size, 3] = alpha
        return table[pixels[..., 0]]
    grey = ctype in (0, 4)
    out[..., :3] = pixels[..., :1] if grey else pixels[..., :3]
    out[..., 3] = pixels[..., -1] if ctype in (4, 6) else 255
    return out
