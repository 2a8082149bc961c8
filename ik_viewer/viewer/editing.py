"""Motion editing in the viewer, GL-free: what the panel's timeline shows and the edit a key adds.

The controller owns the :class:`~ik_viewer.edit.MotionEdit` (``state.edit``):
the original motion and its operations. ``state.motion`` is always
``state.edit.apply()``, so playback, the frame slider and Save motion show the
edited clip; ``state.edit.original`` is the ghost that "show original" draws.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit import CleanFeet, CleanupReport, Contacts, KeyPose, MotionEdit, detect_contacts, edits_path
from ik_viewer.edit.contacts import contact_signals as measured
from ik_viewer.errors import IKViewerError
from ik_viewer.files import write_text_atomic
from ik_viewer.model.skeleton import Motion, Skeleton
from ik_viewer.resources import data_dir

from .intents import CLEANUP_RANGES, CleanFootSkate

KEY_WINDOW_S = 0.25
"""Default reach of a key before and after its frame, seconds."""


@dataclass(frozen=True)
class Timeline:
    """What the Motion section's timeline draws, in frame indices (0-based).

    Attributes:
        n_frames: Frames of the motion.
        rows: ``((point, ((first, last), ...)), ...)``: planted spans per foot point.
        keys: ``((frame index, edit index), ...)``: the keyed frames and their place in the edit list.
        pinned_by: The edit whose cleanup pinned the rows' spans (0-based), or None: the spans a
            cleanup with the current settings would pin.
    """

    n_frames: int
    rows: tuple[tuple[str, tuple[tuple[int, int], ...]], ...]
    keys: tuple[tuple[int, int], ...]
    pinned_by: int | None = None


def open_edit(
    skel: Skeleton, motion: Motion, motion_path: str | None, fps: float
) -> tuple[MotionEdit, str | None, str | None]:
    """A new edit of a loaded motion: the one saved beside it (``walk.edits.json``) if there is one.

    A saved edit that is broken or stale (not an edits file, a bad field, a bone
    or frame the motion lacks, an edit that cannot be applied) never blocks the
    motion: it opens without the edits, and the warning says which file and why.

    Returns:
        The edit (applied once, so its results are cached), the message when one
        was reopened, and the warning when the saved one was not.
    """
    edit = MotionEdit(skel, motion, fps=fps)
    if motion_path is None:
        return edit, None, None
    saved = edits_path(motion_path)
    if not saved.exists():
        return edit, None, None
    without = "the motion opens without its saved edits"
    try:
        reopened = MotionEdit.load(saved, skel, motion)  # its errors name the file
    except IKViewerError as e:
        return edit, None, f"{e}; {without}"
    try:
        reopened.run()
    except IKViewerError as e:  # checked as they were read, but the solve may still refuse one
        return edit, None, f"{saved}: {e}; {without}"
    return reopened, f"reopened {len(reopened.ops)} edit(s) from {saved.absolute()}", None


VIEWER_FIELD = "viewer"
"""The edits file's field for the viewer's own settings of that file (``{"cleanup": {...}}``);
:meth:`~ik_viewer.edit.MotionEdit.from_json` reads past it."""


def write_edits(path: Path, edit: MotionEdit, motion_name: str, cleanup: CleanFootSkate) -> None:
    """Save the edits (:meth:`~ik_viewer.edit.MotionEdit.to_json`) with the file's cleanup settings
    under :data:`VIEWER_FIELD`, atomically."""
    obj = edit.to_json(motion_name)
    obj[VIEWER_FIELD] = {
        "cleanup": {"blend": cleanup.blend, "root": cleanup.root, "height": cleanup.height, "speed": cleanup.speed}
    }
    write_text_atomic(path, json.dumps(obj, indent=1) + "\n")


def file_cleanup(motion_path: str | None, edit: MotionEdit | None) -> CleanFootSkate:
    """The cleanup settings of a motion file: those saved in its edits file, else its last cleanup's,
    else the defaults. A setting that is missing or out of range there is the default; never raises."""
    default = CleanFootSkate()
    for op in reversed(edit.ops if edit is not None else ()):
        if isinstance(op, CleanFeet):
            default = CleanFootSkate(blend=op.blend, root=op.root, height=op.height, speed=op.speed)
            break
    saved: Any = None
    if motion_path is not None:
        try:
            saved = json.loads(edits_path(motion_path).read_text(encoding="utf-8-sig"))
        except (OSError, ValueError, RecursionError):
            saved = None
    settings = saved.get(VIEWER_FIELD, {}).get("cleanup") if isinstance(saved, dict) else None
    if not isinstance(settings, dict) or not isinstance(saved.get(VIEWER_FIELD), dict):
        return default
    values: dict[str, Any] = {}
    for name, (lo, hi) in CLEANUP_RANGES.items():
        v = settings.get(name)
        if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi:
            values[name] = float(v)
    if isinstance(settings.get("root"), bool):
        values["root"] = settings["root"]
    return replace(default, **values)


def key_window_frames(fps: float) -> int:
    """:data:`KEY_WINDOW_S` in frames at ``fps``."""
    return max(1, round(KEY_WINDOW_S * fps))


def contacts_to_show(
    skel: Skeleton,
    edit: MotionEdit,
    reports: tuple[object, ...],
    points: tuple[str, ...] | None = None,
    cleanup: CleanFootSkate | None = None,
) -> Contacts | None:
    """The planted spans the timeline shows: those the last cleanup pinned when it used ``points``
    (None: the defaults), else those a cleanup with the settings ``cleanup`` (None: the defaults)
    would pin, detected on the original: the rows do not change when the cleanup runs."""
    for r in reversed(reports):
        if isinstance(r, CleanupReport):
            if points is None or r.contacts.points == points:
                return r.contacts
            break
    c = cleanup or CleanFootSkate()
    return _detected(skel, edit.original, edit.rate, points, c.height, c.speed)


def pinned_by(reports: tuple[object, ...], contacts: Contacts | None) -> int | None:
    """The edit (0-based) whose cleanup pinned ``contacts``, or None (spans detected, not pinned yet)."""
    for k, r in enumerate(reports):
        if isinstance(r, CleanupReport) and contacts is not None and r.contacts is contacts:
            return k
    return None


@lru_cache(maxsize=8)
def _detected(
    skel: Skeleton, original: Motion, fps: float, points: tuple[str, ...] | None, height: float, speed: float
) -> Contacts | None:
    """The spans of the original motion (frozen, compared by identity): once per loaded motion,
    foot points and thresholds, not again at every key."""
    try:
        return detect_contacts(skel, original, points, height=height, speed=speed, fps=fps)
    except IKViewerError:  # a skeleton without the default foot points
        return None


def saved_points(edit: MotionEdit) -> tuple[str, ...] | None:
    """The foot points of the edit's last cleanup (how a reopened edit restores the picker), or None."""
    for op in reversed(edit.ops):
        if isinstance(op, CleanFeet):
            return op.points
    return None


