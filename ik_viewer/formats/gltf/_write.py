"""Writing glTF 2.0: the document (JSON and one binary buffer) and the ``.glb``/``.gltf`` containers.

The container is written with the standard library (``json``, ``struct``) and
numpy, not pygltflib: the core imports nothing but numpy and the standard
library, and the whole container is a JSON object, a buffer of little-endian
arrays and, for ``.glb``, a 12-byte header and two chunk headers.

* ``.glb``: one file, the JSON chunk then the BIN chunk.
* ``.gltf``: the JSON, and the buffer in ``NAME.bin`` beside it (``buffers[0].uri``),
  written together through :func:`~ik_viewer.files.atomic_files`: both
  files or neither.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, ParseError, SettingsError, shown_path
from ik_viewer.files import PathLike, atomic_files
from ik_viewer.formats.bvh import frame_time_line
from ik_viewer.model import humanoid
from ik_viewer.model.skeleton import DEFAULT_FPS, Motion, Pose, Skeleton, frame_time_of

from ._mesh import body
from ._rig import Rig, build_rig, rig_nodes

GLTF_SUFFIXES = (".glb", ".gltf")
MAX_SKINNED_JOINTS = 65536
"""The joints a skin's ``JOINTS_0`` (unsigned shorts) can address; checked before any other work."""
BODY_COLOUR = (0.72, 0.74, 0.78, 1.0)

_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_GLB_MAGIC, _GLB_JSON, _GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942
_DTYPES = {_FLOAT: "<f4", _UBYTE: "u1", _USHORT: "<u2", _UINT: "<u4"}


def bin_path(path: PathLike) -> Path:
    """The ``.bin`` that a ``.gltf`` file's buffer goes to: its name with ``.bin`` for ``.gltf``."""
    return Path(path).with_suffix(".bin")


def output_paths(path: PathLike) -> list[Path]:
    """Every file :func:`write_gltf` writes for ``path``: the ``.glb``, or the ``.gltf`` and its ``.bin``."""
    p = Path(path)
    return [p, bin_path(p)] if p.suffix.lower() == ".gltf" else [p]


