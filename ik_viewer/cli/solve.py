"""``ik-viewer solve``: one IK solve from the command line.

The exit status is 0 whether or not the solve converged; bad input raises an
:class:`~ik_viewer.errors.IKViewerError`, which ``cli.main`` prints as
``error: ...`` with status 2 (:func:`~ik_viewer.cli.common.error`).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, shown_path
from ik_viewer.formats.inputs import check_outputs, load_inputs, motion_format, write_motion
from ik_viewer.formats.start import resolve_locks, start_pose
from ik_viewer.ik import IKResult, IKSettings, solve_ik
from ik_viewer.model.rotations import euler_matrix
from ik_viewer.model.skeleton import Skeleton

from .common import parse_targets, print_json, warn


def parse_orientations(raw: Sequence[Sequence[str]]) -> dict[str, NDArray[np.float64]]:
    """``[[BONE, RX, RY, RZ], ...]`` (degrees) -> ``{BONE: R_world (3, 3)}``.

    XYZ Euler angles about the world axes, x applied first (``Rz·Ry·Rx``), the
    convention of the ASF ``axis`` line: the wanted world rotation of the bone's
    frame ``G_b·C_b`` (at rest that frame is its ``axis``).

    Raises:
        IKViewerError: An angle that is not a finite number, or a bone given twice.
    """
    out: dict[str, NDArray[np.float64]] = {}
    for bone, *angles in raw:
        xyz = _numbers("--orient", bone, "RX RY RZ".split(), angles)
        if bone in out:
            raise IKViewerError(f"--orient {bone}: bone {bone!r} has two orientations")
        out[bone] = euler_matrix("xyz", np.radians(xyz))
    return out


def parse_poles(raw: Sequence[Sequence[str]]) -> dict[str, tuple[float, float, float]]:
    """``[[BONE, X, Y, Z], ...]`` -> ``{BONE: (x, y, z)}`` (file units; checked by :func:`~ik_viewer.solve_ik`)."""
    out: dict[str, tuple[float, float, float]] = {}
    for bone, *coords in raw:
        x, y, z = _numbers("--pole", bone, "XYZ", coords)
        if bone in out:
            raise IKViewerError(f"--pole {bone}: bone {bone!r} has two poles")
        out[bone] = (x, y, z)
    return out


def parse_stiffness(raw: Sequence[str]) -> dict[str, float]:
    """``["BONE=VALUE", ...]`` -> ``{BONE: value}`` (names and ranges checked by :func:`~ik_viewer.solve_ik`)."""
    out: dict[str, float] = {}
    for text in raw:
        bone, sep, value = text.partition("=")
        if not sep or not bone:
            raise IKViewerError(f"--stiffness expects BONE=VALUE, got {text!r}")
        (out[bone],) = _numbers("--stiffness", bone, ["VALUE"], [value])
    return out


def _numbers(flag: str, bone: str, names: Sequence[str], texts: Sequence[str]) -> list[float]:
    values = []
    for name, text in zip(names, texts, strict=True):
        try:
            v = float(text)
        except ValueError:
            raise IKViewerError(f"{flag} {bone}: {name} must be a number, got {text!r}") from None
        if not math.isfinite(v):
            raise IKViewerError(f"{flag} {bone}: {name} must be finite, got {text!r}")
        values.append(v)
    return values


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
        "orientation_weight": args.orientation_weight,
        "spine_stiffness": args.spine_stiffness,
    }
    return IKSettings(**{k: v for k, v in given.items() if v is not None})


def _effectors(
    result: IKResult, targets: dict[str, tuple[float, float, float]]
) -> list[tuple[str, tuple[float, float, float] | None, tuple[float, float, float]]]:
    """``(bone name as the skeleton writes it, target or None, position)`` per effector, in
    the order given (``result.positions`` keeps the targets' order, then orientation-only bones)."""
    wanted = list(targets.values())
    return [(name, wanted[i] if i < len(wanted) else None, p) for i, (name, p) in enumerate(result.positions.items())]


def result_json(
    skel: Skeleton,
    result: IKResult,
    targets: dict[str, tuple[float, float, float]],
    poles: dict[str, tuple[float, float, float]] | None = None,
) -> dict[str, object]:
    """The ``solve --json`` object: orientation and pole errors in degrees."""
    effectors: dict[str, dict[str, object]] = {}
    orient = {skel.bone(n).name: a for n, a in result.orientation_errors.items()}
    for name, t, p in _effectors(result, targets):
        entry: dict[str, object] = {"position": list(p)}
        if t is not None:
            entry["target"] = list(t)
        if name in orient:
            entry["orientation_error_deg"] = math.degrees(orient[name])
        effectors[name] = entry
    out: dict[str, object] = {
        "converged": result.converged,
        "iterations": result.iterations,
        "error": result.error,
        "reason": result.reason,
        "effectors": effectors,
    }
    if result.pole_errors:
        given = {skel.bone(n).name: list(c) for n, c in (poles or {}).items()}
        out["poles"] = {
            n: {"pole": given.get(n), "swivel_error_deg": None if math.isnan(a) else math.degrees(a)}
            for n, a in result.pole_errors.items()
        }
    out["pose"] = skel.pose_to_dict(result.pose)
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer solve``; returns the exit status."""
    inputs = load_inputs(args.skeleton, args.amc, animation=args.animation)
    skel = inputs.skeleton
    pose = start_pose(skel, inputs.motion, args.frame).pose
    targets = parse_targets(args.target or [])
    orientations = parse_orientations(args.orient or [])
    poles = parse_poles(args.pole or [])
    stiffness = parse_stiffness(args.stiffness or [])
    if not targets and not orientations:
        raise IKViewerError("solve needs at least one --target or --orient")
    if args.out:
        motion_format(args.out, skel)  # a bad file name fails before the solve, not after
        check_outputs([args.out], inputs.files)
    locked = resolve_locks(skel, args.lock)
    cfg = settings_from_args(args)
    result = solve_ik(
        skel,
        pose,
        targets,
        orientations=orientations,
        poles=poles,
        stiffness=stiffness,
        start=args.start,
        locked=locked,
        settings=cfg,
    )
    if args.out:
        write_motion(args.out, skel, result.pose)
    if inputs.warning:  # a BVH file without frames: said once the solve has gone through
        warn(inputs.warning)
    if args.json:
        print_json(result_json(skel, result, targets, poles))
        return 0
    status = "converged" if result.converged else "did not converge"
    print(
        f"{status} ({result.reason}) after {result.iterations} iterations: "
        f"error {result.error:.6g} (from {result.initial_error:.6g}), method {cfg.method}"
    )
    orient = {skel.bone(n).name: a for n, a in result.orientation_errors.items()}
    for name, t, p in _effectors(result, targets):
        reached = f"reached ({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g})"
        line = f"  {name}: {reached}"
        if t is not None:
            line = f"  {name}: target ({t[0]:.6g}, {t[1]:.6g}, {t[2]:.6g})  {reached}  distance {math.dist(p, t):.6g}"
        if name in orient:
            line += f"  orientation error {math.degrees(orient[name]):.4g} deg"
        print(line)
    for name, a in result.pole_errors.items():
        print(f"  pole {name}: swivel error {'undefined' if math.isnan(a) else f'{math.degrees(a):.4g} deg'}")
    if args.out:
        print(f"  wrote {shown_path(Path(args.out).resolve())}")
    return 0
