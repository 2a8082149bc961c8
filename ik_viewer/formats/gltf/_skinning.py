"""How a glTF character's meshes follow its skeleton: node and joint matrices, linear-blend skinning (core: numpy).

The mapping, written once (the viewer's vertex shader, ``render``, picking and the tests all start here):

* **A bone's node.** A node that is a bone (:attr:`GltfInfo.bone_nodes`) is, at a pose,
  ``W = [G_b·A_b | p_b]``: ``G_b`` the bone's world rotation from rest (FK's ``G_world_bone``),
  ``A_b`` the linear part of the node's world matrix at rest (its rotation, which the bone's
  axis frame ``C_b`` is, times any scale), ``p_b`` the bone's start (the joint's position).
  At rest this is the node's rest world matrix exactly, and at a frame of the file's animation
  it is the file's own world matrix (the reader reads each joint's rotation and position off
  them), as long as the animation does not change a scale.
* **A skin's joint matrices** are ``W_joint · inverse_bind`` for each of its joints (the
  file's inverse bind matrices): a skinned vertex is ``Σ_k w_k J_{j_k} v`` with its weights
  divided by their sum (as Blender's armature does); a vertex with no weight stays where its
  mesh node puts it at rest. The skinned mesh node's own transform is not used (glTF's rule).
* **A mesh node without a skin** follows the nearest bone at or above it in the node tree
  (a prop hanging off a hand joint, or every mesh of a file without a skin, whose nodes are
  the bones): ``W_bone(pose) · W_bone(rest)⁻¹ · W_node(rest)``. With no bone above it, it stays
  where it is at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.model.fk import BoneFrames
from ik_viewer.model.skeleton import Skeleton

from ._primitives import GltfPrimitive
from ._read import GltfInfo


@dataclass(frozen=True, eq=False)
class MeshBinding:
    """What posing a character's meshes needs, built once per file by :func:`bind_meshes`.

    Attributes:
        bones: ``(k,)`` the skeleton's bones whose nodes the meshes need (the skins' joints, and
            the bones the unskinned meshes follow).
        rest_linear: ``(k, 3, 3)`` each one's node's world linear part at rest (``A_b``).
        rest_world: ``(k, 4, 4)`` each one's node's world matrix at rest.
        skins: Per skin of the file, ``(n_joints,)`` the row in ``bones`` of each joint.
        inverse_bind: Per skin, ``(n_joints, 4, 4)`` its inverse bind matrices.
        follows: ``(n_primitives,)`` for each primitive of ``info.meshes`` without a skin, the row
            in ``bones`` it follows, -1 when none (it stays at rest); -1 for a skinned one.
        offsets: ``(n_primitives, 4, 4)`` ``W_bone(rest)⁻¹ · W_node(rest)`` of each primitive that
            follows a bone, its ``W_node(rest)`` otherwise.
    """

    bones: NDArray[np.int64]
    rest_linear: NDArray[np.float64]
    rest_world: NDArray[np.float64]
    skins: tuple[NDArray[np.int64], ...]
    inverse_bind: tuple[NDArray[np.float64], ...]
    follows: NDArray[np.int64]
    offsets: NDArray[np.float64]


def bind_meshes(skeleton: Skeleton, info: GltfInfo) -> MeshBinding:
    """The binding of ``info.meshes`` to ``skeleton`` (both from one ``load_gltf(path, meshes=True)``).

    Raises:
        IKViewerError: ``info`` was read without ``meshes=True``.
    """
    n_nodes = len(info.node_parents)
    if info.meshes and (not n_nodes or info.node_rest_world.shape[0] != n_nodes):
        raise IKViewerError(f"{info.path}: the meshes were not read (load_gltf(..., meshes=True))")
    bone_of_node = {n: skeleton.index(name) for name, n in info.bone_nodes.items()}
    rows: dict[int, int] = {}  # node -> row

    def row_of(node: int) -> int:
        if node not in rows:
            rows[node] = len(rows)
        return rows[node]

    skins = tuple(np.array([row_of(n) for n in s.nodes], dtype=np.int64) for s in info.skins)
    follows = np.full(len(info.meshes), -1, dtype=np.int64)
    offsets = np.empty((len(info.meshes), 4, 4))
    for k, prim in enumerate(info.meshes):
        offsets[k] = prim.node_rest_world
        if prim.skin is not None:
            continue
        n = prim.node
        while n >= 0 and n not in bone_of_node:
            n = info.node_parents[n]
        if n >= 0:
            follows[k] = row_of(n)
            offsets[k] = np.linalg.inv(info.node_rest_world[n]) @ prim.node_rest_world
    nodes = sorted(rows, key=rows.__getitem__)
    rest = np.array([info.node_rest_world[n] for n in nodes]).reshape(-1, 4, 4)
    return MeshBinding(
        bones=np.array([bone_of_node[n] for n in nodes], dtype=np.int64),
        rest_linear=rest[:, :3, :3].copy(),
        rest_world=rest,
        skins=skins,
        inverse_bind=tuple(np.asarray(s.inverse_bind_matrices, dtype=np.float64) for s in info.skins),
        follows=follows,
        offsets=offsets,
    )


def node_matrices(binding: MeshBinding, frames: BoneFrames) -> NDArray[np.float64]:
    """``(..., k, 4, 4)`` world matrices of the binding's bone nodes at a pose (or many: ``frames``' leading shape)."""
    G = frames.G_world_bone[..., binding.bones, :, :]
    out = np.zeros(G.shape[:-2] + (4, 4))
    out[..., :3, :3] = G @ binding.rest_linear
    out[..., :3, 3] = frames.start_world[..., binding.bones, :]
    out[..., 3, 3] = 1.0
    return out


def joint_matrices(binding: MeshBinding, nodes: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Per skin, ``(..., n_joints, 4, 4)`` joint matrices ``W_joint · inverse_bind`` of :func:`node_matrices`."""
    return tuple(nodes[..., rows, :, :] @ ibm for rows, ibm in zip(binding.skins, binding.inverse_bind))


