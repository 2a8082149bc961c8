"""Draws a :class:`SceneData` with moderngl. Reads the state, never changes it.

Bones are one instanced draw of a capsule template; joints, pins and the
target one instanced draw of a sphere; then the grid and the joint axes.
Instance buffers grow when needed and are reused from frame to frame, and
:meth:`Renderer.release` frees every GL object the renderer made.

Anti-aliasing: the scene is drawn into a multisampled framebuffer the size of
its viewport, resolved, and copied into the window (:meth:`Renderer.present`).
The window itself has no multisampling, so the panel costs no MSAA work; on
Mesa llvmpipe that halves the frame time compared with a multisampled window.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import moderngl
import numpy as np
from numpy.typing import NDArray

from .camera import OrbitCamera, Viewport
from .geometry import capsule_mesh, grid_lines, sphere_mesh
from .scene import BACKGROUND, GRID, GRID_HALF_EXTENT_M, GRID_SPACING_M, SceneData
from .shaders import load_program

BlitFn = Callable[[int, int, tuple[int, int, int, int], tuple[int, int, int, int]], None]

AMBIENT = 0.35
MSAA_SAMPLES = 4


class SceneTarget:
    """A multisampled colour+depth framebuffer and the texture it resolves into."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], samples: int) -> None:
        self.ctx = ctx
        self.size = size
        self.samples = min(samples, int(ctx.max_samples)) if samples > 1 else 0
        self.color = ctx.renderbuffer(size, 4, samples=self.samples)
        self.depth = ctx.depth_renderbuffer(size, samples=self.samples)
        self.fbo = ctx.framebuffer(self.color, self.depth)
        self.texture = ctx.texture(size, 4)
        self.resolved = ctx.framebuffer(self.texture)

    def release(self) -> None:
        ctx = self.ctx
        if ctx.fbo is not None and ctx.fbo.glo in (self.fbo.glo, self.resolved.glo):
            # Never leave a released framebuffer bound: the next one made would rebind it.
            (ctx.screen or ctx.detect_framebuffer(0)).use()
        for obj in (self.fbo, self.resolved, self.color, self.depth, self.texture):
            obj.release()


def _uniform(prog: moderngl.Program, name: str) -> moderngl.Uniform:
    """A uniform of a program (KeyError when the shader has no such uniform)."""
    return cast(moderngl.Uniform, prog[name])


def gl_viewport_for(viewport: Viewport, fb_height: int, scale: float = 1.0) -> tuple[int, int, int, int]:
    """GL viewport ``(x, y, w, h)`` in framebuffer pixels (origin bottom-left) of a window rectangle."""
    x = int(round(viewport.x * scale))
    w = max(int(round(viewport.width * scale)), 1)
    h = max(int(round(viewport.height * scale)), 1)
    y = fb_height - int(round(viewport.y * scale)) - h
    return x, y, w, h


class _InstanceBuffer:
    """A dynamic buffer that grows by doubling and tells when the VAO must be rebuilt."""

    def __init__(self, ctx: moderngl.Context, row_bytes: int, rows: int = 64) -> None:
        self.ctx = ctx
        self.row_bytes = row_bytes
        self.buffer = ctx.buffer(reserve=row_bytes * rows, dynamic=True)

    def upload(self, data: NDArray[np.float32]) -> bool:
        """Write rows; True when the buffer had to be replaced (rebuild the VAO)."""
        raw = np.ascontiguousarray(data, dtype=np.float32).tobytes()
        grown = False
        if len(raw) > self.buffer.size:
            size = self.buffer.size
            while size < len(raw):
                size *= 2
            self.buffer.release()
            self.buffer = self.ctx.buffer(reserve=size, dynamic=True)
            grown = True
        if raw:
            self.buffer.write(raw)
        return grown

    def release(self) -> None:
        self.buffer.release()


