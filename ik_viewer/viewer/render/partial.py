"""Redrawing only what changed: whether the back buffer keeps the last frame, and imgui within rectangles.

:class:`PartialRedraw` decides, frame by frame, what the window redraws:
everything, or the rectangles :class:`~ik_viewer.viewer.render.damage.Damage` finds.
Partial redraws need a back buffer that still holds the last frame after the
swap. OpenGL does not promise that; Mesa's software rasteriser under X
(llvmpipe: the swap copies the back buffer to the window) keeps it, and that
is also where every pixel costs. So partial redraws are used only on software
GL (``GL_RENDERER``), and only once a check has seen the back buffer keep two
different probe pixels across two swaps. ``IK_VIEWER_PARTIAL=0`` turns them off.

:func:`panel_triangles` gives imgui's triangles to compare with the last
frame's, and :func:`render_within` draws imgui's frame with every clip
rectangle cut down to the damaged rectangles (the OpenGL backend scissors each
command to its clip rectangle, so that is where the work is saved).
"""

from __future__ import annotations

import ctypes
import math
import os
from typing import Any

import moderngl
import numpy as np
from imgui_bundle import imgui
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.viewer.camera import OrbitCamera, Viewport

from .damage import HASH_COEFFS, Box, Damage, Triangles, unique_keys, word_hash
from .renderer import Rect
from .scene import SceneData

SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast")
"""``GL_RENDERER`` words of Mesa's software rasterisers."""
PROBE_COLORS = ((51, 153, 102), (204, 51, 153))
"""Two probe pixels, 8-bit RGB, written one frame apart into the back buffer's corner."""

VERTEX = np.dtype([("pos", "<f4", 2), ("uv", "<f4", 2), ("col", "<u4")])
"""``ImDrawVert`` (20 bytes)."""
INDEX = np.dtype(np.uint32)
"""``ImDrawIdx``: imgui-bundle builds imgui with 32-bit indices."""
DRAW_CMD_BYTES = 72
"""``sizeof(ImDrawCmd)``: ClipRect, TexRef, VtxOffset, IdxOffset, ElemCount, the user callback (checked at run time)."""
DRAW_CMD_ELEM_COUNT = 40
"""Offset of ``ImDrawCmd::ElemCount``."""


def _array(address: int, count: int, dtype: np.dtype[Any]) -> NDArray[Any]:
    """``count`` items of ``dtype`` at ``address`` (imgui's memory: valid until the next frame)."""
    if count == 0:
        return np.zeros(0, dtype=dtype)
    raw = (ctypes.c_ubyte * (count * dtype.itemsize)).from_address(address)
    return np.frombuffer(memoryview(raw), dtype=dtype)


def panel_triangles(draw_data: imgui.ImDrawData) -> Triangles | None:
    """The frame's triangles in drawing order, or None when a texture is changing (compare nothing).

    A triangle's key combines the hashes of its three vertices (position, uv,
    colour) with its command's clip rectangle and texture.
    """
    if any(t.status != imgui.ImTextureStatus.ok for t in draw_data.textures):
        return None
    keys: list[NDArray[np.uint64]] = []
    boxes: list[NDArray[np.float32]] = []
    for draw_list in draw_data.cmd_lists:
        vtx = _array(draw_list.vtx_buffer.data_address(), draw_list.vtx_buffer.size(), VERTEX)
        idx = _array(draw_list.idx_buffer.data_address(), draw_list.idx_buffer.size(), INDEX)
        vertex_hash = word_hash(vtx.view(np.uint32).reshape(-1, 5))
        for cmd in draw_list.cmd_buffer:
            if cmd.user_callback_data is not None or cmd.elem_count == 0:
                continue
            tri = idx[cmd.idx_offset : cmd.idx_offset + cmd.elem_count].reshape(-1, 3).astype(np.int64) + cmd.vtx_offset
            c = cmd.clip_rect
            clip = np.array([c.x, c.y, c.z, c.w], dtype=np.float32)
            tex = np.array([cmd.get_tex_id()], dtype=np.uint64).view(np.uint32)
            cmd_hash = word_hash(np.concatenate([clip.view(np.uint32), tex])[None, :])[0]
            with np.errstate(over="ignore"):
                k = vertex_hash[tri] * HASH_COEFFS[5:8] + cmd_hash
            keys.append(k.sum(axis=1, dtype=np.uint64))
            pos = vtx["pos"][tri]  # (n, 3, 2)
            lo, hi = pos.min(axis=1), pos.max(axis=1)
            boxes.append(np.concatenate([np.maximum(lo, clip[:2]), np.minimum(hi, clip[2:])], axis=1))
    if not keys:
        return Triangles(np.zeros(0, dtype=np.uint64), np.zeros((0, 4), dtype=np.float32))
    return Triangles(unique_keys(np.concatenate(keys)), np.concatenate(boxes).astype(np.float32))