def mesh_matrices(binding: MeshBinding, nodes: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., n_primitives, 4, 4)`` where each unskinned primitive is drawn (a skinned one: its rest node matrix,
    used only for a vertex without weights)."""
    lead = nodes.shape[:-3]
    out = np.broadcast_to(binding.offsets, lead + binding.offsets.shape).copy()
    moving = np.flatnonzero(binding.follows >= 0)
    if moving.size:
        out[..., moving, :, :] = nodes[..., binding.follows[moving], :, :] @ binding.offsets[moving]
    return out


def blend_weights(prim: GltfPrimitive) -> NDArray[np.float64] | None:
    """``(n, 4k)`` the primitive's weights divided by their sum (zeros where the sum is 0), or None unskinned."""
    if prim.weights is None:
        return None
    total = prim.weights.sum(axis=1, keepdims=True)
    return np.divide(prim.weights, total, out=np.zeros_like(prim.weights), where=total > 0)


def skin_matrices(
    prim: GltfPrimitive, joints: NDArray[np.float64] | None, mesh: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(..., n, 4, 4)`` each vertex's blended matrix (``mesh`` for all of an unskinned primitive or an unweighted
    vertex), at one pose or many (the leading shape ``...`` of ``joints`` and ``mesh``).

    Args:
        prim: The primitive.
        joints: ``(..., n_joints, 4, 4)`` its skin's :func:`joint_matrices` (None for an unskinned primitive).
        mesh: ``(..., 4, 4)`` its :func:`mesh_matrices` row.
    """
    n = prim.positions.shape[0]
    w = blend_weights(prim)
    if joints is None or w is None or prim.joints is None:
        return np.broadcast_to(mesh[..., None, :, :], mesh.shape[:-2] + (n, 4, 4))
    G = joints[..., prim.joints, :, :]  # (..., n, k, 4, 4): each vertex's joints
    M = (w[:, None, :] @ G.reshape(G.shape[:-2] + (16,))).reshape(G.shape[:-3] + (4, 4))  # Σ_k w_k J_k
    empty = w.sum(axis=1) == 0
    if empty.any():
        M[..., empty, :, :] = mesh[..., None, :, :]
    return M


def skin_positions(prim: GltfPrimitive, matrices: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., n, 3)`` world positions of the primitive's vertices under :func:`skin_matrices`."""
    return (matrices[..., :3, :3] @ prim.positions[:, :, None])[..., 0] + matrices[..., :3, 3]


def vertex_normals(positions: NDArray[np.float64], triangles: NDArray[np.int64]) -> NDArray[np.float64]:
    """``(n, 3)`` unit normals of a mesh without its own: each vertex's triangles' normals, weighted by area."""
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)  # length: twice the area
    out = np.zeros_like(positions)
    for k in range(3):
        np.add.at(out, triangles[:, k], face)
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, length, out=np.tile([0.0, 1.0, 0.0], (len(out), 1)), where=length > 0)
