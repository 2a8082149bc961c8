"""The viewer's window: GLFW, its OpenGL context, imgui, the input callbacks and the layout file.

The callbacks run inside ``glfw.poll_events`` and ``glfw.wait_events_timeout``:
mouse, keys, drops and the close button become intents queued for the next
frame, and every event owes frames (:mod:`ik_viewer.viewer.redraw`). The frame
loop around it is :class:`ik_viewer.viewer.app.Viewer`.
"""

from __future__ import annotations

# imgui-bundle must be imported before glfw: it points pyGLFW at its own GLFW
# build so that the process has exactly one.
from imgui_bundle import imgui, implot  # isort: skip
import glfw  # isort: skip

import ctypes
import sys
import time
from pathlib import Path
from typing import Any

import moderngl

from ik_viewer.errors import IKViewerError

from . import intents as it
from .camera import Viewport
from .controller import Controller
from .gizmos import Gizmos
from .ini import SavedLayout, write_layout
from .interaction import Pointer, TargetTrail, key_intents
from .layout import Layout
from .panel import Panel
from .redraw import Redraw
from .render.partial import PartialRedraw
from .render.renderer import Renderer
from .render.scene import SceneData

KEY_NAMES = {
    glfw.KEY_Q: "q",
    glfw.KEY_Z: "z",
    glfw.KEY_Y: "y",
    glfw.KEY_S: "s",
    glfw.KEY_SPACE: "space",
    glfw.KEY_R: "r",
    glfw.KEY_F: "f",
    glfw.KEY_HOME: "home",
    glfw.KEY_F1: "f1",
    glfw.KEY_ESCAPE: "escape",
    glfw.KEY_LEFT: "left",
    glfw.KEY_RIGHT: "right",
    glfw.KEY_UP: "up",
    glfw.KEY_DOWN: "down",
}
CHAR_NAMES = {"?": "?"}  # characters whose key depends on the keyboard layout
WHEEL_LINES = 3.0
"""Lines of text a wheel notch scrolls the panel (imgui scrolls 5; desktops scroll 3)."""
IMGUI_WHEEL_LINES = 5.0
"""What imgui scrolls for a wheel event of 1: five times the font size."""


