"""A plain glTF 2.0 reader for tests, straight from the specification; it shares no code with ik_viewer.

:func:`read` takes a ``.glb`` (header, JSON chunk, BIN chunk) or a ``.gltf`` (JSON, its
buffers by ``uri`` beside it) and checks the container as it goes; :func:`accessor`
decodes any accessor (component type, element type, offsets, strides, ``normalized``);
:func:`world_positions` composes each node's ``T·R·S`` (or ``matrix``) down the tree,
with the animation's keyed values at one key index in place of the node's own, as 4x4
matrices and the quaternion formula of the specification.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

COMPONENTS = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class Gltf:
    """A read file: its JSON (``doc``) and its buffers' bytes."""

    def __init__(self, doc: dict, buffers: list[bytes]) -> None:
        self.doc = doc
        self.buffers = buffers


def read(path: Path) -> Gltf:
    """Read a ``.glb`` or ``.gltf`` file, checking the GLB header and chunks on the way."""
    data = Path(path).read_bytes()
    if data[:4] == b"glTF":
        magic, version, length = struct.unpack_from("<4sII", data, 0)
        assert version == 2 and length == len(data), (version, length, len(data))
        json_length, json_type = struct.unpack_from("<II", data, 12)
        assert json_type == 0x4E4F534A and json_length % 4 == 0
        doc = json.loads(data[20 : 20 + json_length].decode("utf-8"))
        at = 20 + json_length
        buffers = []
        if at < len(data):
            bin_length, bin_type = struct.unpack_from("<II", data, at)
            assert bin_type == 0x004E4942 and bin_length % 4 == 0 and at + 8 + bin_length == len(data)
            buffers.append(data[at + 8 : at + 8 + bin_length])
        return Gltf(doc, buffers)
    doc = json.loads(data.decode("utf-8"))
    buffers = [_uri(Path(path).parent, b["uri"]) for b in doc.get("buffers", [])]
    return Gltf(doc, buffers)


def _uri(folder: Path, uri: str) -> bytes:
    """A buffer's bytes: a ``data:...;base64,`` URI decoded, or the file it names beside the ``.gltf``."""
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    return (folder / unquote(uri)).read_bytes()


def accessor(g: Gltf, index: int) -> np.ndarray:
    """The accessor's elements, ``(count, width)`` (``(count,)`` for SCALAR), as float64 (normalized ints scaled)."""
    a = g.doc["accessors"][index]
    view = g.doc["bufferViews"][a["bufferView"]]
    dtype = np.dtype(COMPONENTS[a["componentType"]])
    width = WIDTH[a["type"]]
    element = dtype.itemsize * width
    stride = view.get("byteStride", element)
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    raw = g.buffers[view["buffer"]]
    assert start + stride * (a["count"] - 1) + element <= view.get("byteOffset", 0) + view["byteLength"]
    if stride == element:
        out = np.frombuffer(raw, dtype, a["count"] * width, start).astype(np.float64).reshape(a["count"], width)
    else:
        rows = [np.frombuffer(raw, dtype, width, start + i * stride) for i in range(a["count"])]
        out = np.array(rows, dtype=np.float64).reshape(a["count"], width)
    if a.get("normalized"):
        out = out / np.iinfo(dtype).max
    return out[:, 0] if a["type"] == "SCALAR" else out


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """The 3x3 rotation of a unit quaternion ``(x, y, z, w)`` (glTF's order)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def animated(g: Gltf, animation: int = 0) -> dict[tuple[int, str], tuple[np.ndarray, np.ndarray, str]]:
    """``{(node, path): (times, values, interpolation)}`` of one animation's channels."""
    anim = g.doc["animations"][animation]
    out = {}
    for ch in anim["channels"]:
        s = anim["samplers"][ch["sampler"]]
        key = (ch["target"]["node"], ch["target"]["path"])
        out[key] = (accessor(g, s["input"]), accessor(g, s["output"]), s.get("interpolation", "LINEAR"))
    return out


def local_matrix(node: dict, overrides: dict[str, np.ndarray], unit: bool = False) -> np.ndarray:
    """A node's local 4x4 matrix, with animated ``translation``/``rotation``/``scale`` in place of its own;
    ``unit``: each quaternion divided by its length first (as importers do with float32 keys)."""
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
    t = overrides.get("translation", np.array(node.get("translation", [0.0, 0.0, 0.0])))
    r = overrides.get("rotation", np.array(node.get("rotation", [0.0, 0.0, 0.0, 1.0])))
    s = overrides.get("scale", np.array(node.get("scale", [1.0, 1.0, 1.0])))
    r = np.asarray(r, dtype=np.float64)
    m = np.eye(4)
    m[:3, :3] = quaternion_matrix(r / np.linalg.norm(r) if unit else r) @ np.diag(s)
    m[:3, 3] = t
    return m


def world_matrices(g: Gltf, key: int | None = None, animation: int = 0, unit: bool = False) -> dict[int, np.ndarray]:
    """Every node's world 4x4 matrix; with ``key``, the animation's ``key``-th keyed values applied
    (``unit``: quaternions of length 1, see :func:`local_matrix`)."""
    channels = animated(g, animation) if key is not None else {}
    nodes = g.doc["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    out: dict[int, np.ndarray] = {}

    def world(i: int) -> np.ndarray:
        if i not in out:
            over = {p: v[key] for (n, p), (_, v, _) in channels.items() if n == i}
            m = local_matrix(nodes[i], over, unit)
            out[i] = (world(parent[i]) @ m) if i in parent else m
        return out[i]

    for i in range(len(nodes)):
        world(i)
    return out


def world_matrices_at(g: Gltf, t: float, animation: int = 0, unit: bool = True) -> dict[int, np.ndarray] | None:
    """Every node's world 4x4 matrix at time ``t`` (seconds) of the animation, each channel at its key of
    that time (its first before its first key, its last after its last); None when some channel has no key
    at ``t`` inside its keys (this reader does not interpolate)."""
    nodes = g.doc["nodes"]
    over: dict[int, dict[str, np.ndarray]] = {}
    for (n, p), (times, values, interp) in animated(g, animation).items():
        if interp == "CUBICSPLINE":
            values = values[1::3]
        hits = np.flatnonzero(np.abs(times - t) <= 1e-6)
        if hits.size:
            k = int(hits[0])
        elif t < times[0] or t > times[-1]:
            k = 0 if t < times[0] else len(times) - 1
        else:
            return None
        over.setdefault(n, {})[p] = values[k]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    out: dict[int, np.ndarray] = {}

    def world(i: int) -> np.ndarray:
        if i not in out:
            m = local_matrix(nodes[i], over.get(i, {}), unit)
            out[i] = (world(parent[i]) @ m) if i in parent else m
        return out[i]

    for i in range(len(nodes)):
        world(i)
    return out


def world_positions(g: Gltf, key: int | None = None) -> dict[str, np.ndarray]:
    """``{node name: (3,)}`` world positions of the named nodes at one key (None: at rest)."""
    return {g.doc["nodes"][i].get("name", str(i)): m[:3, 3] for i, m in world_matrices(g, key).items()}
