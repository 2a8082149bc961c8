"""Where a glTF character's feet end below: the lowest vertex of each foot at rest (core: numpy only).

:func:`sole_heights` reads the character's meshes and places their vertices at rest: a skinned
vertex by its joints' rest world matrices times their inverse bind matrices, weighted (the bind
pose need not be the rest pose), an unskinned mesh by its node. A foot's vertices are those whose
heaviest joint is the foot (:func:`~ik_viewer.model.humanoid.find_humanoid`'s ``left_foot``,
``right_foot``) or a bone below it, and those of a mesh hanging off such a joint (a shoe). The
retarget stands these soles on the floor (``retarget(..., target_soles=...)``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ik_viewer.files import PathLike
from ik_viewer.model.humanoid import SIDES, find_humanoid
from ik_viewer.model.skeleton import Skeleton

from ._primitives import read_primitives
from ._read import _bones, _scene_nodes, _tree, _world
from ._source import open_gltf


def sole_heights(path: PathLike, skel: Skeleton) -> dict[str, float]:
    """``{side: height}`` of each foot's lowest vertex at rest (``y``, file units), for the feet that have one.

    Args:
        path: The character's glTF or VRM file.
        skel: Its skeleton as :func:`~ik_viewer.formats.gltf.load_gltf` reads it (which bone is a foot).

    Raises:
        ParseError: A malformed file, or a mesh it cannot decode (Draco).
    """
    src = open_gltf(str(path))
    with np.errstate(all="ignore"):
        tree = _tree(src)
        table = _bones(src, tree)
        world = _world(tree, tree.local, tree.order)
        prims = read_primitives(src, _scene_nodes(src, tree), [len(js) for _, js, _ in table.skins], world)
    node_of = {name: n for n, name in table.names.items()}
    h = find_humanoid(skel)
    out: dict[str, float] = {}
    for side in SIDES:
        foot = h.roles.get(f"{side}_foot")
        if foot is None:
            continue
        feet = {node_of[skel.bones[i].name] for i in skel.subtree(foot) if skel.bones[i].name in node_of}
        low = math.inf
        for pr in prims:
            if pr.skin is None or pr.joints is None or pr.weights is None:
                p, on_foot = pr.node, False
                while p >= 0 and not on_foot:
                    on_foot, p = p in feet, tree.parent[p]
                if on_foot and len(pr.positions):
                    low = min(low, float(_placed(pr.node_rest_world, pr.positions)[:, 1].min()))
                continue
            _, joints, ibm = table.skins[pr.skin]
            joint_nodes = np.array(joints)
            heaviest = joint_nodes[pr.joints[np.arange(len(pr.joints)), np.argmax(pr.weights, axis=1)]]
            mine = np.isin(heaviest, list(feet))
            if not mine.any():
                continue
            M = world[joint_nodes] @ ibm  # (J, 4, 4): bind space to the rest world, per joint
            w = pr.weights[mine]
            w = w / np.where(w.sum(axis=1, keepdims=True) > 0, w.sum(axis=1, keepdims=True), 1.0)
            skinned = np.einsum("vk,vkij->vij", w, M[pr.joints[mine]])
            v = np.einsum("vij,vj->vi", skinned[:, :3, :3], pr.positions[mine]) + skinned[:, :3, 3]
            low = min(low, float(v[:, 1].min()))
        if math.isfinite(low):
            out[side] = low
    return out


def _placed(M: NDArray[np.float64], positions: NDArray[np.float64]) -> NDArray[np.float64]:
    return positions @ M[:3, :3].T + M[:3, 3]
