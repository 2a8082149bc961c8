"""Reading a glTF 2.0 container: the JSON, its buffers, and checked access to its values (core: stdlib + numpy).

* :func:`open_gltf` reads a ``.glb`` (header, JSON chunk, BIN chunk), a ``.gltf``
  or a ``.vrm`` (a ``.glb``) into a :class:`Source`: the JSON document and, on
  demand, the bytes of each buffer: the ``.glb``'s BIN chunk, a ``data:`` URI, or
  a file beside the ``.gltf``. A URI that leaves the file's folder (``..``, an
  absolute path, another scheme, a symbolic link out) is refused: a file may read
  only beside itself.
* Every value is read through :class:`Source`'s checks (:meth:`Source.obj`,
  :meth:`Source.index`, ...), and every fault is one
  :class:`~ik_viewer.errors.ParseError` whose place is the JSON Pointer of the
  value (``FILE:/nodes/12/children/3: ...``).
* Bounded: the JSON is at most :data:`MAX_JSON_BYTES` and nested at most as deep
  as Python's parser allows (deeper is an error, not a crash); a buffer is read
  only when an accessor needs it, and no array is allocated before its bounds are
  checked against the bytes that hold it.
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from ik_viewer.errors import IKViewerError, ParseError

MAX_JSON_BYTES = 64 * 1024 * 1024
"""The largest JSON document read (a real character's is well under 1 MB)."""

GLB_MAGIC, GLB_JSON, GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942

#: Extensions a file may *require*: those that change nothing this reader reads or
#: that it reads (``KHR_mesh_quantization``: integer attributes, which the accessors decode).
SUPPORTED_REQUIRED = frozenset(
    {
        "KHR_mesh_quantization",
        "KHR_texture_transform",
        "KHR_materials_unlit",
        "KHR_materials_emissive_strength",
        "KHR_materials_ior",
        "KHR_materials_specular",
        "KHR_materials_transmission",
        "KHR_materials_volume",
        "KHR_materials_clearcoat",
        "KHR_materials_sheen",
        "KHR_materials_iridescence",
        "KHR_materials_anisotropy",
        "KHR_materials_dispersion",
        "KHR_materials_variants",
        "KHR_lights_punctual",
    }
)
#: Required extensions that change only what the skeleton and its animation never come from: a mesh's
#: geometry (Draco: :func:`~ik_viewer.formats.gltf._primitives.read_primitives` refuses such a primitive
#: by name) and a texture's image (never decoded here). A file that requires one still opens.
MESH_OR_IMAGE_ONLY = frozenset(
    {"KHR_draco_mesh_compression", "EXT_texture_webp", "KHR_texture_basisu", "EXT_texture_avif"}
)


def pointer(*parts: str | int) -> str:
    """The JSON Pointer of ``parts`` (RFC 6901: ``~`` and ``/`` escaped)."""
    return "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in parts)


@dataclass
class Source:
    """A glTF file being read: its JSON document and its buffers.

    Attributes:
        path: The file as given.
        doc: The JSON document (a dict).
        glb_bin: A ``.glb``'s BIN chunk, else None.
        files: Every file beside it that its buffers and images name (checked to be beside it).
    """

    path: str
    doc: dict[str, Any]
    glb_bin: bytes | None = None
    files: tuple[Path, ...] = ()
    _buffers: dict[int, bytes] = field(default_factory=dict, repr=False)

    def fail(self, where: str, message: str) -> ParseError:
        """The error at JSON Pointer ``where``."""
        return ParseError(self.path, 0, message, pointer=where)

    # -- checked values -------------------------------------------------------------------------------------

    def at(self, where: str) -> Any:
        """The value at a JSON Pointer that the caller has checked exists (for messages and re-reads)."""
        value: Any = self.doc
        for part in where.split("/")[1:]:
            key = part.replace("~1", "/").replace("~0", "~")
            value = value[int(key)] if isinstance(value, list) else value[key]
        return value

    def obj(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a JSON object, got {_kind(value)}")
        return value

    def array(self, value: Any, where: str, *, min_items: int = 0) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a JSON array, got {_kind(value)}")
        if len(value) < min_items:
            raise self.fail(where, f"expected at least {min_items} item{'s' if min_items != 1 else ''}")
        return value

    def items(self, key: str) -> list[Any]:
        """A top-level array (``nodes``, ``accessors``...), empty when absent."""
        return self.array(self.doc.get(key, []), pointer(key))

    def integer(self, value: Any, where: str, *, low: int = 0, high: int | None = None) -> int:
        """An integer in ``[low, high]`` (a JSON number with no fraction)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected an integer, got {_kind(value)}")
        if isinstance(value, float) and not (math.isfinite(value) and value == int(value)):
            raise self.fail(where, f"expected an integer, got {value!r}")
        n = int(value)
        if n < low or (high is not None and n > high):
            bounds = f"{low}..{high}" if high is not None else f">= {low}"
            raise self.fail(where, f"expected an integer {bounds}, got {n}")
        return n

    def index(self, value: Any, where: str, what: str) -> int:
        """An index into the top-level array ``what`` (``"nodes"``...)."""
        n = len(self.items(what))
        if n == 0:
            raise self.fail(where, f"refers to {what} {value!r}, and the file has no {what}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected an index into {what}, got {_kind(value)}")
        if not (isinstance(value, int) or (math.isfinite(value) and value == int(value))) or not 0 <= value < n:
            raise self.fail(where, f"{what} index {value!r} out of range (the file has {n} {what}: 0..{n - 1})")
        return int(value)

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {_kind(value)}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(where, f"expected a finite number, got {value!r}")
        return x

    def numbers(self, value: Any, where: str, count: int) -> list[float]:
        items = self.array(value, where)
        if len(items) != count:
            raise self.fail(where, f"expected {count} numbers, got {len(items)}")
        return [self.number(x, f"{where}/{k}") for k, x in enumerate(items)]

    def string(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise self.fail(where, f"expected a string, got {_kind(value)}")
        return value

    # -- buffers --------------------------------------------------------------------------------------------

    def buffer(self, index: int) -> bytes:
        """The bytes of ``buffers[index]`` (at least its ``byteLength``), read once."""
        if index in self._buffers:
            return self._buffers[index]
        where = pointer("buffers", index)
        b = self.obj(self.items("buffers")[index], where)
        length = self.integer(b.get("byteLength"), f"{where}/byteLength", low=1)
        uri = b.get("uri")
        if uri is None:
            if index != 0 or self.glb_bin is None:
                raise self.fail(where, "a buffer without a uri is the .glb's BIN chunk, and there is none")
            data = self.glb_bin
        else:
            data = self.uri_bytes(self.string(uri, f"{where}/uri"), f"{where}/uri", length)
        if len(data) < length:
            raise self.fail(where, f"byteLength is {length} but the buffer holds {len(data)} bytes (truncated?)")
        self._buffers[index] = data
        return data

    def uri_bytes(self, uri: str, where: str, length: int) -> bytes:
        """The bytes a URI names (a data URI, or a file beside this one), at most ``length`` of a file."""
        if uri.startswith("data:"):
            head, comma, payload = uri.partition(",")
            if not comma or not head.endswith(";base64"):
                raise self.fail(where, "a data URI must be base64 (data:...;base64,...)")
            try:
                return base64.b64decode(payload, validate=True)
            except (binascii.Error, ValueError):
                raise self.fail(where, "the data URI is not valid base64") from None
        target = self.beside(uri, where)
        try:
            with open(target, "rb") as f:  # never more than the file holds (a byteLength of 1e18: said below)
                return f.read(min(length, os.fstat(f.fileno()).st_size))
        except OSError as e:
            raise self.fail(where, f"cannot read {target}: {e.strerror or e}") from None

    def beside(self, uri: str, where: str) -> Path:
        """The file a relative ``uri`` names, refused unless it is in this file's folder (or below it)."""
        if ":" in uri.split("/")[0] or uri.startswith(("/", "\\")):
            raise self.fail(where, f"refusing URI {uri!r}: a glTF file may read only files beside itself")
        folder = Path(self.path).resolve().parent
        target = (folder / unquote(uri)).resolve()
        if not target.is_relative_to(folder):
            raise self.fail(where, f"refusing URI {uri!r}: it leaves the file's folder {folder}")
        return target


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return "an array"
    return "a string" if isinstance(value, str) else f"the number {value!r}"


def _parse_json(path: str, data: bytes) -> dict[str, Any]:
    if len(data) > MAX_JSON_BYTES:
        raise ParseError(path, 0, f"the JSON is {len(data)} bytes, more than the {MAX_JSON_BYTES} read", pointer="")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ParseError(path, 0, f"the JSON is not UTF-8 (byte {e.start})", pointer="") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise ParseError(path, e.lineno, f"not JSON: {e.msg} (column {e.colno})") from None
    except RecursionError:
        raise ParseError(path, 0, "the JSON is nested too deeply to read (a JSON bomb?)", pointer="") from None
    except ValueError as e:  # an integer of too many digits
        raise ParseError(path, 0, f"not JSON that can be read: {e}", pointer="") from None
    if not isinstance(doc, dict):
        raise ParseError(path, 0, "expected a JSON object at the top", pointer="")
    return doc


def _glb(path: str, data: bytes) -> tuple[dict[str, Any], bytes | None]:
    """The JSON and the BIN chunk of a ``.glb``'s bytes."""

    def bad(message: str) -> ParseError:
        return ParseError(path, 0, f"not a valid .glb: {message}", pointer="")

    if len(data) < 20:
        raise bad(f"{len(data)} bytes, shorter than the header and a chunk header (truncated?)")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        raise bad("it does not start with 'glTF'")
    if version != 2:
        raise bad(f"container version {version}; only glTF 2.0 is read")
    if length > len(data):
        raise bad(f"the header says {length} bytes and the file has {len(data)} (truncated?)")
    at, doc, binary = 12, None, None
    while at < length:
        if at + 8 > length:
            raise bad(f"a chunk header at byte {at} runs past the end (truncated?)")
        size, kind = struct.unpack_from("<II", data, at)
        if at + 8 + size > length:
            raise bad(f"a chunk at byte {at} of {size} bytes runs past the end at {length} (truncated?)")
        body = data[at + 8 : at + 8 + size]
        if doc is None:
            if kind != GLB_JSON:
                raise bad("the first chunk is not JSON")
            doc = _parse_json(path, body)
        elif kind == GLB_BIN and binary is None:
            binary = body
        at += 8 + size
    if doc is None:
        raise bad("no JSON chunk")
    return doc, binary


def open_gltf(path: str) -> Source:
    """Read a ``.glb``/``.vrm`` or ``.gltf`` file's JSON (and BIN chunk); buffers are read on demand.

    Raises:
        ParseError: Not a glTF 2.0 file, a truncated ``.glb``, or JSON that cannot be read.
        IKViewerError: A file that cannot be opened.
    """
    try:
        with open(path, "rb") as f:
            head = f.read(4)
            if head == b"glTF":
                data = head + f.read()
            else:
                data = head + f.read(MAX_JSON_BYTES + 1 - len(head))
    except OSError as e:
        raise IKViewerError(f"cannot read {path}: {e.strerror or e}") from None
    if data[:4] == b"glTF":
        doc, binary = _glb(str(path), data)
    else:
        doc, binary = _parse_json(str(path), data), None
    src = Source(str(path), doc, binary)
    asset = src.obj(doc.get("asset"), "/asset")
    version = src.string(asset.get("version"), "/asset/version")
    if version.split(".")[0] != "2":
        raise src.fail("/asset/version", f"glTF {version}; only glTF 2.x is read")
    required = src.array(doc.get("extensionsRequired", []), "/extensionsRequired")
    for k, name in enumerate(required):
        if src.string(name, f"/extensionsRequired/{k}") not in SUPPORTED_REQUIRED | MESH_OR_IMAGE_ONLY:
            raise src.fail(
                f"/extensionsRequired/{k}", f"the file requires the extension {name}, which ik-viewer cannot read"
            )
    files = []
    for kind in ("buffers", "images"):
        for k, item in enumerate(src.items(kind)):
            uri = src.obj(item, pointer(kind, k)).get("uri")
            if uri is not None and not src.string(uri, pointer(kind, k, "uri")).startswith("data:"):
                files.append(src.beside(uri, pointer(kind, k, "uri")))
    src.files = tuple(files)
    return src
