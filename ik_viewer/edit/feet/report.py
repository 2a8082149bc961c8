"""What a cleanup did: :class:`CleanupReport`, and the slide of planted points (:func:`slide_mm`)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.contacts import Contacts, point_positions
from ik_viewer.model.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class CleanupReport:
    """What a cleanup did.

    Attributes:
        contacts: The spans that were pinned.
        slide_before_mm, slide_after_mm: Horizontal travel of the planted points
            between consecutive frames of a span, summed over every point and span,
            per planted frame, millimetres; before and after the cleanup.
        max_drift_mm: The largest distance of a point that holds its foot from where it is held,
            after the cleanup, millimetres (0 without spans).
        changed_frames: Frames in which any value changed.
        max_angle_change_deg: The largest change of one rotation DOF, degrees.
        seconds: Wall time of the cleanup.
    """

    contacts: Contacts
    slide_before_mm: float
    slide_after_mm: float
    max_drift_mm: float
    changed_frames: int
    max_angle_change_deg: float
    seconds: float


def slide_mm(positions: NDArray[np.float64], contacts: Contacts, metres: float, up: str = "y") -> float:
    """Horizontal travel per planted frame, mm (see :attr:`CleanupReport.slide_before_mm`).

    Args:
        positions: ``(n_frames, n_points, 3)`` the points' positions, file units.
        contacts: The spans, points in the order of ``positions``.
        metres: Metres per file unit.
        up: The up axis.
    """
    flat = [i for i in range(3) if i != "xyz".index(up)]
    travel, frames = 0.0, 0
    step = np.diff(positions[:, :, flat], axis=0)  # (F - 1, k, 2)
    length = np.ascontiguousarray(np.sqrt((step * step).sum(axis=2)).T)  # (k, F - 1): each point's steps
    for r, p in enumerate(contacts.points):
        for first, last in contacts.spans[p]:
            travel += float(length[r, first:last].sum())
            frames += last - first + 1
    return 1000.0 * metres * travel / frames if frames else 0.0


def cleanup_report(
    skel: Skeleton,
    contacts: Contacts,
    values0: NDArray[np.float64],
    values: NDArray[np.float64],
    lanes: NDArray[np.int64],
    before: NDArray[np.float64],
    pins: NDArray[np.float64],
    metres: float,
    started: float,
) -> CleanupReport:
    """The report of a cleanup that turned the poses ``values0`` into ``values``.

    Args:
        values0, values: ``(n_frames, n_dofs)`` the poses before and after.
        lanes: The frames that were solved (no other frame changed).
        before: ``(n_frames, k, 3)`` the points' positions before, file units.
        pins: ``(n_frames, k, 3)`` where each point is held, NaN where it does not hold its foot (the
            frames where it holds half or more: :attr:`~ik_viewer.edit.feet.targets.FootTargets.holds`).
        metres: Metres per file unit.
        started: :func:`time.perf_counter` when the cleanup started.
    """
    after = before.copy()
    if lanes.size:  # only the solved frames changed
        after[lanes] = point_positions(skel, values[lanes], contacts.points)
    held = np.isfinite(pins[:, :, 0])
    drift = np.sqrt(((after - pins) ** 2).sum(axis=2))[held]
    changed = np.any(values != values0, axis=1)
    rot = skel.rotation_mask()
    return CleanupReport(
        contacts=contacts,
        slide_before_mm=slide_mm(before, contacts, metres),
        slide_after_mm=slide_mm(after, contacts, metres),
        max_drift_mm=1000.0 * metres * float(drift.max()) if drift.size else 0.0,
        changed_frames=int(changed.sum()),
        max_angle_change_deg=math.degrees(float(np.abs(values - values0)[:, rot].max())) if rot.any() else 0.0,
        seconds=time.perf_counter() - started,
    )
