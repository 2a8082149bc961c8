"""What every command shares: the one error path, the output helpers and the argument types.

* Errors: a user's mistake is an :class:`~ik_viewer.errors.IKViewerError` (a command line
  that argparse rejects is a :class:`UsageError`); :func:`error` prints it as one
  ``error: ...`` line to stderr and gives :data:`EXIT_ERROR`. ``cli.main`` calls it for
  every command; ``clean-feet`` also for each of several files that fails.
* Output: :func:`warn` (``warning: ...``, one line; :func:`show_warning` puts Python's
  warnings through it) and :func:`print_json`.
* Argument types and values that several commands read the same way:
  :func:`lock_argument`, :func:`parse_size`, :func:`xyz`, :func:`parse_targets`,
  and the motion and foot points of the motion edits (:func:`motion_inputs`,
  :func:`detection_fps`, :func:`foot_points`).
* The batch options: :func:`batch_run_options` turns them into the batch runner's typed
  :class:`~ik_viewer.cli.batch.BatchOptions`; :func:`refuse_batch_options` refuses them for one file.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from ik_viewer.errors import IKViewerError, one_line
from ik_viewer.formats.inputs import Inputs, holds_skeleton, load_inputs
from ik_viewer.formats.start import LockSpec, parse_lock
from ik_viewer.model.skeleton import Motion, check_fps

from .batch import DEFAULT_GLOBS, BatchOptions
from .batch.scheduler import scheduler_address

EXIT_ERROR = 2
"""The exit status of every error a user can cause."""


class UsageError(IKViewerError):
    """A command line that argparse rejects (an unknown option, ``--frame 1.5``)."""


class Parser(argparse.ArgumentParser):
    """argparse that raises :class:`UsageError` instead of printing the usage and exiting,
    so a mistake is one ``error:`` line like every other (subparsers are of this class too)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def error(message: object) -> int:
    """Print ``error: message`` to stderr; returns :data:`EXIT_ERROR`."""
    print(f"error: {one_line(str(message))}", file=sys.stderr)
    return EXIT_ERROR


def warn(message: object) -> None:
    """Print ``warning: message`` to stderr."""
    print(f"warning: {one_line(str(message))}", file=sys.stderr)


NUMBERS_OVERFLOWED = (
    "numbers overflowed or became undefined (a value in the files or the options is too large "
    "for this command); the results may not be finite"
)
_numeric_warned = False


def show_warning(message: Warning | str, category: type[Warning], *_: object, **__: object) -> None:
    """``warnings.showwarning`` for the command line: a warning (a BVH file with several
    ROOTs, say) as one :func:`warn` line, not Python's two.

    numpy's floating-point warnings (``overflow encountered in cast``) name no input: the
    commands check the numbers they know to be dangerous first, and any left say
    :data:`NUMBERS_OVERFLOWED` once, instead of numpy's words."""
    global _numeric_warned
    if issubclass(category, RuntimeWarning) and " encountered in " in str(message):
        if not _numeric_warned:
            _numeric_warned = True
            warn(NUMBERS_OVERFLOWED)
        return
    warn(message)


def print_json(obj: object) -> None:
    """Print one JSON object (every ``--json``); non-finite numbers (overflow) are a user
    error, not invalid JSON."""
    try:
        text = json.dumps(obj, allow_nan=False)
    except ValueError:
        raise IKViewerError("the result is not finite: numbers in the files overflow") from None
    print(text)


def lock_argument(text: str) -> LockSpec:
    """``--lock BONE:rx,ry`` for argparse (:func:`~ik_viewer.formats.start.parse_lock`; names are checked later)."""
    try:
        return parse_lock(text)
    except IKViewerError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


MAX_SIZE = 16384
"""The largest ``--size`` side: the largest image OpenGL drivers commonly allow
(``render`` also checks the driver's own limits)."""


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> ``(1280, 720)``; each side 1 to :data:`MAX_SIZE`."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive size, got {text!r}")
    if w > MAX_SIZE or h > MAX_SIZE:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_SIZE}x{MAX_SIZE}, got {text!r}")
    return w, h


