"""The scene's reach, checked before anything is drawn (GL-free: ``render`` and the window call it
before a context or a window exists)."""

from __future__ import annotations

import math

import numpy as np

from ik_viewer.errors import IKViewerError, shown_path
from ik_viewer.formats.inputs import Inputs
from ik_viewer.model.skeleton import TRANSLATION_DOFS

__all__ = ["MAX_DRAWN", "check_drawable"]


MAX_DRAWN = 1e12
"""The farthest point ``render`` and ``view`` draw, in file units (the readers bound each number
by :data:`~ik_viewer.model.skeleton.MAX_MAGNITUDE`; this bounds their sum). The scene goes to
OpenGL in float32, with squared distances in the camera and the shaders; 1e12 units (1e15 m in
km units) stays far inside float32's range, so such a file is refused in one line instead of
numbers overflowing."""


def check_drawable(inputs: Inputs, target: tuple[float, float, float] | None) -> None:
    """Refuse a scene that reaches beyond ±:data:`MAX_DRAWN` file units before anything is computed on it.

    The reach is bounded without FK of every frame: the root position plus, for each
    bone, its length and the largest move of its ``tx ty tz`` over the motion. The
    message blames the largest term: a target coordinate, a bone's length, or a
    translation at a frame.

    Raises:
        IKViewerError: Naming the number, where it is (bone, DOF, frame number) and the file.
    """
    skel, motion = inputs.skeleton, inputs.motion
    where = shown_path(inputs.motion_path or inputs.skeleton_path)
    if target is not None and MAX_DRAWN < max(map(abs, target)) < math.inf:  # not finite: SetTarget says so
        raise IKViewerError(f"target {list(target)}: ik-viewer draws within ±{MAX_DRAWN:g} file units")
    root = float(np.abs(skel.root_position).max())
    terms: list[tuple[float, str]] = [(root, f"the root position is {root:g} file units away")]
    terms += [(b.length, f"bone {b.name!r} is {b.length:g} file units long") for b in skel.bones]
    if motion is not None and len(motion):
        for b in skel.bones:
            for k, token in enumerate(b.dofs):
                if token in TRANSLATION_DOFS:
                    column = np.abs(motion.values[:, b.dof_start + k])
                    row = int(np.argmax(column))
                    v = float(column[row])
                    frame = int(motion.frame_numbers[row])
                    terms.append((v, f"frame {frame} moves {b.name!r} {v:g} file units ({token})"))
    reach = sum(v for v, _ in terms)
    if reach > MAX_DRAWN:
        value, what = max(terms)
        if value <= MAX_DRAWN:
            what = f"the skeleton reaches {reach:g} file units (the most: {what})"
        raise IKViewerError(f"{where}: {what}; ik-viewer draws within ±{MAX_DRAWN:g} file units")
