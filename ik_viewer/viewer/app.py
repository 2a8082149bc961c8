"""``ik-viewer view``: the GLFW window, the imgui panel and the render loop.

Each frame, in a fixed order: poll events (mouse and keys become intents),
apply them, draw the panel (more intents), apply those, advance the
controller (playback, solver), draw the scene, draw the panel, swap.

Frames are drawn only when one is due (:mod:`ik_viewer.viewer.redraw`); in
between, the loop sleeps in ``glfw.wait_events_timeout``, so an idle window
costs almost no CPU. Frame times count a frame's work, never that sleep.
"""

from __future__ import annotations

# imgui-bundle must be imported before glfw: it points pyGLFW at its own GLFW
# build so that the process has exactly one.
from imgui_bundle import imgui, implot  # isort: skip
import glfw  # isort: skip

import ctypes
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import moderngl
import numpy as np

from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import LockSpec

from . import intents as it
from .camera import Viewport
from .controller import Controller, load_said, option_intents, state_from_inputs
from .dump import state_json, write_state
from .gizmos import Gizmos
from .ini import SavedLayout, ini_path, read_layout, write_layout
from .interaction import Pointer, TargetTrail, key_intents
from .layout import PANEL_WIDTH, Layout, window_title
from .panel import Panel
from .recent import recent_path
from .redraw import Redraw, animating
from .render.partial import PartialRedraw, gl_rect, partial_from_env, render_within
from .render.png import write_png
from .render.renderer import Renderer, gl_viewport_for
from .render.scene import SceneData, build_scene
from .timing import FrameTimes

FRAME_HISTORY = 20_000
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
}
CHAR_NAMES = {"?": "?"}  # characters whose key depends on the keyboard layout
WHEEL_LINES = 3.0
"""Lines of text a wheel notch scrolls the panel (imgui scrolls 5; desktops scroll 3)."""
IMGUI_WHEEL_LINES = 5.0
"""What imgui scrolls for a wheel event of 1: five times the font size."""