class Renderer:
    """The scene's GL objects for one context.

    Args:
        ctx: The moderngl context (window or EGL standalone).
    """

    def __init__(self, ctx: moderngl.Context, samples: int = MSAA_SAMPLES) -> None:
        self.ctx = ctx
        self.samples = samples
        self.target: SceneTarget | None = None
        self.present_prog = load_program(ctx, "present")
        self.present_vao = ctx.vertex_array(self.present_prog, [])
        self.capsule_prog = load_program(ctx, "capsule")
        self.sphere_prog = load_program(ctx, "sphere")
        self.grid_prog = load_program(ctx, "grid")
        self.lines_prog = load_program(ctx, "lines")

        cv, ci = capsule_mesh(segments=10, rings=2)
        sv, si = sphere_mesh(segments=12, rings=6)
        self.capsule_vbo = ctx.buffer(cv.tobytes())
        self.capsule_ibo = ctx.buffer(ci.tobytes())
        self.sphere_vbo = ctx.buffer(sv.tobytes())
        self.sphere_ibo = ctx.buffer(si.tobytes())
        self.grid_vbo = ctx.buffer(grid_lines(GRID_HALF_EXTENT_M, GRID_SPACING_M).tobytes())

        self.capsule_inst = _InstanceBuffer(ctx, 11 * 4)
        self.sphere_inst = _InstanceBuffer(ctx, 8 * 4)
        self.lines_buf = _InstanceBuffer(ctx, 6 * 4, rows=256)

        self.grid_vao = ctx.vertex_array(self.grid_prog, [(self.grid_vbo, "2f", "in_xz")])
        self.capsule_vao = self._capsule_vao()
        self.sphere_vao = self._sphere_vao()
        self.lines_vao = self._lines_vao()

    # -- VAOs ---------------------------------------------------------------------
    def _capsule_vao(self) -> moderngl.VertexArray:
        return self.ctx.vertex_array(
            self.capsule_prog,
            [
                (self.capsule_vbo, "4f", "in_offset_end"),
                (self.capsule_inst.buffer, "3f 3f 1f 4f/i", "i_start", "i_end", "i_radius", "i_color"),
            ],
            index_buffer=self.capsule_ibo,
            index_element_size=4,
        )

    def _sphere_vao(self) -> moderngl.VertexArray:
        return self.ctx.vertex_array(
            self.sphere_prog,
            [
                (self.sphere_vbo, "3f", "in_pos"),
                (self.sphere_inst.buffer, "3f 1f 4f/i", "i_center", "i_radius", "i_color"),
            ],
            index_buffer=self.sphere_ibo,
            index_element_size=4,
        )

    def _lines_vao(self) -> moderngl.VertexArray:
        return self.ctx.vertex_array(self.lines_prog, [(self.lines_buf.buffer, "3f 3f", "in_pos", "in_color")])

    # -- drawing ------------------------------------------------------------------
    def draw(
        self,
        scene: SceneData,
        camera: OrbitCamera,
        viewport: Viewport,
        framebuffer: moderngl.Framebuffer,
        framebuffer_scale: float = 1.0,
        clear: bool = True,
        gl_viewport: tuple[int, int, int, int] | None = None,
    ) -> None:
        """Draw the scene into ``viewport`` of ``framebuffer``.

        Args:
            scene: What to draw (display metres).
            camera: The view.
            viewport: Window-pixel rectangle (origin top-left).
            framebuffer: Target framebuffer (the window's screen or an offscreen one).
            framebuffer_scale: Framebuffer pixels per window pixel (2 on a Retina screen).
            clear: Clear the whole framebuffer first.
            gl_viewport: GL viewport in framebuffer pixels (bottom-left origin);
                by default the one matching ``viewport``.
        """
        ctx = self.ctx
        framebuffer.use()
        if clear:
            framebuffer.viewport = (0, 0, framebuffer.width, framebuffer.height)
            framebuffer.clear(*BACKGROUND)
        framebuffer.viewport = gl_viewport or gl_viewport_for(viewport, framebuffer.height, framebuffer_scale)
        ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.disable(moderngl.BLEND)

        vp = camera.view_projection(viewport).astype("f4")
        mvp_bytes = vp.T.tobytes()  # GLSL matrices are column-major
        eye = tuple(float(x) for x in camera.eye)

        if len(scene.capsules):
            if self.capsule_inst.upload(scene.capsules):
                self.capsule_vao.release()
                self.capsule_vao = self._capsule_vao()
            _uniform(self.capsule_prog, "u_view_proj").write(mvp_bytes)
            _uniform(self.capsule_prog, "u_eye").value = eye
            _uniform(self.capsule_prog, "u_ambient").value = AMBIENT
            self.capsule_vao.render(moderngl.TRIANGLES, instances=len(scene.capsules))

        if len(scene.spheres):
            if self.sphere_inst.upload(scene.spheres):
                self.sphere_vao.release()
                self.sphere_vao = self._sphere_vao()
            _uniform(self.sphere_prog, "u_view_proj").write(mvp_bytes)
            _uniform(self.sphere_prog, "u_eye").value = eye
            _uniform(self.sphere_prog, "u_ambient").value = AMBIENT
            self.sphere_vao.render(moderngl.TRIANGLES, instances=len(scene.spheres))

        ctx.disable(moderngl.CULL_FACE)
        if len(scene.lines):
            if self.lines_buf.upload(scene.lines):
                self.lines_vao.release()
                self.lines_vao = self._lines_vao()
            _uniform(self.lines_prog, "u_view_proj").write(mvp_bytes)
            self.lines_vao.render(moderngl.LINES, vertices=len(scene.lines))

        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        _uniform(self.grid_prog, "u_view_proj").write(mvp_bytes)
        _uniform(self.grid_prog, "u_ground_y").value = scene.ground_y
        _uniform(self.grid_prog, "u_color").value = GRID
        _uniform(self.grid_prog, "u_fade").value = (GRID_HALF_EXTENT_M * 0.5, GRID_HALF_EXTENT_M)
        self.grid_vao.render(moderngl.LINES)
        ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)

    def present(
        self,
        scene: SceneData,
        camera: OrbitCamera,
        viewport: Viewport,
        screen: moderngl.Framebuffer,
        screen_size: tuple[int, int],
        framebuffer_scale: float = 1.0,
        blit: BlitFn | None = None,
    ) -> None:
        """Draw the scene anti-aliased into ``viewport`` of the window's ``screen``.

        Args:
            screen_size: The window's framebuffer size now, pixels
                (``glfw.get_framebuffer_size``). Not ``screen.size``: moderngl
                reads that once, when the context is made, so after a resize it
                is stale and the scene would land off by the change in height.
            blit: ``glBlitFramebuffer`` bound for this context, when available:
                the samples are then resolved straight into the window, which
                on llvmpipe saves about 4 ms over resolving into a texture and
                drawing it.
        """
        x, y, w, h = gl_viewport_for(viewport, screen_size[1], framebuffer_scale)
        if self.target is None or self.target.size != (w, h):
            if self.target is not None:
                self.target.release()
            self.target = SceneTarget(self.ctx, (w, h), self.samples)
        t = self.target
        self.draw(scene, camera, viewport, t.fbo, gl_viewport=(0, 0, w, h))
        if blit is not None:
            blit(t.fbo.glo, screen.glo, (0, 0, w, h), (x, y, w, h))
            screen.use()
            return
        self.ctx.copy_framebuffer(t.resolved, t.fbo)
        screen.use()
        screen.viewport = (x, y, w, h)
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        t.texture.use(0)
        _uniform(self.present_prog, "u_image").value = 0
        self.present_vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        """Free every GL object made by this renderer."""
        if self.target is not None:
            self.target.release()
            self.target = None
        for obj in (
            self.present_vao,
            self.present_prog,
            self.capsule_vao,
            self.sphere_vao,
            self.lines_vao,
            self.grid_vao,
            self.capsule_vbo,
            self.capsule_ibo,
            self.sphere_vbo,
            self.sphere_ibo,
            self.grid_vbo,
            self.capsule_prog,
            self.sphere_prog,
            self.grid_prog,
            self.lines_prog,
        ):
            obj.release()
        self.capsule_inst.release()
        self.sphere_inst.release()
        self.lines_buf.release()
