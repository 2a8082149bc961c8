"""glTF accessors decoded to numpy arrays, every bound checked first (core: numpy only).

:func:`read_accessor` gives an accessor's elements as ``(count, width)`` float64
(``width`` 1 for ``SCALAR``, 16 for ``MAT4`` in the file's column-major order):
any component type, ``byteOffset`` and ``byteStride``, the column padding of
small-component matrices, ``normalized`` integers scaled by the specification's
formulas (``KHR_mesh_quantization``'s attributes are such accessors), and sparse
accessors (their indices and values over the dense data, or over zeros). An
accessor whose elements do not fit in its buffer view, a view that does not fit
in its buffer, or a sparse index out of order or range is a
:class:`~ik_viewer.errors.ParseError` at the accessor's JSON Pointer, raised
before anything is allocated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._source import Source, pointer

COMPONENTS = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_COLUMNS = {"MAT2": 2, "MAT3": 3, "MAT4": 4}


def buffer_view(src: Source, index: int, where: str) -> tuple[bytes, int, int, int | None]:
    """A buffer view's buffer bytes, its start, its length and its stride (None: packed)."""
    view = src.obj(src.items("bufferViews")[index], pointer("bufferViews", index))
    vw = pointer("bufferViews", index)
    buffer = src.index(view.get("buffer"), f"{vw}/buffer", "buffers")
    offset = src.integer(view.get("byteOffset", 0), f"{vw}/byteOffset")
    length = src.integer(view.get("byteLength"), f"{vw}/byteLength", low=1)
    stride = view.get("byteStride")
    if stride is not None:
        stride = src.integer(stride, f"{vw}/byteStride", low=4, high=252)
    data = src.buffer(buffer)
    declared = src.integer(src.items("buffers")[buffer].get("byteLength"), pointer("buffers", buffer, "byteLength"))
    if offset + length > declared:
        raise src.fail(
            vw, f"bytes {offset}..{offset + length} run past the buffer's {declared} (referred to at {where})"
        )
    return data, offset, length, stride


def _elements(
    src: Source, where: str, view_index: int, byte_offset: int, count: int, dtype: np.dtype, kind: str
) -> NDArray[np.float64] | NDArray[np.int64]:
    """``(count, width)`` values of ``count`` elements of a view, as float64 (float) or int64 (integers)."""
    width = WIDTHS[kind]
    size = dtype.itemsize
    columns = _COLUMNS.get(kind, 1)
    rows = width // columns
    column_bytes = rows * size if kind not in _COLUMNS else -(-(rows * size) // 4) * 4
    element = column_bytes * columns
    data, start, length, stride = buffer_view(src, view_index, where)
    stride = stride or element
    if stride < element:
        raise src.fail(where, f"byteStride {stride} is less than the element's {element} bytes")
    if byte_offset % size:
        raise src.fail(f"{where}/byteOffset", f"{byte_offset} is not a multiple of the component size {size}")
    need = byte_offset + stride * (count - 1) + element
    if need > length:
        raise src.fail(
            where, f"{count} elements of {element} bytes (stride {stride}) need {need} bytes; the view has {length}"
        )
    raw = np.ndarray(
        shape=(count, columns, rows), dtype=dtype, buffer=data, offset=start + byte_offset,
        strides=(stride, column_bytes, size),
    )  # fmt: skip
    out = raw.reshape(count, width)
    return out.astype(np.float64) if dtype.kind == "f" else out.astype(np.int64)


def read_accessor(src: Source, index: int, *, normalize: bool = True) -> NDArray[np.float64]:
    """``accessors[index]`` as ``(count, width)`` float64 (see the module notes).

    Args:
        src: The file.
        index: The accessor (checked by the caller to be in range).
        normalize: Scale ``normalized`` integers to [0, 1] or [-1, 1] (else their raw values).
    """
    where = pointer("accessors", index)
    a = src.obj(src.items("accessors")[index], where)
    ctype = src.integer(a.get("componentType"), f"{where}/componentType")
    if ctype not in COMPONENTS:
        raise src.fail(
            f"{where}/componentType", f"unknown component type {ctype} (expected one of {sorted(COMPONENTS)})"
        )
    kind = src.string(a.get("type"), f"{where}/type")
    if kind not in WIDTHS:
        raise src.fail(f"{where}/type", f"unknown accessor type {kind!r} (expected one of {', '.join(WIDTHS)})")
    count = src.integer(a.get("count"), f"{where}/count", low=1)
    dtype = np.dtype(COMPONENTS[ctype])
    width = WIDTHS[kind]
    offset = src.integer(a.get("byteOffset", 0), f"{where}/byteOffset")
    if a.get("bufferView") is not None:
        view = src.index(a["bufferView"], f"{where}/bufferView", "bufferViews")
        values = _elements(src, where, view, offset, count, dtype, kind).astype(np.float64)
    else:
        if "sparse" not in a:
            raise src.fail(where, "an accessor with neither bufferView nor sparse")
        values = None
    if "sparse" in a:
        values = _sparse(src, a, where, count, dtype, kind, values)
    assert values is not None
    if normalize and a.get("normalized") and dtype.kind != "f":
        top = float(np.iinfo(dtype).max)
        values = values / top if dtype.kind == "u" else np.maximum(values / top, -1.0)
    if not np.isfinite(values).all():
        raise src.fail(where, "holds a value that is not finite (inf or nan)")
    return values.reshape(count, width)


def _sparse(
    src: Source,
    a: dict,
    where: str,
    count: int,
    dtype: np.dtype,
    kind: str,
    dense: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    sw = f"{where}/sparse"
    sparse = src.obj(a["sparse"], sw)
    n = src.integer(sparse.get("count"), f"{sw}/count", low=1, high=count)
    ind = src.obj(sparse.get("indices"), f"{sw}/indices")
    itype = src.integer(ind.get("componentType"), f"{sw}/indices/componentType")
    if itype not in (5121, 5123, 5125):
        raise src.fail(f"{sw}/indices/componentType", f"sparse indices must be unsigned integers, got {itype}")
    iview = src.index(ind.get("bufferView"), f"{sw}/indices/bufferView", "bufferViews")
    ioff = src.integer(ind.get("byteOffset", 0), f"{sw}/indices/byteOffset")
    indices = _elements(src, f"{sw}/indices", iview, ioff, n, np.dtype(COMPONENTS[itype]), "SCALAR")[:, 0].astype(
        np.int64
    )
    if (np.diff(indices) <= 0).any() or indices[-1] >= count:
        raise src.fail(f"{sw}/indices", f"sparse indices must increase strictly and stay below the count {count}")
    val = src.obj(sparse.get("values"), f"{sw}/values")
    vview = src.index(val.get("bufferView"), f"{sw}/values/bufferView", "bufferViews")
    voff = src.integer(val.get("byteOffset", 0), f"{sw}/values/byteOffset")
    values = _elements(src, f"{sw}/values", vview, voff, n, dtype, kind)
    out = np.zeros((count, WIDTHS[kind])) if dense is None else dense.copy()
    out[indices] = values
    return out
