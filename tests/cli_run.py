"""The one way the tests run the command line: in-process, ``run(capsys, *argv)``; in a fresh
process, ``run_process(*argv)``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ik_viewer.cli import main

REPO = Path(__file__).resolve().parents[1]


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path | float) -> tuple[int, str, str]:
    """``ik-viewer ARGV...`` in this process: its exit status, standard output and standard error."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error(err: str) -> str:
    """The one ``error: ...`` line a failed command prints on standard error ``err`` (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def fails_once(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> str:
    """Run the command; it must fail with exactly one ``error:`` line and status 2. The line."""
    code, _, err = run(capsys, *argv)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def run_process(*argv: str | Path, warnings_as_errors: bool = False) -> subprocess.CompletedProcess[str]:
    """``python -m ik_viewer ARGV...`` of this tree in a fresh process, its output captured as text. With
    ``warnings_as_errors`` every warning is an error there (``-W error`` and ``PYTHONWARNINGS=error``, for
    the subprocesses too): a warning anywhere, numpy's included, would be a traceback."""
    strict = ["-W", "error"] if warnings_as_errors else []
    env = {**os.environ, "PYTHONPATH": str(REPO)} | ({"PYTHONWARNINGS": "error"} if warnings_as_errors else {})
    return subprocess.run(
        [sys.executable, *strict, "-m", "ik_viewer", *map(str, argv)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
