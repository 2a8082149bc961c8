"""Files: loading a skeleton, a motion or dropped files, saving the pose or the motion, screenshots,
the recent-files list."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.formats.amc import load_amc
from ik_viewer.formats.inputs import Inputs, holds_skeleton, is_bvh_path, write_motion
from ik_viewer.model.skeleton import Motion, Pose
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.character import character_of
from ik_viewer.viewer.editing import file_cleanup, open_edit, saved_points
from ik_viewer.viewer.recent import remembered, save_recent

from . import retarget
from .build import build_state, default_pole_position, load_said, show_edit, status_message
from .edits import save_edits
from .host import Host, typed_path
from .playback import show_frame
from .view import frame_camera, well_framed


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's; False if it is not."""
    s = c.state
    match intent:
        case it.LoadSkeleton() | it.LoadMotion() | it.LoadFiles():
            if s.unsaved:
                s.unsaved_prompt = intent  # a load cannot be undone: ask first
            else:
                load(c, intent)
        case it.AnswerUnsaved(choice, path):
            answer_unsaved(c, choice, path)
        case it.SavePose(path):
            save(c, path, s.pose, "pose")
        case it.SaveMotion(path):
            if s.motion is None:
                raise IKViewerError("no motion is loaded: load an AMC (or a BVH file) first")
            save(c, path, s.motion, "motion")
            s.saved_edit = s.edit  # the edited clip is on disk: nothing is lost on a load or a quit
        case it.Screenshot(path):
            if not path:
                raise IKViewerError("give a file name for the screenshot")
            s.pending_screenshot = path
        case it.ScreenshotSaved(path):
            s.pending_screenshot = None
            s.message = f"saved screenshot to {Path(path).absolute()}"
        case it.ScreenshotFailed(_, message):
            s.pending_screenshot = None
            s.error = message
        case _:
            return False
    return True


def load(c: Host, intent: it.Intent) -> None:
    """Carry out a load intent, whatever the edits."""
    match intent:
        case it.LoadSkeleton(path):
            load_skeleton(c, path)
        case it.LoadMotion(path):
            load_motion(c, path)
        case it.LoadFiles(paths):
            load_files(c, paths)
        case it.RetargetTo() | it.LeaveRetarget():
            retarget.resume(c, intent)


def answer_unsaved(c: Host, choice: str, path: str | None = None) -> None:
    """The unsaved-edits prompt's answer: save then go on, discard and go on, or cancel.

    A save writes the edits beside the motion, or with ``path`` the whole motion there (a motion with
    no file of its own: the bundled one, a retargeted one). A save that fails keeps the prompt open
    (its error shows); nothing is loaded.
    """
    s = c.state
    if choice not in it.UNSAVED_ANSWERS:
        raise SettingsError(f"the answer must be one of {', '.join(it.UNSAVED_ANSWERS)}, got {choice!r}")
    pending = s.unsaved_prompt
    if pending is None or choice == "cancel":
        s.unsaved_prompt = None
        return
    if choice == "save" and path is not None:
        if s.motion is None:
            raise IKViewerError("no motion is loaded: nothing to save")
        save(c, path, s.motion, "motion")
        s.saved_edit = s.edit
    elif choice == "save":
        save_edits(s)
    said = s.message if choice == "save" else None
    s.unsaved_prompt = None
    if isinstance(pending, it.Quit):
        s.quit_requested = True
    else:
        load(c, pending)
        if said and c.state.error is None:  # what was saved stays said
            c.state.message = f"{said}; {c.state.message}" if c.state.message else said


def save(c: Host, path: str, what: Motion | Pose, noun: str) -> None:
    """Write a pose or the motion as AMC or BVH by the extension (``write_motion``)."""
    path = typed_path(path, f"give a file name (.amc or .bvh) to save the {noun} to")
    write_motion(path, c.state.skeleton, what)
    c.state.message = f"saved {noun} to {Path(path).absolute()}"
    c.state.error = None


def remember(c: Host, inputs: Inputs) -> None:
    """Add files loaded outside the panel (the command line's) to the recent files."""
    if inputs.is_bvh or inputs.gltf is not None:  # one file: skeleton and motion
        _remember(c, "bvh", inputs.skeleton_path)
        return
    _remember(c, "asf", inputs.skeleton_path)
    if inputs.motion_path:
        _remember(c, "amc", inputs.motion_path)


