"""Where a glTF character's feet end below: the lowest vertex of each foot, at rest or at every frame (core: numpy).

A foot's vertices are those whose heaviest joint is the foot (:func:`~ik_viewer.model.humanoid.find_humanoid`'s
``left_foot``, ``right_foot``) or a bone below it, and those of a mesh that follows such a bone (a shoe).
:func:`feet_mesh` cuts them out of the character's primitives once; :func:`feet_lowest` places only
them, by the one skinning of :mod:`~ik_viewer.formats.gltf._skinning` (the bind pose need not be the
rest pose), at each frame of a motion. :func:`sole_heights` is that at rest: the retarget stands these
soles on the floor (``retarget(..., target_soles=...)``), and stands the lowest foot vertex of each
planted frame on it (``retarget(..., target_lowest=...)``, :func:`lowest_foot_vertex`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.files import PathLike
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import SIDES, find_humanoid
from ik_viewer.model.skeleton import Skeleton

from ._primitives import GltfPrimitive
from ._read import load_gltf
from ._skinning import (
    MeshBinding,
    bind_meshes,
    joint_matrices,
    mesh_matrices,
    node_matrices,
    skin_matrices,
    skin_positions,
)

CHUNK_FLOATS = 1 << 22
"""Floats of blended joint matrices :func:`feet_lowest` holds at a time (32 MB): frames go in blocks of that."""


@dataclass(frozen=True, eq=False)
class FeetMesh:
    """A character's foot vertices, cut out of its primitives by :func:`feet_mesh`.

    Attributes:
        skeleton: The character's skeleton (as :func:`~ik_viewer.formats.gltf.load_gltf` reads it).
        binding: Its meshes' :class:`~ik_viewer.formats.gltf.MeshBinding`.
        feet: ``{side: ((primitive index, the primitive cut to that foot's vertices), ...)}``, for the feet
            that have vertices.
    """

    skeleton: Skeleton
    binding: MeshBinding
    feet: dict[str, tuple[tuple[int, GltfPrimitive], ...]]


def feet_mesh(path: PathLike, skel: Skeleton) -> FeetMesh:
    """The foot vertices of the character in ``path`` (the module docstring says which).

    Args:
        path: The character's glTF or VRM file.
        skel: Its skeleton as :func:`~ik_viewer.formats.gltf.load_gltf` reads it (which bone is a foot).

    Raises:
        ParseError: A malformed file, or a mesh it cannot decode (Draco).
    """
    _, _, info = load_gltf(path, meshes=True)
    binding = bind_meshes(skel, info)
    h = find_humanoid(skel)
    feet: dict[str, tuple[tuple[int, GltfPrimitive], ...]] = {}
    for side in SIDES:
        foot = h.roles.get(f"{side}_foot")
        if foot is None:
            continue
        mine_bones = np.isin(binding.bones, skel.subtree(foot))  # per row of the binding: a bone of this foot
        parts = []
        for k, pr in enumerate(info.meshes):
            if pr.skin is None or pr.joints is None or pr.weights is None:
                mine = np.full(len(pr.positions), binding.follows[k] >= 0 and bool(mine_bones[binding.follows[k]]))
            else:
                heaviest = pr.joints[np.arange(len(pr.joints)), np.argmax(pr.weights, axis=1)]
                mine = mine_bones[binding.skins[pr.skin][heaviest]]
            if mine.any():
                parts.append((k, _cut(pr, mine)))
        if parts:
            feet[side] = tuple(parts)
    return FeetMesh(skel, binding, feet)


def _cut(prim: GltfPrimitive, keep: NDArray[np.bool_]) -> GltfPrimitive:
    """The primitive's vertices in ``keep`` alone (what skinning reads; no triangles)."""
    return dataclasses.replace(
        prim,
        positions=prim.positions[keep],
        normals=None,
        texcoords=None,
        joints=None if prim.joints is None else prim.joints[keep],
        weights=None if prim.weights is None else prim.weights[keep],
        triangles=np.zeros((0, 3), dtype=np.int64),
    )


def feet_lowest(feet: FeetMesh, values: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """``{side: (F,)}`` each foot's lowest vertex height (``y``, file units) at each pose of ``values``.

    Args:
        feet: The character's :func:`feet_mesh`.
        values: ``(F, n_dofs)`` poses of its skeleton (a motion's values, radians and file units).
    """
    values = np.atleast_2d(np.asarray(values, dtype=np.float64))
    nodes = node_matrices(feet.binding, bone_frames(feet.skeleton, values))  # (F, k, 4, 4)
    joints, meshes = joint_matrices(feet.binding, nodes), mesh_matrices(feet.binding, nodes)
    out = {}
    for side, parts in feet.feet.items():
        low = np.full(len(values), np.inf)
        for k, pr in parts:
            per_frame = 16 * pr.positions.shape[0] * (1 if pr.joints is None else pr.joints.shape[1])
            step = max(1, CHUNK_FLOATS // per_frame)
            for a in range(0, len(values), step):  # a block of frames at a time (bounded memory)
                J = None if pr.skin is None else joints[pr.skin][a : a + step]
                placed = skin_positions(pr, skin_matrices(pr, J, meshes[a : a + step, k]))
                low[a : a + step] = np.minimum(low[a : a + step], placed[..., 1].min(axis=-1))
        out[side] = low
    return out


def lowest_foot_vertex(feet: FeetMesh, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F,)`` the lowest vertex of either foot at each pose of ``values`` (``retarget``'s ``target_lowest``)."""
    return np.min(list(feet_lowest(feet, values).values()), axis=0)


def sole_heights(path: PathLike, skel: Skeleton) -> dict[str, float]:
    """``{side: height}`` of each foot's lowest vertex at rest (``y``, file units), for the feet that have one.

    Args:
        path: The character's glTF or VRM file.
        skel: Its skeleton as :func:`~ik_viewer.formats.gltf.load_gltf` reads it (which bone is a foot).

    Raises:
        ParseError: A malformed file, or a mesh it cannot decode (Draco).
    """
    return rest_soles(feet_mesh(path, skel))


def rest_soles(feet: FeetMesh) -> dict[str, float]:
    """:func:`sole_heights` of a character's :func:`feet_mesh` read already."""
    low = feet_lowest(feet, feet.skeleton.rest_pose().values)
    return {side: float(v[0]) for side, v in low.items()}
