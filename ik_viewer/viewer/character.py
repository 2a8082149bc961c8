"""A glTF character's meshes as the viewer draws and picks them: GL-free, numpy only.

:func:`character_of` turns what ``load_gltf(..., meshes=True)`` read into a :class:`Character`
once per file (textures: :func:`decode_texture`; PNG by the core, JPEG and WebP by Pillow when installed):
each primitive's vertex rows for the GPU (position, normal, texture coordinates,
up to :data:`MAX_INFLUENCES` joints and weights), its material, the decoded base-colour
textures, and the binding to the skeleton (:func:`~ik_viewer.formats.gltf.bind_meshes`).
:func:`pose_character` gives, for a pose, what the vertex shader needs (every skin's joint
matrices, one array, and each unskinned primitive's matrix) in display metres, and bounding
spheres of the posed mesh (what the partial redraw damages, found without skinning a vertex).
The skinning itself is the core's, written once (:mod:`ik_viewer.formats.gltf._skinning`):
the vertex shader computes it, and :func:`posed_vertices` computes it on the CPU (picking, tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.formats import gltf
from ik_viewer.formats.gltf import GltfInfo, GltfPrimitive, MeshBinding
from ik_viewer.formats.images import ImageError, decode_png, image_kind
from ik_viewer.model.fk import BoneFrames
from ik_viewer.model.skeleton import Skeleton

MAX_INFLUENCES = 8
"""Joints per vertex the vertex shader blends (``JOINTS_0`` and ``JOINTS_1``); a vertex with more keeps its
heaviest eight, their weights divided by their sum."""
MAX_JOINTS = 256
"""The most joints a skin may have to be skinned in the vertex shader (its matrices fill a uniform block, 16 KB);
a primitive of a larger skin is drawn at rest, with a warning."""
VERTEX_FLOATS = 8 + 2 * MAX_INFLUENCES
"""Floats per vertex row: position 3, normal 3, texture coordinates 2, joints, weights."""


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One primitive as the GPU gets it.

    Attributes:
        primitive: The core's primitive (bind-space positions, weights for picking).
        vertices: ``(n, VERTEX_FLOATS)`` float32 rows (joints as floats: each skin's own indices).
        triangles: ``(m, 3)`` uint32.
        joint_base: Where the primitive's skin's joints start in :attr:`CharacterPose.joints` (-1 unskinned).
        colour: ``(4,)`` the material's base colour (linear RGBA).
        texture: An index into :attr:`Character.textures`, or -1.
        alpha_mode, alpha_cutoff, double_sided: The material's.
        influences: The joints per vertex its draw blends: 4, or :data:`MAX_INFLUENCES` when a vertex
            weighs on a fifth (``JOINTS_1`` with a weight; its columns are zeros otherwise).
    """

    primitive: GltfPrimitive
    vertices: NDArray[np.float32]
    triangles: NDArray[np.uint32]
    joint_base: int
    colour: NDArray[np.float64]
    texture: int
    alpha_mode: str
    alpha_cutoff: float
    double_sided: bool
    influences: int = MAX_INFLUENCES


@dataclass(frozen=True, eq=False)
class Character:
    """A character's meshes, built once per file (:func:`character_of`).

    Attributes:
        skeleton: The skeleton they are bound to.
        binding: The core's binding of the meshes to it.
        parts: One per drawable primitive, in the file's order.
        textures: ``(h, w, 4)`` uint8 RGBA images, first row at the top (glTF's texture coordinates' origin).
        joint_count: Every skin's joints together (the rows of :attr:`CharacterPose.joints`).
        spheres: ``(s, 5)`` bounding spheres: the row in :attr:`CharacterPose.matrices` that moves it,
            its centre in that matrix's space, its radius.
        warnings: What could not be shown as the file says (a texture not decoded, influences dropped).
    """

    skeleton: Skeleton
    binding: MeshBinding
    parts: tuple[MeshPart, ...]
    textures: tuple[NDArray[np.uint8], ...]
    joint_count: int
    spheres: NDArray[np.float64]
    warnings: tuple[str, ...] = ()

    @property
    def vertex_count(self) -> int:
        """Vertices of every part."""
        return sum(p.vertices.shape[0] for p in self.parts)

    @property
    def triangle_count(self) -> int:
        """Triangles of every part."""
        return sum(p.triangles.shape[0] for p in self.parts)


