"""Writing a motion into a character's own glTF file (core: numpy and the standard library).

:func:`write_into` reads the character's file again (its JSON and buffers) and writes a new
``.glb`` or ``.gltf`` that keeps all of it (every node, mesh, material, texture, image, sampler,
skin, extension and animation; with ``replace_animations`` the animations are dropped, their data
kept) and adds one animation. The mapping is the inverse of the reader's (:mod:`._read`):

* **Joints by name.** Every bone node of the character (its skins' joints, named as
  :func:`~ik_viewer.formats.gltf.load_gltf` names them) takes the bone of that name of the
  motion's skeleton: the character's own skeleton (a retarget onto it), or any skeleton with those
  joints (a BVH converted from it).
* **World transforms.** A joint's world matrix at a frame is ``[G·A | p]``: ``G`` the bone's world
  rotation from rest and ``p`` its start, from :func:`~ik_viewer.model.fk.bone_frames` (FK is the one
  source of the numbers), ``A`` the joint's rest world matrix's linear part (its rotation and any
  scale). A node that is not a joint keeps its rest transform, so its world follows its parent's.
* **Node channels.** Each joint's local transform is its parent node's world inverse times its own
  (nodes between joints, an ``Armature`` above them, are composed in); its rotation is that local
  linear part over the node's rest scale (scale is never animated: a character's joints keep theirs).
  Every joint gets a rotation channel; a translation channel goes to the top joints and to any joint
  whose local translation leaves its rest one (by more than :data:`STILL` of the rest size). Where the
  character's other animations key a property of a joint or of a node above one that this motion does
  not, the new animation holds it at rest (one key), so a player switching clips shows this one as read.
* **The file.** Every buffer (the ``.glb``'s BIN chunk, data URIs, ``.bin`` files beside it) and every
  image file beside it go into the one buffer written, byte for byte (images get a buffer view and a
  MIME type instead of a URI), so the output stands alone wherever it is written; accessors and buffer
  views keep their indices, only the views' buffer and offsets change. The new key times, rotations and
  translations are float32 accessors appended after them. The animation records its ``frame_time_s`` in
  its ``extras`` (the reader takes the rate from it).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, shown_path
from ik_viewer.files import PathLike, same_file
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.skeleton import DEFAULT_FPS, Motion, Skeleton

from ._read import STILL, _bones, _rotation_part, _Tree, _tree, _trs, _world, closed_upwards, quaternion_matrices
from ._rig import MIN_BLOCK_FRAMES, continuous, quaternions
from ._source import Source, open_gltf, pointer
from ._write import (
    _FLOAT,
    Document,
    _Buffer,
    _check_key_times,
    json_name,
    key_times,
    motion_values,
    output_paths,
    write_document,
)

#: Frames times bones composed at a time (a block's ``(frames, joints, 4, 4)`` arrays: a few MB).
BLOCK_FRAMES_BONES = 1 << 16
#: A joint's local transform must be a translation, a rotation and its rest scale to this share of its size.
SHEAR_TOLERANCE = 1e-6
_MIME = (
    (b"\x89PNG\r\n\x1a\n", "image/png"),
    (b"\xff\xd8\xff", "image/jpeg"),
    (b"\xabKTX 20\xbb\r\n\x1a\n", "image/ktx2"),
)


@dataclass(frozen=True)
class Written:
    """What :func:`write_into` wrote.

    Attributes:
        animation: The new animation's name (the one asked for, made unique among those kept).
        index: Its index in the file's animations.
        frames: Its keys (the motion's frames).
        rotations: Joint nodes with a rotation channel.
        translations: Joint nodes with a translation channel.
        held: Channels that hold a property at rest which the character's other animations key.
        embedded: The files beside the character that were copied into the output's buffer.
        kept_animations: The character's animations kept (none with ``replace_animations``).
    """

    animation: str
    index: int
    frames: int
    rotations: int
    translations: int
    held: int
    embedded: tuple[str, ...]
    kept_animations: int


def write_into(
    path: PathLike,
    character: PathLike,
    skel: Skeleton,
    motion: Motion,
    *,
    name: str = "motion",
    replace_animations: bool = False,
) -> Written:
    """Write ``character``'s glTF file again with ``motion`` added as an animation (the module notes).

    Args:
        path: The output, ``.glb`` (one file) or ``.gltf`` (and its ``.bin``, written together).
        character: The character's ``.glb``, ``.gltf`` or ``.vrm`` file (never overwritten).
        skel: The motion's skeleton: a bone for each of the character's joints, by name.
        motion: The motion (at least one frame); its frame time is the keys' (else 120 fps).
        name: The animation's name (``name 2``, ... when the character keeps one of that name).
        replace_animations: Drop the character's own animations (their data stays in the buffer).

    Raises:
        ParseError: The character's file is malformed.
        IKViewerError: The output is the character or one of its files, a joint the skeleton has no
            bone for, a motion without frames or with values that are not finite, a joint whose
            turned transform its parent's uneven scale shears, or a file that cannot be written.
    """
    for given in output_paths(path):
        if same_file(given, character):
            raise IKViewerError(
                f"{shown_path(given)}: is the character {shown_path(character)}; refusing to overwrite it"
            )
    src = open_gltf(str(character))
    for given in output_paths(path):
        for f in src.files:
            if same_file(given, f):
                raise IKViewerError(
                    f"{shown_path(given)}: is {shown_path(f)}, a file of the character; refusing to overwrite it"
                )
    values = motion_values(skel, motion)
    frame_time = motion.frame_time or 1.0 / DEFAULT_FPS
    _check_key_times(skel, values.shape[0], frame_time, None)
    with np.errstate(all="ignore"):
        plan = _plan(src, skel)
        channels = _channels(plan, skel, values)
    kept = [] if replace_animations else list(src.items("animations"))
    taken = {a.get("name") for a in kept if isinstance(a, dict)}
    unique, k = json_name(name or "motion"), 2
    while unique in taken:
        unique, k = f"{json_name(name or 'motion')} {k}", k + 1
    result: list[Written] = []

    def build(bin_uri: str | None) -> Document:
        doc, buf = _contents(src)
        doc["nodes"] = plan.nodes_json
        times = key_times(buf, np.arange(values.shape[0], dtype=np.float64) * frame_time, frame_time)
        held = _held(src, plan, channels, replace_animations)
        samplers: list[dict[str, Any]] = []
        out: list[dict[str, Any]] = []
        for node, path_, data in channels.all():
            out.append({"sampler": len(samplers), "target": {"node": node, "path": path_}})
            kind = "VEC4" if path_ == "rotation" else "VEC3"
            samplers.append({"input": times, "output": buf.add(data, _FLOAT, kind), "interpolation": "LINEAR"})
        if held:
            one = buf.add(np.zeros(1), _FLOAT, "SCALAR", bounds=True)
            for node, path_, value in held:
                out.append({"sampler": len(samplers), "target": {"node": node, "path": path_}})
                kind = "VEC4" if path_ == "rotation" else "VEC3"
                samplers.append({"input": one, "output": buf.add(value[None], _FLOAT, kind), "interpolation": "STEP"})
        animation = {"name": unique, "samplers": samplers, "channels": out, "extras": {"frame_time_s": frame_time}}
        doc["animations"] = [*kept, animation]
        doc["accessors"] = [*doc.get("accessors", []), *buf.accessors]
        doc["bufferViews"] = [*doc.get("bufferViews", []), *buf.views]
        buffer: dict[str, Any] = {"byteLength": buf.length}
        if bin_uri is not None:
            buffer["uri"] = bin_uri
        doc["buffers"] = [buffer]
        result.append(
            Written(
                unique,
                len(kept),
                values.shape[0],
                len(channels.rotated),
                len(channels.moved),
                len(held),
                tuple(str(f) for f in src.files),
                len(kept),
            )
        )
        return doc, buf.pieces

    write_document(path, build)
    return result[-1]


# -- the joints' channels ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Plan:
    """The character's node tree, which nodes are joints and of which bone, and their rest parts."""

    tree: _Tree
    joints: list[int]  # the joint nodes, parents first
    bone_of: dict[int, int]  # joint node -> the motion skeleton's bone
    order: list[int]  # the joints and every node above them, parents first
    rest_world: NDArray[np.float64]  # (n_nodes, 4, 4): rest world matrices (of the nodes in order)
    rest_trs: dict[int, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]  # joint nodes
    tops: set[int]  # joint nodes with no joint above them
    size: float  # the joints' rest extent (what STILL is a share of)
    nodes_json: list[Any]  # the nodes as written (a joint's matrix as translation, rotation, scale)


def _plan(src: Source, skel: Skeleton) -> _Plan:
    tree = _tree(src)
    table = _bones(src, tree)
    by_name = {b.name: b.index for b in skel.bones if not b.helper}
    missing = [table.names[n] for n in table.nodes if table.names[n] not in by_name]
    if missing:
        shown = ", ".join(missing[:5]) + (f", ... ({len(missing)} in all)" if len(missing) > 5 else "")
        raise IKViewerError(
            f"{shown_path(src.path)}: the motion's skeleton {skel.name or skel.path or ''} has no bone for "
            f"the character's joints {shown}; a motion goes into a character's file on its own skeleton "
            "(retarget it onto the character first)"
        )
    order = closed_upwards(tree, table.nodes)
    rest_world = _world(tree, tree.local, order)
    nodes_json = copy.deepcopy(src.items("nodes"))
    rest_trs = {}
    for n in table.nodes:
        trs = tree.trs[n]
        if trs is None:  # an animated node has translation, rotation and scale: its matrix is written as such
            trs = _matrix_trs(src, n, tree.local[n])
            node = nodes_json[n]
            del node["matrix"]
            node["translation"], node["rotation"], node["scale"] = (
                [float(x) for x in part] for part in (trs[0], trs[1], trs[2])
            )
        rest_trs[n] = trs
    joints = set(table.nodes)
    tops = {n for n in table.nodes if table.above[n] < 0}
    points = rest_world[table.nodes, :3, 3]
    size = float(np.ptp(points, axis=0).max()) if len(points) > 1 else 1.0
    return _Plan(
        tree,
        [i for i in order if i in joints],
        {n: by_name[table.names[n]] for n in table.nodes},
        order,
        rest_world,
        rest_trs,
        tops,
        size if size > 0 else 1.0,
        nodes_json,
    )


def _matrix_trs(
    src: Source, node: int, m: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A joint's rest ``matrix`` as translation, quaternion and scale (refused when it shears)."""
    A = m[:3, :3]
    s = np.linalg.norm(A, axis=0)
    if np.linalg.det(A) < 0:
        s[0] = -s[0]
    R = _rotation_part(A / np.where(s == 0, 1.0, s))
    t, q = m[:3, 3].copy(), quaternions(R)
    if not np.allclose(_trs(t, q, s), m, rtol=0, atol=SHEAR_TOLERANCE * max(1.0, float(np.abs(m).max()))):
        raise src.fail(pointer("nodes", node, "matrix"), "a joint's matrix shears, and glTF cannot animate it")
    return t, q, s


@dataclass(frozen=True, eq=False)
class _Channels:
    rotated: list[int]  # joint nodes
    rotations: NDArray[np.float32]  # (len(rotated), F, 4)
    moved: list[int]
    translations: NDArray[np.float32]  # (len(moved), F, 3)

    def all(self) -> list[tuple[int, str, NDArray[np.float32]]]:
        return [(n, "rotation", self.rotations[k]) for k, n in enumerate(self.rotated)] + [
            (n, "translation", self.translations[k]) for k, n in enumerate(self.moved)
        ]


def _channels(plan: _Plan, skel: Skeleton, values: NDArray[np.float64]) -> _Channels:
    """The joints' local rotations and translations at every frame, a block of frames at a time."""
    tree, joints = plan.tree, plan.joints
    F = values.shape[0]
    row = {n: k for k, n in enumerate(joints)}
    bones = [plan.bone_of[n] for n in joints]
    A = plan.rest_world[joints, :3, :3]  # (J, 3, 3)
    scale = np.array([plan.rest_trs[n][2] for n in joints])  # (J, 3)
    safe = np.where(scale == 0, 1.0, scale)
    rest_t = np.array([plan.rest_trs[n][0] for n in joints])
    rotations = np.empty((len(joints), F, 4), dtype=np.float32)
    translations = np.empty((len(joints), F, 3))
    step = max(MIN_BLOCK_FRAMES, BLOCK_FRAMES_BONES // max(len(skel.bones), 1))
    parent_of = [tree.parent[n] for n in joints]
    before: NDArray[np.float64] | None = None
    for a in range(0, F, step):
        fr = bone_frames(skel, values[a : a + step], bones)
        m = fr.G_world_bone.shape[0]
        W = np.zeros((m, len(joints), 4, 4))
        W[..., :3, :3] = fr.G_world_bone[:, bones] @ A
        W[..., :3, 3] = fr.start_world[:, bones]
        W[..., 3, 3] = 1.0
        world: dict[int, NDArray[np.float64]] = {}
        for n in plan.order:  # the nodes between and above the joints keep their rest transforms
            p = tree.parent[n]
            if n in row:
                world[n] = W[:, row[n]]
            else:
                world[n] = np.broadcast_to(tree.local[n], (m, 4, 4)) if p < 0 else world[p] @ tree.local[n]
        eye = np.broadcast_to(np.eye(4), (m, 4, 4))
        above = np.stack([world[p] if p >= 0 else eye for p in parent_of], axis=1)  # (m, J, 4, 4)
        local = _affine_inverse(above) @ W
        linear = local[..., :3, :3] / safe[None, :, None, :]  # the rotation times the rest scale, over it
        q = quaternions(linear)  # a rotation's to rounding (normalised); a shear shows in what it gives back
        sheared = np.abs(quaternion_matrices(q) - linear).max(axis=(0, 2, 3))
        if (sheared > SHEAR_TOLERANCE).any():
            n = joints[int(np.argmax(sheared))]
            raise IKViewerError(
                f"joint node {n} ({tree.names[n] or 'unnamed'}): turned under its parent's uneven scale it "
                "shears, and glTF's translation, rotation and scale cannot hold that"
            )
        q = continuous(np.moveaxis(q, 0, 1), before)
        rotations[:, a : a + m] = q
        before = q[:, -1]
        translations[:, a : a + m] = np.moveaxis(local[..., :3, 3], 0, 1)
    moves = np.abs(translations - rest_t[:, None, :]).max(axis=(1, 2)) > STILL * plan.size
    moved = [k for k, n in enumerate(joints) if n in plan.tops or moves[k]]
    with np.errstate(over="ignore"):  # beyond float32: inf, which the buffer refuses
        kept_t = translations[moved].astype(np.float32)
    return _Channels(list(joints), rotations, [joints[k] for k in moved], kept_t)


def _affine_inverse(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 4, 4)`` inverses of affine matrices."""
    out = np.zeros_like(M)
    inv = np.linalg.inv(M[..., :3, :3])
    out[..., :3, :3] = inv
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", inv, M[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _held(
    src: Source, plan: _Plan, channels: _Channels, replace_animations: bool
) -> list[tuple[int, str, NDArray[np.float64]]]:
    """``(node, path, rest value)`` of each property of the joints and the nodes above them that the
    character's other animations key and the new one does not (none when they are dropped)."""
    if replace_animations:
        return []
    ours = {(n, "rotation") for n in channels.rotated} | {(n, "translation") for n in channels.moved}
    mine = set(plan.order)
    keyed: set[tuple[int, str]] = set()
    for anim in src.items("animations"):
        for ch in anim.get("channels", []) if isinstance(anim, dict) else []:
            target = ch.get("target") if isinstance(ch, dict) else None
            if not isinstance(target, dict):
                continue
            node, path = target.get("node"), target.get("path")
            if isinstance(node, int) and node in mine and path in ("translation", "rotation", "scale"):
                keyed.add((node, path))
    out = []
    for node, path in sorted(keyed - ours):
        trs = plan.rest_trs.get(node) or plan.tree.trs[node]
        if trs is None:
            continue  # an animated node has no matrix: the character's own file says so
        out.append((node, path, {"translation": trs[0], "rotation": trs[1], "scale": trs[2]}[path]))
    return out


# -- the container ------------------------------------------------------------------------------------------


def _contents(src: Source) -> tuple[dict[str, Any], _Buffer]:
    """A copy of the character's JSON whose buffer views point into one new buffer holding every buffer's
    bytes and every image file's, and that buffer, open for more."""
    doc = copy.deepcopy(src.doc)
    views = src.items("bufferViews")
    buf = _Buffer(first_view=len(views), first_accessor=len(src.items("accessors")))
    starts = [buf.raw(memoryview(src.buffer(k))[: _byte_length(src, k)]) for k in range(len(src.items("buffers")))]
    for k, raw in enumerate(views):
        view = doc["bufferViews"][k]
        where = pointer("bufferViews", k)
        src.obj(raw, where)
        b = src.index(raw.get("buffer"), f"{where}/buffer", "buffers")
        offset = src.integer(raw.get("byteOffset", 0), f"{where}/byteOffset")
        length = src.integer(raw.get("byteLength"), f"{where}/byteLength", low=1)
        if offset + length > _byte_length(src, b):
            raise src.fail(where, f"bytes {offset}..{offset + length} run past buffer {b}'s {_byte_length(src, b)}")
        view["buffer"], view["byteOffset"] = 0, starts[b] + offset
        ext = (
            view.get("extensions", {}).get("EXT_meshopt_compression")
            if isinstance(view.get("extensions"), dict)
            else None
        )
        if isinstance(ext, dict):  # its compressed bytes are named by buffer and offset too
            eb = src.index(ext.get("buffer"), f"{where}/extensions/EXT_meshopt_compression/buffer", "buffers")
            ext["buffer"] = 0
            ext["byteOffset"] = starts[eb] + src.integer(
                ext.get("byteOffset", 0), f"{where}/extensions/EXT_meshopt_compression/byteOffset"
            )
    for k, raw in enumerate(src.items("images")):
        uri = src.obj(raw, pointer("images", k)).get("uri")
        if not isinstance(uri, str) or uri.startswith("data:"):
            continue  # in a buffer view already, or in the JSON
        where = pointer("images", k, "uri")
        file = src.beside(uri, where)
        try:
            data = file.read_bytes()
        except OSError as e:
            raise src.fail(where, f"cannot read {file}: {e.strerror or e}") from None
        image = doc["images"][k]
        del image["uri"]
        image["bufferView"] = buf.view(data)
        image["mimeType"] = raw.get("mimeType") or _mime(src, where, file, data)
    return doc, buf


def _byte_length(src: Source, k: int) -> int:
    return src.integer(
        src.obj(src.items("buffers")[k], pointer("buffers", k)).get("byteLength"),
        pointer("buffers", k, "byteLength"),
        low=1,
    )


def _mime(src: Source, where: str, file: Path, data: bytes) -> str:
    """An image's MIME type by its first bytes (a buffer view's image must name one)."""
    for magic, mime in _MIME:
        if data.startswith(magic):
            return mime
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    raise src.fail(where, f"{file.name}: not a PNG, JPEG, WebP or KTX2 image, so it cannot be put in the file")
