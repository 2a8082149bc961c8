"""Draws a :class:`SceneData` with moderngl. Reads the state, never changes it.

Anti-aliased (the default): every capsule and sphere is one instance of a
ray-cast impostor (``shaders/impostor.glsl``, a sphere being a capsule whose
ends coincide), drawn in one instanced call, far instances first. The pixel's
coverage comes from its distance to the silhouette, so edges are smooth with
one sample per pixel: no multisampled framebuffer, no resolve, no copy into the
window. Then the grid and the joint axes, as smoothed lines.

Instances whose alpha is below 1 (a translucent "ghost", say) are drawn after
the opaque ones, far first, without writing depth. To draw something more,
append rows to ``SceneData.capsules`` (``start, end, radius, rgba``) or
``SceneData.spheres`` (``centre, radius, rgba``): :func:`impostor_rows` takes
them as they come.

Without anti-aliasing (``antialias=False``) the same instances are drawn as lit
triangle meshes (``capsule.glsl``, ``sphere.glsl``): the plain path, and the
benchmark's bare-window floor.

``scissor`` limits a draw to a rectangle of the framebuffer: the window redraws
only the pixels that changed (:mod:`ik_viewer.viewer.render.damage`).

Instance buffers grow when needed and are reused from frame to frame, and
:meth:`Renderer.release` frees every GL object the renderer made.
"""

from __future__ import annotations

import math
from typing import cast

import moderngl
import numpy as np
from numpy.typing import NDArray

from ik_viewer.viewer.camera import OrbitCamera, Viewport

from .geometry import box_mesh, capsule_mesh, grid_lines, sphere_mesh
from .meshes import MeshDraw
from .scene import BACKGROUND, GRID, GRID_HALF_EXTENT_M, GRID_SPACING_M, SceneData
from .shaders import load_program

AMBIENT = 0.35
IN_FRONT_DEPTH = 1e-3
"""Over a character's mesh the bones' depths are scaled by this: in front of the mesh (whose depths are larger
but for a surface almost at the near plane), and still in their own order."""
AA_MARGIN_PX = 1.5
"""How far the impostor boxes reach past the silhouette, pixels: room for the anti-aliased fringe."""
GL_LINE_SMOOTH = 0x0B20
SEPARATE_BLEND = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
"""Colour blends by alpha; the framebuffer's alpha stays 1 (a compositor would show through otherwise)."""

Rect = tuple[int, int, int, int]
"""``(x, y, w, h)`` in framebuffer pixels, origin bottom-left (GL's)."""


def _uniform(prog: moderngl.Program, name: str) -> moderngl.Uniform:
    """A uniform of a program (KeyError when the shader has no such uniform)."""
    return cast(moderngl.Uniform, prog[name])


def gl_viewport_for(viewport: Viewport, fb_height: int, scale: float = 1.0) -> Rect:
    """GL viewport ``(x, y, w, h)`` in framebuffer pixels (origin bottom-left) of a window rectangle."""
    x = int(round(viewport.x * scale))
    w = max(int(round(viewport.width * scale)), 1)
    h = max(int(round(viewport.height * scale)), 1)
    y = fb_height - int(round(viewport.y * scale)) - h
    return x, y, w, h


