"""Shared fixtures, and the no-skip rule of CI.

With ``IK_VIEWER_NO_SKIPS=1`` (``.ci/run`` sets it), a run in which any test
skipped fails: there the samples folder, EGL and Xvfb are all present, so a
skip can only mean something is missing that would turn the suite silently
green. Without it, skips are allowed and each says why (``-ra``).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from ik_viewer.resources import default_skeleton_path, skate_motion_path

NO_SKIPS = os.environ.get("IK_VIEWER_NO_SKIPS") == "1"


@pytest.fixture(autouse=True, scope="session")
def _private_config_dir(tmp_path_factory: pytest.TempPathFactory):
    """The viewer keeps its recent files in XDG_CONFIG_HOME: never the user's own during tests
    (viewer subprocesses inherit it)."""
    old = os.environ.get("XDG_CONFIG_HOME")
    os.environ["XDG_CONFIG_HOME"] = str(tmp_path_factory.mktemp("xdg_config"))
    yield
    if old is None:
        os.environ.pop("XDG_CONFIG_HOME", None)
    else:
        os.environ["XDG_CONFIG_HOME"] = old


@pytest.fixture
def clip(tmp_path: Path) -> tuple[Path, Path]:
    """The bundled skeleton and skating walk, copied where edits can be saved beside them."""
    asf, amc = tmp_path / "humanoid.asf", tmp_path / "skate.amc"
    shutil.copy(default_skeleton_path(), asf)
    shutil.copy(skate_motion_path(), amc)
    return asf, amc


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter is not None else []
    if NO_SKIPS and skipped:
        reporter.ensure_newline()
        reporter.write_line(f"IK_VIEWER_NO_SKIPS=1: {len(skipped)} test(s) skipped; every test must run here", red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture
def write(tmp_path: Path):
    """Write text (or bytes) to a file in tmp_path and return its path."""

    def _write(name: str, content: str | bytes) -> Path:
        p = tmp_path / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8", newline="")
        return p

    return _write
