"""What an X display shows, read with Xlib's XGetImage through ctypes (no xwd or imagemagick needed).

The end-to-end tests use it to see the window as the user sees it, after the
swap, rather than the framebuffer the app would read back itself.
"""

from __future__ import annotations

import ctypes
import ctypes.util

import numpy as np
from numpy.typing import NDArray

Z_PIXMAP = 2
ALL_PLANES = ctypes.c_ulong(~0 & 0xFFFFFFFFFFFFFFFF)


class _XImage(ctypes.Structure):
    # The leading fields of Xlib's XImage, as declared in X11/Xlib.h.
    _fields_ = [
        ("width", ctypes.c_int),
        ("height", ctypes.c_int),
        ("xoffset", ctypes.c_int),
        ("format", ctypes.c_int),
        ("data", ctypes.POINTER(ctypes.c_ubyte)),
        ("byte_order", ctypes.c_int),
        ("bitmap_unit", ctypes.c_int),
        ("bitmap_bit_order", ctypes.c_int),
        ("bitmap_pad", ctypes.c_int),
        ("depth", ctypes.c_int),
        ("bytes_per_line", ctypes.c_int),
        ("bits_per_pixel", ctypes.c_int),
        ("red_mask", ctypes.c_ulong),
        ("green_mask", ctypes.c_ulong),
        ("blue_mask", ctypes.c_ulong),
    ]


def _xlib() -> ctypes.CDLL:
    name = ctypes.util.find_library("X11") or "libX11.so.6"
    x = ctypes.CDLL(name)
    x.XOpenDisplay.restype = ctypes.c_void_p
    x.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x.XDefaultRootWindow.restype = ctypes.c_ulong
    x.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x.XGetImage.restype = ctypes.POINTER(_XImage)
    x.XGetImage.argtypes = [
        ctypes.c_void_p,
        ctypes.c_ulong,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_uint,
        ctypes.c_uint,
        ctypes.c_ulong,
        ctypes.c_int,
    ]
    x.XFree.argtypes = [ctypes.c_void_p]
    x.XCloseDisplay.argtypes = [ctypes.c_void_p]
    return x


def grab(display: str, x: int, y: int, width: int, height: int) -> NDArray[np.uint8]:
    """The screen's pixels in a rectangle of the root window: ``(height, width, 3)`` RGB, first row at the top.

    Raises:
        RuntimeError: The display cannot be opened or the image has a layout this does not read.
    """
    xlib = _xlib()
    dpy = xlib.XOpenDisplay(display.encode())
    if not dpy:
        raise RuntimeError(f"cannot open X display {display}")
    try:
        root = xlib.XDefaultRootWindow(dpy)
        ptr = xlib.XGetImage(dpy, root, x, y, width, height, ALL_PLANES, Z_PIXMAP)
        if not ptr:
            raise RuntimeError(f"XGetImage failed for {width}x{height}+{x}+{y}")
        img = ptr.contents
        try:
            bpp, stride = img.bits_per_pixel, img.bytes_per_line
            masks = (img.red_mask, img.green_mask, img.blue_mask)
            if bpp not in (24, 32) or masks != (0xFF0000, 0xFF00, 0xFF) or img.byte_order != 0:
                raise RuntimeError(f"unexpected XImage layout: {bpp} bits, masks {masks}, byte order {img.byte_order}")
            raw = np.ctypeslib.as_array(img.data, shape=(height * stride,)).copy()
        finally:
            xlib.XFree(img.data)
            xlib.XFree(ptr)
    finally:
        xlib.XCloseDisplay(dpy)
    step = bpp // 8
    rows = raw.reshape(height, stride)[:, : width * step].reshape(height, width, step)
    return rows[:, :, 2::-1].copy()  # B G R (X) in memory on a little-endian server
