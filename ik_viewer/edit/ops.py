"""The operations of a :class:`~ik_viewer.edit.MotionEdit`, and the one place of their defaults.

:class:`CleanFeet` (a foot-skate cleanup, its contacts detected on the motion it is applied to) and
:class:`KeyPose` (a keyed pose edit) are frozen data: what :mod:`~ik_viewer.edit.session` saves and
runs. Their field defaults are the defaults of :func:`~ik_viewer.edit.detect_contacts`,
:func:`~ik_viewer.edit.clean_foot_skate`, :func:`~ik_viewer.edit.solve_key`, the command line and
the edits file, as the solver's live on :class:`~ik_viewer.ik.IKSettings`. No rate is stored here: an
edit runs at its :class:`~ik_viewer.edit.MotionEdit`'s ``fps`` (None: the motion's own).
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ik_viewer.errors import IKViewerError

from .falloff import check_falloff

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class CleanFeet:
    """A foot-skate cleanup (:func:`~ik_viewer.edit.clean_foot_skate`), its contacts
    detected (:func:`~ik_viewer.edit.detect_contacts`) on the motion it is applied to.

    Attributes:
        blend: Seconds over which the cleanup fades in before and out after each span.
        root: Let the root translation drop where a held foot is out of the leg's reach (off by default:
            the upper body and the root are left as they were).
        points: The foot points (bone names), or None for the rig's own (``default_points``).
        height: Metres above a point's own ground level that still count as planted.
        speed: Horizontal speed (m/s) under which a low point is planted.
        min_frames: Shortest span and gap, frames; None: 0.05 s of frames at the rate.
        up: The up axis.
    """

    blend: float = 0.1
    root: bool = False
    points: tuple[str, ...] | None = None
    height: float = 0.05
    speed: float = 0.5
    min_frames: int | None = None
    up: str = "y"


@dataclass(frozen=True)
class KeyPose:
    """A keyed pose edit (:func:`~ik_viewer.edit.key_pose`) at the frame numbered ``frame``.

    Build one with :meth:`make` from the mappings that :func:`~ik_viewer.solve_ik` takes.

    Attributes:
        frame: The keyed frame's number as written in the file.
        targets: ``((bone, (x, y, z)), ...)``, world, file units.
        start: The chain's last movable bone (None: the root).
        locked: ``((bone, (dof, ...)), ...)`` held DOFs.
        window: ``(before, after)`` frames over which the change fades.
        falloff: One of :data:`~ik_viewer.edit.falloff.FALLOFFS`.
    """

    frame: int
    targets: tuple[tuple[str, Vec3], ...]
    start: str | None = None
    locked: tuple[tuple[str, tuple[str, ...]], ...] = ()
    window: tuple[int, int] = (30, 30)
    falloff: str = "smooth"

    @classmethod
    def make(
        cls,
        frame: int,
        targets: Mapping[str, ArrayLike],
        *,
        start: str | None = None,
        locked: Mapping[str, Iterable[str]] | None = None,
        window: tuple[int, int] | None = None,
        falloff: str | None = None,
    ) -> KeyPose:
        """A key from ``{bone: (x, y, z)}`` targets and ``{bone: dofs}`` locks (checked when applied);
        ``window`` and ``falloff`` None: the class's defaults."""
        tgt = tuple((str(b), _vec3(t, b)) for b, t in targets.items())
        locks = tuple((str(b), tuple(sorted(d))) for b, d in (locked or {}).items())
        return cls(
            int(frame),
            tgt,
            start,
            locks,
            check_window(cls.window if window is None else window),
            check_falloff(cls.falloff if falloff is None else falloff),
        )


Op = CleanFeet | KeyPose


def check_window(window: tuple[int, int]) -> tuple[int, int]:
    """``(before, after)`` as two integers >= 0 (frames)."""
    try:
        before, after = window
    except (TypeError, ValueError):
        raise IKViewerError(f"window must be two frame counts (before, after), got {window!r}") from None
    for v in (before, after):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise IKViewerError(f"window must be two whole numbers of frames >= 0, got {window!r}")
    return int(before), int(after)


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 3, 40, 40, 40


def _show(value: Any) -> str:
    """A short repr of a JSON value for a message (deep or long values cut)."""
    return _REPR.repr(value)


def _vec3(value: Any, bone: str) -> Vec3:
    try:
        x, y, z = (float(c) for c in value)
    except (TypeError, ValueError, OverflowError):
        raise IKViewerError(f"target of {bone!r} must be three numbers, got {_show(value)}") from None
    if not all(math.isfinite(c) for c in (x, y, z)):
        raise IKViewerError(f"target of {bone!r} must be finite, got {[x, y, z]}")
    return x, y, z
