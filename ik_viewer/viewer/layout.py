"""The window's layout and the names it shows, GL-free: where the panel, the scene, the
playback strip and the status bar go, the window title, and bone names without a common prefix.

```
+---------+---------------------------------+
|         |                                 |
|  panel  |             scene               |
| (width  |                                 |
|  drags) +---------------------------------+
|         |  playback strip (with a motion)  |
+---------+---------------------------------+
|  status bar (as tall as its text)         |
+-------------------------------------------+
```

Sizes are window pixels (origin top-left). The strip's and the status bar's
heights are what they measured when last drawn (the panel reports them), so a
longer error makes the bar taller in the next frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from .camera import Viewport

PANEL_WIDTH = 400.0
"""The panel's width at the first start, unscaled pixels (then the user's, remembered in imgui's ini file)."""
PANEL_MIN = 240.0
"""The narrowest panel, unscaled pixels."""
PANEL_MAX_SHARE = 0.6
"""The panel takes at most this share of the window's width."""
NAME_SEPARATORS = (":", "|")
"""What ends a namespace prefix of bone names (``mixamorig:Hips``, ``rig|Hips``)."""


@dataclass(frozen=True)
class Layout:
    """The window cut into its parts, window pixels.

    Attributes:
        width, height: The window.
        panel_width: The panel on the left (from the top to the status bar).
        strip_height: The playback strip under the scene (0 without a motion).
        status_height: The status bar along the bottom, the whole width.
    """

    width: float
    height: float
    panel_width: float
    strip_height: float
    status_height: float

    @property
    def scene(self) -> Viewport:
        """The scene: right of the panel, above the strip."""
        x = float(int(self.panel_width))
        h = self.height - self.strip_height - self.status_height
        return Viewport(x, 0.0, max(self.width - x, 1.0), max(float(int(h)), 1.0))

    @property
    def strip(self) -> Viewport:
        """The playback strip: under the scene, as wide."""
        s = self.scene
        return Viewport(s.x, s.y + s.height, s.width, max(self.strip_height, 1.0))

    @property
    def status(self) -> Viewport:
        """The status bar: the bottom of the window."""
        return Viewport(0.0, self.height - self.status_height, max(self.width, 1.0), max(self.status_height, 1.0))

    @property
    def panel_height(self) -> float:
        """The panel's height: down to the status bar."""
        return max(self.height - self.status_height, 1.0)


def panel_width_limits(window_width: float, scale: float) -> tuple[float, float]:
    """``(narrowest, widest)`` panel in window pixels for a window ``window_width`` wide."""
    lo = PANEL_MIN * scale
    return lo, max(lo, window_width * PANEL_MAX_SHARE)


def clamp_panel_width(width: float, window_width: float, scale: float) -> float:
    """``width`` within :func:`panel_width_limits`."""
    lo, hi = panel_width_limits(window_width, scale)
    return float(min(max(width, lo), hi))


def short_names(names: Iterable[str]) -> dict[str, str]:
    """``{name: shown}``: the names without the namespace they all share (``mixamorig:Spine`` ->
    ``Spine``), or as they are when they do not all share one (a name is never shortened to nothing)."""
    names = list(names)
    if not names:
        return {}
    prefix: str | None = None
    for sep in NAME_SEPARATORS:
        heads = {n.rpartition(sep)[0] for n in names}
        if len(heads) == 1 and next(iter(heads)):
            prefix = next(iter(heads)) + sep
            break
    if prefix is None:
        return {n: n for n in names}
    return {n: n[len(prefix) :] or n for n in names}


def window_title(skeleton_path: str, motion_path: str | None, unsaved: bool) -> str:
    """``* walk.amc (humanoid.asf) - ik-viewer``: the files' names as written on disk, ``*`` for unsaved edits."""
    skel = Path(skeleton_path).name
    if motion_path and Path(motion_path).name != skel:
        files = f"{Path(motion_path).name} ({skel})"
    else:
        files = skel
    return f"{'* ' if unsaved else ''}{files} - ik-viewer"
