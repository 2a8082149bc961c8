"""Mouse and keyboard to intents, numpy only (no GL, no window).

The window forwards only the events imgui does not want; this module decides
what they mean:

* left press on the target: drag it in the view plane through it (during
  playback also a press where the target was drawn a moment ago: it moves
  faster than a hand can aim, see :class:`TargetTrail`);
* left click (press and release without moving) on a bone: make it the effector;
* left drag elsewhere: orbit; right or middle drag, or Shift + left drag: pan;
* scroll: zoom; while dragging the target, scroll moves it in depth.
"""

from __future__ import annotations

import enum
from collections import deque
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from . import intents as it
from .camera import Viewport
from .picking import DragPlane, pick_mesh_bone, pick_segment, ray_sphere
from .render.scene import SceneData
from .state import ViewerState

Vec3 = NDArray[np.float64]

LEFT, RIGHT, MIDDLE = 0, 1, 2
CLICK_SLOP_PX = 4.0
TARGET_PICK_MIN_PX = 10.0
BONE_PICK_MIN_PX = 6.0
DEPTH_STEP = 0.05  # of the camera distance per wheel notch, while dragging the target
TRAIL_S = 0.75  # how long a moving target's drawn positions stay grabbable (aim, reaction, a slow frame)


class TargetTrail:
    """Where the target was drawn in the last :data:`TRAIL_S` seconds, window pixels.

    During playback the target rides on the effector and moves every frame; by
    the time a press arrives it is no longer where the user saw it. A press
    near any of these positions grabs it.
    """

    def __init__(self, keep_s: float = TRAIL_S) -> None:
        self.keep_s = keep_s
        self._points: deque[tuple[float, float, float]] = deque()

    def add(self, t: float, px: float, py: float) -> None:
        """The target was drawn at ``(px, py)`` at time ``t`` (seconds)."""
        self._points.append((t, px, py))
        while self._points and self._points[0][0] < t - self.keep_s:
            self._points.popleft()

    def clear(self) -> None:
        self._points.clear()

    def recent(self, now: float) -> list[tuple[float, float]]:
        """The positions drawn within ``keep_s`` before ``now``."""
        return [(x, y) for t, x, y in self._points if t >= now - self.keep_s]


class Mode(enum.Enum):
    NONE = "none"
    PRESSED = "pressed"  # left button down, not moved yet: a click or the start of an orbit
    ORBIT = "orbit"
    PAN = "pan"
    DRAG_TARGET = "drag_target"
    DRAG_POLE = "drag_pole"