def impostor_rows(
    scene: SceneData, eye: NDArray[np.float64], forward: NDArray[np.float64]
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The scene's capsules and spheres as capsule rows, in drawing order.

    Returns:
        ``(opaque, translucent)``: ``(n, 11)`` float32 rows ``start, end, radius,
        rgba`` (a sphere's start and end are its centre), each sorted far to
        near along ``forward`` (so an anti-aliased edge blends over what is
        behind it); rows whose alpha is below 1 are the translucent ones.
    """
    sph = scene.spheres
    rows = np.empty((len(scene.capsules) + len(sph), 11), dtype=np.float32)
    rows[: len(scene.capsules)] = scene.capsules
    s = rows[len(scene.capsules) :]
    s[:, 0:3] = sph[:, 0:3]
    s[:, 3:6] = sph[:, 0:3]
    s[:, 6:11] = sph[:, 3:8]
    depth = ((rows[:, 0:3] + rows[:, 3:6]) * 0.5 - eye) @ forward
    order = np.argsort(-depth, kind="stable")
    rows = rows[order]
    clear = rows[:, 10] < 1.0
    return rows[~clear], rows[clear]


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


class _Instanced:
    """One instanced draw: a template mesh, a program, and a growing per-instance buffer."""

    def __init__(
        self,
        ctx: moderngl.Context,
        program: str,
        mesh: tuple[NDArray[np.float32], NDArray[np.uint32]],
        vertex: tuple[str, ...],
        instance: tuple[str, ...],
    ) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, program)
        self.vbo = ctx.buffer(mesh[0].tobytes())
        self.ibo = ctx.buffer(mesh[1].tobytes())
        self.vertex = vertex
        self.instance = instance
        row_floats = sum(int(f[0]) for f in instance[0].removesuffix("/i").split())
        self.inst = _InstanceBuffer(ctx, row_floats * 4)
        self.vao = self._vao()

    def _vao(self) -> moderngl.VertexArray:
        return self.ctx.vertex_array(
            self.prog,
            [(self.vbo, *self.vertex), (self.inst.buffer, *self.instance)],
            index_buffer=self.ibo,
            index_element_size=4,
        )

    def render(self, rows: NDArray[np.float32]) -> None:
        if not len(rows):
            return
        if self.inst.upload(rows):
            self.vao.release()
            self.vao = self._vao()
        self.vao.render(moderngl.TRIANGLES, instances=len(rows))

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.ibo, self.prog):
            obj.release()
        self.inst.release()


CAPSULE_INSTANCE = ("3f 3f 1f 4f/i", "i_start", "i_end", "i_radius", "i_color")


class Renderer:
    """The scene's GL objects for one context.

    Args:
        ctx: The moderngl context (window or EGL standalone).
        antialias: Ray-cast impostors with analytic anti-aliasing (True), or
            plain lit meshes with hard edges (False).
    """

    def __init__(self, ctx: moderngl.Context, antialias: bool = True) -> None:
        self.ctx = ctx
        self.antialias = antialias
        self.grid_prog = load_program(ctx, "grid")
        self.lines_prog = load_program(ctx, "lines")
        self.grid_vbo = ctx.buffer(grid_lines(GRID_HALF_EXTENT_M, GRID_SPACING_M).tobytes())
        self.grid_vao = ctx.vertex_array(self.grid_prog, [(self.grid_vbo, "2f", "in_xz")])
        self.lines_buf = _InstanceBuffer(ctx, 6 * 4, rows=256)
        self.lines_vao = self._lines_vao()
        self.draws: list[_Instanced] = []
        self.meshes: MeshDraw | None = None  # made when a character is first drawn
        if antialias:
            self.impostors = _Instanced(ctx, "impostor", box_mesh(), ("4f", "in_offset_end"), CAPSULE_INSTANCE)
            self.draws = [self.impostors]
        else:
            self.capsules = _Instanced(
                ctx, "capsule", capsule_mesh(segments=10, rings=2), ("4f", "in_offset_end"), CAPSULE_INSTANCE
            )
            self.spheres = _Instanced(
                ctx,
                "sphere",
                sphere_mesh(segments=12, rings=6),
                ("3f", "in_pos"),
                ("3f 1f 4f/i", "i_center", "i_radius", "i_color"),
            )
            self.draws = [self.capsules, self.spheres]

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
        gl_viewport: Rect | None = None,
        scissor: Rect | None = None,
    ) -> None:
        """Draw the scene into ``viewport`` of ``framebuffer``.

        Args:
            scene: What to draw (display metres).
            camera: The view.
            viewport: Window-pixel rectangle (origin top-left).
            framebuffer: Target framebuffer (the window's screen or an offscreen one).
            framebuffer_scale: Framebuffer pixels per window pixel (2 on a Retina screen).
            clear: Clear the viewport (within ``scissor``) to the background first.
            gl_viewport: GL viewport in framebuffer pixels (bottom-left origin);
                by default the one matching ``viewport`` in a framebuffer of
                ``framebuffer.height`` rows.
            scissor: Touch only this rectangle (framebuffer pixels, bottom-left origin).
        """
        ctx = self.ctx
        framebuffer.use()
        gl_vp = gl_viewport or gl_viewport_for(viewport, framebuffer.height, framebuffer_scale)
        framebuffer.viewport = gl_vp
        area = _intersect(gl_vp, scissor) if scissor is not None else gl_vp
        if area is None:
            return
        framebuffer.scissor = area
        if clear:
            framebuffer.clear(*BACKGROUND)
        vp = camera.view_projection(viewport).astype("f4")
        mvp_bytes = vp.T.tobytes()  # GLSL matrices are column-major
        eye, forward = camera.eye, camera.forward

        ctx.enable(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.blend_func = SEPARATE_BLEND  # type: ignore[assignment]  # moderngl takes 2 or 4; the stub says 2
        ctx.enable_direct(GL_LINE_SMOOTH)
        # The grid first, as a decal under everything: an anti-aliased edge drawn later blends over its lines.
        framebuffer.depth_mask = False
        _uniform(self.grid_prog, "u_view_proj").write(mvp_bytes)
        _uniform(self.grid_prog, "u_ground_y").value = scene.ground_y
        _uniform(self.grid_prog, "u_color").value = GRID
        _uniform(self.grid_prog, "u_fade").value = (GRID_HALF_EXTENT_M * 0.5, GRID_HALF_EXTENT_M)
        self.grid_vao.render(moderngl.LINES)
        framebuffer.depth_mask = True

        if scene.mesh is not None:  # the character, then the bones over it (their depths squeezed in front)
            if self.meshes is None:
                self.meshes = MeshDraw(ctx)
            self.meshes.draw(scene.mesh, framebuffer, mvp_bytes, (float(eye[0]), float(eye[1]), float(eye[2])), AMBIENT)

        for d in self.draws:
            _uniform(d.prog, "u_view_proj").write(mvp_bytes)
            _uniform(d.prog, "u_eye").value = tuple(float(x) for x in eye)
            _uniform(d.prog, "u_ambient").value = AMBIENT
        if self.antialias:
            prog = self.impostors.prog
            _uniform(prog, "u_forward").value = tuple(float(x) for x in forward)
            _uniform(prog, "u_px_per_unit").value = gl_vp[3] / (2.0 * math.tan(math.radians(camera.fov_y) / 2.0))
            _uniform(prog, "u_margin_px").value = AA_MARGIN_PX
            _uniform(prog, "u_aa").value = 1.0
            _uniform(prog, "u_depth_scale").value = 1.0 if scene.mesh is None else IN_FRONT_DEPTH
            opaque, translucent = impostor_rows(scene, eye, forward)
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = "front"  # the boxes' far sides: the camera may be inside a box
            self.impostors.render(opaque)
            framebuffer.depth_mask = False
            self.impostors.render(translucent)
            framebuffer.depth_mask = True
            ctx.cull_face = "back"
        else:
            ctx.enable(moderngl.CULL_FACE)
            caps, sph = scene.capsules, scene.spheres
            self.capsules.render(caps[caps[:, 10] >= 1.0])
            self.spheres.render(sph[sph[:, 7] >= 1.0])
            framebuffer.depth_mask = False
            self.capsules.render(caps[caps[:, 10] < 1.0])
            self.spheres.render(sph[sph[:, 7] < 1.0])
            framebuffer.depth_mask = True

        ctx.disable(moderngl.CULL_FACE)
        if len(scene.lines):
            if self.lines_buf.upload(scene.lines):
                self.lines_vao.release()
                self.lines_vao = self._lines_vao()
            _uniform(self.lines_prog, "u_view_proj").write(mvp_bytes)
            self.lines_vao.render(moderngl.LINES, vertices=len(scene.lines))
        ctx.disable_direct(GL_LINE_SMOOTH)
        ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        framebuffer.scissor = None  # type: ignore[assignment]  # None turns the scissor test off

    def release(self) -> None:
        """Free every GL object made by this renderer."""
        for d in self.draws:
            d.release()
        if self.meshes is not None:
            self.meshes.release()
        for obj in (self.lines_vao, self.grid_vao, self.grid_vbo, self.grid_prog, self.lines_prog):
            obj.release()
        self.lines_buf.release()


def _intersect(a: Rect, b: Rect) -> Rect | None:
    """The overlap of two rectangles, or None when they do not overlap."""
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    return (x0, y0, x1 - x0, y1 - y0) if x1 > x0 and y1 > y0 else None
