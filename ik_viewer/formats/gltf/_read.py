"""Reading glTF 2.0 and VRM characters into the project's model (core: numpy + the standard library).

The mapping, written once:

* **Bones.** The joints of *every* skin (their union: a character of many skinned
  meshes, VRoid's 13, lists overlapping subsets of one skeleton) are the bones; a
  file without a skin has every node of its scene as a bone (it is animated by
  moving nodes). A bone's parent is the nearest joint above it in the node tree:
  nodes between two joints (an ``Armature``, a mesh node) are folded into the rest
  transforms. Where the joints have several tops, the lowest node above all of
  them is the root bone too (else a ``root`` bone at the origin is added). Names
  are the nodes' (``Node_<index>`` for an unnamed one, as Blender names it),
  made unique as the BVH reader makes them. At most :data:`MAX_NODES` nodes.
* **Rest.** The scene as the nodes' ``translation``/``rotation``/``scale`` (or
  ``matrix``) place it, animation aside. Each joint becomes a bone as a BVH joint
  does (:func:`~ik_viewer.formats.bvh._hierarchy.skeleton_from_joint`: the
  bone runs from the joint to the child joints' shared offset, zero-DOF helper
  bones where they branch), with the joint's rest world rotation as its axis frame
  ``C`` (an ASF ``axis``): its DOFs turn it about its own rest axes.
* **DOFs.** Every joint ``rx ry rz`` (``M = Rz·Ry·Rx`` of its rotation from rest,
  in its rest frame: ``G_parent C M Cᵀ`` is its world rotation from rest); the root
  also ``tx ty tz`` (world), and any other joint whose position relative to its
  parent moves in the animation (a translation channel, or an animated node folded
  in above it) by more than :data:`STILL` of the rest size ``tx ty tz`` in its rest
  frame (a smaller move is float32's rounding of a constant key, and is left out). Poses are read off the file's own
  world matrices, so FK of the model puts every joint where the file does; scale
  is not a DOF (a scaled joint's rotation is the rotation part, its position exact).
* **Motion.** One animation (the first by default; by name or index), sampled
  (LINEAR with slerp for rotations, STEP, CUBICSPLINE) at one rate: on the grid of
  the key times where they all lie on one (the keys themselves when none is missing);
  the rate is then the grid's (a whole number of frames per second where float32
  key times are within 1e-6 of one, or the exporter's ``frame_time_s`` recorded in
  the scene's ``extras`` when that agrees). Otherwise at ``fps`` (else 120 fps)
  from the first key to the last. Before its first key and after its last, a
  channel holds its value.
* **Also read:** each skin's inverse bind matrices (:class:`GltfSkin`, for
  skinning), and a VRM 0.x (``extensions.VRM``) or 1.0 (``extensions.VRMC_vrm``)
  humanoid bone map (:attr:`GltfInfo.humanoid`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.files import PathLike
from ik_viewer.formats.bvh._hierarchy import Joint, skeleton_from_joint, unique_name
from ik_viewer.model.euler import euler_angles
from ik_viewer.model.fk import rest_height
from ik_viewer.model.skeleton import MAX_MAGNITUDE, Motion, Skeleton, beyond_magnitude

from ._accessors import read_accessor
from ._primitives import GltfImage, GltfPrimitive, read_images, read_primitives
from ._source import Source, open_gltf, pointer

DEFAULT_FPS = 120.0
"""The rate an animation whose keys lie on no one grid is sampled at, without ``fps``."""
MAX_VALUES = 20_000_000
"""The most pose values (frames times DOFs) one motion may have: a bound on what a file can make us allocate."""
MAX_NODES = 200_000
"""The most nodes a file may have (their matrices are allocated at once)."""
#: Rotation channels as tokens in BVH channel order (``Rz·Ry·Rx``: ZYX Euler angles); position channels.
ROTATION_CHANNELS = ("rz", "ry", "rx")
POSITION_CHANNELS = ("tx", "ty", "tz")
#: A joint's move from its rest place counts (becomes tx ty tz) above this fraction of the rest height.
STILL = 1e-7
_GRID = 1e-4  # key times on one grid: every gap within this fraction of a gap of it
_CHUNK = 2048  # frames of world matrices composed at once


@dataclass(frozen=True, eq=False)
class GltfSkin:
    """One skin of the file.

    Attributes:
        name: The skin's name ("" when unnamed).
        joints: The bone of each joint, in the skin's joint order (what ``JOINTS_0`` indexes).
        nodes: The node of each joint.
        inverse_bind_matrices: ``(n_joints, 4, 4)`` the file's inverse bind matrices as matrices
            acting on column vectors (the file stores them column-major); identities when absent.
    """

    name: str
    joints: tuple[str, ...]
    nodes: tuple[int, ...]
    inverse_bind_matrices: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class GltfInfo:
    """What :func:`load_gltf` read besides the skeleton and motion.

    Attributes:
        path: The file.
        animations: Every animation's name, in file order (``""`` unnamed).
        animation: The index of the animation read, or None (the file has none: the rest pose).
        frame_time: Seconds per frame of the motion, or None.
        rate: How the rate was chosen: ``"keys"`` (the keys' own grid), ``"fps"`` (the ``fps``
            given), ``"default"`` (:data:`DEFAULT_FPS`), or None without a motion.
        skins: Every skin (empty for a file without one).
        bone_nodes: ``{bone name: node index}`` of every bone that is a node.
        humanoid: ``{VRM humanoid bone ("hips", "leftUpperLeg", ...): bone name}``; empty without VRM.
        vrm: ``"0.x"``, ``"1.0"`` or None.
        files: The files beside it that its buffers and images name (inputs too: never to be overwritten).
        meshes: With ``load_gltf(..., meshes=True)``, every triangle primitive of the scene's
            mesh nodes (:class:`~ik_viewer.formats.gltf._primitives.GltfPrimitive`); else empty.
        images: With ``meshes=True``, every image's bytes (:class:`GltfImage`, undecoded); else empty.
        textures: With ``meshes=True``, each texture's image (an index into ``images``, or None).
        node_parents: With ``meshes=True``, each node's parent node (-1 at the top); else empty.
        node_rest_world: With ``meshes=True``, ``(n_nodes, 4, 4)`` every node's world matrix at rest
            (what :mod:`~ik_viewer.formats.gltf._skinning` poses the meshes from); else ``(0, 4, 4)``.
    """

    path: str
    animations: tuple[str, ...]
    animation: int | None
    frame_time: float | None
    rate: str | None
    skins: tuple[GltfSkin, ...]
    bone_nodes: Mapping[str, int]
    humanoid: Mapping[str, str]
    vrm: str | None
    meshes: tuple[GltfPrimitive, ...] = ()
    files: tuple[str, ...] = ()
    images: tuple[GltfImage, ...] = ()
    textures: tuple[int | None, ...] = ()
    node_parents: tuple[int, ...] = ()
    node_rest_world: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4, 4)))

    @property
    def animation_name(self) -> str | None:
        """The name of the animation read (``""`` unnamed), or None."""
        return None if self.animation is None else self.animations[self.animation]


# -- rotations ----------------------------------------------------------------------------------------------


def quaternion_matrices(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 3, 3)`` rotations of quaternions ``(..., 4)`` ``(x, y, z, w)``, normalised first."""
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-300)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _rotation_part(A: NDArray[np.float64]) -> NDArray[np.float64]:
    """The nearest rotation to each ``(..., 3, 3)`` (its polar factor; a mirror's made proper).

    A rotation times a uniform scale (the common case) is divided by the scale, as it is;
    any other matrix goes through the SVD.
    """
    scale = np.cbrt(np.linalg.det(A))
    R = A / np.where(scale == 0, 1.0, scale)[..., None, None]
    off = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(-1, -2))
    bad = (off > 1e-12) | (scale == 0)
    if bad.any():
        U, _, Vt = np.linalg.svd(A[bad])
        P = U @ Vt
        R[bad] = np.where((np.linalg.det(P) < 0)[..., None, None], -P, P)
    return R


