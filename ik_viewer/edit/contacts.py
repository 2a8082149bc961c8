"""Foot contacts: the frames in which each foot point is planted on the ground.

A *point* is the end point of a bone (the ball is the end of ``lfoot``, the toe tip the end of
``ltoes``; the ankle, the end of ``ltibia``, may be named too), named by its bone.
A *span* is a run of frames ``(first, last)``, 0-based indices into the motion,
inclusive at both ends.

The rule, in metres (the skeleton's units through :func:`~ik_viewer.model.humanoid.metres_per_unit`):

* the point's ground level is a low percentile (:data:`GROUND_PERCENTILE`) of its
  own height over the clip, so a clip recorded above or below ``y = 0`` works;
* a point is planted while it is within ``height`` of its ground and moves slower
  than ``speed`` horizontally (one rule, no separate entry threshold: a contact that
  hovers just under ``height`` is a contact);
* gaps shorter than ``min_frames`` between two spans are closed, then spans
  shorter than ``min_frames`` are dropped (``min_frames`` defaults to
  :data:`MIN_SPAN_SECONDS` of frames at ``fps``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.model.fk import bone_end_points
from ik_viewer.model.humanoid import SIDES, find_humanoid, metres_per_unit
from ik_viewer.model.skeleton import Motion, Skeleton, check_fps

from .ops import CleanFeet

DEFAULT_POINTS = ("lfoot", "rfoot", "ltoes", "rtoes")
"""CMU names of the ball and toe-tip bones (:func:`default_points` finds them on any rig)."""
UP_AXES = ("x", "y", "z")
GROUND_PERCENTILE = 5.0
MIN_SPAN_SECONDS = 0.05

Span = tuple[int, int]
"""``(first, last)`` frame indices (0-based), inclusive."""


@dataclass(frozen=True, eq=False)
class Contacts:
    """Planted spans of each foot point of one motion.

    Attributes:
        points: Point names (bone names as the skeleton writes them), in order.
        spans: ``{point: ((first, last), ...)}``: frame indices, 0-based, inclusive,
            in time order, never overlapping.
        n_frames: Frames of the motion they were detected on.
        fps: Frames per second the speeds (and blend times) are measured with.
        up: The up axis the heights were measured along (``"x"``, ``"y"`` or ``"z"``).
    """

    points: tuple[str, ...]
    spans: Mapping[str, tuple[Span, ...]]
    n_frames: int
    fps: float
    up: str = "y"

    @property
    def n_spans(self) -> int:
        """Spans over all points."""
        return sum(len(s) for s in self.spans.values())

    def planted(self) -> NDArray[np.bool_]:
        """``(n_points, n_frames)``: True where a point is planted."""
        out = np.zeros((len(self.points), self.n_frames), dtype=bool)
        for r, p in enumerate(self.points):
            for first, last in self.spans[p]:
                out[r, first : last + 1] = True
        return out

    def frame_numbers(self, motion: Motion) -> dict[str, list[list[int]]]:
        """``{point: [[first, last], ...]}`` with frame numbers as written in the AMC."""
        numbers = motion.frame_numbers
        return {p: [[int(numbers[a]), int(numbers[b])] for a, b in self.spans[p]] for p in self.points}


def default_points(skel: Skeleton) -> tuple[str, ...]:
    """The foot points a skeleton has, spelled as it writes them: the ball (the foot's end) and
    the toe tip (the toes' end) of each leg, both balls first; a foot without toes (DAZ's ``lFoot``)
    gives its end and the ankle (its shin's end), and a leg that ends at the ankle its shin's end.
    The legs are found by :func:`~ik_viewer.model.humanoid.find_humanoid` (CMU, MotionBuilder,
    Mixamo and Biovision names, else the tree's shape)."""
    h = find_humanoid(skel)
    ends = {side: [h.roles.get(f"{side}_{part}") for part in ("foot", "toes")] for side in SIDES}
    for side in SIDES:
        if ends[side] == [None, None]:
            ends[side] = [h.roles.get(f"{side}_shin"), None]
        elif ends[side][1] is None:  # no toes: the foot's end and the ankle (the shin's end), held as one
            ends[side][1] = h.roles.get(f"{side}_shin")
    found = (ends[side][k] for k in range(2) for side in SIDES)
    return tuple(skel.bones[i].name for i in found if i is not None)


def resolve_points(skel: Skeleton, points: Sequence[str] | None) -> tuple[str, ...]:
    """Point names checked against the skeleton and spelled as it writes them.

    Raises:
        BoneNameError: An unknown bone (the message lists the valid ones).
        IKViewerError: No points given and the skeleton has none of the defaults.
    """
    if points is None:
        found = default_points(skel)
        if not found:
            raise IKViewerError(
                "no feet found by their names (CMU, MotionBuilder, Mixamo, Biovision) or the legs' shape; "
                "name the foot bones (--points, or the viewer's foot-point picker)"
            )
        return found
    names = tuple(skel.bones[skel.index(p)].name for p in points)
    if not names:
        raise IKViewerError("at least one foot point is needed")
    if len(set(names)) != len(names):
        raise IKViewerError(f"a foot point is given twice: {', '.join(names)}")
    return names


def check_motion(motion: Motion) -> None:
    """A motion to edit must have frames."""
    if len(motion) == 0:
        raise IKViewerError("the motion has no frames")


def point_positions(skel: Skeleton, values: NDArray[np.float64], points: Sequence[str]) -> NDArray[np.float64]:
    """``(n_frames, n_points, 3)`` world end points of the points' bones, file units."""
    return bone_end_points(skel, values, [skel.index(p) for p in points])


def detect_contacts(
    skel: Skeleton,
    motion: Motion,
    points: Sequence[str] | None = CleanFeet.points,
    height: float = CleanFeet.height,
    speed: float = CleanFeet.speed,
    fps: float | None = None,
    min_frames: int | None = CleanFeet.min_frames,
    up: str = CleanFeet.up,
) -> Contacts:
    """The planted spans of each foot point (the rule of the module docstring); the defaults are
    :class:`~ik_viewer.edit.CleanFeet`'s.

    Args:
        skel: The skeleton.
        motion: The motion.
        points: Bone names whose end points are the foot points; default the
            :func:`default_points`.
        height: Metres above the point's own ground level.
        speed: Horizontal speed, metres per second.
        fps: Frames per second; None: the motion's own (:attr:`~ik_viewer.model.skeleton.Motion.fps`).
        min_frames: Shortest span and shortest gap kept, frames; default
            :data:`MIN_SPAN_SECONDS` at ``fps`` (at least 2).
        up: The up axis, ``"x"``, ``"y"`` (CMU) or ``"z"``.

    Raises:
        BoneNameError: An unknown point.
        SettingsError: A threshold, rate or axis out of range.
        IKViewerError: A motion without frames.
    """
    check_motion(motion)
    names = resolve_points(skel, points)
    fps = motion.fps if fps is None else check_fps(fps)
    for label, v in (("height", height), ("speed", speed)):
        if not (math.isfinite(v) and v > 0.0):
            raise SettingsError(f"{label} must be a number > 0, got {v}")
    if up not in UP_AXES:
        raise SettingsError(f"up must be one of {', '.join(UP_AXES)}, got {up!r}")
    if min_frames is None:
        min_frames = max(2, round(MIN_SPAN_SECONDS * fps))
    if isinstance(min_frames, bool) or not isinstance(min_frames, int) or min_frames < 1:
        raise SettingsError(f"min_frames must be an integer >= 1, got {min_frames}")
    rel, horizontal = contact_signals(skel, motion, names, fps, up)
    planted = (rel < height) & (horizontal < speed)
    spans = {p: planted_spans(planted[:, r], min_frames) for r, p in enumerate(names)}
    return Contacts(names, spans, len(motion), fps, up)


def contact_signals(
    skel: Skeleton, motion: Motion, points: Sequence[str], fps: float, up: str = "y"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """What :func:`detect_contacts` holds against its thresholds: ``(F, k)`` each point's height
    above its own ground level (the :data:`GROUND_PERCENTILE` of its height), metres, and ``(F, k)``
    its horizontal speed (central differences), metres per second."""
    pos = point_positions(skel, motion.values, points) * metres_per_unit(skel)  # (F, k, 3) metres
    a = UP_AXES.index(up)
    flat = [i for i in range(3) if i != a]
    height = pos[:, :, a] - np.percentile(pos[:, :, a], GROUND_PERCENTILE, axis=0)
    if len(motion) > 1:
        vel = np.gradient(pos[:, :, flat], axis=0) * fps
        return height, np.sqrt((vel * vel).sum(axis=2))
    return height, np.zeros(height.shape)


def runs_of(mask: NDArray[np.bool_]) -> list[Span]:
    """The runs of True in a 1-D mask, as inclusive ``(first, last)``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[False], mask, [False]]).astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def planted_spans(planted: NDArray[np.bool_], min_frames: int) -> tuple[Span, ...]:
    """The runs of ``planted``, gaps under ``min_frames`` closed, then spans under ``min_frames`` dropped."""
    merged: list[Span] = []
    for span in runs_of(planted):
        if merged and span[0] - merged[-1][1] - 1 < min_frames:
            merged[-1] = (merged[-1][0], span[1])
        else:
            merged.append(span)
    return tuple(s for s in merged if s[1] - s[0] + 1 >= min_frames)