@dataclass(frozen=True, eq=False)
class CharacterPose:
    """What draws the character at one pose, display metres.

    Attributes:
        character: The character posed.
        joints: ``(joint_count, 4, 4)`` every skin's joint matrices (``W_joint · inverse_bind``), one after another.
        meshes: ``(n_parts, 4, 4)`` each part's matrix (an unskinned part is drawn by it; a skinned part's
            vertices without weights too).
        spheres: ``(s, 4)`` the posed mesh's bounding spheres: centre, radius.
    """

    character: Character
    joints: NDArray[np.float64]
    meshes: NDArray[np.float64]
    spheres: NDArray[np.float64]

    @property
    def matrices(self) -> NDArray[np.float64]:
        """``joints`` then ``meshes``: what :attr:`Character.spheres` index."""
        return np.concatenate([self.joints, self.meshes])


def decode_texture(data: bytes, name: str) -> NDArray[np.uint8]:
    """``(h, w, 4)`` RGBA pixels of a texture's image: a PNG by the core's decoder; a JPEG or WebP through
    Pillow, imported only then (the core imports numpy alone).

    Raises:
        ImageError: Not a PNG, JPEG or WebP; malformed; or a JPEG or WebP without Pillow installed.
    """
    kind = image_kind(data)
    if kind == "png":
        return decode_png(data, name)
    if kind not in ("jpeg", "webp"):
        raise ImageError(f"{name}: not a PNG, JPEG or WebP image")
    try:
        import io

        from PIL import Image  # optional: only JPEG and WebP textures need it
    except ImportError:
        raise ImageError(f"{name}: a {kind.upper()} image needs Pillow: pip install pillow") from None
    try:
        with Image.open(io.BytesIO(data)) as im:
            return np.asarray(im.convert("RGBA"), dtype=np.uint8).copy()
    except (OSError, ValueError, Image.DecompressionBombError) as e:
        raise ImageError(f"{name}: cannot decode the {kind.upper()} image: {e}") from None


def _influences(prim: GltfPrimitive) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """``(n, MAX_INFLUENCES)`` joints and weights (weights summing to 1), and whether some were dropped."""
    n = prim.positions.shape[0]
    joints = np.zeros((n, MAX_INFLUENCES))
    weights = np.zeros((n, MAX_INFLUENCES))
    w = gltf.blend_weights(prim)
    if w is None or prim.joints is None:
        return joints, weights, False
    dropped = False
    j = prim.joints
    if w.shape[1] > MAX_INFLUENCES:
        keep = np.argsort(-w, axis=1, kind="stable")[:, :MAX_INFLUENCES]
        dropped = bool(np.take_along_axis(w, np.argsort(-w, axis=1)[:, MAX_INFLUENCES:], axis=1).max() > 0)
        w = np.take_along_axis(w, keep, axis=1)
        j = np.take_along_axis(j, keep, axis=1)
        total = w.sum(axis=1, keepdims=True)
        w = np.divide(w, total, out=np.zeros_like(w), where=total > 0)
    joints[:, : j.shape[1]] = j
    weights[:, : w.shape[1]] = w
    return joints, weights, dropped


