"""A vertical lift that stands a character's lowest point on the floor on planted frames (numpy only).

:func:`floor_lift` is a pure function on ``(F,)`` arrays: given where the lowest point of a character's
feet is at each frame (a mesh's lowest foot vertex, say: the caller measures it, ``formats`` is not
imported here), which frames have a foot planted, and the floor, it returns the lift ``(F,)`` to add to
the whole body's height (a rigid move: no leg changes shape). On planted frames the lift is
``floor − lowest``; across a short gap between planted frames it goes from one side's value to the
other's, and across a longer one (or before the first and after the last) it fades to 0 over ``ease``
seconds (:func:`~ik_viewer.edit.falloff.falloff_weights`' C² ``"smoother"``). The result is then
smoothed by a Gaussian of ``smooth`` seconds (σ), so the lift's velocity and acceleration have no
jump where the lowest point passes from the heel to the toes or from one foot to the other. A frame
that the lift (or the motion itself) leaves with its lowest point under the floor by more than
``slack`` is then held on the floor too, a held one that the smoothing leaves under it held that much
higher, and the lift found again (at most :data:`ROUNDS` times): the lift puts nothing into the floor.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import SettingsError

from .contacts import runs_of
from .falloff import falloff_weights

EASE_S = 0.15
"""Seconds over which the lift fades in before planted frames and out after them."""
SMOOTH_S = 0.02
"""The Gaussian's σ, seconds: short against a step (~0.5 s), long against a frame."""
SLACK_M = 0.003
"""Metres under the floor that a frame's lowest point may go before that frame is held on the floor too."""
ROUNDS = 12
"""Times the lift is found again with the frames it left under the floor held on it."""


def floor_lift(
    lowest: ArrayLike,
    planted: ArrayLike,
    floor: float,
    fps: float,
    *,
    ease: float = EASE_S,
    smooth: float = SMOOTH_S,
    slack: float = 0.0,
) -> NDArray[np.float64]:
    """``(F,)`` the height to add to the body at each frame so that ``lowest`` is at ``floor`` on planted frames.

    Args:
        lowest: ``(F,)`` the height of the body's lowest point at each frame (any length unit).
        planted: ``(F,)`` bool, the frames with a foot planted (none: the lift is 0).
        floor: The floor's height, the unit of ``lowest``.
        fps: Frames per second.
        ease: Seconds over which the lift fades in and out around planted frames; gaps between planted
            frames shorter than twice this are bridged.
        smooth: The Gaussian's σ in seconds (0: none).
        slack: How far under the floor (the unit of ``lowest``; :data:`SLACK_M` in metres) the lifted lowest
            point may go on a frame before that frame is held on the floor too.

    Raises:
        SettingsError: Arrays of different lengths, a lowest height that is not finite on a planted
            frame, a floor that is not finite, or a rate, ease, σ or slack out of range.
    """
    low = np.asarray(lowest, dtype=np.float64)
    mask = np.asarray(planted, dtype=bool)
    if low.ndim != 1 or mask.shape != low.shape:
        raise SettingsError(f"lowest and planted must be (F,) arrays alike, got {low.shape} and {mask.shape}")
    if not (np.isfinite(floor) and fps > 0 and ease >= 0 and smooth >= 0 and slack >= 0):
        raise SettingsError(
            f"floor finite, fps > 0, ease, smooth and slack >= 0, got {floor}, {fps}, {ease}, {smooth}, {slack}"
        )
    if not np.isfinite(low[mask]).all():
        raise SettingsError("lowest must be finite on the planted frames")
    extra = np.zeros(len(low))  # how much higher than the floor each held frame is held
    lift = _lift(low, mask, floor, ease * fps, smooth * fps)
    for _ in range(ROUNDS):
        deficit = (floor - slack) - (low + lift)  # (a NaN or an infinite height is never under)
        under = deficit > 0
        if not under.any():
            break
        extra[under & mask] += deficit[under & mask]
        mask = mask | under
        lift = _lift(low - extra, mask, floor, ease * fps, smooth * fps)
    return lift


def _lift(
    low: NDArray[np.float64], mask: NDArray[np.bool_], floor: float, width: float, sigma: float
) -> NDArray[np.float64]:
    """:func:`floor_lift` of one set of held frames (``width``, ``sigma``: frames)."""
    lift = np.zeros(len(low))
    lift[mask] = floor - low[mask]
    F = len(low)
    for a, b in runs_of(~mask):
        frames = np.arange(a, b + 1)
        if 0 < a and b < F - 1 and b - a + 2 <= 2 * width:  # a short gap: from one side's lift to the other's
            w = falloff_weights(frames - (a - 1), b - a + 2, "smoother")
            lift[a : b + 1] = w * lift[a - 1] + (1.0 - w) * lift[b + 1]
            continue
        if a > 0:
            lift[a : b + 1] += lift[a - 1] * falloff_weights(frames - (a - 1), width, "smoother")
        if b < F - 1:
            lift[a : b + 1] += lift[b + 1] * falloff_weights((b + 1) - frames, width, "smoother")
    return _gaussian(lift, sigma)


def _gaussian(x: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """``x`` smoothed by a Gaussian of ``sigma`` frames, its ends held (0: ``x`` itself)."""
    if sigma <= 0 or len(x) < 2:
        return x
    r = int(np.ceil(3.0 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    return held_convolution(x, k / k.sum())


def held_convolution(x: NDArray[np.float64], kernel: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F,)`` ``x`` convolved with an odd-length, normalised ``kernel``, its first and last values held beyond
    its ends (a smoothing that neither pulls the ends towards zero nor shortens the signal)."""
    r = len(kernel) // 2
    padded = np.concatenate([np.full(r, x[0]), x, np.full(r, x[-1])])
    return np.convolve(padded, kernel, mode="valid")
