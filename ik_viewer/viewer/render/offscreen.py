"""``ik-viewer render``: the viewer's scene, without the panel, drawn offscreen through EGL.

The state is built by the controller from intents, as in the window; this
module only reads it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import moderngl
import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, shown_path
from ik_viewer.formats.inputs import check_outputs
from ik_viewer.formats.start import start_pose
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import OrbitCamera, Viewport
from ik_viewer.viewer.controller import Controller, load_said, option_intents, state_from_inputs
from ik_viewer.viewer.state import ViewerState

from .drawable import check_drawable
from .png import write_png
from .renderer import Renderer
from .scene import SceneData, build_scene


def create_egl_context() -> moderngl.Context:
    """A standalone OpenGL 3.3+ context through EGL (needs no display).

    Raises:
        IKViewerError: EGL or a usable driver is missing.
    """
    try:
        return moderngl.create_standalone_context(backend="egl", require=330)  # type: ignore[arg-type]
    except Exception as e:  # glcontext raises plain Exceptions
        raise IKViewerError(
            f"cannot create an EGL OpenGL context ({e}); install libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri"
        ) from None


def check_size(size: tuple[int, int], info: Mapping[str, Any]) -> None:
    """Check an image size against the driver's limits (``ctx.info``) before any framebuffer is made.

    Raises:
        IKViewerError: A side larger than the largest renderbuffer or viewport the driver allows.
    """
    w, h = size
    rb = int(info.get("GL_MAX_RENDERBUFFER_SIZE") or 2**31)  # unknown: no limit of its own
    vw, vh = info.get("GL_MAX_VIEWPORT_DIMS") or (rb, rb)
    max_w, max_h = min(rb, int(vw)), min(rb, int(vh))
    if not (0 < w <= max_w and 0 < h <= max_h):
        raise IKViewerError(f"--size {w}x{h}: this OpenGL driver draws images of at most {max_w}x{max_h}")


def render_scene(
    ctx: moderngl.Context, scene: SceneData, camera: OrbitCamera, size: tuple[int, int], renderer: Renderer
) -> NDArray[np.uint8]:
    """Draw ``scene`` over a whole ``size`` image offscreen: ``(h, w, 3)`` uint8 pixels, first row at the top."""
    color = ctx.renderbuffer(size, 4)
    depth = ctx.depth_renderbuffer(size)
    fbo = ctx.framebuffer(color, depth)
    try:
        renderer.draw(scene, camera, Viewport(0, 0, size[0], size[1]), fbo)
        raw = fbo.read(components=3, alignment=1)
        return np.frombuffer(raw, dtype=np.uint8).reshape(size[1], size[0], 3)[::-1].copy()
    finally:
        (ctx.screen or ctx.detect_framebuffer(0)).use()  # never leave a released framebuffer bound
        for obj in (fbo, color, depth):
            obj.release()


def render_state(
    ctx: moderngl.Context, state: ViewerState, size: tuple[int, int], renderer: Renderer | None = None
) -> NDArray[np.uint8]:
    """Draw the state's scene over the whole image; returns ``(h, w, 3)`` uint8 pixels, first row at the top."""
    r = renderer or Renderer(ctx)
    try:
        return render_scene(ctx, build_scene(state), state.camera, size, r)
    finally:
        if renderer is None:
            r.release()


def state_for_render(
    skeleton: str | None,
    motion: str | None,
    frame: int | None = None,
    target: tuple[float, float, float] | None = None,
    size: tuple[int, int] = (1280, 720),
    animation: str | None = None,
    mesh: bool = True,
) -> ViewerState:
    """The state ``ik-viewer render`` draws: the frame, and the chain solved towards ``target``.

    Built from the intents the panel sends (SetFrame, SetTarget, Solve,
    FrameAll), applied strictly: a bad frame or target raises.

    Raises:
        IKViewerError: A bad file, a frame the motion does not have (or no
            motion), a non-finite target, a scene beyond float32's reach (:func:`check_drawable`).
    """
    inputs, said = load_said(skeleton, motion, default_motion=True, animation=animation)
    first = start_pose(inputs.skeleton, inputs.motion, frame)
    check_drawable(inputs, target)
    viewport = Viewport(0, 0, size[0], size[1])
    state = state_from_inputs(inputs, viewport, said)
    controller = Controller(state, viewport)
    intents = option_intents(frame_index=first.index, target=target, mesh=mesh)
    if target is not None:
        intents.append(it.Solve())
    intents.append(it.FrameAll())
    controller.apply_all(intents, strict=True)
    return controller.state


def render_png(
    skeleton: str | None,
    motion: str | None,
    *,
    frame: int | None = None,
    target: tuple[float, float, float] | None = None,
    out: str,
    size: tuple[int, int] = (1280, 720),
    animation: str | None = None,
    mesh: bool = True,
) -> tuple[str, ...]:
    """Draw the scene without the panel to a PNG through EGL (``ik-viewer render``; needs no display).

    Args:
        skeleton: ASF file, or ``None`` for the bundled humanoid (and its walk).
        motion: AMC file for that skeleton, or ``None``.
        frame: Frame number as written in the AMC (default: the first frame).
        target: Solve the chain towards this point first; world, file units.
        out: The PNG file to write.
        size: Image size in pixels.
        animation: A glTF file's animation, by name or index (None: the first).
        mesh: Draw a glTF character's skinned meshes, the bones over them (False: the bones only).

    Returns:
        The warnings of opening the files (``state.warnings``: a BVH file without
        frames, saved edits that were not reopened), for the caller to show.

    Raises:
        IKViewerError: ``out`` not named ``.png`` (PNG is the one image format written); a bad
            file, frame or target; a size larger than the driver draws; no EGL; a PNG that cannot
            be written.
    """
    check_outputs([out], [skeleton, motion])
    if Path(out).suffix.lower() != ".png":
        raise IKViewerError(f"--out {shown_path(out)}: render writes PNG images only; name the file .png")
    state = state_for_render(skeleton, motion, frame, target, size, animation, mesh)
    ctx = create_egl_context()
    try:
        check_size(size, ctx.info)
        pixels = render_state(ctx, state, size)
    finally:
        ctx.release()
    write_png(out, pixels)
    return state.warnings
