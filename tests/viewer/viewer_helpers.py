"""Helpers shared by the viewer tests (a plain module: conftest files are not importable)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = Path(os.environ.get("IK_VIEWER_SAMPLES", REPO.parent / "shared" / "asf_amc"))


def sample_file(rel: str) -> Path:
    """A real sample file, or skip with the reason."""
    path = SAMPLES / rel
    if not path.exists():
        pytest.skip(f"real ASF/AMC samples not found at {SAMPLES} (set IK_VIEWER_SAMPLES)")
    return path
