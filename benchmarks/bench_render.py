"""Frame time and memory of the interactive viewer, under Xvfb with the real window and panel.

What it measures (issue #4, "Speed and resources"):

1. The median frame time at 1280x720 with the panel, a full CMU skeleton and
   the target dragged with the mouse: the pointer events go through the
   window's own input path (imgui's GLFW callbacks, which chain to the
   viewer's), and the pointer circles, so the solver has work in every frame.
   vsync off. A frame's time is its work (events, panel, solve, draw, swap);
   the viewer draws only when a frame is due and never counts the time it
   waits for events.

   The floor, drawn by this script in the same run: a bare 1280x720 window
   beside the viewer's (the Xvfb screen is two windows wide) that draws the
   same instances (the scene of the viewer's last frame, over the whole
   window, no panel) and swaps, once with plain meshes and no anti-aliasing
   and once with the viewer's anti-aliased impostors; the floor is the
   cheaper. Blocks of frames of each variant take turns (bare, viewer, bare,
   viewer with anti-aliasing off, ...), so load from other processes falls on
   all of them alike; the ratios printed are of medians over all their blocks.
2. Memory over 10,000 frames: resident set size (RSS) sampled along the way.
3. Memory over 100 skeleton reloads through the controller (the panel's Load
   path), and the number of live moderngl buffers before and after, to show
   that GPU buffers are released rather than piling up.
4. Idle: CPU time and frames drawn over a few seconds with no input.

Run:  python benchmarks/bench_render.py            (about 5 minutes)
      python benchmarks/bench_render.py --frames-only (1. only)
      ... --motion                                    (the walk loaded: the strip and the timeline drawn)
      python benchmarks/bench_render.py --quick    (fewer frames, for a smoke test)

It starts its own Xvfb unless --display is given. Numbers on a shared 2-core
machine are noisy: compare the ratios printed, which come from the same run.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from _common import SAMPLES


def rss_mib() -> float:
    """Resident set size of this process, MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def start_xvfb() -> tuple[subprocess.Popen[bytes], str]:
    if shutil.which("Xvfb") is None:
        sys.exit("Xvfb is not installed (apt-get install xvfb), or pass --display")
    for n in range(200, 260):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            break
    proc = subprocess.Popen(
        # Two windows wide: the bare window sits beside the viewer's, neither covering the other.
        ["Xvfb", f":{n}", "-screen", "0", "2560x720x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 10
    while not Path(f"/tmp/.X11-unix/X{n}").exists():
        if time.monotonic() > deadline or proc.poll() is not None:
            sys.exit("Xvfb did not start")
        time.sleep(0.05)
    time.sleep(0.2)
    return proc, f":{n}"


def live_buffers() -> int:
    """moderngl buffers that are still alive (not released)."""
    import moderngl

    gc.collect()
    return sum(
        1 for o in gc.get_objects() if isinstance(o, moderngl.Buffer) and type(o.mglo).__name__ != "InvalidObject"
    )


class Drag:
    """A mouse drag of the target through the window's input path, one pointer event per frame.

    The events go to imgui's GLFW callbacks, which chain to the viewer's, exactly
    as a real pointer's do; the real pointer is warped along so that imgui's own
    per-frame cursor query agrees.
    """

    RADIUS_PX = 60.0
    PERIOD = 240  # frames per circle

    def __init__(self, viewer: Any) -> None:
        self.v = viewer
        self.grab = (0.0, 0.0)
        self.k = 0  # pointer events so far: the circle goes on across runs

    def _pointer(self, x: float, y: float) -> None:
        import glfw
        from imgui_bundle import imgui

        glfw.set_cursor_pos(self.v.window, x, y)
        imgui.backends.glfw_cursor_pos_callback(self.v._addr, x, y)

    def press(self) -> None:
        """Put the pointer on the target and press the left button."""
        import glfw
        from imgui_bundle import imgui

        self.v.run(max_frames=3)  # the start-up frames: the target's pixel is known
        s = self.v.controller.state
        px = s.camera.project(s.target * s.scale, self.v.scene_viewport())
        self.grab = (float(px[0]), float(px[1]))
        self._pointer(*self.grab)
        imgui.backends.glfw_mouse_button_callback(self.v._addr, glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0)
        self.v.run(max_frames=1)
        if self.v.pointer.mode.value != "drag_target":
            sys.exit(f"the press at {self.grab} did not grab the target ({self.v.pointer.mode})")

    def step(self, v: Any, n: int) -> None:
        """Move the pointer to the next point of the circle (``on_frame`` of ``Viewer.run``)."""
        self.k += 1
        a = 2 * math.pi * self.k / self.PERIOD
        self._pointer(self.grab[0] + self.RADIUS_PX * (math.cos(a) - 1), self.grab[1] + self.RADIUS_PX * math.sin(a))

    def release(self) -> None:
        import glfw
        from imgui_bundle import imgui

        imgui.backends.glfw_mouse_button_callback(self.v._addr, glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0)
        self.v.run(max_frames=1)


TARGET_RATIO = 1.25
"""Issue 10: the viewer's frame while dragging is at most this many times the bare-window floor."""
BARE = "bare window, plain meshes, no AA"
BARE_AA = "bare window, anti-aliased impostors"
VIEWER = "viewer, anti-aliased (default)"
VIEWER_NO_AA = "viewer, IK_VIEWER_AA=0"
BLOCK = 50
"""Frames per block; the variants take turns block by block."""


class BareWindow:
    """The floor: a 1280x720 window with no panel that draws the viewer's scene over all of it, plain meshes.

    Beside the viewer's window (x = 1280), with its own GL context; :meth:`frame`
    makes that context current and :meth:`done` gives the viewer's back.
    """

    def __init__(self, viewer: Any, antialias: bool = False) -> None:
        import glfw
        import moderngl

        from ik_viewer.viewer.render.renderer import Renderer

        self.viewer = viewer
        glfw.window_hint(glfw.RESIZABLE, False)
        self.window = glfw.create_window(1280, 720, "bare", None, None)
        glfw.set_window_pos(self.window, 1280, 0)
        glfw.make_context_current(self.window)
        glfw.swap_interval(0)
        self.ctx = moderngl.create_context(require=330)
        self.renderers = {False: Renderer(self.ctx, antialias=False), True: Renderer(self.ctx, antialias=True)}
        self.done()

    def frame(self, antialias: bool) -> float:
        """One bare frame (poll, clear, draw, swap); its time, ms."""
        import glfw

        from ik_viewer.viewer.camera import Viewport

        t0 = time.perf_counter()
        glfw.poll_events()
        s = self.viewer.controller.state
        self.renderers[antialias].draw(self.viewer._scene, s.camera, Viewport(0, 0, 1280, 720), self.ctx.screen)
        glfw.swap_buffers(self.window)
        return (time.perf_counter() - t0) * 1000

    def done(self) -> None:
        import glfw

        glfw.make_context_current(self.viewer.window)

    def close(self) -> None:
        import glfw

        glfw.make_context_current(self.window)
        for r in self.renderers.values():
            r.release()
        self.ctx.release()
        glfw.destroy_window(self.window)
        self.done()


class Frames(NamedTuple):
    median: float
    p90: float
    tick_ms: float  # the controller's tick (the solver), median; 0 for the bare window


def compare_frames(viewer: Any, drag: Drag, bare: BareWindow, solve_ms: list[float], frames: int) -> dict[str, Frames]:
    """Each variant's frames, in blocks that take turns, while the target is dragged."""
    from ik_viewer.viewer import intents as it
    from ik_viewer.viewer.render.renderer import Renderer

    aa_renderer = viewer.renderer
    plain_renderer = Renderer(viewer.ctx, antialias=False)
    c = viewer.controller

    def viewer_variant(renderer: Any, solve: bool, partial: bool = True) -> Any:
        def run(n: int) -> tuple[list[float], list[float]]:
            viewer.renderer = renderer
            viewer.partial.allowed = partial
            c.apply(it.SetSolveContinuously(solve))
            viewer.run(max_frames=3, on_frame=drag.step)  # the switch settles
            viewer.frame_ms.clear()
            solve_ms.clear()
            viewer.run(max_frames=n, on_frame=drag.step)
            return list(viewer.frame_ms.values()), list(solve_ms)

        return run

    def bare_variant(antialias: bool) -> Any:
        def run(n: int) -> tuple[list[float], list[float]]:
            bare.frame(antialias)
            out = [bare.frame(antialias) for _ in range(n)]
            bare.done()
            return out, []

        return run

    variants = {
        BARE: bare_variant(False),
        VIEWER: viewer_variant(aa_renderer, True),
        VIEWER_NO_AA: viewer_variant(plain_renderer, True),
        "viewer, anti-aliased, no solver": viewer_variant(aa_renderer, False),
        "viewer, anti-aliased, IK_VIEWER_PARTIAL=0": viewer_variant(aa_renderer, True, partial=False),
        BARE_AA: bare_variant(True),
    }
    times: dict[str, list[float]] = {k: [] for k in variants}
    ticks: dict[str, list[float]] = {k: [] for k in variants}
    viewer.run(max_frames=60, on_frame=drag.step)  # warm-up
    for _ in range(max(frames // BLOCK, 1)):
        for name, run in variants.items():
            t, k = run(BLOCK)
            times[name] += t
            ticks[name] += k
    viewer.renderer = aa_renderer
    viewer.partial.allowed = True
    c.apply(it.SetSolveContinuously(True))
    plain_renderer.release()
    out = {}
    for k in variants:
        tick = float(np.median(ticks[k])) if ticks[k] else 0.0
        out[k] = Frames(float(np.median(times[k])), float(np.percentile(times[k], 90)), tick)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--display", help="use this X display instead of starting Xvfb")
    ap.add_argument("--timed-frames", type=int, default=1000, help="frames of each variant")
    ap.add_argument("--soak-frames", type=int, default=10_000)
    ap.add_argument("--reloads", type=int, default=100)
    ap.add_argument("--idle-seconds", type=float, default=5.0)
    ap.add_argument("--quick", action="store_true", help="200 timed frames, 1000 soak frames, 20 reloads, 3 s idle")
    ap.add_argument("--frames-only", action="store_true", help="measure the frame times (1.) only")
    ap.add_argument(
        "--motion",
        action="store_true",
        help="load the skeleton's walk too (the playback strip, the timeline and the Motion section drawn)",
    )
    args = ap.parse_args()
    if args.quick:
        args.timed_frames, args.soak_frames, args.reloads, args.idle_seconds = 200, 1000, 20, 3.0

    xvfb = None
    if args.display:
        os.environ["DISPLAY"] = args.display
    else:
        xvfb, os.environ["DISPLAY"] = start_xvfb()
    os.environ.pop("WAYLAND_DISPLAY", None)

    from ik_viewer import load_amc, load_asf
    from ik_viewer.resources import default_motion_path, default_skeleton_path
    from ik_viewer.viewer import intents as it
    from ik_viewer.viewer.app import Viewer  # imports imgui before glfw
    from ik_viewer.viewer.camera import Viewport
    from ik_viewer.viewer.controller import Controller, build_state

    cmu = SAMPLES / "cmu_07" / "07-walk.asf"
    asf = cmu if cmu.exists() else default_skeleton_path()
    skel = load_asf(asf)
    print(f"skeleton: {asf} ({len(skel.bones)} bones, {skel.n_dofs} dofs)")

    motion = None
    amc = SAMPLES / "cmu_07" / "07_05-walk.amc" if asf == cmu else default_motion_path()
    if args.motion:
        motion = load_amc(amc, skel)
        print(f"motion: {amc} ({len(motion)} frames)")
    vp = Viewport(360, 0, 920, 720)
    state = build_state(skel, str(asf), motion, None, viewport=vp)
    viewer = Viewer(Controller(state, vp), (1280, 720), vsync=False)
    c = viewer.controller
    gl = viewer.ctx.info
    print(f"GL: {gl['GL_RENDERER']} | {gl['GL_VERSION']} | window 1280x720, vsync off, panel on")

    solve_ms: list[float] = []

    # Time the solver inside the frame by wrapping the controller's tick.
    tick = c.tick

    def timed_tick(dt: float) -> None:
        t0 = time.perf_counter()
        tick(dt)
        solve_ms.append((time.perf_counter() - t0) * 1000)

    c.tick = timed_tick  # type: ignore[method-assign]
    drag = Drag(viewer)
    drag.press()
    print(f"partial redraws: {'on' if viewer.partial.active else 'off'} (on when the back buffer keeps the last frame)")
    bare = BareWindow(viewer)
    frames = compare_frames(viewer, drag, bare, solve_ms, args.timed_frames)
    bare.close()

    # 1. Frame time.
    # The floor: the cheaper bare window (the anti-aliased impostors may well cost less than the meshes).
    floor = min(frames[BARE].median, frames[BARE_AA].median)
    print(f"\n1. frame time while dragging the target (median over {args.timed_frames} frames each, in blocks)")
    for name, f in frames.items():
        extra = f"  controller tick {f.tick_ms:.2f} ms" if f.tick_ms else ""
        print(f"   {name:42s} {f.median:6.2f} ms  x{f.median / floor:.2f}  (p90 {f.p90:.2f} ms){extra}")
    ratio = frames[VIEWER].median / floor
    verdict = "MET" if ratio <= TARGET_RATIO else "MISSED"
    print(f"   viewer / bare floor: x{ratio:.2f}; target <= x{TARGET_RATIO}: {verdict}")
    print(f"   viewer / bare window with plain meshes: x{frames[VIEWER].median / frames[BARE].median:.2f}")
    aa_cost = frames[VIEWER].median - frames[VIEWER_NO_AA].median
    print(f"   anti-aliasing costs {aa_cost:+.2f} ms in the viewer")

    if args.frames_only:
        return finish(viewer, xvfb)

    # 2. Soak: 10,000 frames with the solver.
    print(f"\n2. memory over {args.soak_frames} frames (solver every frame)")
    viewer.frame_ms.clear()
    samples: list[tuple[int, float]] = []
    t0 = time.perf_counter()
    chunk = max(args.soak_frames // 10, 1)
    done = 0
    while done < args.soak_frames:
        viewer.run(max_frames=chunk, on_frame=drag.step)
        done += chunk
        samples.append((done, rss_mib()))
    soak_s = time.perf_counter() - t0
    first, last = samples[0][1], samples[-1][1]
    print("   RSS MiB: " + "  ".join(f"{n}:{m:.1f}" for n, m in samples))
    print(
        f"   growth from frame {samples[0][0]} to {samples[-1][0]}: {last - first:+.1f} MiB"
        f"  ({soak_s:.0f} s, median {np.median(viewer.frame_ms):.2f} ms/frame)"
    )

    # 3. Reloads.
    print(f"\n3. memory over {args.reloads} skeleton reloads (alternating {asf.name} and the bundled humanoid)")
    paths = [str(asf), str(default_skeleton_path())]
    viewer.run(max_frames=5, on_frame=drag.step)
    buf0, rss0 = live_buffers(), rss_mib()
    rss_at: list[float] = []
    for k in range(args.reloads):
        c.apply(it.LoadSkeleton(paths[k % 2]))
        if c.state.error:
            print("   load failed:", c.state.error)
            break
        viewer.run(max_frames=3, on_frame=drag.step)
        if (k + 1) % max(args.reloads // 5, 1) == 0:
            rss_at.append(rss_mib())
    buf1, rss1 = live_buffers(), rss_mib()
    print("   RSS MiB after each fifth: " + "  ".join(f"{m:.1f}" for m in rss_at))
    print(f"   RSS {rss0:.1f} -> {rss1:.1f} MiB ({rss1 - rss0:+.1f}); live moderngl buffers {buf0} -> {buf1}")
    # Old skeletons must not stay alive (the viewer's state, its caches and the
    # IK chain cache all drop them): one is current, one is this script's own.
    from ik_viewer import Skeleton

    gc.collect()
    alive = sum(1 for o in gc.get_objects() if isinstance(o, Skeleton))
    print(f"   live Skeleton objects after the reloads: {alive} (the current one and this script's own)")
    drag.release()

    # 4. Idle.
    viewer.run(max_seconds=1.0)  # the frames owed after the last input
    drawn0, cpu0, t0 = len(viewer.frame_ms), time.process_time(), time.perf_counter()
    viewer.run(max_seconds=args.idle_seconds)
    idle_s = time.perf_counter() - t0
    cpu = (time.process_time() - cpu0) / idle_s
    print(f"\n4. idle for {idle_s:.1f} s: {100 * cpu:.2f} % of one core, {len(viewer.frame_ms) - drawn0} frames drawn")
    print(f"   target <= 2 %: {'MET' if cpu <= 0.02 else 'MISSED'}")

    return finish(viewer, xvfb)


def finish(viewer: Any, xvfb: subprocess.Popen[bytes] | None) -> int:
    viewer.close()
    print(f"load average now: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if xvfb is not None:
        xvfb.terminate()
        xvfb.wait(timeout=5)
    return 0


if __name__ == "__main__":
    sys.exit(main())
