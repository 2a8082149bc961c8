"""The viewer's frame with a glTF character, against the same scene's stick figure and a bare draw of its triangles.

Issue #26's done-when: on llvmpipe, a character's drag frame costs at most 1.5x the stick figure's.
Each frame here is what the viewer does in a drag, without the window: the target moved
(``SetTarget``), the chain solved (``Controller.tick``), the scene built (``build_scene``: FK, the
joint matrices) and drawn by the viewer's :class:`Renderer` at 1280x720 into an EGL framebuffer,
then ``ctx.finish()`` (the GPU's work counted). Variants, in blocks that take turns so the load of
other processes falls on all alike:

* ``character``: the mesh (skinned in the vertex shader) and the bones over it;
* ``stick``: the same state with the mesh hidden (``ShowMesh(False)``): the bones alone;
* ``bare``: a plain program drawing the same triangles, unskinned and unlit, after a clear: the floor
  of putting that many triangles on the screen;
* ``clear``: the clear alone (in ``bare`` too).

Besides the ratios it prints the floor of the character / stick figure ratio while every triangle is drawn each
frame: ``(stick + bare - clear) / stick`` (the bones, plus the triangles at no cost but llvmpipe's own per
triangle). Each variant's median CPU time of the process (every llvmpipe thread) is printed beside the
wall-clock median: on a loaded machine it moves less.

Run:  python benchmarks/bench_character.py [CHARACTER] [--frames N]
      (default: the VRoid character of ../shared/characters, 22k vertices, 13 textures)
It prints each variant's median frame time and the ratios. Numbers on a shared 2-core machine are noisy.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import moderngl
import numpy as np
from _common import SAMPLES

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller
from ik_viewer.viewer.render.offscreen import create_egl_context, state_for_render
from ik_viewer.viewer.render.renderer import Renderer
from ik_viewer.viewer.render.scene import build_scene

SIZE = tuple(int(x) for x in __import__("os").environ.get("BENCH_SIZE", "1280x720").split("x"))
BARE_VERTEX = """#version 330 core
uniform mat4 u_view_proj;
in vec3 in_position;
void main() { gl_Position = u_view_proj * vec4(in_position, 1.0); }
"""
BARE_FRAGMENT = """#version 330 core
out vec4 f_color;
void main() { f_color = vec4(0.8, 0.8, 0.8, 1.0); }
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "character", nargs="?", default=str(SAMPLES.parent / "characters" / "VRoid_AnimeBoy" / "scene.gltf")
    )
    ap.add_argument("--frames", type=int, default=60, help="frames per block (5 blocks of each variant)")
    args = ap.parse_args()
    ctx = create_egl_context()
    color, depth = ctx.renderbuffer(SIZE, 4), ctx.depth_renderbuffer(SIZE)
    fbo = ctx.framebuffer(color, depth)
    vp = Viewport(0, 0, *SIZE)
    state = state_for_render(args.character, None, size=SIZE)
    assert state.character is not None, f"{args.character}: no mesh"
    ch = state.character
    c = Controller(state, vp)
    renderer = Renderer(ctx)
    start = c.state.target.copy()
    radius = 0.1 * c.state.height_m / max(c.state.scale, 1e-12)

    prog = ctx.program(vertex_shader=BARE_VERTEX, fragment_shader=BARE_FRAGMENT)
    bare = []
    for part in ch.parts:
        vbo = ctx.buffer(np.ascontiguousarray(part.vertices).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(part.triangles).tobytes())
        bare.append(ctx.vertex_array(prog, [(vbo, "3f 84x", "in_position")], index_buffer=ibo, index_element_size=4))

    def frame(k: int, variant: str) -> tuple[float, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        if variant == "clear":
            fbo.use()
            fbo.clear(0.1, 0.1, 0.1, 1.0)
        elif variant == "bare":
            fbo.use()
            fbo.clear(0.1, 0.1, 0.1, 1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            prog["u_view_proj"].write(c.state.camera.view_projection(vp).astype("f4").T.tobytes())  # type: ignore[union-attr]
            for vao in bare:
                vao.render(moderngl.TRIANGLES)
        else:
            a = 2 * np.pi * k / 90
            c.apply(it.SetTarget(tuple(start + radius * np.array([np.cos(a), np.sin(a), 0.5 * np.sin(2 * a)]))))
            c.tick(1 / 60)
            renderer.draw(build_scene(c.state), c.state.camera, vp, fbo)
        ctx.finish()
        return (time.perf_counter() - t0) * 1000, (time.process_time() - c0) * 1000

    variants = ("character", "stick", "bare", "clear")
    times: dict[str, list[float]] = {v: [] for v in variants}
    cpu: dict[str, list[float]] = {v: [] for v in variants}
    c.apply(it.BeginDrag())
    for block in range(5):
        for variant in variants:
            c.apply(it.ShowMesh(variant != "stick"))
            for k in range(args.frames):
                ms, cpu_ms = frame(block * args.frames + k, variant)
                if k >= 3:  # the first frames of a block upload (a texture, buffers)
                    times[variant].append(ms)
                    cpu[variant].append(cpu_ms)
    c.apply(it.EndDrag())
    med = {v: statistics.median(t) for v, t in times.items()}
    med_cpu = {v: statistics.median(t) for v, t in cpu.items()}
    print(f"{Path(args.character).name}: {ch.vertex_count} vertices, {ch.triangle_count} triangles, "
          f"{len(ch.textures)} textures, {len(c.state.skeleton.bones)} bones; {SIZE[0]}x{SIZE[1]}, "
          f"{ctx.info['GL_RENDERER']}")  # fmt: skip
    for v in times:
        print(f"  {v:9s} median {med[v]:7.2f} ms (CPU {med_cpu[v]:7.2f} ms) over {len(times[v])} frames")
    for m, what in ((med, "wall"), (med_cpu, "CPU")):
        floor = (m["stick"] + m["bare"] - m["clear"]) / m["stick"]
        print(f"  {what}: character / stick figure {m['character'] / m['stick']:.2f}x, "
              f"character / bare triangles {m['character'] / m['bare']:.2f}x, "
              f"floor drawing every triangle {floor:.2f}x")  # fmt: skip
    renderer.release()


if __name__ == "__main__":
    main()
