"""A minimal PNG writer for 8-bit RGB(A) images (zlib only, no Pillow), and the reader of what it writes."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ik_viewer.files import write_bytes_atomic
from ik_viewer.formats.images import ImageError, decode_png


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_png(pixels: NDArray[np.uint8]) -> bytes:
    """PNG bytes of an ``(h, w, 3)`` or ``(h, w, 4)`` uint8 image, first row at the top."""
    img = np.ascontiguousarray(pixels, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"expected (h, w, 3|4) pixels, got shape {img.shape}")
    h, w, c = img.shape
    color_type = 2 if c == 3 else 6
    rows = np.concatenate([np.zeros((h, 1), dtype=np.uint8), img.reshape(h, w * c)], axis=1)
    header = struct.pack(">IIBBBBB", w, h, 8, color_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + _chunk(b"IEND", b"")
    )


def write_png(path: str | Path, pixels: NDArray[np.uint8]) -> None:
    """Write ``pixels`` (see :func:`encode_png`) to ``path`` atomically: a failed write leaves no
    truncated PNG (:func:`~ik_viewer.files.write_bytes_atomic`).

    Raises:
        IKViewerError: When the file cannot be written.
    """
    write_bytes_atomic(path, encode_png(pixels))


def read_png(path: str | Path) -> NDArray[np.uint8]:
    """Read an 8-bit RGB or RGBA PNG (as written by :func:`write_png`): ``(h, w, 3)`` or ``(h, w, 4)``.

    Decoded by :func:`ik_viewer.formats.images.decode_png` (which reads every PNG a texture uses).
    """
    data = Path(path).read_bytes()
    try:
        pixels = decode_png(data, str(path))
    except ImageError as e:
        raise ValueError(str(e)) from None
    return pixels[..., :3].copy() if data[25:26] == b"\x02" else pixels  # IHDR's colour type 2: RGB
