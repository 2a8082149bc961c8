"""The drawable meshes of a glTF file, as arrays for skinning and drawing (core: numpy only).

:func:`read_primitives` reads every mesh primitive of the scene's nodes that draws
triangles (``TRIANGLES``, strips and fans made lists; points and lines left out):
positions, normals, the first texture coordinates, every ``JOINTS_n``/``WEIGHTS_n`` set
side by side, the triangles, and the material's base colour (and base-colour texture).
Integer and normalized attributes (``KHR_mesh_quantization``) come out as float64
values as the accessors decode them. A joint index past its skin's joints, or a
triangle index past the vertices, is a :class:`~ik_viewer.errors.ParseError` at its
JSON Pointer. A primitive compressed with ``KHR_draco_mesh_compression`` is refused by
name (the file requires the extension, or its accessors have no data).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._accessors import buffer_view, read_accessor
from ._source import Source, pointer

_TRIANGLES, _STRIP, _FAN = 4, 5, 6


@dataclass(frozen=True, eq=False)
class GltfPrimitive:
    """One triangle primitive of a mesh node.

    Attributes:
        node: The node that draws it.
        mesh: The mesh's index; ``name`` its name ("" unnamed).
        skin: The node's skin (an index into :attr:`GltfInfo.skins`), or None.
        positions: ``(n, 3)`` in the mesh's space (a skinned mesh: the bind space the
            inverse bind matrices map from; else the node's local space).
        normals: ``(n, 3)`` or None.
        texcoords: ``(n, 2)`` ``TEXCOORD_0`` or None.
        joints: ``(n, 4k)`` indices into the skin's joints (every ``JOINTS_n`` set), or None.
        weights: ``(n, 4k)`` their weights, or None.
        triangles: ``(m, 3)`` vertex indices.
        material: The material's index, or None.
        base_colour: ``(4,)`` linear RGBA ``baseColorFactor``.
        base_colour_texture: The base-colour texture's index, or None.
        node_rest_world: ``(4, 4)`` the node's world matrix at rest (where an unskinned mesh is drawn).
        alpha_mode: The material's ``alphaMode``: ``"OPAQUE"``, ``"MASK"`` or ``"BLEND"``.
        alpha_cutoff: Its ``alphaCutoff`` (``MASK``: a fragment below it is not drawn).
        double_sided: Its ``doubleSided`` (else only the front faces show).
    """

    node: int
    mesh: int
    name: str
    skin: int | None
    positions: NDArray[np.float64]
    normals: NDArray[np.float64] | None
    texcoords: NDArray[np.float64] | None
    joints: NDArray[np.int64] | None
    weights: NDArray[np.float64] | None
    triangles: NDArray[np.int64]
    material: int | None
    base_colour: NDArray[np.float64]
    base_colour_texture: int | None
    node_rest_world: NDArray[np.float64]
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False


@dataclass(frozen=True, eq=False)
class GltfImage:
    """One image of the file, undecoded (:func:`ik_viewer.formats.images.decode_image` decodes it).

    Attributes:
        name: The image's name, else its URI, else ``image <index>``.
        mime: Its ``mimeType`` ("" when not given).
        data: Its bytes (from a buffer view, a data URI or the file beside it).
    """

    name: str
    mime: str
    data: bytes


MAX_IMAGE_BYTES = 256 * 1024 * 1024
"""The largest image file read beside a ``.gltf``."""


def read_images(src: Source) -> tuple[tuple[GltfImage, ...], tuple[int | None, ...]]:
    """Every image's bytes, and each texture's image (its ``source``, or an ``EXT_texture_webp`` source)."""
    images = []
    for k, raw in enumerate(src.items("images")):
        where = pointer("images", k)
        image = src.obj(raw, where)
        uri = image.get("uri")
        label = image.get("name") if isinstance(image.get("name"), str) else uri if isinstance(uri, str) else None
        if image.get("bufferView") is not None:
            v = src.index(image["bufferView"], f"{where}/bufferView", "bufferViews")
            data, start, length, _ = buffer_view(src, v, where)
            payload = data[start : start + length]
        elif uri is not None:
            payload = src.uri_bytes(src.string(uri, f"{where}/uri"), f"{where}/uri", MAX_IMAGE_BYTES)
        else:
            raise src.fail(where, "an image with neither uri nor bufferView")
        mime = image.get("mimeType")
        images.append(GltfImage(str(label or f"image {k}"), mime if isinstance(mime, str) else "", bytes(payload)))
    sources: list[int | None] = []
    for k, raw in enumerate(src.items("textures")):
        where = pointer("textures", k)
        texture = src.obj(raw, where)
        ext = texture.get("extensions")
        source = texture.get("source")
        if isinstance(ext, dict) and isinstance(ext.get("EXT_texture_webp"), dict):
            source = ext["EXT_texture_webp"].get("source", source)
            where = f"{where}/extensions/EXT_texture_webp"
        sources.append(None if source is None else src.index(source, f"{where}/source", "images"))
    return tuple(images), tuple(sources)


def _attribute(src: Source, attributes: dict, key: str, where: str, count: int | None, width: int) -> NDArray | None:
    if key not in attributes:
        return None
    a = src.index(attributes[key], f"{where}/attributes/{key}", "accessors")
    values = read_accessor(src, a)
    if values.shape[1] != width or (count is not None and values.shape[0] != count):
        raise src.fail(
            f"{where}/attributes/{key}",
            f"expected {count if count is not None else 'n'} x {width} values, "
            f"got {values.shape[0]} x {values.shape[1]}",
        )
    return values


def _triangles(indices: NDArray[np.int64], mode: int) -> NDArray[np.int64]:
    if mode == _TRIANGLES:
        return indices[: len(indices) // 3 * 3].reshape(-1, 3)
    n = len(indices) - 2
    if n <= 0:
        return np.zeros((0, 3), dtype=np.int64)
    k = np.arange(n)
    if mode == _STRIP:  # every other triangle turned, so all face one way
        even = k % 2 == 0
        a = indices[k]
        b = np.where(even, indices[k + 1], indices[k + 2])
        c = np.where(even, indices[k + 2], indices[k + 1])
        return np.stack([a, b, c], axis=1)
    return np.stack([np.full(n, indices[0]), indices[k + 1], indices[k + 2]], axis=1)  # a fan


def read_primitives(
    src: Source, nodes: list[int], skin_sizes: list[int], rest_world: NDArray[np.float64]
) -> tuple[GltfPrimitive, ...]:
    """Every triangle primitive of the mesh nodes among ``nodes`` (in that order).

    Args:
        src: The file.
        nodes: The nodes to look at (the scene's, parents first).
        skin_sizes: The number of joints of each skin (for the joint indices' bound).
        rest_world: ``(n_nodes, 4, 4)`` every node's world matrix at rest.
    """
    out: list[GltfPrimitive] = []
    meshes = src.items("meshes")
    materials = src.items("materials")
    for n in nodes:
        node = src.obj(src.items("nodes")[n], pointer("nodes", n))
        if node.get("mesh") is None:
            continue
        m = src.index(node["mesh"], pointer("nodes", n, "mesh"), "meshes")
        skin = src.index(node["skin"], pointer("nodes", n, "skin"), "skins") if node.get("skin") is not None else None
        mesh = src.obj(meshes[m], pointer("meshes", m))
        name = str(mesh["name"]) if isinstance(mesh.get("name"), str) else ""
        for p, raw in enumerate(src.array(mesh.get("primitives"), pointer("meshes", m, "primitives"), min_items=1)):
            where = pointer("meshes", m, "primitives", p)
            prim = src.obj(raw, where)
            mode = src.integer(prim.get("mode", _TRIANGLES), f"{where}/mode", high=6)
            if mode not in (_TRIANGLES, _STRIP, _FAN):
                continue  # points and lines: nothing to shade
            ext = prim.get("extensions")
            if isinstance(ext, dict) and "KHR_draco_mesh_compression" in ext:
                position = src.obj(prim.get("attributes"), f"{where}/attributes").get("POSITION")
                accessors = src.items("accessors")
                if not (isinstance(position, int) and 0 <= position < len(accessors)) or (
                    isinstance(accessors[position], dict) and accessors[position].get("bufferView") is None
                ):
                    raise src.fail(
                        f"{where}/extensions/KHR_draco_mesh_compression",
                        "the primitive is compressed with KHR_draco_mesh_compression, which ik-viewer cannot decode",
                    )
            attributes = src.obj(prim.get("attributes"), f"{where}/attributes")
            if "POSITION" not in attributes:
                raise src.fail(f"{where}/attributes", "a primitive without POSITION")
            positions = _attribute(src, attributes, "POSITION", where, None, 3)
            assert positions is not None
            count = positions.shape[0]
            normals = _attribute(src, attributes, "NORMAL", where, count, 3)
            texcoords = _attribute(src, attributes, "TEXCOORD_0", where, count, 2)
            sets = []
            k = 0
            while f"JOINTS_{k}" in attributes:
                j = _attribute(src, attributes, f"JOINTS_{k}", where, count, 4)
                w = _attribute(src, attributes, f"WEIGHTS_{k}", where, count, 4)
                if w is None:
                    raise src.fail(f"{where}/attributes", f"JOINTS_{k} without WEIGHTS_{k}")
                assert j is not None
                sets.append((j, w, k))
                k += 1
            joints = weights = None
            if sets:
                joints = np.concatenate([j for j, _, _ in sets], axis=1).astype(np.int64)
                weights = np.concatenate([w for _, w, _ in sets], axis=1)
                if skin is not None and (joints >= skin_sizes[skin]).any() | (joints < 0).any():
                    raise src.fail(
                        f"{where}/attributes/JOINTS_0",
                        f"a joint index past the skin's {skin_sizes[skin]} joints (skin {skin})",
                    )
            if prim.get("indices") is not None:
                a = src.index(prim["indices"], f"{where}/indices", "accessors")
                raw_indices = read_accessor(src, a)
                if raw_indices.shape[1] != 1:
                    raise src.fail(f"{where}/indices", "indices must be a SCALAR accessor")
                indices = raw_indices[:, 0].astype(np.int64)
                if indices.size and (indices.max() >= count or indices.min() < 0):
                    raise src.fail(f"{where}/indices", f"an index past the primitive's {count} vertices")
            else:
                indices = np.arange(count, dtype=np.int64)
            material = None
            colour = np.ones(4)
            texture = None
            alpha_mode, alpha_cutoff, double_sided = "OPAQUE", 0.5, False
            if prim.get("material") is not None:
                material = src.index(prim["material"], f"{where}/material", "materials")
                mat = src.obj(materials[material], pointer("materials", material))
                alpha_mode = str(mat.get("alphaMode", "OPAQUE"))
                if alpha_mode not in ("OPAQUE", "MASK", "BLEND"):
                    raise src.fail(pointer("materials", material, "alphaMode"), f"unknown alphaMode {alpha_mode!r}")
                alpha_cutoff = src.number(mat.get("alphaCutoff", 0.5), pointer("materials", material, "alphaCutoff"))
                double_sided = mat.get("doubleSided") is True
                pbr = mat.get("pbrMetallicRoughness")
                if isinstance(pbr, dict):
                    mw = pointer("materials", material, "pbrMetallicRoughness")
                    if "baseColorFactor" in pbr:
                        colour = np.array(src.numbers(pbr["baseColorFactor"], f"{mw}/baseColorFactor", 4))
                    tex = pbr.get("baseColorTexture")
                    if isinstance(tex, dict) and tex.get("index") is not None:
                        texture = src.index(tex["index"], f"{mw}/baseColorTexture/index", "textures")
            out.append(
                GltfPrimitive(
                    node=n,
                    mesh=m,
                    name=name,
                    skin=skin,
                    positions=positions,
                    normals=normals,
                    texcoords=texcoords,
                    joints=joints,
                    weights=weights,
                    triangles=_triangles(indices, mode),
                    material=material,
                    base_colour=colour,
                    base_colour_texture=texture,
                    node_rest_world=rest_world[n].copy(),
                    alpha_mode=alpha_mode,
                    alpha_cutoff=alpha_cutoff,
                    double_sided=double_sided,
                )
            )
    return tuple(out)
