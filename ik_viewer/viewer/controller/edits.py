"""The motion's edits: foot-skate cleanup, keys from the pose shown, removing one, saving them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ik_viewer.edit import CleanFeet, CleanupReport, KeyPose, KeyResult, MotionEdit
from ik_viewer.edit.contacts import resolve_points
from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.editing import contacts_to_show, saved_edits_path, write_edits
from ik_viewer.viewer.state import ViewerState

from .build import show_edit
from .host import Host
from .playback import show_frame
from .problem import solve_problem


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's; False if it is not."""
    s = c.state
    match intent:
        case it.CleanFootSkate(blend, root, height, speed):
            points = s.foot_points
            change_edit(
                s, lambda e: e.add(CleanFeet(blend=blend, root=root, points=points, height=height, speed=speed))
            )
            report = s.edit_reports[-1]
            assert isinstance(report, CleanupReport)
            s.message = (
                f"cleaned {report.contacts.n_spans} planted span(s): slide {report.slide_before_mm:.3g} -> "
                f"{report.slide_after_mm:.3g} mm per planted frame, {report.changed_frames} frames changed"
            )
        case it.SetCleanupSettings(settings):
            for name, (lo, hi) in it.CLEANUP_RANGES.items():
                v = getattr(settings, name)
                if not (isinstance(v, int | float) and lo <= v <= hi):
                    raise SettingsError(f"the cleanup's {name} must be in [{lo:g}, {hi:g}], got {v!r}")
            s.cleanup = settings
            if s.edit is not None:  # the rows show what a cleanup with these would pin
                s.contacts = contacts_to_show(s.skeleton, s.edit, s.edit_reports, s.foot_points, settings)
        case it.KeyCurrentPose():
            key_current_pose(s)
        case it.SetKeyWindow(frames):
            if not (isinstance(frames, int) and frames >= 0):
                raise SettingsError(f"the key window must be a whole number of frames >= 0, got {frames!r}")
            s.key_window = frames
        case it.RemoveEdit(index):
            change_edit(s, lambda e: e.remove(index))
            s.message = f"removed edit {index + 1}"
        case it.ShowOriginal(on):
            s.show_original = on
        case it.SaveEdits():
            save_edits(s)
        case it.SetFootPoints(bones):
            set_foot_points(s, bones)
        case _:
            return False
    return True


def save_edits(s: ViewerState) -> None:
    """Write the edits beside the motion (``walk.edits.json``), with the file's cleanup settings;
    they are saved from then on."""
    if s.edit is None:
        raise IKViewerError("no motion is loaded: there are no edits to save")
    if s.retarget is not None and s.motion_path is None:
        raise IKViewerError(
            "the retargeted motion has no file to save edits beside: Save motion writes it, edits and all"
        )
    edits_file = saved_edits_path(s.motion_path)
    write_edits(edits_file, s.edit, Path(s.motion_path or "").name, s.cleanup)
    s.saved_edit = s.edit
    s.message = f"saved {len(s.edit.ops)} edit(s) to {edits_file.absolute()}"
    s.error = None


def set_foot_points(s: ViewerState, bones: tuple[str, ...] | None) -> None:
    """Choose the foot points (bones checked and spelled as the skeleton writes them); the timeline
    shows their planted spans on the original motion until a cleanup says otherwise."""
    if s.edit is None:
        raise IKViewerError("no motion is loaded: foot points are for a motion's cleanup")
    points = None if bones is None else resolve_points(s.skeleton, bones)
    s.foot_points = points
    s.contacts = contacts_to_show(s.skeleton, s.edit, s.edit_reports, points, s.cleanup)


def change_edit(s: ViewerState, change: Callable[[MotionEdit], MotionEdit]) -> None:
    """Apply a change to the motion's edits; the frame shown is the same frame of the new motion."""
    if s.edit is None:
        raise IKViewerError("no motion is loaded: load an AMC (or a BVH file) first")
    s.playing = False
    show_edit(s, change(s.edit))  # raises before anything changes: the state stays
    show_frame(s, s.frame_index)


def key_current_pose(s: ViewerState) -> None:
    """A key at the frame shown, from what the user posed: the effector's target and the moved pins."""
    if s.motion is None:
        raise IKViewerError("no motion is loaded: a key goes on a frame of a motion")
    problem = solve_problem(s)
    frame = int(s.motion.frame_numbers[s.frame_index])
    key = KeyPose.make(
        frame,
        problem.targets,
        start=problem.start,
        locked=problem.locked,
        window=(s.key_window, s.key_window),
    )
    change_edit(s, lambda e: e.add(key))
    result = s.edit_reports[-1]
    assert isinstance(result, KeyResult)
    numbers = s.motion.frame_numbers
    first, last = int(numbers[result.first]), int(numbers[result.last])
    s.message = f"keyed frame #{frame} (error {result.ik.error:.3g}): frames #{first}..#{last} changed"
