"""Keyed pose edits: IK at one frame, the change spread over a window of frames.

The change of every DOF at the keyed frame (rotations the short way round,
within ±π, so an edit never adds a 360° turn) is added to the frames around it
times a weight (:func:`~ik_viewer.edit.falloff.falloff_weights`): 1 at the frame,
falling monotonically to exactly 0 at ``before`` frames before it and ``after``
frames after it, with zero slope at both ends (a displacement map, Lee and Shin
1999). Frames outside the window are not touched.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ik_viewer.errors import IKViewerError
from ik_viewer.ik import IKResult, IKSettings, solve_ik
from ik_viewer.model.skeleton import Motion, Skeleton

from .contacts import check_motion
from .falloff import check_falloff, falloff_weights
from .ops import KeyPose, check_window


@dataclass(frozen=True, eq=False)
class KeyResult:
    """A keyed edit.

    Attributes:
        motion: The edited motion (same frame numbers).
        ik: The solve at the keyed frame (``ik.pose`` is the keyed frame's new pose).
        first, last: The 0-based indices of the first and last frames that may
            have changed (the window, clipped to the motion).
    """

    motion: Motion
    ik: IKResult
    first: int
    last: int


def wrap_angles(delta: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """``delta`` with its rotation entries (``rotation`` True) taken the short way, in [−π, π)."""
    return np.where(rotation, (delta + math.pi) % (2.0 * math.pi) - math.pi, delta)


def solve_key(
    skel: Skeleton,
    motion: Motion,
    frame_index: int,
    targets: Mapping[str, ArrayLike],
    *,
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    window: tuple[int, int] = KeyPose.window,
    falloff: str = KeyPose.falloff,
    settings: IKSettings | None = None,
) -> KeyResult:
    """Pose one frame with IK and fade the change in and out over a window.

    Args:
        skel: The skeleton.
        motion: The motion (not changed).
        frame_index: The keyed frame, a 0-based index (``motion.index_of_frame(n)``
            for the frame numbered ``n`` in the file).
        targets: ``{effector bone: (x, y, z)}``, world, file units (as for :func:`~ik_viewer.solve_ik`).
        start: As for :func:`~ik_viewer.solve_ik`.
        locked: As for :func:`~ik_viewer.solve_ik`.
        settings: As for :func:`~ik_viewer.solve_ik`.
        window: ``(before, after)``, frames: the change reaches 0 that many frames
            before and after the keyed frame (0: only the keyed frame on that side); default
            :class:`~ik_viewer.edit.KeyPose`'s, as is ``falloff``'s.
        falloff: One of :data:`~ik_viewer.edit.falloff.FALLOFFS`.

    Returns:
        A :class:`KeyResult`: the edited motion (frames outside the window bit for bit
        the input's), the solve at the keyed frame and the frames that may have changed.

    Raises:
        IKViewerError: A frame index outside the motion, a negative window, or any
            error of :func:`~ik_viewer.solve_ik` (unknown bone, bad target, ...).
    """
    check_motion(motion)
    before, after = check_window(window)
    check_falloff(falloff)
    n = len(motion)
    if isinstance(frame_index, bool) or not isinstance(frame_index, (int, np.integer)) or not 0 <= frame_index < n:
        raise IKViewerError(f"frame index must be in 0..{n - 1}, got {frame_index!r}")
    i = int(frame_index)
    original = motion.values
    ik = solve_ik(skel, original[i], targets, start=start, locked=locked, settings=settings)
    delta = wrap_angles(ik.pose.values - original[i], skel.rotation_mask())
    first, last = max(0, i - before + 1), min(n - 1, i + after - 1)
    rows = np.arange(first, last + 1)
    d = rows - i
    w = np.where(d < 0, falloff_weights(-d, before, falloff), falloff_weights(d, after, falloff))
    values = original.copy()
    values[rows] = original[rows] + w[:, None] * delta
    return KeyResult(Motion(values, motion.frame_numbers, motion.frame_time), ik, first, last)


def key_pose(
    skel: Skeleton, motion: Motion, frame_index: int, targets: Mapping[str, ArrayLike], **options: Any
) -> Motion:
    """:func:`solve_key`'s edited motion alone: pose one frame with IK, the change faded over a window.

    ``options`` are :func:`solve_key`'s keyword arguments (``start``, ``locked``,
    ``window``, ``falloff``, ``settings``), so that both have one signature.
    """
    return solve_key(skel, motion, frame_index, targets, **options).motion