class Pointer:
    """What the mouse is doing, across press, move and release."""

    def __init__(self) -> None:
        self.mode = Mode.NONE
        self.button = -1
        self.press_px = (0.0, 0.0)
        self.last_px = (0.0, 0.0)
        self.pressed_bone: str | None = None
        self.plane: DragPlane | None = None
        self.pole: str | None = None  # the pole being dragged

    @property
    def active(self) -> bool:
        """True while a button press that started in the scene is held."""
        return self.mode is not Mode.NONE

    # -- events ---------------------------------------------------------------------
    def press(
        self,
        button: int,
        px: float,
        py: float,
        shift: bool,
        state: ViewerState,
        scene: SceneData,
        viewport: Viewport,
        trail: Sequence[tuple[float, float]] = (),
    ) -> list[it.Intent]:
        """A button went down at window pixel ``(px, py)``.

        Args:
            trail: Where a moving target was drawn a moment ago (see
                :class:`TargetTrail`); a press near one of them grabs it too.
        """
        if self.active or not viewport.contains(px, py):
            return []
        self.button, self.press_px, self.last_px = button, (px, py), (px, py)
        if button in (RIGHT, MIDDLE) or (button == LEFT and shift):
            self.mode = Mode.PAN
            return []
        if button != LEFT:
            return []
        origin, direction = state.camera.ray(px, py, viewport)
        for bone, centre in scene.poles:
            r = max(scene.target_radius, self._slack(state, viewport, centre, TARGET_PICK_MIN_PX))
            if ray_sphere(origin, direction, centre, r) is not None:
                self.plane = DragPlane.start(centre, state.camera.forward, origin, direction)
                self.mode, self.pole = Mode.DRAG_POLE, bone
                return [it.BeginDrag()]
        if self._hits_target(origin, direction, state, scene, viewport) or self._near_trail(
            px, py, trail, state, scene, viewport
        ):
            self.plane = DragPlane.start(scene.target, state.camera.forward, origin, direction)
            self.mode = Mode.DRAG_TARGET
            return [it.BeginDrag()]
        self.pressed_bone = self._pick_bone(origin, direction, state, scene, viewport)
        self.mode = Mode.PRESSED
        return []

    def move(self, px: float, py: float, state: ViewerState, viewport: Viewport) -> list[it.Intent]:
        """The cursor moved to ``(px, py)``."""
        dx, dy = px - self.last_px[0], py - self.last_px[1]
        self.last_px = (px, py)
        if self.mode is Mode.PRESSED:
            if np.hypot(px - self.press_px[0], py - self.press_px[1]) <= CLICK_SLOP_PX:
                return []
            self.mode = Mode.ORBIT
            dx, dy = px - self.press_px[0], py - self.press_px[1]
        if self.mode is Mode.ORBIT:
            return [it.Orbit(dx, dy)]
        if self.mode is Mode.PAN:
            return [it.Pan(dx, dy)]
        if self.mode in (Mode.DRAG_TARGET, Mode.DRAG_POLE) and self.plane is not None:
            origin, direction = state.camera.ray(px, py, viewport)
            p_display = self.plane.target_for(origin, direction)
            if p_display is None:
                return []
            p = p_display / state.scale
            xyz = (float(p[0]), float(p[1]), float(p[2]))
            if self.mode is Mode.DRAG_POLE and self.pole is not None:
                return [it.SetPole(self.pole, xyz)]
            return [it.SetTarget(xyz)]
        return []

    def release(self, button: int, px: float, py: float) -> list[it.Intent]:
        """A button went up."""
        if not self.active or button != self.button:
            return []
        out: list[it.Intent] = []
        if self.mode in (Mode.DRAG_TARGET, Mode.DRAG_POLE):
            out.append(it.EndDrag())
        elif self.mode is Mode.PRESSED and self.pressed_bone is not None:
            out.append(it.SetEffector(self.pressed_bone))
        self.mode, self.button, self.plane, self.pressed_bone, self.pole = Mode.NONE, -1, None, None, None
        return out

    def scroll(
        self, dy: float, state: ViewerState, viewport: Viewport, at: tuple[float, float] | None = None
    ) -> list[it.Intent]:
        """Wheel turned by ``dy`` notches (positive: away from the user), the cursor at window pixel ``at``.

        Zooms towards the point under the cursor, except while the target is dragged: then it
        pushes the target away from the camera (or pulls it closer), keeping it under the cursor.
        """
        if not dy:
            return []
        if self.mode in (Mode.DRAG_TARGET, Mode.DRAG_POLE) and self.plane is not None:
            step = DEPTH_STEP * state.camera.distance * dy
            self.plane = DragPlane(
                self.plane.point + step * self.plane.normal, self.plane.normal, self.plane.grab_offset
            )
            return self.move(*self.last_px, state, viewport)
        return [it.Zoom(dy, at)]

    # -- picking --------------------------------------------------------------------
    @staticmethod
    def _slack(state: ViewerState, viewport: Viewport, p: Vec3, min_px: float) -> float:
        """World radius that covers ``min_px`` pixels at point ``p``."""
        depth = max(float((p - state.camera.eye) @ state.camera.forward), 1e-6)
        return min_px / state.camera.pixels_per_unit(depth, viewport)

    def _hits_target(
        self, origin: Vec3, direction: Vec3, state: ViewerState, scene: SceneData, viewport: Viewport
    ) -> bool:
        r = max(scene.target_radius * 1.25, self._slack(state, viewport, scene.target, TARGET_PICK_MIN_PX))
        return ray_sphere(origin, direction, scene.target, r) is not None

    def _near_trail(
        self,
        px: float,
        py: float,
        trail: Sequence[tuple[float, float]],
        state: ViewerState,
        scene: SceneData,
        viewport: Viewport,
    ) -> bool:
        """True when ``(px, py)`` is within the target's pick radius of a recently drawn position."""
        if not trail:
            return False
        depth = max(float((scene.target - state.camera.eye) @ state.camera.forward), 1e-6)
        r_px = max(scene.target_radius * 1.25 * state.camera.pixels_per_unit(depth, viewport), TARGET_PICK_MIN_PX)
        return any(np.hypot(px - x, py - y) <= r_px for x, y in trail)

    def _pick_bone(
        self, origin: Vec3, direction: Vec3, state: ViewerState, scene: SceneData, viewport: Viewport
    ) -> str | None:
        """Name of the bone under the ray (its capsule; else on a character's mesh, the bone that weighs
        most there), or ``None``."""
        n = len(scene.capsule_bones)  # the bones' rows; a ghost after them is not pickable
        if not n:
            return self._pick_mesh(origin, direction, state, scene)
        a = scene.capsules[:n, 0:3].astype(np.float64)
        b = scene.capsules[:n, 3:6].astype(np.float64)
        mid = (a + b) / 2
        slack = np.array([self._slack(state, viewport, m, BONE_PICK_MIN_PX) for m in mid])
        radius = np.maximum(scene.capsules[:n, 6] * 1.5, slack)
        row = pick_segment(origin, direction, a, b, radius)
        if row is None:
            return self._pick_mesh(origin, direction, state, scene)
        return state.skeleton.bones[int(scene.capsule_bones[row])].name

    @staticmethod
    def _pick_mesh(origin: Vec3, direction: Vec3, state: ViewerState, scene: SceneData) -> str | None:
        if scene.mesh is None:
            return None
        hit = pick_mesh_bone(origin, direction, scene.mesh)
        return None if hit is None else state.skeleton.bones[hit[0]].name


