"""Where a glTF character's feet end below: the lowest vertex of each foot at rest (core: numpy only).

:func:`sole_heights` places the character's vertices at rest by the one skinning of
:mod:`~ik_viewer.formats.gltf._skinning` (the bind pose need not be the rest pose). A foot's
vertices are those whose heaviest joint is the foot (:func:`~ik_viewer.model.humanoid.find_humanoid`'s
``left_foot``, ``right_foot``) or a bone below it, and those of a mesh that follows such a bone (a
shoe). The retarget stands these soles on the floor (``retarget(..., target_soles=...)``).
"""

from __future__ import annotations

import math

import numpy as np

from ik_viewer.files import PathLike
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import SIDES, find_humanoid
from ik_viewer.model.skeleton import Skeleton

from ._read import load_gltf
from ._skinning import bind_meshes, joint_matrices, mesh_matrices, node_matrices, skin_matrices, skin_positions


def sole_heights(path: PathLike, skel: Skeleton) -> dict[str, float]:
    """``{side: height}`` of each foot's lowest vertex at rest (``y``, file units), for the feet that have one.

    Args:
        path: The character's glTF or VRM file.
        skel: Its skeleton as :func:`~ik_viewer.formats.gltf.load_gltf` reads it (which bone is a foot).

    Raises:
        ParseError: A malformed file, or a mesh it cannot decode (Draco).
    """
    _, _, info = load_gltf(path, meshes=True)
    binding = bind_meshes(skel, info)
    nodes = node_matrices(binding, bone_frames(skel, skel.rest_pose().values))
    joints, meshes = joint_matrices(binding, nodes), mesh_matrices(binding, nodes)
    placed = [
        skin_positions(pr, skin_matrices(pr, None if pr.skin is None else joints[pr.skin], meshes[k]))
        for k, pr in enumerate(info.meshes)
    ]
    h = find_humanoid(skel)
    out: dict[str, float] = {}
    for side in SIDES:
        foot = h.roles.get(f"{side}_foot")
        if foot is None:
            continue
        feet = np.isin(binding.bones, skel.subtree(foot))  # per row of the binding: a bone of this foot
        low = math.inf
        for k, pr in enumerate(info.meshes):
            if pr.skin is None or pr.joints is None or pr.weights is None:
                mine = np.full(len(pr.positions), binding.follows[k] >= 0 and bool(feet[binding.follows[k]]))
            else:
                heaviest = pr.joints[np.arange(len(pr.joints)), np.argmax(pr.weights, axis=1)]
                mine = feet[binding.skins[pr.skin][heaviest]]
            if mine.any():
                low = min(low, float(placed[k][mine, 1].min()))
        if math.isfinite(low):
            out[side] = low
    return out
