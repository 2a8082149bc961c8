"""The one way the tests run the command line in-process: ``run(capsys, *argv)``."""

from __future__ import annotations

from pathlib import Path

import pytest

from ik_viewer.cli import main


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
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