CONTROLS: tuple[tuple[str, str], ...] = (
    (
        "Left-drag the green sphere",
        "move the target in the view plane; the chain follows every frame, warm-started from the last pose."
        " During playback this pauses on the frame shown and poses it (a press where the moving sphere was"
        f" drawn in the last {TRAIL_S:g} s counts)",
    ),
    ("Left-drag the purple sphere", "move the pole target (the elbow or knee bends towards it)"),
    ("Scroll while dragging the target", "move it away from / towards the camera"),
    ("Left-click a bone", "make it the effector"),
    ("Left-click a character's mesh", "make the bone that weighs most there the effector"),
    ("Left-drag empty space", "orbit"),
    ("Right- or middle-drag, Shift + left-drag", "pan"),
    ("Scroll", "zoom towards the point under the cursor (over the panel: scroll it, three lines a notch)"),
    ("Orbit down to the floor", "the orbit stops with the eye just above the ground"),
    (
        "`F` / `Home`",
        "frame the skeleton (both figures while retargeting) / the start-up view's direction and distance,"
        " on the skeleton where it is now",
    ),
    ("`Left` / `Right`", "one frame back / on (pauses)"),
    ("`Shift+Left` / `Shift+Right`", "the first / last frame"),
    ("`Up` / `Down`", "the next / previous key"),
    ("`R`", "reset the pose (back to the motion frame or rest pose)"),
    ("`Space`", "play / pause the motion"),
    ("`F1` / `?`", "show / hide this list of controls (`Esc` hides it)"),
    ("`Ctrl+Z`", "undo the last action (a whole drag, a panel edit, a lock, a pin, a solve, Reset pose, a frame)"),
    ("`Ctrl+Shift+Z` / `Ctrl+Y`", "redo"),
    ("`Ctrl+S`", "save the motion's edits beside it (`walk.amc` -> `walk.edits.json`; reopened with the motion)"),
    ("`Ctrl+Q`", "quit (with unsaved edits it asks first: save, discard or cancel; so does the close button)"),
    ("Drop `.asf` / `.amc` / `.bvh` files on the window", "load them"),
    ("Pink spheres at the feet", "the foot points planted at this frame (the timeline's pink spans)"),
)
"""Every mouse action and key, ``(input, action)`` in Markdown: the help overlay and the table in ``docs/viewer.md``."""


def controls_markdown() -> str:
    """The table in ``docs/viewer.md`` of :data:`CONTROLS` (``python -m ik_viewer.viewer.interaction`` prints it)."""
    rows = ["| Input | Action |", "| --- | --- |", *(f"| {a} | {b} |" for a, b in CONTROLS)]
    return "\n".join(rows) + "\n"


def plain(markdown: str) -> str:
    """Text of a :data:`CONTROLS` cell for the overlay (no Markdown code marks)."""
    return markdown.replace("`", "")


def key_intents(key: str, ctrl: bool, typing: bool, shift: bool = False) -> list[it.Intent]:
    """Intents for a key press (each one listed in :data:`CONTROLS`).

    Args:
        key: ``"q"``, ``"z"``, ``"y"``, ``"s"``, ``"space"``, ``"r"``, ``"f"``, ``"home"``, ``"f1"``,
            ``"?"`` (a typed character), ``"escape"``, ``"left"``, ``"right"``, ``"up"``, ``"down"``
            or anything else.
        ctrl: Control is held.
        typing: imgui wants the keyboard (a text field is active); only Ctrl+Q counts
            then (Ctrl+Z in a text field is the field's own undo).
        shift: Shift is held.
    """
    if ctrl and key == "q":
        return [it.Quit()]
    if ctrl and not typing and key in ("z", "y"):
        return [it.Redo() if key == "y" or shift else it.Undo()]
    if ctrl and key == "s":
        return [it.SaveEdits()]
    if typing or ctrl:
        return []
    keys: dict[str, list[it.Intent]] = {
        "space": [it.TogglePlay()],
        "r": [it.ResetPose()],
        "f": [it.FrameAll()],
        "home": [it.ResetCamera()],
        "f1": [it.ToggleHelp()],
        "?": [it.ToggleHelp()],
        "escape": [it.ShowHelp(False)],
        "left": [it.JumpToEnd(False) if shift else it.StepFrame(-1)],
        "right": [it.JumpToEnd(True) if shift else it.StepFrame(1)],
        "up": [it.JumpToKey(True)],
        "down": [it.JumpToKey(False)],
    }
    return keys.get(key, [])


if __name__ == "__main__":
    print(controls_markdown(), end="")
