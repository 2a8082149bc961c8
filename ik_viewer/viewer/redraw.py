"""When the window draws a frame: only when something changed. No GL, no window.

An idle viewer must cost (almost) nothing, so the loop sleeps in
``glfw.wait_events_timeout`` until a frame is due. A frame is due when

* input arrived (mouse, keys, text, focus, a resize or an expose): then a few
  frames, because imgui spreads a press and a release over several frames and
  answers a click one frame after it; and one frame each a little later, for
  the tooltips imgui shows once the mouse has rested on an item;
* the state is animating: a motion plays, a solve has not converged yet
  (continuous solving), a screenshot waits to be taken;
* an intent was applied or the state was animating in the last frame: once
  more, so that the panel shows the state the scene already shows;
* a file dialog is open: a few times a second, to collect its answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .state import ViewerState

FRAMES_AFTER_INPUT = 3
"""Frames drawn after an input event (a press and a release in one poll take imgui two frames, plus one to answer)."""
LATER_FRAMES_S = (0.25, 0.6)
"""One frame each this long after the last input: imgui's tooltip delays (0.15 s resting, 0.4 s normal) have passed."""
IDLE_WAKE_S = 1.0
"""Longest sleep in one wait; waking draws nothing unless a frame is due."""


def animating(state: ViewerState) -> bool:
    """True while the state changes by itself from frame to frame: playback, a continuing solve, a screenshot."""
    return state.playing or (state.needs_solve and state.solve_continuously) or state.pending_screenshot is not None


@dataclass
class Redraw:
    """Which frames are owed. Times are seconds on one monotonic clock (``time.perf_counter``).

    Attributes:
        owed: Frames to draw as soon as possible (a few at start-up).
        later: Times at which one frame is owed.
    """

    owed: int = FRAMES_AFTER_INPUT
    later: list[float] = field(default_factory=list)

    def input(self, now: float) -> None:
        """An input event arrived (any window callback)."""
        self.owed = max(self.owed, FRAMES_AFTER_INPUT)
        self.later = [now + d for d in LATER_FRAMES_S]

    def changed(self) -> None:
        """Something changed that the last frame did not show yet: one more frame."""
        self.owed = max(self.owed, 1)

    def due(self, now: float, busy: bool) -> bool:
        """Whether to draw now.

        Args:
            now: The time.
            busy: The state is animating or intents wait to be applied.
        """
        return busy or self.owed > 0 or any(t <= now for t in self.later)

    def timeout(self, now: float) -> float:
        """How long to wait for events before :meth:`due` may change by itself, seconds (>= 0)."""
        t = IDLE_WAKE_S
        if self.later:
            t = min(t, min(self.later) - now)
        return max(t, 0.0)

    def drawn(self, now: float) -> None:
        """A frame was drawn at ``now``."""
        self.owed = max(self.owed - 1, 0)
        self.later = [t for t in self.later if t > now]
