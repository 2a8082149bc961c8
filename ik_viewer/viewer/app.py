"""``ik-viewer view``: the frame loop around the window, and :func:`run_view`.

Each frame, in a fixed order: poll events (mouse and keys become intents),
apply them, draw the panel (more intents), apply those, advance the
controller (playback, solver), draw the scene, draw the panel, swap. The
window, its callbacks and the layout file are :mod:`ik_viewer.viewer.window`.

Frames are drawn only when one is due (:mod:`ik_viewer.viewer.redraw`); in
between, the loop sleeps in ``glfw.wait_events_timeout``, so an idle window
costs almost no CPU. Frame times count a frame's work, never that sleep.
"""

from __future__ import annotations

# imgui-bundle must be imported before glfw: it points pyGLFW at its own GLFW
# build so that the process has exactly one.
from imgui_bundle import imgui  # isort: skip
import glfw  # isort: skip

import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ik_viewer.errors import IKViewerError
from ik_viewer.files import check_writable
from ik_viewer.formats.inputs import check_outputs
from ik_viewer.formats.start import LockSpec

from . import intents as it
from .camera import Viewport
from .controller import Controller, load_said, option_intents, state_from_inputs
from .dump import state_json, write_state
from .ini import ini_path, read_layout
from .layout import PANEL_WIDTH, window_title
from .recent import recent_path
from .redraw import animating
from .render.drawable import check_drawable
from .render.partial import gl_rect, partial_from_env, render_within
from .render.png import write_png
from .render.renderer import gl_viewport_for
from .render.scene import build_scene
from .timing import FrameTimes
from .window import Window

FRAME_HISTORY = 20_000


class Viewer(Window):
    """The frame loop of a :class:`~ik_viewer.viewer.window.Window` (same arguments)."""

    def __init__(self, controller: Controller, *args: Any, **kwargs: Any) -> None:
        # Preallocated, so a viewer left open for hours does not grow: the median
        # in --dump-state is over the last FRAME_HISTORY frames.
        self.frame_ms = FrameTimes(FRAME_HISTORY)
        self._frames_drawn = 0
        self._playing = False  # playback ran through the last frame: its dt counts
        super().__init__(controller, *args, **kwargs)
        self._last = time.perf_counter()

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
            self.panel.probe.value("app", {"focused": focused, "frames": self._frames_drawn, "size": size})
            px = c.state.camera.project(c.state.target * c.state.scale, viewport)
            xywh = [viewport.x, viewport.y, viewport.width, viewport.height]
            self.panel.probe.value("scene.viewport", {"xywh": xywh})
            self.panel.probe.value("scene.target", {"px": [round(float(px[0]), 2), round(float(px[1]), 2)]})
            cam = c.state.camera
            self.panel.probe.value("camera", {"yaw": float(cam.yaw), "pitch": float(cam.pitch)})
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
    animation: str | None = None,
    mesh: bool = True,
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
        dump_state: Write the final state as JSON there on exit (refused before the window opens
            when it names an input, or its folder is missing or read-only).
        animation: A glTF file's animation, by name or index (None: the first).
        mesh: Draw a glTF character's skinned meshes (False: the bones only; the panel's Show mesh).

    The layout (open sections, the panel's width, the window's size) is kept in
    ``imgui.ini`` in the user's config folder (:mod:`ik_viewer.viewer.ini`).

    Returns:
        The median frame time, milliseconds.

    Raises:
        IKViewerError: A bad file or option (before a window opens), no display,
            or a dump file that cannot be written.
    """
    inputs, said = load_said(skeleton, motion, default_motion=True, animation=animation)
    check_drawable(inputs, target)  # as render's: a scene float32 cannot hold is refused before the window
    if dump_state:  # never an input, and never found unwritable only after the session
        check_outputs([dump_state], inputs.files)
        check_writable(dump_state)
    layout_file = ini_path()
    saved = read_layout(layout_file)
    size = size or saved.size or (1280, 720)
    guess = Viewport(PANEL_WIDTH, 0, max(size[0] - PANEL_WIDTH, 1), size[1])
    state = state_from_inputs(inputs, guess, said)
    controller = Controller(state, guess, recent_file=recent_path())
    if skeleton is not None:  # files the user named are remembered as if opened in the panel
        controller.remember(inputs)
    # Bad options fail here, before a window opens; a target is solved towards in the first frame.
    controller.apply_all(option_intents(end=end, start=start, locks=locks, target=target, mesh=mesh), strict=True)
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
