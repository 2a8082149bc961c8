"""Fixtures for the viewer tests: sample files, an EGL context, an X server.

* ``egl_ctx``: a standalone OpenGL context through EGL; the test is skipped when
  EGL (or a driver) is missing, and fails if it leaves a GL error behind.
* ``xserver``: a private Xvfb display (started here when the binary exists, so
  a plain ``pytest`` runs the end-to-end tests), with xdotool; skipped when no
  X server can be started or reached.

Markers follow the fixtures: a test that uses ``egl_ctx`` is ``gl``; one that
uses ``xserver`` (a real window) is ``gl``, ``e2e`` and ``slow``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

SCREEN = (1920, 1080)
"""Size of the test Xvfb's screen, pixels."""
PANEL_SCREEN = (1280, 720)
"""Display size of the headless imgui context of ``gui``, pixels."""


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


def _free_display() -> int:
    for n in range(90, 190):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return n
    raise RuntimeError("no free X display number")


@pytest.fixture(scope="session")
def xserver() -> Iterator[str]:
    """DISPLAY of an X server for real windows: our own Xvfb when possible."""
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    proc = None
    display = None
    if shutil.which("Xvfb"):
        n = _free_display()
        proc = subprocess.Popen(
            # Larger than the 1280x720 window, so that a test can make it bigger and still see all of it.
            ["Xvfb", f":{n}", "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24", "-nolisten", "tcp"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and proc.poll() is None:
            if _display_works(f":{n}"):
                display = f":{n}"
                break
            time.sleep(0.1)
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
