"""Non-destructive editing: the original motion and an ordered list of operations.

A :class:`MotionEdit` never changes its motion. :meth:`MotionEdit.apply` runs
its operations in order, each on the result of the ones before it, so the
last key of overlapping keys meets its target exactly at its frame. Adding or
removing an operation gives a new :class:`MotionEdit`; removing one and
applying again gives exactly what applying without it gives. Results of
leading runs of operations are cached and shared by the edits derived from one
another, so adding a key to a long list solves only that key.

The edits of ``walk.amc`` are saved beside it as ``walk.edits.json``
(:func:`edits_path`)::

    {"format": "ik-viewer-edits", "version": 1, "motion": "walk.amc", "fps": null,
     "ops": [{"op": "clean_feet", "blend": 0.1, "root": true, "points": null,
              "height": 0.05, "speed": 0.5, "min_frames": null, "up": "y"},
             {"op": "key_pose", "frame": 120, "targets": {"rfingers": [x, y, z]},
              "start": "lowerback", "locked": {"rhumerus": ["rx"]},
              "window": [30, 30], "falloff": "smooth"}]}

``fps`` null (or absent) is the motion's own rate (:attr:`MotionEdit.rate`). The defaults of a missing
field are :class:`CleanFeet`'s and :class:`KeyPose`'s (:mod:`~ik_viewer.edit.ops`).
``frame`` is the frame number as written in the AMC; targets are world
positions in the file's units; blend is seconds, height metres, speed m/s.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ik_viewer.errors import IKViewerError, ParseError, shown_path
from ik_viewer.files import PathLike, write_text_atomic
from ik_viewer.model.skeleton import Motion, Skeleton

from .contacts import UP_AXES, check_fps, check_motion, detect_contacts
from .feet import CleanupReport, clean_foot_skate
from .keys import KeyResult, solve_key
from .ops import CleanFeet, KeyPose, Op, _show

FORMAT = "ik-viewer-edits"
VERSION = 1
_CACHE_SIZE = 32


Report = CleanupReport | KeyResult


def run_op(op: Op, skel: Skeleton, motion: Motion, fps: float) -> tuple[Motion, Report]:
    """One operation applied to ``motion`` at ``fps`` frames per second: the edited motion and its report."""
    if isinstance(op, CleanFeet):
        contacts = detect_contacts(skel, motion, op.points, op.height, op.speed, fps, op.min_frames, op.up)
        return clean_foot_skate(skel, motion, contacts, op.blend, op.root)
    result = solve_key(
        skel,
        motion,
        motion.index_of_frame(op.frame),
        dict(op.targets),
        start=op.start,
        locked={b: set(d) for b, d in op.locked} or None,
        window=op.window,
        falloff=op.falloff,
    )
    return result.motion, result


@dataclass(frozen=True, eq=False)
class EditResult:
    """:meth:`MotionEdit.run`: the edited motion and one report per operation, in order
    (a :class:`~ik_viewer.edit.CleanupReport` or a :class:`~ik_viewer.edit.KeyResult`)."""

    motion: Motion
    reports: tuple[Report, ...]


@dataclass(frozen=True, eq=False)
class MotionEdit:
    """The original motion and the operations applied to it, in order.

    Attributes:
        skeleton: The skeleton.
        original: The motion as loaded; never changed.
        ops: The operations (:class:`CleanFeet`, :class:`KeyPose`).
        fps: Frames per second of the cleanups' speeds and blends; None (the default): the motion's own
            (:attr:`~ik_viewer.model.skeleton.Motion.fps`: a BVH's ``Frame Time``, else the default).
            :attr:`rate` is the one used.
    """

    skeleton: Skeleton
    original: Motion
    ops: tuple[Op, ...] = ()
    fps: float | None = None
    _cache: dict[tuple[Op, ...], tuple[Motion, Report]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        check_motion(self.original)
        if self.fps is not None:
            object.__setattr__(self, "fps", check_fps(self.fps))
        object.__setattr__(self, "ops", tuple(self.ops))

    @property
    def rate(self) -> float:
        """The frames per second the operations run at: ``fps``, else the original motion's own."""
        return self.original.fps if self.fps is None else self.fps

    def _with(self, ops: Iterable[Op]) -> MotionEdit:
        return MotionEdit(self.skeleton, self.original, tuple(ops), self.fps, self._cache)

    def add(self, op: Op) -> MotionEdit:
        """A new edit with ``op`` last."""
        return self._with((*self.ops, op))

    def remove(self, index: int) -> MotionEdit:
        """A new edit without the operation at ``index``."""
        if not -len(self.ops) <= index < len(self.ops):
            raise IKViewerError(f"no edit {index}: there are {len(self.ops)}")
        ops = list(self.ops)
        del ops[index]
        return self._with(ops)

    def replace(self, index: int, op: Op) -> MotionEdit:
        """A new edit with the operation at ``index`` replaced by ``op``."""
        if not -len(self.ops) <= index < len(self.ops):
            raise IKViewerError(f"no edit {index}: there are {len(self.ops)}")
        ops = list(self.ops)
        ops[index] = op
        return self._with(ops)

    def run(self) -> EditResult:
        """Apply every operation in order; the motion and each operation's report."""
        motion = self.original
        reports: list[Report] = []
        for n in range(1, len(self.ops) + 1):
            key = self.ops[:n]
            hit = self._cache.get(key)
            if hit is None:
                hit = run_op(self.ops[n - 1], self.skeleton, motion, self.rate)
                if len(self._cache) >= _CACHE_SIZE:
                    del self._cache[next(iter(self._cache))]
                self._cache[key] = hit
            motion = hit[0]
            reports.append(hit[1])
        return EditResult(motion, tuple(reports))

    def apply(self) -> Motion:
        """The edited motion (the original itself without operations)."""
        return self.run().motion

    # ------------------------------------------------------------------ JSON

    def to_json(self, motion_name: str = "") -> dict[str, Any]:
        """The JSON object of the module docstring."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "motion": motion_name,
            "fps": self.fps,  # null: the motion's own
            "ops": [_op_json(op) for op in self.ops],
        }

    def save(self, path: PathLike, motion_name: str = "") -> None:
        """Write :meth:`to_json` (atomically).

        Raises:
            IKViewerError: The file cannot be written.
        """
        write_text_atomic(path, json.dumps(self.to_json(motion_name), indent=1) + "\n")

    @classmethod
    def load(cls, path: PathLike, skeleton: Skeleton, original: Motion) -> MotionEdit:
        """Read a file written by :meth:`save` for this skeleton and motion.

        Raises:
            ParseError: Not JSON, not an edits file, or an edit this skeleton and
                motion cannot take: a wrong type or value, a bone or a frame
                number they lack (``FILE:LINE: message``).
            IKViewerError: The file cannot be read.
        """
        p = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8-sig")  # a byte order mark is allowed, as everywhere
        except OSError as e:
            raise IKViewerError(f"cannot read {shown_path(p)}: {e.strerror or e}") from None
        except UnicodeDecodeError:
            raise ParseError(p, 1, "not UTF-8 text; expected an edits JSON file") from None
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as e:
            raise ParseError(p, e.lineno, f"not JSON: {e.msg}") from None
        except ValueError as e:  # an integer of more than 4300 digits
            raise ParseError(p, 1, f"not an edits file: {e}") from None
        except RecursionError:
            raise ParseError(p, 1, "not an edits file: JSON nested too deeply") from None
        return cls.from_json(obj, skeleton, original, p)

    @classmethod
    def from_json(cls, obj: Any, skeleton: Skeleton, original: Motion, path: str = "<json>") -> MotionEdit:
        """The edit of a :meth:`to_json` object (``path`` only names it in errors).

        Every field is checked here, with the bones and frame numbers each edit
        names against ``skeleton`` and ``original``.

        Raises:
            ParseError: Not an edits object, or an edit that is broken or not for this motion.
        """
        if not isinstance(obj, dict) or obj.get("format") != FORMAT:
            raise ParseError(path, 1, f'expected an object with "format": "{FORMAT}"')
        if obj.get("version") != VERSION:
            raise ParseError(path, 1, f"unsupported version {_show(obj.get('version'))}; expected {VERSION}")
        ops = obj.get("ops")
        if not isinstance(ops, list):
            raise ParseError(path, 1, '"ops" must be a list')
        try:
            fps = None if obj.get("fps") is None else check_fps(_number(obj, "fps"))
        except IKViewerError as e:
            raise ParseError(path, 1, str(e)) from None
        parsed: list[Op] = []
        for n, o in enumerate(ops, 1):
            try:
                parsed.append(_op_from_json(o, skeleton, original))
            except IKViewerError as e:
                raise ParseError(path, 1, f"edit {n}: {e}") from None
        return cls(skeleton, original, tuple(parsed), fps)


def edits_path(motion_path: PathLike) -> Path:
    """Where the edits of a motion are saved: ``walk.amc`` -> ``walk.edits.json``."""
    return Path(motion_path).with_suffix(".edits.json")


def _op_json(op: Op) -> dict[str, Any]:
    if isinstance(op, CleanFeet):
        d = asdict(op)
        d["points"] = None if op.points is None else list(op.points)
        return {"op": "clean_feet", **d}
    return {
        "op": "key_pose",
        "frame": op.frame,
        "targets": {b: list(t) for b, t in op.targets},
        "start": op.start,
        "locked": {b: list(d) for b, d in op.locked},
        "window": list(op.window),
        "falloff": op.falloff,
    }


_MISSING: Any = object()


def _value(o: dict[str, Any], key: str, default: Any) -> Any:
    v = o.get(key, default)
    if v is _MISSING:
        raise IKViewerError(f'"{key}" is missing')
    return v


def _number(o: dict[str, Any], key: str, default: Any = _MISSING) -> float:
    """``o[key]``: a finite JSON number (not a bool)."""
    v = _value(o, key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise IKViewerError(f'"{key}" must be a number, got {_show(v)}')
    try:
        out = float(v)
    except OverflowError:
        out = math.inf
    if not math.isfinite(out):
        raise IKViewerError(f'"{key}" must be a finite number, got {_show(v)}')
    return out


def _whole(o: dict[str, Any], key: str, value: Any) -> int:
    """A JSON whole number (``120`` or ``120.0``) of at most 2**31 in size."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise IKViewerError(f'"{key}" must be a whole number, got {_show(value)}')
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        raise IKViewerError(f'"{key}" must be a whole number, got {_show(value)}')
    if not -(2**31) <= value < 2**31:
        raise IKViewerError(f'"{key}" is out of range: {_show(value)}')
    return int(value)


def _text(o: dict[str, Any], key: str, default: Any = _MISSING, *, null: bool = False) -> Any:
    """``o[key]``: a string (or null when ``null``)."""
    v = _value(o, key, default)
    if not (isinstance(v, str) or (null and v is None)):
        raise IKViewerError(f'"{key}" must be a {"string or null" if null else "string"}, got {_show(v)}')
    return v


def _bone(skeleton: Skeleton, key: str, name: str) -> str:
    """A bone the skeleton has, as it writes the name."""
    i = skeleton.find(name)
    if i is None:
        raise IKViewerError(f'"{key}" names bone {_show(name)}, which the skeleton does not have')
    return skeleton.bones[i].name


def _op_from_json(o: Any, skeleton: Skeleton, motion: Motion) -> Op:
    """One edit of the JSON, every field checked, its bones and frame against ``skeleton`` and ``motion``."""
    if not isinstance(o, dict):
        raise IKViewerError(f"an edit must be an object, got {_show(o)}")
    kind = o.get("op")
    if kind == "clean_feet":
        return _clean_feet_from_json(o, skeleton)
    if kind == "key_pose":
        return _key_pose_from_json(o, skeleton, motion)
    raise IKViewerError(f"unknown edit {_show(kind)}; edits are clean_feet, key_pose")


def _clean_feet_from_json(o: dict[str, Any], skeleton: Skeleton) -> CleanFeet:
    points = o.get("points")
    if points is not None:
        if not isinstance(points, list) or not all(isinstance(p, str) for p in points):
            raise IKViewerError(f'"points" must be a list of bone names or null, got {_show(points)}')
        points = tuple(_bone(skeleton, "points", p) for p in points)
    root = o.get("root", CleanFeet.root)
    if not isinstance(root, bool):
        raise IKViewerError(f'"root" must be true or false, got {_show(root)}')
    min_frames = o.get("min_frames")
    if min_frames is not None:
        min_frames = _whole(o, "min_frames", min_frames)
        if min_frames < 1:
            raise IKViewerError(f'"min_frames" must be >= 1 or null, got {min_frames}')
    d = CleanFeet
    blend, height, speed = _number(o, "blend", d.blend), _number(o, "height", d.height), _number(o, "speed", d.speed)
    if blend < 0:
        raise IKViewerError(f'"blend" must be >= 0 seconds, got {blend}')
    for key, v in (("height", height), ("speed", speed)):
        if v <= 0:
            raise IKViewerError(f'"{key}" must be > 0, got {v}')
    up = _text(o, "up", CleanFeet.up)
    if up not in UP_AXES:
        raise IKViewerError(f'"up" must be one of {", ".join(UP_AXES)}, got {_show(up)}')
    return CleanFeet(blend, root, points, height, speed, min_frames, up)


def _key_pose_from_json(o: dict[str, Any], skeleton: Skeleton, motion: Motion) -> KeyPose:
    frame = _whole(o, "frame", _value(o, "frame", _MISSING))
    if not np.any(motion.frame_numbers == frame):
        first, last = int(motion.frame_numbers.min()), int(motion.frame_numbers.max())
        raise IKViewerError(f"no frame {frame} in the motion (frames {first}..{last})")
    targets = _value(o, "targets", _MISSING)
    if not isinstance(targets, dict) or not targets:
        raise IKViewerError(f'"targets" must be an object of bone: [x, y, z], got {_show(targets)}')
    for bone, t in targets.items():
        _bone(skeleton, "targets", bone)
        if not isinstance(t, list) or len(t) != 3 or any(isinstance(c, (bool, str)) for c in t):
            raise IKViewerError(f"target of {_show(bone)} must be three numbers, got {_show(t)}")
    start = _text(o, "start", None, null=True)
    if start is not None:
        _bone(skeleton, "start", start)
    locked = o.get("locked")
    locked = {} if locked is None else locked
    if not isinstance(locked, dict):
        raise IKViewerError(f'"locked" must be an object of bone: [dof, ...], got {_show(locked)}')
    for bone, dofs in locked.items():
        if not isinstance(dofs, list) or not all(isinstance(d, str) for d in dofs):
            raise IKViewerError(f"the locked DOFs of {_show(bone)} must be a list of names, got {_show(dofs)}")
        for d in dofs:
            skeleton.dof_index(_bone(skeleton, "locked", bone), d)
    window = o.get("window", list(KeyPose.window))
    if not isinstance(window, list) or len(window) != 2:
        raise IKViewerError(f'"window" must be two frame counts [before, after], got {_show(window)}')
    return KeyPose.make(
        frame,
        targets,
        start=start,
        locked=locked,
        window=(_whole(o, "window", window[0]), _whole(o, "window", window[1])),
        falloff=_text(o, "falloff", KeyPose.falloff),
    )