def xyz(values: Sequence[float] | None) -> tuple[float, float, float] | None:
    """``--target X Y Z`` (``view``, ``render``) as a tuple, or None."""
    return None if values is None else (values[0], values[1], values[2])


def parse_targets(raw: Sequence[Sequence[str]]) -> dict[str, tuple[float, float, float]]:
    """``--target BONE X Y Z`` (``solve``, ``edit``): ``[[BONE, X, Y, Z], ...]`` -> ``{BONE as given: (x, y, z)}``.

    Only the command-line part: the coordinates as numbers. Bone names, finite
    values and one target per bone are checked by :func:`~ik_viewer.solve_ik`.

    Raises:
        IKViewerError: A coordinate that is not a number, or the same ``--target``
            bone given twice (a dict cannot pass both on).
    """
    out: dict[str, tuple[float, float, float]] = {}
    for bone, *coords in raw:
        values = []
        for axis, text in zip("XYZ", coords, strict=True):
            try:
                values.append(float(text))
            except ValueError:
                raise IKViewerError(f"--target {bone}: {axis} must be a number, got {text!r}") from None
        if bone in out:
            raise IKViewerError(f"--target {bone}: bone {bone!r} has two targets")
        out[bone] = (values[0], values[1], values[2])
    return out


def motion_inputs(
    skeleton: str | None, motion: str | None, animation: str | None = None, fps: float | None = None
) -> tuple[Inputs, Motion]:
    """The skeleton and the motion of a motion edit: an ASF and an AMC, or one BVH or glTF file (given as
    either; ``animation`` and ``fps`` as :func:`~ik_viewer.formats.inputs.load_inputs` takes them)."""
    if motion is not None and holds_skeleton(motion):
        skeleton, motion = motion, None
    inputs = load_inputs(skeleton, motion, animation=animation, fps=fps)
    return inputs, inputs.require_motion()


def detection_fps(given: float | None, motion: Motion) -> float:
    """``--fps`` (checked as ``convert`` checks it: a finite frame time), else the motion's own rate
    (:attr:`~ik_viewer.model.skeleton.Motion.fps`: a BVH's ``Frame Time``, else the default)."""
    return motion.fps if given is None else check_fps(given)


def foot_points(text: str | None) -> list[str] | None:
    """``--points BONE,...`` as a list of names, or None (the default points)."""
    return None if text is None else [p.strip() for p in text.split(",") if p.strip()]


def batch_run_options(args: argparse.Namespace) -> BatchOptions:
    """The batch options of a command given ``--out-dir`` (``cli.build_parser``'s ``batch_options``), checked.

    Raises:
        IKViewerError: ``--out`` given too, ``--jobs`` below 1, or an empty or malformed ``--scheduler``.
    """
    if getattr(args, "out", None):
        raise IKViewerError("--out is for one motion; with --out-dir each output is named after its input")
    if args.jobs < 1:
        raise IKViewerError(f"--jobs must be >= 1, got {args.jobs}")
    return BatchOptions(
        out_dir=Path(args.out_dir),
        globs=tuple(args.glob) if args.glob else DEFAULT_GLOBS,
        jobs=args.jobs,
        scheduler=scheduler_address(args.scheduler),
        force=args.force,
        json=args.json,
    )


def refuse_batch_options(args: argparse.Namespace, force: bool = False) -> None:
    """For one file (no ``--out-dir``): the options that only a batch reads are a mistake, not ignored.

    Args:
        force: The command reads ``--force`` for one file too (``convert``: replace a ``.bin``).

    Raises:
        IKViewerError: ``--glob``, ``--scheduler`` (an empty one too) or ``--force`` without ``--out-dir``.
    """
    given = [
        flag
        for flag, value in (
            ("--glob", args.glob),
            ("--scheduler", args.scheduler is not None),
            ("--force", args.force and not force),
        )
        if value
    ]
    if given:
        raise IKViewerError(f"{' and '.join(given)} go with --out-dir DIR (many files)")
