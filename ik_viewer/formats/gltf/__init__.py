"""glTF 2.0: characters in (glTF, VRM), a skeleton and its motion out (three.js, Unity, Unreal, Godot, Blender).

* :func:`load_gltf` reads ``.glb``, ``.gltf`` (its buffers beside it or in data URIs)
  and ``.vrm``: the skins' joints as bones, one animation as a motion, and a
  :class:`GltfInfo` (the animations, the rate used, each skin's inverse bind
  matrices, a VRM humanoid map). The mapping is in ``_read``, the container in
  ``_source``, the accessors in ``_accessors``.
* :func:`write_gltf` writes ``.glb`` (one binary file) or ``.gltf`` (JSON with a
  ``.bin`` beside it): one node per joint, a skin, one animation at the clip's
  rate, metres, Y up, and (``mesh=True``) a simple skinned body.
* :func:`gltf_document` is the same document in memory (the JSON and the buffer).
* :func:`bind_meshes` binds ``info.meshes`` (``load_gltf(..., meshes=True)``) to the skeleton; at a pose,
  :func:`node_matrices`, :func:`joint_matrices`, :func:`mesh_matrices` and :func:`skin_matrices` /
  :func:`skin_positions` give what the viewer's vertex shader computes (linear-blend skinning), in
  ``_skinning``.
* :func:`write_into` writes a motion into a character's own file: the file kept whole, one
  animation added (``_into``); :func:`sole_heights` finds its feet's lowest vertices at rest and
  :func:`feet_lowest` at every frame (``_soles``), where a retarget stands them on the floor.
* The mapping of bones to nodes is in :mod:`ik_viewer.formats.gltf._rig`, the
  body in ``_mesh``, the containers in ``_write``.
"""

from ._into import Written, write_into
from ._primitives import GltfImage, GltfPrimitive
from ._read import GltfInfo, GltfSkin, load_gltf
from ._rig import Node, Rig, build_rig, rig_nodes
from ._skinning import (
    MeshBinding,
    bind_meshes,
    blend_weights,
    joint_matrices,
    mesh_matrices,
    node_matrices,
    skin_matrices,
    skin_positions,
    vertex_normals,
)
from ._soles import FeetMesh, feet_lowest, feet_mesh, lowest_foot_vertex, rest_soles, sole_heights
from ._write import GLTF_SUFFIXES, bin_path, gltf_document, output_paths, write_gltf

READ_SUFFIXES = (".glb", ".gltf", ".vrm")
"""The file names :func:`load_gltf` reads (any case): a ``.vrm`` is a ``.glb``."""

__all__ = [
    "GLTF_SUFFIXES",
    "READ_SUFFIXES",
    "FeetMesh",
    "GltfImage",
    "GltfInfo",
    "GltfPrimitive",
    "MeshBinding",
    "bind_meshes",
    "blend_weights",
    "joint_matrices",
    "mesh_matrices",
    "node_matrices",
    "skin_matrices",
    "skin_positions",
    "vertex_normals",
    "GltfSkin",
    "Node",
    "Rig",
    "bin_path",
    "build_rig",
    "feet_lowest",
    "feet_mesh",
    "gltf_document",
    "load_gltf",
    "lowest_foot_vertex",
    "output_paths",
    "rest_soles",
    "rig_nodes",
    "sole_heights",
    "write_gltf",
    "write_into",
    "Written",
]
