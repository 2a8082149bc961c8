"""The ASF writer, beside the reader (:mod:`ik_viewer.formats.asf`): any skeleton as an Acclaim ASF file.

The AMC side is :func:`ik_viewer.write_amc`: a skeleton and its motion share
one DOF layout, so after :func:`~ik_viewer.formats.bvh.to_acclaim` (which only renames bones) the
motion read from a BVH file is written as it is::

    skel, motion = load_bvh("walk.bvh")
    asf_skel = to_acclaim(skel)
    write_asf("walk.asf", asf_skel)
    write_amc("walk.amc", asf_skel, motion)

Numbers are written with the fewest digits that read back to the same float,
so ``load_asf`` gives the same skeleton to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from ik_viewer.errors import IKViewerError
from ik_viewer.files import PathLike, write_text_atomic
from ik_viewer.model.euler import euler_angles
from ik_viewer.model.skeleton import ROTATION_DOFS, Bone, Skeleton

_NOT_IN_NAMES = "()#,"


def asf_name(name: str) -> str:
    """``name`` with what an ASF name cannot hold (white space, ``( ) , #``, a leading ``:``) turned into ``_``."""
    out = "".join("_" if ch.isspace() or ch in _NOT_IN_NAMES else ch for ch in name)
    return "_" + out[1:] if out.startswith(":") else out or "_"


def _check_names(skel: Skeleton) -> None:
    if skel.bones[0].name != "root":
        raise IKViewerError(
            f"the root bone is named {skel.bones[0].name!r}; ASF calls it 'root': "
            "convert with ik_viewer.formats.bvh.to_acclaim(skel) first"
        )
    seen = {"root"}
    for b in skel.bones[1:]:
        if asf_name(b.name) != b.name or b.name.lower() in seen:
            raise IKViewerError(
                f"bone name {b.name!r} cannot be written in an ASF (white space, ( ) , #, a leading ':' "
                "or a repeat); convert with ik_viewer.formats.bvh.to_acclaim(skel) first"
            )
        seen.add(b.name.lower())


def _axis_xyz(C: np.ndarray) -> str:
    """``ax ay az XYZ`` (degrees) for a frame ``C = Rz(az)·Ry(ay)·Rx(ax)``."""
    az, ay, ax = np.degrees(euler_angles(C[None], "ZYX")[0]).tolist()
    return f"{ax!r} {ay!r} {az!r}"


def _limits(b: Bone) -> list[str]:
    if not len(b.dofs) or np.isinf(b.limits).all() and (b.limits[:, 0] < 0).all():
        return []
    pairs = []
    for d, (lo, hi) in zip(b.dofs, b.limits.tolist()):
        if d in ROTATION_DOFS:
            lo, hi = math.degrees(lo), math.degrees(hi)
        pairs.append(f"({lo!r} {hi!r})")
    return ["    limits " + pairs[0]] + ["           " + q for q in pairs[1:]]


def format_asf(skel: Skeleton) -> str:
    """ASF text for a skeleton (``angle deg``); names must suit an ASF (see :func:`~ik_viewer.to_acclaim`)."""
    _check_names(skel)
    root = skel.bones[0]
    lines = ["# written by ik-viewer", ":version 1.10", f":name {asf_name(skel.name) if skel.name else 'skeleton'}"]
    lines += [":units", "  mass 1.0"]
    if skel.length_unit is not None:
        lines.append(f"  length {skel.length_unit!r}")
    lines += ["  angle deg", ":root", "  order " + " ".join(d.upper() for d in root.dofs), "  axis XYZ"]
    lines.append("  position " + " ".join(repr(float(v)) for v in skel.root_position))
    lines.append("  orientation " + _axis_xyz(root.C_world_axis))
    lines.append(":bonedata")
    for b in skel.bones[1:]:
        direction = b.direction_world if np.any(b.direction_world) else np.array([0.0, 0.0, 1.0])
        lines += ["  begin", f"    id {b.index}", f"    name {b.name}"]
        lines.append("    direction " + " ".join(repr(float(v)) for v in direction))
        lines.append(f"    length {float(b.length)!r}")
        lines.append(f"    axis {_axis_xyz(b.C_world_axis)} XYZ")
        if b.dofs:
            lines.append("    dof " + " ".join(b.dofs))
        lines += _limits(b)
        lines.append("  end")
    lines += [":hierarchy", "  begin"]
    for b in skel.bones:
        kids = skel.children(b.index)
        if kids:
            lines.append("    " + " ".join([b.name] + [skel.bones[k].name for k in kids]))
    lines.append("  end")
    return "\n".join(lines) + "\n"


def write_asf(path: PathLike, skel: Skeleton) -> None:
    """Write a skeleton as an ASF file (see :func:`format_asf`).

    Written to a temporary file beside it and then renamed, so a failed write
    never leaves half a file.

    Raises:
        IKViewerError: Names an ASF cannot hold (use :func:`~ik_viewer.formats.bvh.to_acclaim`), or a
            file that cannot be written.
    """
    text = format_asf(skel)
    write_text_atomic(path, text)
