"""Weights that fade an edit in and out over frames: the one falloff of every edit.

A weight is 1 where an edit holds fully and falls to 0 at a distance ``width``
(in frames); frames at a distance of ``width`` or more get exactly 0, so they
are left bit for bit as they were.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import SettingsError

FALLOFFS = ("smooth", "smoother")
"""``smooth``: ``1 − (3x² − 2x³)``, C¹ (zero slope at both ends). ``smoother``:
``1 − (6x⁵ − 15x⁴ + 10x³)``, C²."""


def check_falloff(falloff: str) -> str:
    """``falloff`` if it is one of :data:`FALLOFFS`, else a :class:`SettingsError` that lists them."""
    if falloff not in FALLOFFS:
        raise SettingsError(f"falloff must be one of {', '.join(FALLOFFS)}, got {falloff!r}")
    return falloff


def falloff_weights(distance: ArrayLike, width: float, falloff: str = "smooth") -> NDArray[np.float64]:
    """The weight at each distance from the full edit, falling monotonically from 1 to 0.

    Args:
        distance: Distances in frames, ``>= 0``, any shape.
        width: Distance in frames at which the weight reaches 0; ``<= 0`` gives 1 at
            distance 0 and 0 everywhere else.
        falloff: One of :data:`FALLOFFS`.

    Returns:
        Weights in [0, 1], the shape of ``distance``: 1 at distance 0, exactly 0 at
        ``width`` and beyond, with zero slope at both ends.
    """
    check_falloff(falloff)
    d = np.asarray(distance, dtype=np.float64)
    if width <= 0.0:
        return (d <= 0.0).astype(np.float64)
    x = np.clip(d / width, 0.0, 1.0)
    ramp = x * x * (3.0 - 2.0 * x) if falloff == "smooth" else x * x * x * (x * (6.0 * x - 15.0) + 10.0)
    return np.where(x >= 1.0, 0.0, 1.0 - ramp)
