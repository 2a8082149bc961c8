"""Recently opened files, kept across sessions in the user's config directory; GL-free.

The list lives in the user's config directory for the OS, as platformdirs gives it
(``$XDG_CONFIG_HOME/ik-viewer/recent.json`` on Linux, ``~/.config`` when
``XDG_CONFIG_HOME`` is unset or relative, as the XDG base directory spec says;
``~/Library/Application Support/ik-viewer`` on macOS; ``%APPDATA%\\ik-viewer`` on Windows) as
``{"recent": [[kind, absolute path], ...]}``, newest first. A missing or
unreadable file is an empty list and a failed write is reported, never raised:
the list is a convenience and must not stop the viewer.
"""

from __future__ import annotations

import json
from pathlib import Path

import platformdirs

from ik_viewer.errors import IKViewerError
from ik_viewer.files import write_text_atomic

RECENT_MAX = 10
KINDS = ("asf", "amc", "bvh")

Recent = list[tuple[str, str]]
"""``[(kind, absolute path), ...]``, newest first; kind is ``asf``, ``amc`` or ``bvh``."""


def config_dir() -> Path:
    """The OS's user config folder for ik-viewer (platformdirs); on Linux a relative
    ``$XDG_CONFIG_HOME`` is ignored, as the spec says."""
    path = platformdirs.user_config_path("ik-viewer", appauthor=False, roaming=True)
    return path if path.is_absolute() else Path.home() / ".config" / "ik-viewer"


def recent_path() -> Path:
    """Where the recent-files list is kept."""
    return config_dir() / "recent.json"


def load_recent(path: Path) -> Recent:
    """The list saved at ``path``; empty when the file is missing or not a list this module wrote."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        rows = data["recent"]
        out = [(str(k), str(p)) for k, p in rows if k in KINDS and isinstance(p, str)]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return out[:RECENT_MAX]


def save_recent(path: Path, recent: Recent) -> str | None:
    """Write the list; returns None, or why it could not be written."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps({"recent": [list(r) for r in recent[:RECENT_MAX]]}, indent=1) + "\n")
    except (OSError, IKViewerError) as e:
        return f"could not save the recent-files list to {path}: {e}"
    return None


def remembered(recent: Recent, kind: str, path: str) -> Recent:
    """``recent`` with ``(kind, absolute path)`` first and no duplicate, at most :data:`RECENT_MAX` long."""
    entry = (kind, str(Path(path).expanduser().absolute()))
    return [entry, *(r for r in recent if r != entry)][:RECENT_MAX]