class Viewer:
    """The window around a :class:`Controller`.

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
        # Preallocated, so a viewer left open for hours does not grow: the median
        # in --dump-state is over the last FRAME_HISTORY frames.
        self.frame_ms = FrameTimes(FRAME_HISTORY)
        self._pending: list[it.Intent] = []
        self.pointer = Pointer()
        self._trail = TargetTrail()  # where a playing target was drawn: still grabbable
        self._scene: SceneData | None = None
        # The scene rectangle of the frame on screen: the mouse picks in what the user sees.
        self._drawn_viewport: Viewport | None = None
        self._rescale = False
        self._cursor: tuple[float, float] | None = None  # from the last motion event
        self._frames_drawn = 0
        self.redraw = Redraw()
        self._playing = False  # playback ran through the last frame: its dt counts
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
        self._last = time.perf_counter()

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
            self._pending += self.pointer.scroll(dy, self.controller.state, self._picking_viewport())

    def _on_key(self, window: Any, key: int, scancode: int, action: int, mods: int) -> None:
        self._event()
        if action == glfw.PRESS and key in KEY_NAMES:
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

    # -- the loop ---------------------------------------------------------------------
    def frame(self) -> None:
        """One frame: events, panel, controller, scene, panel drawing, swap.

        Its time, from here to after the swap, goes into ``frame_ms`` (and the
        controller's fps); the wait for events before it does not.
        """
        t0 = time.perf_counter()
        # Playback advances by the time since the last frame only if it was playing
        # then too: after an idle minute, Play starts from the frame shown.
        dt = t0 - self._last if self._playing else 0.0
        self._last = t0
        glfw.poll_events()
        if self._rescale:
            self._apply_scale()
        c = self.controller
        viewport = self.scene_viewport()
        c.viewport = viewport
        applied = self._take_pending()
        c.apply_all(applied)

        imgui.backends.opengl3_new_frame()
        imgui.backends.glfw_new_frame()
        imgui.new_frame()
        if self.panel.probe.path is not None:
            self._frames_drawn += 1
            focused = bool(glfw.get_window_attrib(self.window, glfw.FOCUSED))
            size = list(self._window_size)
            self.panel.probe.value("app", {"focused": focused, "frames": min(self._frames_drawn, 10), "size": size})
            px = c.state.camera.project(c.state.target * c.state.scale, viewport)
            xywh = [viewport.x, viewport.y, viewport.width, viewport.height]
            self.panel.probe.value("scene.viewport", {"xywh": xywh})
            self.panel.probe.value("scene.target", {"px": [round(float(px[0]), 2), round(float(px[1]), 2)]})
        asked = self.panel.draw(c.state, *self._window_size)
        asked += self.gizmos.draw(c.state, viewport)
        if self.panel.probe.path is not None:
            x_px = c.state.camera.project(c.state.target * c.state.scale + (0.05, 0.0, 0.0), viewport)
            along = [round(float(x_px[0] - px[0]), 2), round(float(x_px[1] - px[1]), 2)]
            self.panel.probe.value("gizmo", {"hover": self.gizmos.wants_mouse, "x_axis_px": along})
        c.apply_all(asked)
        imgui.render()
        if self.scene_viewport() != viewport:  # the panel's edge was dragged, the status bar grew
            self.redraw.changed()
        if imgui.get_io().want_save_ini_settings or self.panel.sections_changed:
            self.save_layout()
        title = window_title(c.state.skeleton_path, c.state.motion_path, c.state.unsaved)
        if title != self._title:
            glfw.set_window_title(self.window, title)
            self._title = title

        busy = animating(c.state)
        c.tick(dt)
        self._playing = c.state.playing
        state = c.state
        self._scene = build_scene(state)
        fb_w, fb_h = self._fb_size
        win_w, _ = self._window_size
        screen = self.ctx.screen
        screen.use()
        screen.viewport = (0, 0, fb_w, fb_h)
        draw_data = imgui.get_draw_data()
        # Only what changed, when the back buffer keeps the last frame (None: everything).
        boxes = self.partial.boxes(self._scene, state.camera, viewport, draw_data, (fb_w, fb_h))
        if fb_w > 0 and fb_h > 0:  # the opaque panel and the scene cover every pixel: no clear
            # The framebuffer's size now, not screen.size: moderngl reads that once, when the
            # context is made, so after a resize the scene would land off by the change in height.
            scale = fb_w / max(win_w, 1)
            gl_vp = gl_viewport_for(viewport, fb_h, scale)
            for scissor in [None] if boxes is None else [gl_rect(b, fb_h, scale) for b in boxes]:
                self.renderer.draw(self._scene, state.camera, viewport, screen, gl_viewport=gl_vp, scissor=scissor)
        self._drawn_viewport = viewport
        screen.use()
        screen.viewport = (0, 0, fb_w, fb_h)
        render_within(draw_data, boxes)
        shot = state.pending_screenshot
        if shot:
            c.apply(self._screenshot(shot, fb_w, fb_h))
        self.partial.before_swap(screen)
        glfw.swap_buffers(self.window)
        t1 = time.perf_counter()
        ms = (t1 - t0) * 1000.0
        self.frame_ms.append(ms)
        c.apply(it.FrameTimed(ms))
        self.redraw.drawn(t1)
        if state.playing:
            tx, ty, _ = state.camera.project(self._scene.target, viewport)
            self._trail.add(t1, float(tx), float(ty))
        else:
            self._trail.clear()
        if applied or asked or busy or shot:
            self.redraw.changed()  # the panel was drawn before these took effect

    def frame_due(self) -> bool:
        """Whether a frame is due now (see :mod:`ik_viewer.viewer.redraw`)."""
        # imgui takes at most one press or release of each key and button per frame
        # (its trickled input queue): typed text needs a frame per key.
        backlog = len(imgui.get_current_context().input_events_queue) > 0
        busy = backlog or bool(self._pending) or animating(self.controller.state)
        return self.redraw.due(time.perf_counter(), busy)

    def wait_for_frame(self, deadline: float | None = None) -> bool:
        """Sleep in ``glfw.wait_events_timeout`` until a frame is due; True when one is.

        Events are handled in there (their callbacks queue intents and owe
        frames). Returns False when the window should close or, with a
        ``deadline`` (``time.perf_counter`` seconds), when it passes first.
        """
        while not self.should_close():
            if self.frame_due():
                return True
            now = time.perf_counter()
            if deadline is not None and now >= deadline:
                return False
            timeout = self.redraw.timeout(now)
            glfw.wait_events_timeout(timeout if deadline is None else min(timeout, deadline - now))
        return False

    def request_frame(self) -> None:
        """Owe one frame (for scripts that change the controller's state directly)."""
        self.redraw.changed()

    def _take_pending(self) -> list[it.Intent]:
        out, self._pending = self._pending, []
        return out

    def _screenshot(self, path: str, w: int, h: int) -> it.ScreenshotSaved | it.ScreenshotFailed:
        """Write the window's pixels as a PNG; the result is reported to the controller."""
        raw = self.ctx.screen.read(viewport=(0, 0, w, h), components=3, alignment=1)
        _ = self.ctx.error  # reading the screen can leave a GL error queued; clear it
        pixels = np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)[::-1]
        try:
            write_png(path, pixels)
        except IKViewerError as e:
            return it.ScreenshotFailed(path, str(e))
        return it.ScreenshotSaved(path)

    def should_close(self) -> bool:
        """True once the window was closed or Quit was asked for."""
        return bool(glfw.window_should_close(self.window)) or self.controller.state.quit_requested

    def run(
        self,
        max_frames: int | None = None,
        on_frame: Callable[[Viewer, int], None] | None = None,
        max_seconds: float | None = None,
    ) -> int:
        """Draw frames as they fall due until the window closes, ``max_frames`` were drawn or ``max_seconds`` passed.

        Args:
            max_frames: Stop after this many frames.
            on_frame: Called before waiting for each frame, with the frame's number
                (scripts and benchmarks inject input there).
            max_seconds: Stop after this long, even while idle.

        Returns:
            The number of frames drawn.
        """
        deadline = None if max_seconds is None else time.perf_counter() + max_seconds
        n = 0
        while max_frames is None or n < max_frames:
            if on_frame is not None:
                on_frame(self, n)
            if not self.wait_for_frame(deadline):
                break
            self.frame()
            n += 1
        return n

    def median_frame_ms(self, skip: int = 5) -> float:
        """Median frame time, leaving out the first ``skip`` frames (start-up) when there are more."""
        times = self.frame_ms.values()
        times = times[skip:] if times.size > skip else times
        return float(np.median(times)) if times.size else 0.0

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


def antialias_from_env() -> bool:
    """Anti-aliased edges unless ``IK_VIEWER_AA=0`` (plain meshes, hard edges)."""
    text = os.environ.get("IK_VIEWER_AA", "").strip()
    if text not in ("", "0", "1"):
        raise IKViewerError(f"IK_VIEWER_AA must be 0 or 1, got {text!r}")
    return text != "0"


def run_view(
    skeleton: str | None,
    motion: str | None,
    *,
    end: str | None = None,
    start: str | None = None,
    target: tuple[float, float, float] | None = None,
    locks: Sequence[LockSpec] = (),
    size: tuple[int, int] | None = None,
    vsync: bool = True,
    dump_state: str | None = None,
) -> float:
    """Open the viewer and run it until the window closes (``ik-viewer`` and ``ik-viewer view``).

    Args:
        skeleton: ASF or BVH file, or ``None`` for the bundled humanoid (and its walk).
        motion: AMC file for an ASF skeleton, or ``None``.
        end: Effector bone (default: a hand, or the deepest leaf).
        start: Last movable bone of the chain (default: ``lowerback`` or the root's child).
        target: The effector's target, world, file units (default: where the effector is).
        locks: DOFs locked at start; no DOFs locks the whole bone.
        size: Window size in screen coordinates (None: the size it had when last closed, else 1280x720).
        vsync: Wait for vertical sync on swap.
        dump_state: Write the final state as JSON there on exit.

    The layout (open sections, the panel's width, the window's size) is kept in
    ``$XDG_CONFIG_HOME/ik-viewer/imgui.ini`` (:mod:`ik_viewer.viewer.ini`).

    Returns:
        The median frame time, milliseconds.

    Raises:
        IKViewerError: A bad file or option (before a window opens), no display,
            or a dump file that cannot be written.
    """
    inputs, said = load_said(skeleton, motion, default_motion=True)
    layout_file = ini_path()
    saved = read_layout(layout_file)
    size = size or saved.size or (1280, 720)
    guess = Viewport(PANEL_WIDTH, 0, max(size[0] - PANEL_WIDTH, 1), size[1])
    state = state_from_inputs(inputs, guess, said)
    controller = Controller(state, guess, recent_file=recent_path())
    if skeleton is not None:  # files the user named are remembered as if opened in the panel
        controller.remember(inputs)
    # Bad options fail here, before a window opens; a target is solved towards in the first frame.
    controller.apply_all(option_intents(end=end, start=start, locks=locks, target=target), strict=True)
    viewer = Viewer(
        controller,
        size,
        vsync=vsync,
        probe_path=os.environ.get("IK_VIEWER_UI_PROBE"),
        antialias=antialias_from_env(),
        partial=partial_from_env(),
        layout_file=layout_file,
        saved=saved,
    )
    try:
        controller.apply(it.FrameAll(home=True), strict=True)  # now with the real viewport: the start-up view
        viewer.run()
        viewport = viewer.scene_viewport()
        data = state_json(controller.state, viewport, [viewer.median_frame_ms()])
    finally:
        viewer.close()
    if dump_state:
        write_state(dump_state, data)
    return float(data["frame_ms_median"])