def foot_point_choices(skel: Skeleton) -> tuple[str, ...]:
    """The bones a foot point can be: every joint with a length (a BVH reader's helpers and the root left out)."""
    return tuple(b.name for b in skel.bones[1:] if not b.helper and b.length > 0)


@dataclass(frozen=True)
class ContactSignals:
    """What the contact detector reads of one foot point over a clip (for the contact plot).

    Attributes:
        point: The point's bone.
        height_m: ``(n_frames,)`` metres above the point's own ground level (the
            :data:`~ik_viewer.edit.contacts.GROUND_PERCENTILE` percentile of its height).
        speed_mps: ``(n_frames,)`` horizontal speed, metres per second.
    """

    point: str
    height_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]


@lru_cache(maxsize=8)
def contact_signals(skel: Skeleton, motion: Motion, point: str, fps: float) -> ContactSignals:
    """The height above ground and the horizontal speed of ``point`` over ``motion`` (``y`` up):
    :func:`~ik_viewer.edit.contacts.contact_signals`, what :func:`~ik_viewer.edit.detect_contacts`
    holds against its thresholds (``motion`` frozen, compared by identity: once per motion shown and point)."""
    heights, speeds = measured(skel, motion, [point], fps)
    height, speed = heights[:, 0].copy(), speeds[:, 0].copy()
    for a in (height, speed):
        a.flags.writeable = False
    return ContactSignals(point, height, speed)


def timeline(edit: MotionEdit, contacts: Contacts | None, reports: tuple[object, ...] = ()) -> Timeline:
    """The :class:`Timeline` of an edit (``reports``: its operations', to tell pinned spans)."""
    rows = () if contacts is None else tuple((p, tuple(contacts.spans[p])) for p in contacts.points)
    numbers = edit.original.frame_numbers
    keys = tuple((int((numbers == op.frame).argmax()), i) for i, op in enumerate(edit.ops) if isinstance(op, KeyPose))
    return Timeline(len(edit.original), rows, keys, pinned_by(reports, contacts))


def describe(op: CleanFeet | KeyPose) -> str:
    """One line for the list of edits."""
    if isinstance(op, CleanFeet):
        return f"clean feet (blend {op.blend:g} s{', root' if op.root else ''})"
    bones = ", ".join(b for b, _ in op.targets)
    return f"key #{op.frame}: {bones} (window -{op.window[0]}/+{op.window[1]})"


def is_bundled(path: str | None) -> bool:
    """True for a file of the bundled data (read from the package: never written beside)."""
    if path is None:
        return False
    try:
        return Path(path).resolve().parent == data_dir().resolve()
    except OSError:
        return False


def can_save_edits(motion_path: str | None) -> bool:
    """Whether Save edits has a place to write: a motion file of the user's own."""
    return motion_path is not None and not is_bundled(motion_path)


def saved_edits_path(motion_path: str | None) -> Path:
    """Where Save edits writes (beside the motion).

    Raises:
        IKViewerError: No motion file, or the bundled one (read from the package: Ctrl+S
            wrote ``humanoid_walk.edits.json`` into it).
    """
    if motion_path is None:
        raise IKViewerError("no motion file to save the edits beside")
    if is_bundled(motion_path):
        raise IKViewerError(
            "the bundled motion is read from the package: no motion file to save the edits beside "
            "(Save motion writes the edited clip to a file of your own)"
        )
    return edits_path(motion_path)