def _remember(c: Host, kind: str, path: str) -> None:
    c.state.recent = remembered(c.state.recent, kind, path)
    if c.recent_file is not None:
        problem = save_recent(c.recent_file, c.state.recent)
        if problem:
            c.state.message = problem


def load_skeleton(c: Host, path: str) -> None:
    """An ASF (the motion goes) or a BVH file (its skeleton and motion)."""
    path = typed_path(path, "give the path of an ASF or BVH file")
    loaded, said = load_said(path, None)  # raises ParseError / OSError: the old state stays
    what = f"{len(loaded.skeleton.bones)} bones"
    if loaded.motion is not None:
        what += f", {len(loaded.motion)} frames"
    old = c.state
    new = build_state(
        loaded.skeleton,
        path,
        loaded.motion,
        loaded.motion_path,
        viewport=c.viewport,
        warnings=said,
        loaded=f"loaded {Path(path).absolute()}: {what}",
        character=character_of(loaded.skeleton, loaded.gltf),
    )
    new.solver, new.solve_continuously = old.solver, old.solve_continuously
    new.show_axes, new.recent, new.loop = old.show_axes, old.recent, old.loop
    new.show_mesh, new.show_bones = old.show_mesh, old.show_bones
    new.follow, new.show_help = old.follow, old.show_help
    new.frame_ms = old.frame_ms
    c.state = new
    c.forget_history()
    _remember(c, "bvh" if loaded.is_bvh or loaded.gltf is not None else "asf", path)


def load_motion(c: Host, path: str) -> None:
    """An AMC for the skeleton shown (a BVH file brings its own skeleton)."""
    path = typed_path(path, "give the path of an AMC file")
    if holds_skeleton(path):  # a BVH or glTF file brings its own skeleton
        load_skeleton(c, path)
        return
    s = c.state
    if is_bvh_path(s.skeleton_path):
        raise IKViewerError(f"{path}: the skeleton shown is a BVH file's; an AMC needs its ASF")
    motion = load_amc(path, s.skeleton)
    if len(motion) == 0:
        raise IKViewerError(f"{path}: the motion has no frames")
    edit, reopened, warning = open_edit(s.skeleton, motion, path, s.fps)
    s.retarget = None  # another motion for the target: retarget mode ends
    s.motion_path = path
    s.foot_points = saved_points(edit)
    s.cleanup = file_cleanup(path, edit)  # this file's settings, not the last clip's
    show_edit(s, edit)
    s.saved_edit = s.edit
    c.forget_history()
    s.playing = False
    s.play_clock = 0.0
    show_frame(s, 0)
    for bone in s.poles:  # re-placed by the new pose: the old spot may be far off
        s.poles[bone] = default_pole_position(s, bone)
    if not well_framed(s, c.viewport):  # elsewhere in the world (nctu_hw3/IK.amc), small, or off to a side
        frame_camera(s, c.viewport, home=True)  # the start-up view of these files
    s.error = None
    s.warnings = (warning,) if warning else ()
    loaded = f"loaded {Path(path).absolute()}: {len(motion)} frames" + (f"; {reopened}" if reopened else "")
    s.message = status_message(s.warnings, loaded)
    _remember(c, "amc", path)


def load_files(c: Host, paths: Sequence[str]) -> None:
    """Dropped files: a BVH file, or an ASF and (or) an AMC (the last of each kind)."""
    by_kind: dict[str, list[str]] = {}
    for p in paths:
        by_kind.setdefault(Path(p).suffix.lower(), []).append(p)
    other = [p for k, ps in by_kind.items() if k not in (".asf", ".amc", ".bvh") for p in ps]
    if other:
        raise IKViewerError(f"not an .asf, .amc or .bvh file: {', '.join(other)}")
    bvh, asf, amc = (by_kind.get(k, []) for k in (".bvh", ".asf", ".amc"))
    if bvh and (asf or amc):
        raise IKViewerError("drop a .bvh file alone, or an .asf with its .amc")
    for p in (bvh or asf)[-1:]:
        load_skeleton(c, p)
    for p in amc[-1:]:
        load_motion(c, p)