def _trs(t: NDArray[np.float64], q: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 4, 4)`` ``T·R·S`` of translations, quaternions and scales."""
    out = np.zeros(np.broadcast_shapes(t.shape[:-1], q.shape[:-1], s.shape[:-1]) + (4, 4))
    out[..., :3, :3] = quaternion_matrices(q) * s[..., None, :]
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


# -- the node tree -----------------------------------------------------------------------------------------


@dataclass
class _Tree:
    parent: list[int]  # -1: a top node
    children: list[list[int]]
    order: list[int]  # every node, parents first
    trs: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None]  # None: a matrix
    local: NDArray[np.float64]  # (n, 4, 4) rest
    names: list[str]


def _tree(src: Source) -> _Tree:
    nodes = src.items("nodes")
    n = len(nodes)
    if n > MAX_NODES:
        raise src.fail("/nodes", f"{n} nodes, more than the {MAX_NODES} read (a character has thousands at most)")
    parent = [-1] * n
    children: list[list[int]] = [[] for _ in range(n)]
    local = np.tile(np.eye(4), (n, 1, 1))
    trs: list[Any] = [None] * n
    names: list[str] = []
    for i, raw in enumerate(nodes):
        where = pointer("nodes", i)
        node = src.obj(raw, where)
        name = node.get("name")
        names.append(src.string(name, f"{where}/name") if name is not None else "")
        for k, c in enumerate(src.array(node.get("children", []), f"{where}/children")):
            c = src.index(c, f"{where}/children/{k}", "nodes")
            if c == i:
                raise src.fail(f"{where}/children/{k}", f"node {i} is its own child (a cycle)")
            if parent[c] >= 0:
                raise src.fail(f"{where}/children/{k}", f"node {c} has two parents, nodes {parent[c]} and {i}")
            parent[c] = i
            children[i].append(c)
        if "matrix" in node:
            if any(k in node for k in ("translation", "rotation", "scale")):
                raise src.fail(where, "a node has a matrix or translation/rotation/scale, not both")
            m = np.array(_bounded(src, src.numbers(node["matrix"], f"{where}/matrix", 16), f"{where}/matrix"))
            m = m.reshape(4, 4).T  # column-major
            if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-6):
                raise src.fail(f"{where}/matrix", "the matrix's last row must be 0 0 0 1 (an affine transform)")
            local[i] = m
        else:
            t = _bounded(
                src, src.numbers(node.get("translation", [0, 0, 0]), f"{where}/translation", 3), f"{where}/translation"
            )
            q = np.array(src.numbers(node.get("rotation", [0, 0, 0, 1]), f"{where}/rotation", 4))
            s = _bounded(src, src.numbers(node.get("scale", [1, 1, 1]), f"{where}/scale", 3), f"{where}/scale")
            if not np.linalg.norm(q) > 0:
                raise src.fail(f"{where}/rotation", "a rotation quaternion of length zero")
            trs[i] = (t, q, s)
            local[i] = _trs(t, q, s)
    order: list[int] = []
    for top in (i for i in range(n) if parent[i] < 0):
        stack = [top]
        while stack:
            i = stack.pop()
            order.append(i)
            stack.extend(reversed(children[i]))
    if len(order) != n:  # every node of a cycle has a parent, so no walk from a top reaches it
        seen = set(order)
        first = min(i for i in range(n) if i not in seen)
        raise src.fail(pointer("nodes", first), f"node {first} is in a cycle of children")
    return _Tree(parent, children, order, trs, local, names)


def closed_upwards(tree: _Tree, nodes: list[int]) -> list[int]:
    """``nodes`` and every node above them, parents first."""
    needed: set[int] = set()
    for i in nodes:
        p = i
        while p >= 0 and p not in needed:
            needed.add(p)
            p = tree.parent[p]
    return [i for i in tree.order if i in needed]


def _world(tree: _Tree, local: NDArray[np.float64], only: list[int]) -> NDArray[np.float64]:
    """``(..., n, 4, 4)`` world matrices of the nodes in ``only`` (parents first, closed upwards)."""
    out = np.empty_like(local)
    for i in only:
        p = tree.parent[i]
        out[..., i, :, :] = local[..., i, :, :] if p < 0 else out[..., p, :, :] @ local[..., i, :, :]
    return out


# -- skins and the bones ------------------------------------------------------------------------------------


def _skins(src: Source) -> list[tuple[str, list[int], NDArray[np.float64]]]:
    out = []
    for k, raw in enumerate(src.items("skins")):
        where = pointer("skins", k)
        skin = src.obj(raw, where)
        joints = [
            src.index(j, f"{where}/joints/{m}", "nodes")
            for m, j in enumerate(src.array(skin.get("joints"), f"{where}/joints", min_items=1))
        ]
        if len(set(joints)) != len(joints):
            raise src.fail(f"{where}/joints", "a node is listed twice among the skin's joints")
        if skin.get("inverseBindMatrices") is not None:
            a = src.index(skin["inverseBindMatrices"], f"{where}/inverseBindMatrices", "accessors")
            if src.items("accessors")[a].get("type") != "MAT4":
                raise src.fail(f"{where}/inverseBindMatrices", "inverse bind matrices must be a MAT4 accessor")
            m = read_accessor(src, a)
            if m.shape[0] < len(joints):
                raise src.fail(
                    f"{where}/inverseBindMatrices", f"{m.shape[0]} matrices for {len(joints)} joints (one each)"
                )
            ibm = np.swapaxes(m[: len(joints)].reshape(-1, 4, 4), 1, 2)  # column-major in the file
        else:
            ibm = np.tile(np.eye(4), (len(joints), 1, 1))
        name = skin.get("name")
        out.append((src.string(name, f"{where}/name") if name is not None else "", joints, ibm))
    return out


def _scene_nodes(src: Source, tree: _Tree) -> list[int]:
    """The nodes of the default scene (every top node when there are no scenes), parents first."""
    scenes = src.items("scenes")
    if not scenes:
        tops = [i for i in range(len(tree.parent)) if tree.parent[i] < 0]
    else:
        k = src.index(src.doc.get("scene", 0), "/scene", "scenes")
        scene = src.obj(scenes[k], pointer("scenes", k))
        tops = []
        for m, i in enumerate(src.array(scene.get("nodes", []), pointer("scenes", k, "nodes"))):
            i = src.index(i, pointer("scenes", k, "nodes", m), "nodes")
            if tree.parent[i] >= 0:
                raise src.fail(pointer("scenes", k, "nodes", m), f"node {i} is a scene's top node and has a parent")
            tops.append(i)
    inside = set()
    for top in tops:
        stack = [top]
        while stack:
            i = stack.pop()
            inside.add(i)
            stack.extend(tree.children[i])
    return [i for i in tree.order if i in inside]


def _bone_nodes(tree: _Tree, joints: set[int]) -> tuple[list[int], dict[int, int], bool]:
    """The bone nodes (parents first), each one's parent bone node (-1: the root), and whether a
    ``root`` bone at the origin must be added above several tops."""
    bones = [i for i in tree.order if i in joints]

    def joint_above(i: int) -> int:
        p = tree.parent[i]
        while p >= 0 and p not in joints:
            p = tree.parent[p]
        return p

    above = {i: joint_above(i) for i in bones}
    tops = [i for i in bones if above[i] < 0]
    if len(tops) <= 1:
        return bones, above, False
    chains = []
    for t in tops:
        chain = []
        p = tree.parent[t]
        while p >= 0:
            chain.append(p)
            p = tree.parent[p]
        chains.append(chain)
    common = set(chains[0]).intersection(*chains[1:])
    if not common:
        return bones, above, True
    lowest = next(p for p in chains[0] if p in common)
    return _bone_nodes(tree, joints | {lowest})


# -- animation ------------------------------------------------------------------------------------------------


@dataclass
class _Channel:
    node: int
    path: str  # translation, rotation, scale
    times: NDArray[np.float64]  # (k,)
    values: NDArray[np.float64]  # (k, w) or (3k, w) for CUBICSPLINE
    interpolation: str
    where: str


def _channels(src: Source, k: int, tree: _Tree) -> list[_Channel]:
    where = pointer("animations", k)
    anim = src.obj(src.items("animations")[k], where)
    samplers = src.array(anim.get("samplers"), f"{where}/samplers")
    out: list[_Channel] = []
    seen: dict[tuple[int, str], int] = {}
    read: dict[int, tuple[NDArray[np.float64], NDArray[np.float64], str]] = {}
    widths = {"translation": 3, "rotation": 4, "scale": 3}
    for c, raw in enumerate(src.array(anim.get("channels"), f"{where}/channels", min_items=1)):
        cw = f"{where}/channels/{c}"
        ch = src.obj(raw, cw)
        target = src.obj(ch.get("target"), f"{cw}/target")
        path = src.string(target.get("path"), f"{cw}/target/path")
        if path == "weights" or target.get("node") is None:
            continue  # morph weights, or another extension's target: not a joint's
        if path not in widths:
            raise src.fail(f"{cw}/target/path", f"unknown path {path!r} (translation, rotation, scale or weights)")
        node = src.index(target.get("node"), f"{cw}/target/node", "nodes")
        if tree.trs[node] is None:
            raise src.fail(f"{cw}/target/node", f"node {node} has a matrix, and an animated node must have TRS")
        if (node, path) in seen:
            raise src.fail(cw, f"channels {seen[node, path]} and {c} both animate node {node}'s {path}")
        seen[node, path] = c
        s = src.integer(ch.get("sampler"), f"{cw}/sampler", high=len(samplers) - 1)
        if s not in read:
            sw = f"{where}/samplers/{s}"
            sampler = src.obj(samplers[s], sw)
            interpolation = src.string(sampler.get("interpolation", "LINEAR"), f"{sw}/interpolation")
            if interpolation not in ("LINEAR", "STEP", "CUBICSPLINE"):
                raise src.fail(f"{sw}/interpolation", f"unknown interpolation {interpolation!r}")
            a_in = src.index(sampler.get("input"), f"{sw}/input", "accessors")
            a_out = src.index(sampler.get("output"), f"{sw}/output", "accessors")
            times = read_accessor(src, a_in)
            if times.shape[1] != 1:
                raise src.fail(f"{sw}/input", "key times must be a SCALAR accessor")
            times = times[:, 0]
            if (np.diff(times) < 0).any():
                raise src.fail(f"{sw}/input", "key times must not decrease")
            values = read_accessor(src, a_out)
            per_key = 3 if interpolation == "CUBICSPLINE" else 1
            if values.shape[0] != per_key * times.shape[0]:
                raise src.fail(
                    f"{sw}/output",
                    f"{values.shape[0]} values for {times.shape[0]} keys ({per_key} per key for {interpolation})",
                )
            read[s] = (times, values, interpolation)
        times, values, interpolation = read[s]
        if values.shape[1] != widths[path]:
            raise src.fail(
                cw, f"a {path} channel needs {widths[path]} numbers per key, its sampler has {values.shape[1]}"
            )
        if path != "rotation":  # (quaternions are normalised)
            _bounded(src, values, f"{where}/samplers/{ch.get('sampler')}/output")
        out.append(_Channel(node, path, times, values, interpolation, cw))
    return out


def _bounded(src: Source, values: Any, where: str) -> NDArray[np.float64]:
    """``values`` (finite) as an array, or a ParseError at ``where`` naming the first beyond ±:data:`MAX_MAGNITUDE`."""
    a = np.asarray(values, dtype=np.float64)
    big = np.flatnonzero(np.abs(a) > MAX_MAGNITUDE)
    if big.size:
        k = int(big[0])
        what = f"value {k}" if a.ndim < 2 else f"key {k // a.shape[1]}'s value {k % a.shape[1]}"
        raise src.fail(where, beyond_magnitude(what, f"{a.flat[k]:g}"))
    return a


def _frame_times(
    src: Source, channels: list[_Channel], fps: float | None, n_values_per_frame: int, where: str, animation: int = 0
) -> tuple[NDArray[np.float64], float, str]:
    """The times to sample at, seconds per frame, and how the rate was chosen."""
    keyed = [c.times for c in channels if c.times.size > 1]
    if not keyed:
        start = min((float(c.times[0]) for c in channels), default=0.0)
        return np.array([start]), 1.0 / (fps or DEFAULT_FPS), "fps" if fps else "default"
    union = np.unique(np.concatenate(keyed))
    start, end = float(union[0]), float(union[-1])
    tol = 1e-6 * max(abs(start), abs(end), 1.0)  # float32 key times
    gaps = np.diff(union)
    smallest = float(gaps.min()) if gaps.size else 0.0
    if smallest > tol:
        n_steps = int(round((end - start) / smallest))
        if (n_steps + 1) * n_values_per_frame <= MAX_VALUES:
            step = (end - start) / n_steps
            k = (union - start) / step
            if np.abs(k - np.round(k)).max() * step <= _GRID * step + tol:
                recorded = _recorded_frame_time(src, animation)
                whole = round(1.0 / step)  # float32 times of k/30 s give 29.9999997 fps: it is 30
                if recorded and abs(recorded - step) <= _GRID * step:
                    frame_time = recorded
                elif whole >= 1 and abs(whole * step - 1.0) <= 1e-6:
                    frame_time = 1.0 / whole
                else:
                    frame_time = step
                grid = union if len(union) == n_steps + 1 else start + np.arange(n_steps + 1) * step
                return grid, frame_time, "keys"
    rate = float(fps) if fps else DEFAULT_FPS
    n = int(math.floor((end - start) * rate * (1 + 1e-12) + 1e-9)) + 1
    if n * n_values_per_frame > MAX_VALUES:
        raise src.fail(where, f"the keys span {end - start:.6g} s: {n} frames at {rate:g} fps, too many to read")
    return start + np.arange(n) / rate, 1.0 / rate, "fps" if fps else "default"


def _recorded_frame_time(src: Source, animation: int) -> float | None:
    """The ``frame_time_s`` ik-viewer's writers record (a number > 0): in the animation's ``extras``
    (a motion written into a character's file), else in ``scenes[0].extras`` (a file of its own)."""
    places = [src.items("animations")[animation]]
    scenes = src.doc.get("scenes")
    if isinstance(scenes, list) and scenes:
        places.append(scenes[0])
    for place in places:
        extras = place.get("extras") if isinstance(place, dict) else None
        if isinstance(extras, dict):
            ft = extras.get("frame_time_s")
            if isinstance(ft, (int, float)) and not isinstance(ft, bool) and math.isfinite(ft) and ft > 0:
                return float(ft)
    return None


def _slerp(q0: NDArray[np.float64], q1: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)  # the shorter way
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    near = sin < 1e-9
    safe = np.where(near, 1.0, sin)
    a = np.where(near, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    b = np.where(near, u, np.sin(u * theta) / safe)
    return a * q0 + b * q1


def sample(channel: _Channel, at: NDArray[np.float64]) -> NDArray[np.float64]:
    """The channel's values at times ``at``, ``(len(at), width)``: held before the first key and after the last."""
    t, v = channel.times, channel.values
    n = t.shape[0]
    if channel.interpolation == "CUBICSPLINE":
        v_in, v_mid, v_out = v[0::3], v[1::3], v[2::3]
    else:
        v_mid = v
    if n == 1:
        out = np.repeat(v_mid[:1], len(at), axis=0)
    else:
        k = np.clip(np.searchsorted(t, at, side="right") - 1, 0, n - 2)  # the key at or before
        t0, t1 = t[k], t[k + 1]
        dt = t1 - t0
        u = np.clip(np.where(dt > 0, (at - t0) / np.where(dt > 0, dt, 1.0), 0.0), 0.0, 1.0)[:, None]
        if channel.interpolation == "STEP":
            out = np.where(u >= 1.0, v_mid[k + 1], v_mid[k])
        elif channel.interpolation == "LINEAR":
            if channel.path == "rotation":
                out = _slerp(v_mid[k], v_mid[k + 1], u)
            else:
                out = (1.0 - u) * v_mid[k] + u * v_mid[k + 1]
        else:
            u2, u3 = u * u, u * u * u
            d = dt[:, None]
            out = (
                (2 * u3 - 3 * u2 + 1) * v_mid[k]
                + (u3 - 2 * u2 + u) * d * v_out[k]
                + (-2 * u3 + 3 * u2) * v_mid[k + 1]
                + (u3 - u2) * d * v_in[k + 1]
            )
    if channel.path == "rotation":
        norm = np.linalg.norm(out, axis=-1, keepdims=True)
        out = out / np.where(norm > 0, norm, 1.0)
    return out


# -- VRM ------------------------------------------------------------------------------------------------------


def _humanoid(src: Source, bone_of_node: Mapping[int, str]) -> tuple[dict[str, str], str | None]:
    ext = src.doc.get("extensions")
    if not isinstance(ext, dict):
        return {}, None
    out: dict[str, str] = {}
    if "VRMC_vrm" in ext:
        where = "/extensions/VRMC_vrm/humanoid/humanBones"
        vrm = src.obj(ext["VRMC_vrm"], "/extensions/VRMC_vrm")
        bones = src.obj(src.obj(vrm.get("humanoid"), "/extensions/VRMC_vrm/humanoid").get("humanBones"), where)
        for role, raw in bones.items():
            entry = src.obj(raw, pointer(*where[1:].split("/"), role))
            node = src.index(entry.get("node"), pointer(*where[1:].split("/"), role, "node"), "nodes")
            if node in bone_of_node:
                out[role] = bone_of_node[node]
        return out, "1.0"
    if "VRM" in ext:
        where = "/extensions/VRM/humanoid/humanBones"
        vrm = src.obj(ext["VRM"], "/extensions/VRM")
        bones_list = src.array(src.obj(vrm.get("humanoid"), "/extensions/VRM/humanoid").get("humanBones"), where)
        for k, raw in enumerate(bones_list):
            entry = src.obj(raw, f"{where}/{k}")
            role = src.string(entry.get("bone"), f"{where}/{k}/bone")
            node = src.index(entry.get("node"), f"{where}/{k}/node", "nodes")
            if node in bone_of_node:
                out[role] = bone_of_node[node]
        return out, "0.x"
    return {}, None


# -- the reader -------------------------------------------------------------------------------------------------


def _choose(src: Source, animation: int | str | None) -> int | None:
    anims = src.items("animations")
    if not anims:
        if animation is not None:
            raise IKViewerError(f"{src.path}: has no animation (asked for {animation!r})")
        return None
    if animation is None:
        return 0
    names = [a.get("name") if isinstance(a, dict) else None for a in anims]
    if isinstance(animation, str):
        if animation in names:
            return names.index(animation)
        if not animation.strip().lstrip("-").isdigit():
            listed = ", ".join(f"{k}: {n!r}" if n else f"{k}" for k, n in enumerate(names))
            raise IKViewerError(f"{src.path}: no animation named {animation!r}; it has {listed}")
        animation = int(animation)
    if not 0 <= animation < len(anims):
        raise IKViewerError(f"{src.path}: no animation {animation}; it has {len(anims)} (0..{len(anims) - 1})")
    return int(animation)


def load_gltf(
    path: PathLike, animation: int | str | None = None, fps: float | None = None, *, meshes: bool = False
) -> tuple[Skeleton, Motion | None, GltfInfo]:
    """Read a glTF 2.0 (``.glb``, ``.gltf``) or VRM (``.vrm``) character: its skeleton, one animation, and more.

    See :mod:`ik_viewer.formats.gltf._read` for how joints become bones and keys become frames.

    Args:
        path: The file. A ``.gltf``'s buffers are read from beside it (or its data URIs).
        animation: Which animation: its index, or its name (a string of digits that names
            none is an index); None: the first. A file without animations gives no motion.
        fps: The rate to sample an animation whose keys lie on no one grid (None: 120).
        meshes: Also read the meshes' triangles, attributes and base colours (``info.meshes``).

    Returns:
        ``(skeleton, motion or None, info)``; the motion's frames are numbered 1 to N and its
        ``frame_time`` is the rate's. Lengths are the file's metres.

    Raises:
        ParseError: A malformed file (``FILE:/json/pointer: message``), a required extension it
            cannot read, a URI outside the file's folder.
        IKViewerError: A file that cannot be read, or an animation it does not have.
    """
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise IKViewerError(f"fps must be a finite number > 0, got {fps!r}")
    src = open_gltf(str(path))
    with np.errstate(all="ignore"):  # numbers out of range are checked, and said once, as a ParseError
        try:
            return _load(src, path, animation, fps, meshes)
        except np.linalg.LinAlgError:
            raise src.fail("/nodes", "the nodes' transforms are not finite numbers") from None


@dataclass(frozen=True)
class _Bones:
    """Which nodes are bones: the bone nodes (parents first), each one's parent bone node (-1: the root),
    whether a ``root`` bone at the origin is added above several tops (its name), and the bones' names."""

    skins: list[tuple[str, list[int], NDArray[np.float64]]]
    nodes: list[int]
    above: dict[int, int]
    root_name: str  # "" when none is added
    names: dict[int, str]


def _bones(src: Source, tree: _Tree) -> _Bones:
    skins = _skins(src)
    joints = {j for _, js, _ in skins for j in js} if skins else set(_scene_nodes(src, tree))
    if not joints:
        raise src.fail("/nodes", "the file has no skin and no nodes in its scene: no skeleton to read")
    nodes, above, add_root = _bone_nodes(tree, joints)
    taken: dict[str, int] = {}
    names = {i: unique_name(tree.names[i] or f"Node_{i}", taken) for i in nodes}
    root_name = unique_name("root", taken) if add_root else ""  # the nodes keep their names
    return _Bones(skins, nodes, above, root_name, names)


def _load(
    src: Source, path: PathLike, animation: int | str | None, fps: float | None, meshes: bool
) -> tuple[Skeleton, Motion | None, GltfInfo]:
    tree = _tree(src)
    table = _bones(src, tree)
    skins, nodes, above, names, root_name = table.skins, table.nodes, table.above, table.names, table.root_name
    add_root = bool(root_name)
    chosen = _choose(src, animation)
    channels = _channels(src, chosen, tree) if chosen is not None else []

    # The joints' rest world matrices.
    order = closed_upwards(tree, nodes)
    needed = set(order)
    rest_world = _world(tree, tree.local, order)
    if not np.isfinite(rest_world[order]).all():
        raise src.fail("/nodes", "the nodes' rest transforms are not finite numbers (too large?)")
    B = len(nodes) + add_root
    # Per bone (the added root first): its node (-1), its parent bone (-1), rest frame C and position.
    bone_node = ([-1] if add_root else []) + nodes
    row = {n: k for k, n in enumerate(bone_node) if n >= 0}
    parent_row = [-1] * B
    for k, n in enumerate(bone_node):
        if n >= 0:
            parent_row[k] = row[above[n]] if above[n] >= 0 else (0 if add_root else -1)
    W_rest = np.array([rest_world[n] if n >= 0 else np.eye(4) for n in bone_node])
    C = _rotation_part(W_rest[:, :3, :3])
    P_rest = W_rest[:, :3, 3]

    # The motion's frames: world matrices of the needed nodes at each time, in chunks.
    if chosen is not None:
        n_dofs_guess = 6 * B + 3
        times, frame_time, rate = _frame_times(src, channels, fps, n_dofs_guess, pointer("animations", chosen), chosen)
    else:
        times, frame_time, rate = np.zeros(1), None, None
    F = len(times)
    if F * (6 * B + 3) > MAX_VALUES:
        raise src.fail(pointer("animations", chosen or 0), f"{F} frames of {B} bones, too many to read")
    G = np.empty((F, B, 3, 3))
    P = np.empty((F, B, 3))
    by_node: dict[int, list[_Channel]] = {}
    for ch in channels:
        if ch.node in needed:
            by_node.setdefault(ch.node, []).append(ch)
    C_T = np.swapaxes(C, -1, -2)
    for lo in range(0, F, _CHUNK):
        at = times[lo : lo + _CHUNK]
        local = np.broadcast_to(tree.local, (len(at),) + tree.local.shape).copy()
        for node, chs in by_node.items():
            rest = tree.trs[node]
            assert rest is not None
            parts = {"translation": rest[0], "rotation": rest[1], "scale": rest[2]}
            for ch in chs:
                parts[ch.path] = sample(ch, at)
            local[:, node] = _trs(
                np.broadcast_to(parts["translation"], (len(at), 3)),
                np.broadcast_to(parts["rotation"], (len(at), 4)),
                np.broadcast_to(parts["scale"], (len(at), 3)),
            )
        world = _world(tree, local, order) if by_node else np.broadcast_to(rest_world, local.shape)
        Wb = np.stack([world[:, n] if n >= 0 else np.broadcast_to(np.eye(4), (len(at), 4, 4)) for n in bone_node], 1)
        if not np.isfinite(Wb).all():
            raise src.fail(pointer("animations", chosen or 0), "the animated transforms are not finite numbers")
        G[lo : lo + len(at)] = _rotation_part(Wb[..., :3, :3]) @ C_T  # the turn from the rest frame
        P[lo : lo + len(at)] = Wb[..., :3, 3]

    # The joint tree (BVH's, with world-aligned offsets), its skeleton, then each joint's own axes.
    height_guess = float(np.ptp(P_rest, axis=0).max()) if B > 1 else 1.0
    G_parent = np.stack([G[:, p] if p >= 0 else np.broadcast_to(np.eye(3), (F, 3, 3)) for p in parent_row], 1)
    P_parent = np.stack([P[:, p] if p >= 0 else np.zeros((F, 3)) for p in parent_row], 1)
    offset = np.array([P_rest[k] - (P_rest[p] if p >= 0 else 0.0) for k, p in enumerate(parent_row)])
    # tx ty tz: the move of each joint from where its parent's rotation alone puts it, in its rest frame.
    move_world = np.einsum("fbji,fbj->fbi", G_parent, P - P_parent) - offset  # in the parent's rest-aligned frame
    move = np.einsum("bji,fbj->fbi", C, move_world)
    M = np.swapaxes(C, -1, -2) @ np.swapaxes(G_parent, -1, -2) @ G @ C
    moves = [parent_row[k] < 0 or bool(np.abs(move[:, k]).max() > STILL * max(height_guess, 1e-300)) for k in range(B)]
    joint_of: list[Joint] = []
    for k in range(B):
        name = root_name if bone_node[k] < 0 else names[bone_node[k]]
        channels_k = (POSITION_CHANNELS if moves[k] else ()) + ROTATION_CHANNELS
        x, y, z = (float(v) for v in offset[k])
        joint_of.append(Joint(name, (x, y, z), channels_k, []))  # no line: a JSON file has none
    for k in range(B):
        if parent_row[k] >= 0:
            joint_of[parent_row[k]].children.append(joint_of[k])
    skel, pose_of_channel = skeleton_from_joint(joint_of[0], name=_scene_name(src), path=str(path))
    bone_of_name = {b.name: b for b in skel.bones}
    bones = list(skel.bones)
    for k in range(B):
        b = bone_of_name[joint_of[k].name]
        axis = C[k].copy()
        axis.flags.writeable = False
        bones[b.index] = replace(b, C_world_axis=axis)
    skel = replace(skel, bones=tuple(bones), length_unit=None, angle_unit="deg")

    # Channel values in the tree's order (Joint.walk), then into the pose layout.
    walk = joint_of[0].walk()
    k_of = {id(j): k for k, j in enumerate(joint_of)}
    columns = []
    angles = euler_angles(M, "ZYX")  # (F, B, 3): Rz·Ry·Rx
    for j in walk:
        k = k_of[id(j)]
        if moves[k]:
            columns.append(move[:, k] if parent_row[k] >= 0 else P[:, k] - P_rest[k])
        columns.append(angles[:, k])
    values = np.concatenate(columns, axis=1)
    pose = np.empty_like(values)
    pose[:, pose_of_channel] = values
    motion = None
    if chosen is not None:
        motion = Motion(pose, np.arange(1, F + 1), frame_time=frame_time)

    bone_nodes = {names[n]: n for n in nodes}
    bone_of_node = {n: names[n] for n in nodes}
    gskins = tuple(
        GltfSkin(name, tuple(bone_of_node[j] for j in js), tuple(js), _frozen(ibm)) for name, js, ibm in skins
    )
    humanoid, vrm = _humanoid(src, bone_of_node)
    prims: tuple[GltfPrimitive, ...] = ()
    images: tuple[GltfImage, ...] = ()
    textures: tuple[int | None, ...] = ()
    all_world = np.zeros((0, 4, 4))
    if meshes:
        all_world = _world(tree, tree.local, tree.order)
        prims = read_primitives(src, _scene_nodes(src, tree), [len(js) for _, js, _ in skins], all_world)
        images, textures = read_images(src)
    anims = src.items("animations")
    info = GltfInfo(
        path=str(path),
        animations=tuple(str(a.get("name") or "") if isinstance(a, dict) else "" for a in anims),
        animation=chosen,
        frame_time=frame_time,
        rate=rate,
        skins=gskins,
        bone_nodes=bone_nodes,
        humanoid=humanoid,
        vrm=vrm,
        meshes=prims,
        files=tuple(str(f) for f in src.files),
        images=images,
        textures=textures,
        node_parents=tuple(tree.parent) if meshes else (),
        node_rest_world=_frozen(all_world),
    )
    if not np.isfinite(pose).all() or not math.isfinite(rest_height(skel)):
        raise src.fail("/nodes", "the joints' positions are not finite numbers")
    return skel, motion, info


def _frozen(a: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.array(a, dtype=np.float64)
    out.flags.writeable = False
    return out


def _scene_name(src: Source) -> str:
    scenes = src.doc.get("scenes")
    if isinstance(scenes, list) and scenes and isinstance(scenes[0], dict) and isinstance(scenes[0].get("name"), str):
        return str(scenes[0]["name"])
    return ""