def _sphere(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """A sphere around ``points`` (their box's centre, the farthest point's distance)."""
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    return centre, float(np.linalg.norm(points - centre, axis=1).max())


def character_of(skeleton: Skeleton, info: GltfInfo | None) -> Character | None:
    """The character of a glTF file read with ``meshes=True``; None without meshes (or not a glTF file)."""
    if info is None or not info.meshes:
        return None
    binding = gltf.bind_meshes(skeleton, info)
    warned: list[str] = []
    images: dict[int, int] = {}
    textures: list[NDArray[np.uint8]] = []
    skin_base = np.concatenate([[0], np.cumsum([len(rows) for rows in binding.skins])]).astype(int)
    parts: list[MeshPart] = []
    spheres: list[list[float]] = []
    for k, prim in enumerate(info.meshes):
        texture = -1
        if prim.base_colour_texture is not None and prim.texcoords is not None:
            image = info.textures[prim.base_colour_texture] if prim.base_colour_texture < len(info.textures) else None
            if image is not None and image not in images:
                try:
                    textures.append(decode_texture(info.images[image].data, info.images[image].name))
                    images[image] = len(textures) - 1
                except IKViewerError as e:
                    warned.append(f"{info.path}: {e}; its base colour is used instead")
                    images[image] = -1
            texture = images.get(image, -1) if image is not None else -1
        joints, weights, dropped = _influences(prim)
        if dropped:
            warned.append(f"{info.path}: mesh {prim.mesh} has vertices of more than {MAX_INFLUENCES} joints; "
                          "the heaviest are drawn")  # fmt: skip
        normals = prim.normals if prim.normals is not None else gltf.vertex_normals(prim.positions, prim.triangles)
        uv = prim.texcoords if prim.texcoords is not None else np.zeros((prim.positions.shape[0], 2))
        rows = np.concatenate([prim.positions, normals, uv, joints, weights], axis=1).astype(np.float32)
        base = int(skin_base[prim.skin]) if prim.skin is not None else -1
        if prim.skin is not None and len(binding.skins[prim.skin]) > MAX_JOINTS:
            warned.append(f"{info.path}: skin {prim.skin} has {len(binding.skins[prim.skin])} joints, more than "
                          f"the {MAX_JOINTS} the viewer skins; mesh {prim.mesh} is drawn at rest")  # fmt: skip
            base = -1
        parts.append(
            MeshPart(
                primitive=prim,
                vertices=rows,
                triangles=prim.triangles.astype(np.uint32),
                joint_base=base,
                colour=np.asarray(prim.base_colour, dtype=np.float64),
                texture=texture,
                alpha_mode=prim.alpha_mode,
                alpha_cutoff=prim.alpha_cutoff,
                double_sided=prim.double_sided,
                influences=MAX_INFLUENCES if weights[:, 4:].any() else 4,
            )
        )
        used = np.unique(prim.triangles)
        if prim.skin is None or prim.joints is None:
            centre, radius = _sphere(prim.positions[used]) if used.size else (np.zeros(3), 0.0)
            spheres.append([int(skin_base[-1]) + k, *centre, radius])
            continue
        w = gltf.blend_weights(prim)
        assert w is not None
        for j in np.unique(prim.joints[used][w[used] > 0]):
            near = used[(prim.joints[used] == j).any(axis=1)]
            centre, radius = _sphere(prim.positions[near])
            spheres.append([base + int(j), *centre, radius])
    return Character(
        skeleton=skeleton,
        binding=binding,
        parts=tuple(parts),
        textures=tuple(textures),
        joint_count=int(skin_base[-1]),
        spheres=np.array(spheres, dtype=np.float64).reshape(-1, 5),
        warnings=tuple(warned),
    )


def pose_character(character: Character, frames: BoneFrames, scale: float) -> CharacterPose:
    """The joint and part matrices of one pose (``frames``: file units), and its bounding spheres, display metres."""
    nodes = gltf.node_matrices(character.binding, frames)
    to_display = np.diag([scale, scale, scale, 1.0])
    joints = to_display @ np.concatenate([*gltf.joint_matrices(character.binding, nodes), np.zeros((0, 4, 4))])
    meshes = to_display @ gltf.mesh_matrices(character.binding, nodes)
    M = np.concatenate([joints, meshes])[character.spheres[:, 0].astype(np.int64)]
    centres = np.einsum("nij,nj->ni", M[:, :3, :3], character.spheres[:, 1:4]) + M[:, :3, 3]
    stretch = np.linalg.norm(M[:, :3, :3], axis=1).max(axis=1)  # the longest column: at least the largest scale
    spheres = np.concatenate([centres, (character.spheres[:, 4] * stretch * np.sqrt(3.0))[:, None]], axis=1)
    return CharacterPose(character=character, joints=joints, meshes=meshes, spheres=spheres)


def posed_vertices(pose: CharacterPose, part: int) -> NDArray[np.float64]:
    """``(n, 3)`` one part's vertices at the pose, display metres: the vertex shader's skinning on the CPU."""
    character = pose.character
    p = character.parts[part]
    prim = p.primitive
    joints = None
    if p.joint_base >= 0 and prim.skin is not None:
        joints = pose.joints[p.joint_base : p.joint_base + len(character.binding.skins[prim.skin])]
    return gltf.skin_positions(prim, gltf.skin_matrices(prim, joints, pose.meshes[part]))