def _clip_rects(draw_list: imgui.ImDrawList) -> NDArray[np.float32] | None:
    """The draw list's clip rectangles, ``(n, 4)``, as a writable view of imgui's own memory.

    Iterating ``cmd_buffer`` gives copies, so the rectangles are reached
    through the buffer's address: ``ClipRect`` opens each ``ImDrawCmd``. None
    when the memory does not match the copies (another imgui layout): then
    nothing is clipped.
    """
    cmds = list(draw_list.cmd_buffer)
    raw = _array(draw_list.cmd_buffer.data_address(), len(cmds) * DRAW_CMD_BYTES, np.dtype(np.uint8))
    rects = raw.view(np.float32).reshape(len(cmds), DRAW_CMD_BYTES // 4)[:, :4]
    counts = raw.view(np.uint32).reshape(len(cmds), DRAW_CMD_BYTES // 4)[:, DRAW_CMD_ELEM_COUNT // 4]
    for cmd, rect, count in zip(cmds, rects, counts):
        c = cmd.clip_rect
        if tuple(rect) != (c.x, c.y, c.z, c.w) or count != cmd.elem_count:
            return None
    return rects


def whole_pixels(boxes: list[Box], scale: float = 1.0) -> list[Box]:
    """``boxes`` grown to whole window pixels (and one more where ``scale`` pixels of the
    framebuffer per window pixel is not whole), so that every pixel a box touches is inside it.

    imgui's OpenGL backend scissors with the clip rectangle's corners truncated: a box ending at
    606.9 redrew up to pixel 605, and pixel 606, which the scene's rectangle did redraw
    (:func:`gl_rect` rounds outwards), kept the last frame's (a removed key left an orange pixel).
    """
    pad = 0.0 if float(scale).is_integer() else 1.0
    return [
        (math.floor(x0) - pad, math.floor(y0) - pad, math.ceil(x1) + pad, math.ceil(y1) + pad)
        for x0, y0, x1, y1 in boxes
    ]


def render_within(draw_data: imgui.ImDrawData, boxes: list[Box] | None) -> None:
    """Draw imgui's frame (``opengl3_render_draw_data``), only within ``boxes`` (None: everywhere),
    grown to :func:`whole_pixels`."""
    rects = [] if boxes is None else [_clip_rects(draw_list) for draw_list in draw_data.cmd_lists]
    if boxes is None or any(r is None for r in rects):
        imgui.backends.opengl3_render_draw_data(draw_data)
        return
    boxes = whole_pixels(boxes, float(draw_data.framebuffer_scale.x))
    views = [r for r in rects if r is not None]
    full = [r.copy() for r in views]
    try:
        for x0, y0, x1, y1 in boxes:
            for view, clip in zip(views, full):
                view[:, 0] = np.maximum(clip[:, 0], x0)
                view[:, 1] = np.maximum(clip[:, 1], y0)
                view[:, 2] = np.minimum(clip[:, 2], x1)
                view[:, 3] = np.minimum(clip[:, 3], y1)
            imgui.backends.opengl3_render_draw_data(draw_data)
    finally:
        for view, clip in zip(views, full):
            view[:] = clip


def partial_from_env() -> bool:
    """Partial redraws allowed unless ``IK_VIEWER_PARTIAL=0``."""
    text = os.environ.get("IK_VIEWER_PARTIAL", "").strip()
    if text not in ("", "0", "1"):
        raise IKViewerError(f"IK_VIEWER_PARTIAL must be 0 or 1, got {text!r}")
    return text != "0"


def gl_rect(box: Box, fb_height: int, scale: float) -> Rect:
    """A window rectangle (top-left origin) as whole framebuffer pixels, GL's bottom-left origin."""
    x0, x1 = math.floor(box[0] * scale), math.ceil(box[2] * scale)
    y0, y1 = math.floor(box[1] * scale), math.ceil(box[3] * scale)
    return x0, fb_height - y1, max(x1 - x0, 0), max(y1 - y0, 0)


class PartialRedraw:
    """Per frame: which rectangles of the window to redraw (None: all of it).

    Args:
        ctx: The window's context.
        allowed: Partial redraws may be used (``IK_VIEWER_PARTIAL``; may be
            changed later); they still are only on software GL, after the
            back-buffer check.
    """

    def __init__(self, ctx: moderngl.Context, allowed: bool = True) -> None:
        self.ctx = ctx
        renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
        self.allowed = allowed
        self.possible = any(w in renderer for w in SOFTWARE_GL)
        self.active = False  # the check passed: the back buffer keeps the last frame
        self._passes = 0
        self._expect: tuple[int, int, int] | None = None
        self.damage = Damage()

    def boxes(
        self,
        scene: SceneData,
        camera: OrbitCamera,
        viewport: Viewport,
        draw_data: imgui.ImDrawData,
        size: tuple[int, int],
    ) -> list[Box] | None:
        """The rectangles to redraw this frame, window pixels (None: everything). Call before drawing."""
        if not (self.possible and self.allowed):
            self.damage.reset()
            return None
        if self._expect is not None:
            self._check()
        boxes = self.damage.frame(scene, camera, viewport, panel_triangles(draw_data), size)
        return boxes if self.active else None

    def _check(self) -> None:
        """Read the probe pixel written before the last swap: is it still there?"""
        raw = self.ctx.screen.read(viewport=(0, 0, 1, 1), components=3, alignment=1)
        _ = self.ctx.error  # reading the screen can leave a GL error queued
        kept = tuple(raw) == self._expect
        self._expect = None
        if not kept:
            self.possible = False
            return
        self._passes += 1
        if self._passes == len(PROBE_COLORS):
            self.active = True
            self.damage.reset()  # this frame in full: it paints over the probe pixel

    def before_swap(self, screen: moderngl.Framebuffer) -> None:
        """While checking: write the next probe pixel into the back buffer's bottom-left corner."""
        if not (self.possible and self.allowed) or self.active:
            return
        color = PROBE_COLORS[self._passes]
        screen.use()
        screen.scissor = (0, 0, 1, 1)
        screen.clear(color[0] / 255.0, color[1] / 255.0, color[2] / 255.0, 1.0)
        screen.scissor = None  # type: ignore[assignment]  # None turns the scissor test off
        self._expect = color
