"""glTF 2.0 out: a skeleton and its motion for three.js, Unity, Unreal, Godot, the web and Blender.

* :func:`write_gltf` writes ``.glb`` (one binary file) or ``.gltf`` (JSON with a
  ``.bin`` beside it): one node per joint, a skin, one animation at the clip's
  rate, metres, Y up, and (``mesh=True``) a simple skinned body.
* :func:`gltf_document` is the same document in memory (the JSON and the buffer).
* The mapping of bones to nodes is in :mod:`ik_viewer.formats.gltf._rig`, the
  body in ``_mesh``, the containers in ``_write``.
"""

from ._rig import Node, Rig, build_rig, rig_nodes
from ._write import GLTF_SUFFIXES, bin_path, gltf_document, output_paths, write_gltf

__all__ = [
    "GLTF_SUFFIXES",
    "Node",
    "Rig",
    "bin_path",
    "build_rig",
    "gltf_document",
    "output_paths",
    "rig_nodes",
    "write_gltf",
]
