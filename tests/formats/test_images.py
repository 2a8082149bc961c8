"""The PNG decoder (numpy and zlib) against PNGs made here with every row filter, by a plain encoder
written from the specification (the filters applied to the original bytes, which needs no decoding)."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from samples import character_sample

from ik_viewer.formats.images import ImageError, decode_png
from ik_viewer.viewer.character import decode_texture


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _paeth(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))


def encode(img: np.ndarray, filters: list[int], ctype: int) -> bytes:
    """A PNG of ``img`` ``(h, w, channels)`` uint8, row ``r`` filtered with ``filters[r]``."""
    h, w, c = img.shape
    x = img.astype(np.int64).reshape(h, w * c)
    up = np.vstack([np.zeros((1, w * c), np.int64), x[:-1]])
    left = np.hstack([np.zeros((h, c), np.int64), x[:, :-c]])
    up_left = np.hstack([np.zeros((h, c), np.int64), up[:, :-c]])
    predictors = [np.zeros_like(x), left, up, (left + up) // 2, _paeth(left, up, up_left)]
    pred = np.stack([predictors[f][r] for r, f in enumerate(filters)])
    rows = np.hstack([np.array(filters, np.uint8)[:, None], ((x - pred) & 255).astype(np.uint8)])
    header = struct.pack(">IIBBBBB", w, h, 8, ctype, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes()))
        + _chunk(b"IEND", b"")
    )


@pytest.mark.parametrize("ctype, channels", [(0, 1), (4, 2), (2, 3), (6, 4)])
@pytest.mark.parametrize("shape", [(1, 1), (5, 3), (3, 7), (33, 40)])
def test_every_filter_decodes_to_the_pixels_encoded(ctype, channels, shape):
    rng = np.random.default_rng(hash((ctype, shape)) % 2**32)
    img = rng.integers(0, 256, (*shape, channels), dtype=np.uint8)
    filters = [int(f) for f in rng.integers(0, 5, shape[0])]
    out = decode_png(encode(img, filters, ctype))
    grey = channels <= 2
    assert out.shape == (*shape, 4)
    assert (out[..., :3] == (img[..., :1] if grey else img[..., :3])).all()
    assert (out[..., 3] == (img[..., -1] if channels in (2, 4) else 255)).all()


def test_a_palette_with_transparency():
    index = np.array([[[0], [1]], [[2], [0]]], dtype=np.uint8)
    png = encode(index, [0, 4], 3)
    palette = _chunk(b"PLTE", bytes([10, 20, 30, 40, 50, 60, 70, 80, 90]))
    at = png.index(b"IDAT") - 4
    png = png[:at] + palette + _chunk(b"tRNS", bytes([0, 128])) + png[at:]
    out = decode_png(png)
    assert out[0, 0].tolist() == [10, 20, 30, 0] and out[0, 1].tolist() == [40, 50, 60, 128]
    assert out[1, 0].tolist() == [70, 80, 90, 255]


def test_bad_images_are_one_clear_error():
    good = encode(np.zeros((4, 4, 3), np.uint8), [0] * 4, 2)
    for bad, words in [
        (b"not an image", "not a PNG, JPEG or WebP"),
        (good[:40], "truncated"),
        (good.replace(b"IHDR", b"IHDX"), "no IHDR"),
    ]:
        with pytest.raises(ImageError, match=words):
            decode_texture(bad, "x.png")


def test_a_characters_texture_decodes():
    # The KayKit mannequin's texture: RGBA, rows filtered with Sub, Up and Paeth.
    data = character_sample("KayKit_Mannequin/mannequin_texture.png").read_bytes()
    out = decode_png(data)
    assert out.shape == (512, 512, 4) and len(np.unique(out.reshape(-1, 4), axis=0)) > 8
