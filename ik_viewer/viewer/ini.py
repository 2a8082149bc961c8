"""The window's layout kept between runs: imgui's ini text plus the window's size; GL-free.

The file is ``imgui.ini`` in the user's config folder (beside ``recent.json``; :func:`.recent.config_dir`).
It holds imgui's own settings (the panel's width: ``[Window][ik-viewer]``),
and one section of ours that imgui skips when it reads the file: the window's
size and which of the panel's sections are open (imgui keeps that only while
it runs)::

    [ik-viewer][Window]
    Size=1280,720
    Open=files,locks,motion
    Closed=chain,solver

The viewer reads it at start (:func:`read_layout`) and writes it when imgui
says its settings changed and on exit (:func:`write_layout`), through the one
file writer. Like the recent files, a missing or unreadable file is the default
layout and a failed write is reported, never raised.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ik_viewer.errors import IKViewerError
from ik_viewer.files import write_text_atomic

from .recent import config_dir

INI_NAME = "imgui.ini"
OUR_SECTION = "[ik-viewer][Window]"
MAX_BYTES = 1 << 20
"""A larger file is not the viewer's: it is ignored."""


def ini_path() -> Path:
    """``imgui.ini`` in :func:`.recent.config_dir`."""
    return config_dir() / INI_NAME


@dataclass(frozen=True)
class SavedLayout:
    """What the file held.

    Attributes:
        imgui_text: imgui's part, for ``imgui.load_ini_settings_from_memory``.
        size: The window's size, screen coordinates, or None.
        sections: ``{section key: open}`` of the panel's sections (those not listed: their default).
    """

    imgui_text: str = ""
    size: tuple[int, int] | None = None
    sections: dict[str, bool] = field(default_factory=dict)


def parse_layout(text: str) -> SavedLayout:
    """The file's text as imgui's part and our window size (a bad size is left out)."""
    size: tuple[int, int] | None = None
    sections: dict[str, bool] = {}
    ours = False
    kept: list[str] = []
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            ours = stripped == OUR_SECTION
        if not ours:
            kept.append(line)
        elif stripped.startswith("Size="):
            w, _, h = stripped[len("Size=") :].partition(",")
            if w.strip().isdigit() and h.strip().isdigit() and 0 < int(w) <= 32768 and 0 < int(h) <= 32768:
                size = (int(w), int(h))
        elif stripped.startswith(("Open=", "Closed=")):
            key, _, names = stripped.partition("=")
            sections.update(dict.fromkeys((n for n in names.split(",") if n.strip()), key == "Open"))
    return SavedLayout("\n".join(kept).strip() + "\n" if kept else "", size, sections)


def layout_text(imgui_text: str, size: tuple[int, int], sections: Mapping[str, bool] | None = None) -> str:
    """The file's text: imgui's settings, then our window size and open sections."""
    out = f"{imgui_text.rstrip()}\n\n{OUR_SECTION}\nSize={int(size[0])},{int(size[1])}\n".lstrip()
    if sections:
        out += f"Open={','.join(k for k, v in sections.items() if v)}\n"
        out += f"Closed={','.join(k for k, v in sections.items() if not v)}\n"
    return out


def read_layout(path: Path) -> SavedLayout:
    """The saved layout, or the default one when the file is missing, too big or unreadable."""
    try:
        if path.stat().st_size > MAX_BYTES:
            return SavedLayout()
        return parse_layout(path.read_text(encoding="utf-8", errors="replace"))
    except OSError:
        return SavedLayout()


def write_layout(
    path: Path, imgui_text: str, size: tuple[int, int], sections: Mapping[str, bool] | None = None
) -> str | None:
    """Write the layout; returns what went wrong (a warning), or None."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, layout_text(imgui_text, size, sections))
    except (OSError, IKViewerError) as e:
        return f"could not save the window layout to {path}: {e}"
    return None
