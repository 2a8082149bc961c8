"""Fixtures for the viewer tests: sample files, an EGL context, an X server.

* ``egl_ctx``: a standalone OpenGL context through EGL; the test is skipped when
  EGL (or a driver) is missing, and fails if it leaves a GL error behind.
* ``xserver``: a private Xvfb display (started here when the binary exists, so
  a plain ``pytest`` runs the end-to-end tests), with xdotool; skipped when no
  X server can be started or reached.
* Controllers without a window: ``humanoid_walk`` and ``cmu_walk`` (a skeleton and
  its motion, read once a module), ``ctl`` and ``cmu_ctl`` (a fresh controller on
  them), ``open_clip`` (a controller on an ASF and AMC pair, such as ``clip``'s).

Markers follow the fixtures: a test that uses ``egl_ctx`` is ``gl``; one that
uses ``xserver`` (a real window) is ``gl``, ``e2e`` and ``slow``.
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from samples import sample

from ik_viewer import load_amc, load_asf
from ik_viewer.model.skeleton import Motion, Skeleton
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state

SCREEN = (1920, 1080)
"""Size of the test Xvfb's screen, pixels."""
PANEL_SCREEN = (1280, 720)
"""Display size of the headless imgui context of ``gui``, pixels."""
VP = Viewport(360, 0, 920, 720)
"""The scene's rectangle the controllers of these fixtures are built for."""


@pytest.fixture(scope="module")
def humanoid_walk() -> tuple[Skeleton, Motion]:
    """The bundled humanoid and its walk."""
    skel = load_asf(default_skeleton_path())
    return skel, load_amc(default_motion_path(), skel)


@pytest.fixture
def ctl(humanoid_walk: tuple[Skeleton, Motion]) -> Controller:
    """A controller on the bundled humanoid and its walk, as the viewer opens it."""
    skel, motion = humanoid_walk
    state = build_state(skel, str(default_skeleton_path()), motion, str(default_motion_path()), viewport=VP)
    return Controller(state, VP)


@pytest.fixture(scope="module")
def cmu_walk() -> tuple[Skeleton, Motion]:
    """CMU subject 7's skeleton and its walk 07_05 (skipped without the shared samples)."""
    skel = load_asf(sample("cmu_07/07-walk.asf"))
    return skel, load_amc(sample("cmu_07/07_05-walk.amc"), skel)


@pytest.fixture
def cmu_ctl(cmu_walk: tuple[Skeleton, Motion]) -> Controller:
    """A controller on CMU subject 7's walk."""
    skel, motion = cmu_walk
    return Controller(build_state(skel, "07-walk.asf", motion, "07_05-walk.amc", viewport=VP), VP)


@pytest.fixture
def open_clip() -> Callable[..., Controller]:
    """A function: a controller on an ASF file and its AMC motion (``viewport``: the scene's rectangle)."""

    def opened(asf: Path, amc: Path, viewport: Viewport = VP) -> Controller:
        skel = load_asf(asf)
        return Controller(build_state(skel, str(asf), load_amc(amc, skel), str(amc), viewport=viewport), viewport)

    return opened


@pytest.fixture
def gui() -> Iterator[None]:
    """A headless imgui and implot context (no window, no GL), for drawing the panel."""
    imgui_bundle = pytest.importorskip("imgui_bundle")
    imgui, implot = imgui_bundle.imgui, imgui_bundle.implot
    imgui.create_context()
    implot.create_context()
    io = imgui.get_io()
    io.set_ini_filename("")
    io.display_size = imgui.ImVec2(*PANEL_SCREEN)
    io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
    yield
    implot.destroy_context()
    imgui.destroy_context()


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        fixtures = getattr(item, "fixturenames", ())
        if "egl_ctx" in fixtures or "xserver" in fixtures:
            item.add_marker(pytest.mark.gl)
        if "xserver" in fixtures:
            item.add_marker(pytest.mark.e2e)
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def _egl_context():  # type: ignore[no-untyped-def]
    moderngl = pytest.importorskip("moderngl")
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as e:  # glcontext raises plain Exceptions
        pytest.skip(f"no EGL OpenGL context ({e}); install libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri")
    yield ctx
    ctx.release()


@pytest.fixture
def egl_ctx(_egl_context):  # type: ignore[no-untyped-def]
    """The shared EGL context; asserts no GL error is left queued by the test."""
    _ = _egl_context.error  # start clean
    yield _egl_context
    assert _egl_context.error == "GL_NO_ERROR"


def _display_works(display: str) -> bool:
    env = {**os.environ, "DISPLAY": display}
    try:
        r = subprocess.run(["xdotool", "getdisplaygeometry"], env=env, capture_output=True, timeout=5, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def _start_xvfb() -> tuple[subprocess.Popen[bytes], str | None]:
    """An Xvfb of our own, and its DISPLAY (None if it did not come up). Xvfb picks a free display number
    itself and writes it to a pipe (``-displayfd``): choosing one here and starting Xvfb on it raced with
    other test runs, and a worker whose server lost the race could find the other run's display working
    and share it (one run's keys then went to the other's window)."""
    read_end, write_end = os.pipe()
    proc = subprocess.Popen(
        # Larger than the 1280x720 window, so that a test can make it bigger and still see all of it.
        ["Xvfb", "-displayfd", str(write_end), "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        pass_fds=(write_end,),
    )
    os.close(write_end)
    text = b""
    deadline = time.monotonic() + 10
    with os.fdopen(read_end, "rb", buffering=0) as pipe:
        while b"\n" not in text and time.monotonic() < deadline and proc.poll() is None:
            ready, _, _ = select.select([pipe], [], [], 0.1)
            if ready:
                chunk = pipe.read(64)
                if not chunk:
                    break
                text += chunk
    if not text.strip().isdigit():
        return proc, None
    display = f":{int(text)}"
    while time.monotonic() < deadline and proc.poll() is None:
        if _display_works(display):
            return proc, display
        time.sleep(0.1)
    return proc, None


@pytest.fixture(scope="session")
def xserver() -> Iterator[str]:
    """DISPLAY of an X server for real windows: our own Xvfb when possible."""
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    proc = None
    display = None
    if shutil.which("Xvfb"):
        proc, display = _start_xvfb()
    if display is None and os.environ.get("DISPLAY") and _display_works(os.environ["DISPLAY"]):
        display = os.environ["DISPLAY"]
    if display is None:
        if proc is not None:
            proc.kill()
        pytest.skip("no X server: Xvfb could not be started and DISPLAY is not reachable")
    yield display
    if proc is not None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