class Window:
    """The window around a :class:`Controller`: GLFW, the GL context, imgui and the input callbacks.

    Args:
        controller: Owns the state.
        size: Window size in screen coordinates.
        vsync: Wait for vertical sync on swap.
        probe_path: UI probe file for tests (see :mod:`ik_viewer.viewer.panel`).
        antialias: Anti-aliased edges (ray-cast impostors) or plain meshes.
        partial: Redraw only what changed where that works (:mod:`ik_viewer.viewer.render.partial`).
        layout_file: Where the layout is kept between runs (:mod:`ik_viewer.viewer.ini`), or None.
        saved: The layout read from there at start.
    """

    def __init__(
        self,
        controller: Controller,
        size: tuple[int, int] = (1280, 720),
        vsync: bool = True,
        probe_path: str | None = None,
        antialias: bool = True,
        partial: bool = True,
        layout_file: Path | None = None,
        saved: SavedLayout | None = None,
    ) -> None:
        self.controller = controller
        self.layout_file = layout_file
        self._layout_warned = False
        self._pending: list[it.Intent] = []
        self.pointer = Pointer()
        self._trail = TargetTrail()  # where a playing target was drawn: still grabbable
        self._scene: SceneData | None = None
        # The scene rectangle of the frame on screen: the mouse picks in what the user sees.
        self._drawn_viewport: Viewport | None = None
        self._rescale = False
        self._cursor: tuple[float, float] | None = None  # from the last motion event
        self.redraw = Redraw()
        glfw.ERROR_REPORTING = "ignore"  # errors are reported below, in one line, not as warnings
        if not glfw.init():
            _, desc = glfw.get_error()
            why = desc.decode(errors="replace") if isinstance(desc, bytes) else str(desc or "")
            raise IKViewerError(
                f"cannot open a window: {why or 'GLFW failed'} (for a PNG without a display use `ik-viewer render`)"
            )
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.SAMPLES, 0)  # the scene's edges are anti-aliased in its shader
        glfw.window_hint(glfw.RESIZABLE, True)
        glfw.window_hint(glfw.SCALE_TO_MONITOR, True)
        self.window = glfw.create_window(size[0], size[1], "ik-viewer", None, None)
        if not self.window:
            _, desc = glfw.get_error()
            glfw.terminate()
            why = desc.decode(errors="replace") if isinstance(desc, bytes) else str(desc or "")
            raise IKViewerError(f"cannot open a window with an OpenGL 3.3 core context: {why}")
        glfw.make_context_current(self.window)
        glfw.swap_interval(1 if vsync else 0)
        self.ctx = moderngl.create_context(require=330)
        self.renderer = Renderer(self.ctx, antialias=antialias)
        self.partial = PartialRedraw(self.ctx, partial)

        # Our callbacks first: imgui's GLFW backend chains to them. Every event owes frames.
        glfw.set_mouse_button_callback(self.window, self._on_button)
        glfw.set_cursor_pos_callback(self.window, self._on_cursor)
        glfw.set_key_callback(self.window, self._on_key)
        glfw.set_char_callback(self.window, self._on_char)
        glfw.set_window_focus_callback(self.window, lambda *_: self._event())
        glfw.set_cursor_enter_callback(self.window, lambda *_: self._event())
        glfw.set_window_refresh_callback(self.window, lambda *_: self._event())  # exposed
        # The sizes are kept from these callbacks: asking GLFW is a round trip to the X server (a few ms when busy).
        self._window_size: tuple[int, int] = tuple(glfw.get_window_size(self.window))  # type: ignore[assignment]
        self._fb_size: tuple[int, int] = tuple(glfw.get_framebuffer_size(self.window))  # type: ignore[assignment]
        glfw.set_framebuffer_size_callback(self.window, self._on_framebuffer_size)
        glfw.set_window_size_callback(self.window, self._on_window_size)
        glfw.set_drop_callback(self.window, self._on_drop)  # type: ignore[arg-type]  # the stub is wrong
        glfw.set_window_content_scale_callback(self.window, self._on_content_scale)
        glfw.set_window_close_callback(self.window, self._on_close)
        self._title = ""
        imgui.create_context()
        implot.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")  # the viewer reads and writes the layout itself (with the window's size)
        if saved is not None and saved.imgui_text:
            imgui.load_ini_settings_from_memory(saved.imgui_text)
        io.config_input_text_cursor_blink = False  # a blinking cursor would need frames while idle
        self.ui_scale = self._ui_scale()
        imgui.get_style().scale_all_sizes(self.ui_scale)
        imgui.get_style().font_scale_dpi = self.ui_scale
        # Opaque: the panel and the scene cover the window, so it is never cleared.
        imgui.get_style().set_color_(imgui.Col_.window_bg, imgui.ImVec4(0.11, 0.115, 0.13, 1.0))
        addr = ctypes.cast(self.window, ctypes.c_void_p).value
        if addr is None:
            raise IKViewerError("GLFW returned no window")
        self._addr = addr
        imgui.backends.glfw_init_for_opengl(self._addr, True)
        # Set after imgui's backend, so it replaces imgui's own: the wheel reaches imgui scaled
        # to WHEEL_LINES a notch (it has no setting for that), and the scene as it was.
        glfw.set_scroll_callback(self.window, self._on_scroll)
        imgui.backends.opengl3_init("#version 330 core")
        self.panel = Panel(self.ui_scale, probe_path, saved.sections if saved is not None else None)
        self.gizmos = Gizmos(self.ui_scale)
        self.controller.viewport = self.scene_viewport()

    # -- geometry ---------------------------------------------------------------------
    def _ui_scale(self) -> float:
        """Panel scale: the content scale, minus what the framebuffer already scales (macOS)."""
        cs = max(glfw.get_window_content_scale(self.window))
        fb_w, _ = self._fb_size
        win_w, _ = self._window_size
        fb_ratio = fb_w / win_w if win_w else 1.0
        return max(cs / fb_ratio, 0.5)

    def layout(self) -> Layout:
        """The window cut into the panel, the scene, the strip and the status bar (window pixels)."""
        w, h = self._window_size
        return self.panel.layout(self.controller.state.motion is not None, w, h)

    def scene_viewport(self) -> Viewport:
        """The scene's part of the window: right of the panel, above the strip and the status bar."""
        return self.layout().scene

    def _picking_viewport(self) -> Viewport:
        """The scene rectangle of the frame the user sees (the current one before the first frame)."""
        return self._drawn_viewport or self.scene_viewport()

    # -- callbacks (run inside glfw.poll_events and glfw.wait_events_timeout) ------------
    def _event(self) -> None:
        self.redraw.input(time.perf_counter())

    def _mouse_free(self) -> bool:
        return self.pointer.active or not (imgui.get_io().want_capture_mouse or self.gizmos.wants_mouse)

    def _on_button(self, window: Any, button: int, action: int, mods: int) -> None:
        self._event()
        # Where the pointer was when this press happened: the last motion event,
        # not glfw.get_cursor_pos(), which asks the X server where it is *now*
        # (on a busy machine the drag may be over by the time events are read).
        x, y = self._cursor if self._cursor is not None else glfw.get_cursor_pos(window)
        if action == glfw.PRESS and self._mouse_free() and self._scene is not None:
            shift = bool(mods & glfw.MOD_SHIFT)
            s = self.controller.state
            trail = self._trail.recent(time.perf_counter()) if s.playing else []
            vp = self._picking_viewport()
            self._pending += self.pointer.press(button, x, y, shift, s, self._scene, vp, trail)
        elif action == glfw.RELEASE:
            self._pending += self.pointer.release(button, x, y)

    def _on_cursor(self, window: Any, x: float, y: float) -> None:
        self._event()
        self._cursor = (x, y)
        if self.pointer.active:
            self._pending += self.pointer.move(x, y, self.controller.state, self._picking_viewport())

    def _on_scroll(self, window: Any, dx: float, dy: float) -> None:
        self._event()
        scale = WHEEL_LINES / IMGUI_WHEEL_LINES
        imgui.get_io().add_mouse_wheel_event(float(dx) * scale, float(dy) * scale)
        if self._mouse_free():
            self._pending += self.pointer.scroll(dy, self.controller.state, self._picking_viewport(), self._cursor)

    def _on_key(self, window: Any, key: int, scancode: int, action: int, mods: int) -> None:
        self._event()
        repeat = action == glfw.REPEAT and key in (glfw.KEY_LEFT, glfw.KEY_RIGHT)  # held: step on
        if (action == glfw.PRESS or repeat) and key in KEY_NAMES:
            typing = imgui.get_io().want_capture_keyboard
            ctrl, shift = bool(mods & glfw.MOD_CONTROL), bool(mods & glfw.MOD_SHIFT)
            self._pending += key_intents(KEY_NAMES[key], ctrl, typing, shift)

    def _on_char(self, window: Any, codepoint: int) -> None:
        self._event()
        name = CHAR_NAMES.get(chr(codepoint))
        if name is not None:
            self._pending += key_intents(name, False, imgui.get_io().want_capture_keyboard)

    def _on_framebuffer_size(self, window: Any, w: int, h: int) -> None:
        self._event()
        self._fb_size = (w, h)

    def _on_window_size(self, window: Any, w: int, h: int) -> None:
        self._event()
        self._window_size = (w, h)

    def _on_close(self, window: Any) -> None:
        """The window's close button: a Quit, which asks first when edits are unsaved."""
        self._event()
        glfw.set_window_should_close(window, False)
        self._pending.append(it.Quit())

    def _on_drop(self, window: Any, paths: list[str]) -> None:
        self._event()
        self._pending.append(it.LoadFiles(tuple(paths)))

    def _on_content_scale(self, window: Any, sx: float, sy: float) -> None:
        self._event()
        self._rescale = True  # moved to a monitor with another DPI

    def _apply_scale(self) -> None:
        new = self._ui_scale()
        if abs(new - self.ui_scale) > 1e-3:
            style = imgui.get_style()
            style.scale_all_sizes(new / self.ui_scale)
            style.font_scale_dpi = new
            self.ui_scale = self.panel.scale = self.gizmos.scale = new
        self._rescale = False

    def save_layout(self) -> None:
        """Write the layout (imgui's settings and the window's size) to :attr:`layout_file`."""
        io = imgui.get_io()
        io.want_save_ini_settings = False
        self.panel.sections_changed = False
        if self.layout_file is None:
            return
        problem = write_layout(
            self.layout_file, imgui.save_ini_settings_to_memory(), self._window_size, self.panel.sections
        )
        if problem and not self._layout_warned:  # once: it is a convenience, never an error
            print(f"warning: {problem}", file=sys.stderr)
            self._layout_warned = True

    def close(self) -> None:
        """Keep the layout, release GL objects, imgui and the window."""
        self.save_layout()
        self.renderer.release()
        imgui.backends.opengl3_shutdown()
        imgui.backends.glfw_shutdown()
        implot.destroy_context()
        imgui.destroy_context()
        self.ctx.release()
        glfw.destroy_window(self.window)
        glfw.terminate()
