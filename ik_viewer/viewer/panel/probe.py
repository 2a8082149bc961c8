"""The UI probe: the screen rectangles of the panel's widgets, written as JSON (a test hook)."""

from __future__ import annotations

import json
from typing import Any, TypeVar

from imgui_bundle import imgui

from ik_viewer.files import write_text_atomic

T = TypeVar("T")


class Probe:
    """Records widget rectangles for the UI probe file (a test hook)."""

    def __init__(self, path: str | None) -> None:
        self.path = path
        self.items: dict[str, dict[str, Any]] = {}
        self._written = ""

    def item(self, name: str, text: str | None = None) -> None:
        """Record the last imgui item under ``name``."""
        if self.path is None:
            return
        lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        entry: dict[str, Any] = {
            "rect": [round(lo.x, 1), round(lo.y, 1), round(hi.x, 1), round(hi.y, 1)],
            "visible": bool(imgui.is_item_visible()),
        }
        if text is not None:
            entry["text"] = text
        self.items[name] = entry

    def record(self, name: str, result: T, text: str | None = None) -> T:
        """The widget just drawn, recorded under ``name`` (see :meth:`item`); returns its imgui ``result``.

        For example ``if self.probe.record("files.load", imgui.button("Load")):``.
        """
        self.item(name, text)
        return result

    def text(self, name: str, line: str, color: imgui.ImVec4 | None = None, text: str | None = None) -> None:
        """Draw ``line`` (in ``color``, else the style's) and record it under ``name`` (see :meth:`item`)."""
        if color is None:
            imgui.text(line)
        else:
            imgui.text_colored(color, line)
        self.item(name, text)

    def value(self, name: str, data: dict[str, Any]) -> None:
        """Record something that is not a widget (for example the target's pixel)."""
        if self.path is not None:
            self.items[name] = data

    def flush(self) -> None:
        """Write the file when something changed since the last write."""
        if self.path is None:
            return
        text = json.dumps(self.items, sort_keys=True)
        self.items = {}
        if text == self._written:
            return
        write_text_atomic(self.path, text)
        self._written = text