class _Buffer:
    """One glTF buffer being laid out: each array its own 4-byte aligned buffer view and accessor.

    ``first_view``, ``first_accessor``: how many buffer views and accessors the document has before
    these (a character's own, when a motion is added to its file); the indices returned count them.
    """

    def __init__(self, first_view: int = 0, first_accessor: int = 0) -> None:
        self.pieces: list[bytes | memoryview] = []
        self.length = 0
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []
        self.first_view = first_view
        self.first_accessor = first_accessor

    def raw(self, blob: bytes | memoryview) -> int:
        """Append ``blob`` (padded to 4 bytes) with no view of its own; its byte offset."""
        at = self.length
        self.pieces.append(blob)
        self.length += len(blob)
        pad = -self.length % 4
        if pad:
            self.pieces.append(b"\0" * pad)
            self.length += pad
        return at

    def view(self, blob: bytes | memoryview, target: int | None = None) -> int:
        """Append ``blob`` as a buffer view of its own; the view's index."""
        view: dict[str, Any] = {"buffer": 0, "byteOffset": self.raw(blob), "byteLength": len(blob)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        return self.first_view + len(self.views) - 1

    def add(
        self, data: NDArray[Any], component: int, kind: str, target: int | None = None, bounds: bool = False
    ) -> int:
        """Store ``data`` (``(count, k)`` or ``(count,)``) as ``component`` values; the accessor's index."""
        if component == _FLOAT:
            with np.errstate(over="ignore"):
                raw = np.ascontiguousarray(data, dtype=_DTYPES[component])
            if not np.isfinite(raw).all():
                raise IKViewerError("a position in metres is beyond float32's range; glTF cannot hold it")
        else:
            raw = np.ascontiguousarray(data, dtype=_DTYPES[component])
        blob = memoryview(raw.data).cast("B")  # the array's own bytes: no copy of a long channel
        accessor: dict[str, Any] = {
            "bufferView": self.view(blob, target),
            "componentType": component,
            "count": int(raw.shape[0]),
            "type": kind,
        }
        if bounds:
            flat = raw.reshape(raw.shape[0], -1)
            accessor["min"] = [_number(x) for x in flat.min(axis=0)]
            accessor["max"] = [_number(x) for x in flat.max(axis=0)]
        self.accessors.append(accessor)
        return self.first_accessor + len(self.accessors) - 1


def json_name(name: str) -> str:
    """``name`` as a glTF name (JSON holds Unicode text only), losslessly: as it is when it is
    Unicode, else (the bytes of a file name that are not UTF-8, held as surrogates) each byte
    that is not UTF-8 as ``\\xHH`` and each backslash doubled, which reads back to the bytes."""
    try:
        name.encode("utf-8")
        return name
    except UnicodeEncodeError:
        text = name.replace("\\", "\\\\")
        raw = text.encode("utf-8", "surrogateescape" if _escaped_bytes_only(name) else "backslashreplace")
        return raw.decode("utf-8", "backslashreplace")


def _escaped_bytes_only(name: str) -> bool:
    """Whether every surrogate in ``name`` is a byte that ``surrogateescape`` held (U+DC80..U+DCFF)."""
    return all(not 0xD800 <= ord(c) <= 0xDFFF or 0xDC80 <= ord(c) <= 0xDCFF for c in name)


def _number(x: Any) -> float | int:
    """A float32 (or integer) array value as the JSON number that reads back to it exactly."""
    return int(x) if isinstance(x, np.integer) else float(x)


def _vec(v: NDArray[np.float64]) -> list[float]:
    return [float(x) for x in v]


def gltf_document(
    skel: Skeleton,
    motion: Motion | Pose,
    *,
    mesh: bool = True,
    fps: float | None = None,
    metres_per_unit: float | None = None,
    name: str = "motion",
    bin_uri: str | None = None,
) -> tuple[dict[str, Any], list[bytes | memoryview]]:
    """The glTF JSON and its buffer's pieces (concatenated, they are ``buffers[0]``), as written.

    Arguments as :func:`write_gltf`; ``name`` is the animation's, ``bin_uri`` the
    buffer's ``uri`` (None: a ``.glb``'s buffer, which has none).
    """
    values = motion_values(skel, motion)
    if fps is not None:
        frame_time = frame_time_of(fps)
    elif isinstance(motion, Motion) and motion.frame_time:
        frame_time = motion.frame_time
    else:
        frame_time = 1.0 / DEFAULT_FPS
    _check_key_times(skel, values.shape[0], frame_time, fps)
    nodes = rig_nodes(skel)  # before any heavy work: a skin's joint limit is known from the nodes alone
    if mesh and len(nodes) > MAX_SKINNED_JOINTS:
        raise IKViewerError(
            f"a skinned mesh can address {MAX_SKINNED_JOINTS} joints and this skeleton has {len(nodes)} nodes; "
            "write it without the mesh (--no-mesh, mesh=False)"
        )
    if metres_per_unit is None:
        scale = humanoid.metres_per_unit(skel)  # the parameter shadows the function
    else:
        scale = float(metres_per_unit)
    if not (math.isfinite(scale) and scale > 0):
        raise SettingsError(f"metres_per_unit must be a finite number > 0, got {metres_per_unit!r}")
    rig = build_rig(skel, values, frame_time, scale, nodes=nodes)
    if not np.isfinite(rig.rest_world_m).all():
        raise IKViewerError("the skeleton's positions in metres are not finite (too large for glTF)")
    return _document(rig, skel, mesh, name, bin_uri)


def motion_values(skel: Skeleton, motion: Motion | Pose) -> NDArray[np.float64]:
    """``(frames, n_dofs)`` the values a glTF animation is made of, checked: the skeleton's width, at least one
    frame, every value finite.

    Raises:
        IKViewerError: Naming what is wrong.
    """
    values = np.asarray(motion.values, dtype=np.float64)
    values = values[None, :] if isinstance(motion, Pose) else values
    if values.ndim != 2 or values.shape[1] != skel.n_dofs:
        raise IKViewerError(f"the motion has {values.shape[-1]} values per frame; the skeleton has {skel.n_dofs} dofs")
    if values.shape[0] == 0:
        raise IKViewerError("the motion has no frames, and a glTF animation needs at least one")
    if not np.isfinite(values).all():
        raise IKViewerError("the motion has a value that is not finite (inf or nan); glTF cannot hold it")
    return values


_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _check_key_times(skel: Skeleton, n_frames: int, frame_time: float, fps: float | None) -> None:
    """Refuse a frame time whose last key time is beyond float32's range (glTF's key times are
    float32), blaming where it came from: ``fps``, or the motion's own (its BVH's ``Frame Time``,
    with the file and line when the skeleton's file says so).

    Raises:
        SettingsError: ``fps`` is the cause.
        ParseError: The BVH file's ``Frame Time`` is (``FILE:LINE``).
        IKViewerError: The motion's own frame time is, its line unknown.
    """
    last = (n_frames - 1) * frame_time
    if last <= _FLOAT32_MAX:
        return
    what = f"puts frame {n_frames} at {last:g} s, beyond float32's range (glTF's key times)"
    if fps is not None:
        raise SettingsError(f"fps {fps:g} (a frame time of {frame_time:g} s) {what}")
    if skel.path:  # a BVH file's skeleton: is its Frame Time this one?
        line = frame_time_line(skel.path, frame_time)
        if line is not None:
            raise ParseError(skel.path, line, f"Frame Time {frame_time:g} s {what}; give another fps")
    raise IKViewerError(f"the motion's frame time {frame_time:g} s {what}; give another fps")


def _document(
    rig: Rig, skel: Skeleton, mesh: bool, name: str, bin_uri: str | None
) -> tuple[dict[str, Any], list[bytes | memoryview]]:
    buf = _Buffer()
    n_nodes = len(rig.nodes)
    children: list[list[int]] = [[] for _ in rig.nodes]
    for k, n in enumerate(rig.nodes):
        if n.parent >= 0:
            children[n.parent].append(k)
    nodes: list[dict[str, Any]] = []
    for k, n in enumerate(rig.nodes):
        node: dict[str, Any] = {"name": json_name(n.name)}
        if rig.rest_local_m[k].any():
            node["translation"] = _vec(rig.rest_local_m[k])
        if children[k]:
            node["children"] = children[k]
        nodes.append(node)
    # The skin: every node a joint, bound at rest (world-aligned frames: a translation each).
    ibm = np.zeros((n_nodes, 4, 4))
    ibm[:, [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
    ibm[:, 3, :3] = -rig.rest_world_m  # column-major: the 4th column's x, y, z
    skin = {"name": json_name(skel.name or "skeleton"), "joints": list(range(n_nodes)), "skeleton": 0}
    skin["inverseBindMatrices"] = buf.add(ibm.reshape(n_nodes, 16), _FLOAT, "MAT4")
    # The animation: one sampler per channel, all on the one time accessor.
    times = key_times(buf, rig.times_s, rig.frame_time_s)
    samplers: list[dict[str, Any]] = []
    channels: list[dict[str, Any]] = []
    for path, kind, nodes_of, data in (
        ("translation", "VEC3", rig.moved, rig.translations_m),
        ("rotation", "VEC4", rig.rotated, rig.rotations),
    ):
        for row, k in enumerate(nodes_of):
            out = buf.add(data[row], _FLOAT, kind)
            channels.append({"sampler": len(samplers), "target": {"node": k, "path": path}})
            samplers.append({"input": times, "output": out, "interpolation": "LINEAR"})
    scene_nodes = [0]
    doc: dict[str, Any] = {"asset": {"version": "2.0", "generator": "ik-viewer"}, "scene": 0}
    meshes: list[dict[str, Any]] = []
    if mesh:
        shape = body(rig, {k: k for k in range(n_nodes)})
        if shape.indices.size:
            joints = np.zeros((shape.joints.size, 4), dtype=np.int64)
            joints[:, 0] = shape.joints
            weights = np.zeros((shape.joints.size, 4))
            weights[:, 0] = 1.0
            n_vertices = shape.positions.shape[0]
            attributes = {
                "POSITION": buf.add(shape.positions, _FLOAT, "VEC3", _ARRAY_BUFFER, bounds=True),
                "NORMAL": buf.add(shape.normals, _FLOAT, "VEC3", _ARRAY_BUFFER),
                "JOINTS_0": buf.add(joints, _UBYTE if n_nodes <= 256 else _USHORT, "VEC4", _ARRAY_BUFFER),
                "WEIGHTS_0": buf.add(weights, _FLOAT, "VEC4", _ARRAY_BUFFER),
            }
            index_type = _USHORT if n_vertices <= 65535 else _UINT
            indices = buf.add(shape.indices, index_type, "SCALAR", _ELEMENT_ARRAY_BUFFER)
            meshes.append(
                {
                    "name": "body",
                    "primitives": [{"attributes": attributes, "indices": indices, "material": 0, "mode": 4}],
                }
            )
            nodes.append({"name": "body", "mesh": 0, "skin": 0})
            scene_nodes.append(len(nodes) - 1)
            doc["materials"] = [
                {
                    "name": "body",
                    "pbrMetallicRoughness": {
                        "baseColorFactor": list(BODY_COLOUR),
                        "metallicFactor": 0.0,
                        "roughnessFactor": 0.8,
                    },
                }
            ]
    extras = {"metres_per_unit": rig.metres_per_unit, "frame_time_s": rig.frame_time_s}
    doc["scenes"] = [{"name": json_name(skel.name or name), "nodes": scene_nodes, "extras": extras}]
    doc["nodes"] = nodes
    if meshes:
        doc["meshes"] = meshes
    doc["skins"] = [skin]
    doc["animations"] = [{"name": json_name(name), "samplers": samplers, "channels": channels}]
    doc["accessors"] = buf.accessors
    doc["bufferViews"] = buf.views
    buffer: dict[str, Any] = {"byteLength": buf.length}
    if bin_uri is not None:
        buffer["uri"] = bin_uri
    doc["buffers"] = [buffer]
    return doc, buf.pieces


def key_times(buf: _Buffer, times_s: NDArray[np.float64], frame_time_s: float) -> int:
    """The accessor of an animation's key times (float32, with their bounds), refused unless distinct."""
    if (np.diff(times_s.astype(np.float32)) <= 0).any():
        raise IKViewerError(
            f"{len(times_s)} frames at {1.0 / frame_time_s:.6g} fps do not have distinct float32 key times"
        )
    return buf.add(times_s, _FLOAT, "SCALAR", bounds=True)


def _json_bytes(doc: dict[str, Any]) -> bytes:
    return json.dumps(doc, ensure_ascii=False, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _glb(doc: dict[str, Any], pieces: list[bytes | memoryview]) -> Iterator[bytes | memoryview]:
    """The ``.glb`` bytes in pieces: the header, the JSON chunk (space padded), the BIN chunk."""
    text = _json_bytes(doc)
    text += b" " * (-len(text) % 4)
    length = sum(len(p) for p in pieces)  # a multiple of 4: every view is padded
    total = 12 + 8 + len(text) + 8 + length
    yield struct.pack("<III", _GLB_MAGIC, 2, total)
    yield struct.pack("<II", len(text), _GLB_JSON) + text
    yield struct.pack("<II", length, _GLB_BIN)
    yield from pieces


def write_gltf(
    path: PathLike,
    skel: Skeleton,
    motion: Motion | Pose,
    *,
    mesh: bool = True,
    fps: float | None = None,
    metres_per_unit: float | None = None,
) -> None:
    """Write a skeleton and its motion as glTF 2.0: ``.glb`` (one binary file) or ``.gltf`` (JSON, ``.bin`` beside).

    One node per joint (see :mod:`ik_viewer.formats.gltf`), a skin over them, one
    animation sampled at the clip's rate (``LINEAR``, frame 0 at 0 s), metres, Y up.

    Args:
        path: The ``.glb`` or ``.gltf`` file (any case); a ``.gltf``'s buffer goes to
            :func:`bin_path` (``NAME.bin``), the two written together, both or neither.
        skel: The skeleton (ASF or BVH).
        motion: A :class:`Motion` (at least one frame) or one :class:`Pose` (a one-key animation).
        mesh: Add a simple skinned body (a box per bone) so that any viewer shows something.
        fps: Frames per second of the keys; None: the motion's ``frame_time`` (a BVH's), else 120.
        metres_per_unit: Metres per file unit; None: the skeleton's known or guessed
            scale, :func:`~ik_viewer.model.humanoid.metres_per_unit` (what the viewer,
            the solver and the motion edits use). Recorded in the scene's ``extras``.

    Raises:
        IKViewerError: Another extension, a motion without frames, of the wrong width or
            with values that are not finite, or a file that cannot be written (then
            nothing is left behind).
        SettingsError: A bad ``fps`` or ``metres_per_unit``.
    """
    name = Path(path).stem or "motion"
    write_document(
        path,
        lambda bin_uri: gltf_document(
            skel, motion, mesh=mesh, fps=fps, metres_per_unit=metres_per_unit, name=name, bin_uri=bin_uri
        ),
    )


Document = tuple[dict[str, Any], list[bytes | memoryview]]
"""A glTF document as written: its JSON and the pieces of its one buffer."""


def write_document(path: PathLike, build: Callable[[str | None], Document]) -> None:
    """Write the document ``build(bin_uri)`` makes as ``.glb`` (``bin_uri`` None: the buffer is the BIN chunk)
    or as ``.gltf`` and its :func:`bin_path` ``.bin`` (``bin_uri`` the ``.bin``'s URI), the two together
    through :func:`~ik_viewer.files.atomic_files`: both or neither.

    Raises:
        IKViewerError: Another extension, a ``.bin`` name that a URI cannot hold, or a file that cannot be
            written (then nothing is left behind).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in GLTF_SUFFIXES:
        raise IKViewerError(f"{shown_path(path)}: expected a .glb or .gltf file name")
    if suffix == ".glb":
        doc, pieces = build(None)
        with atomic_files(p) as (f,):
            for piece in _glb(doc, pieces):
                f.write(piece)
        return
    sidecar = bin_path(p)
    if json_name(sidecar.name) != sidecar.name:
        raise IKViewerError(
            f"{shown_path(sidecar)}: a .gltf names its .bin by a URI, and this name is not UTF-8; "
            "rename the file, or write a .glb"
        )
    doc, pieces = build(quote(sidecar.name))
    with atomic_files(p, sidecar) as (f, b):
        f.write(_json_bytes(doc))
        for piece in pieces:
            b.write(piece)
