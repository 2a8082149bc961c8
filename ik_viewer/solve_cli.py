"""``ik-viewer solve``: one IK solve from the command line.

The exit status is 0 whether or not the solve converged; bad input raises an
:class:`~ik_viewer.errors.IKViewerError`, which ``cli.main`` prints as
``error: ...`` with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path

from .errors import IKViewerError
from .ik import IKResult, IKSettings, solve_ik
from .inputs import load_inputs, motion_format, resolve_locks, start_pose, write_motion
from .skeleton import Skeleton


def print_json(obj: object) -> None:
    """Print one JSON object (``fk --json`` and ``solve --json``); non-finite numbers
    (overflow) are a user error, not invalid JSON."""
    try:
        text = json.dumps(obj, allow_nan=False)
    except ValueError:
        raise IKViewerError("the result is not finite: numbers in the files overflow") from None
    print(text)


def parse_targets(raw: Sequence[Sequence[str]]) -> dict[str, tuple[float, float, float]]:
    """``[[BONE, X, Y, Z], ...]`` -> ``{BONE as given: (x, y, z)}``.

    Only the command-line part: the coordinates as numbers. Bone names, finite
    values and one target per bone are checked by :func:`~ik_viewer.solve_ik`.

    Raises:
        IKViewerError: A coordinate that is not a number, or the same ``--target``
            bone given twice (a dict cannot pass both on).
    """
    out: dict[str, tuple[float, float, float]] = {}
    for bone, *coords in raw:
        xyz = []
        for axis, text in zip("XYZ", coords, strict=True):
            try:
                xyz.append(float(text))
            except ValueError:
                raise IKViewerError(f"--target {bone}: {axis} must be a number, got {text!r}") from None
        if bone in out:
            raise IKViewerError(f"--target {bone}: bone {bone!r} has two targets")
        out[bone] = (xyz[0], xyz[1], xyz[2])
    return out


def settings_from_args(args: argparse.Namespace) -> IKSettings:
    """The solver settings from the command line: options left unset (None) keep IKSettings' defaults.

    Raises:
        SettingsError: A value out of range (the message names the setting).
    """
    given = {
        "method": args.method,
        "step": args.step,
        "epsilon": args.epsilon,
        "max_iterations": args.max_iterations,
        "damping": args.damping,
        "limits": False if args.no_limits else None,
    }
    return IKSettings(**{k: v for k, v in given.items() if v is not None})


def _effectors(
    result: IKResult, targets: dict[str, tuple[float, float, float]]
) -> list[tuple[str, tuple[float, float, float], tuple[float, float, float]]]:
    """``(bone name as the skeleton writes it, target, position)`` per effector,
    in the order given (``result.positions`` keeps the targets' order)."""
    return [(name, t, p) for (name, p), t in zip(result.positions.items(), targets.values(), strict=True)]


def result_json(skel: Skeleton, result: IKResult, targets: dict[str, tuple[float, float, float]]) -> dict[str, object]:
    """The ``solve --json`` object."""
    return {
        "converged": result.converged,
        "iterations": result.iterations,
        "error": result.error,
        "reason": result.reason,
        "effectors": {name: {"target": list(t), "position": list(p)} for name, t, p in _effectors(result, targets)},
        "pose": skel.pose_to_dict(result.pose),
    }


def run_solve(args: argparse.Namespace) -> int:
    """Run ``ik-viewer solve``; returns the exit status."""
    inputs = load_inputs(args.skeleton, args.amc)
    skel = inputs.skeleton
    pose = start_pose(skel, inputs.motion, args.frame).pose
    targets = parse_targets(args.target)
    if args.out:
        motion_format(args.out, skel)  # a bad file name fails before the solve, not after
    locked = resolve_locks(skel, args.lock)
    cfg = settings_from_args(args)
    result = solve_ik(skel, pose, targets, start=args.start, locked=locked, settings=cfg)
    if args.out:
        write_motion(args.out, skel, result.pose)
    if args.json:
        print_json(result_json(skel, result, targets))
        return 0
    status = "converged" if result.converged else "did not converge"
    print(
        f"{status} ({result.reason}) after {result.iterations} iterations: "
        f"error {result.error:.6g} (from {result.initial_error:.6g}), method {cfg.method}"
    )
    for name, t, p in _effectors(result, targets):
        dist = math.dist(p, t)
        print(
            f"  {name}: target ({t[0]:.6g}, {t[1]:.6g}, {t[2]:.6g})  "
            f"reached ({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g})  distance {dist:.6g}"
        )
    if args.out:
        print(f"  wrote {Path(args.out).resolve()}")
    return 0
