"""Loading the ``.glsl`` programs: one file per program, stages chosen by defines.

A file holds every stage; ``#if defined VERTEX_SHADER`` and
``#if defined FRAGMENT_SHADER`` pick them. The loader moves the ``#version``
line first, adds the stage's define and a ``#line`` directive, so the driver's
line numbers are the file's, and a compile error names the file and the line.

A line ``#include "FILE"`` is replaced by the text of FILE (relative to the
including file's folder, so ``lit.glsl`` is ``shaders/lit.glsl``); included
files may include others, and have no ``#version`` line. The loader does this
before the GLSL preprocessor runs, so an ``#include`` inside an ``#if`` block is
read even when the block is left out. The loader keeps, for every line of the
expanded text, the file and line it came from, and rewrites the driver's line
numbers with it: an error in an included file names that file. (A ``#line N
SOURCE`` per file would not do: Mesa reports every error in source 0.)
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import moderngl

from ik_viewer.errors import IKViewerError
from ik_viewer.resources import shader_dir

PROGRAMS = ("impostor", "capsule", "sphere", "grid", "lines", "skinned")
STAGES = {"vertex_shader": "VERTEX_SHADER", "fragment_shader": "FRAGMENT_SHADER"}

Origin = list[tuple[str, int]]
"""For each line of an expanded source (index 0 is line 1): the file and line it came from."""

_VERSION = re.compile(r"^[ \t]*#version[ \t]+.*$", re.MULTILINE)  # not \s: that would eat blank lines
_INCLUDE_LINE = re.compile(r"^\s*#\s*include\b")
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*(?://.*)?$')
# Mesa: "0:12(5): error: ..."; NVIDIA/AMD: "ERROR: 0:12: ..." or "0(12) : error".
# One pattern, so a rewritten reference is never matched again.
_LINE_REF = re.compile(r"\b0(?::(?P<mesa>\d+)\((?P<column>\d+)\):?|:(?P<colon>\d+):|\((?P<paren>\d+)\))")


class ShaderError(IKViewerError):
    """A shader file that is missing or does not compile."""


def shader_path(name: str) -> Path:
    """Path of ``shaders/NAME.glsl`` (source checkout or installed wheel)."""
    return shader_dir() / f"{name}.glsl"


def _read(path: Path, where: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as e:
        raise ShaderError(f"{where}cannot read shader {path}: {e.strerror or e}") from None


def expand_includes(source: str, path: Path, _including: tuple[Path, ...] = ()) -> tuple[str, Origin]:
    """Replace every ``#include "FILE"`` line of ``source`` (the text of ``path``) by FILE's text.

    Returns:
        The expanded text, and for each of its lines the ``(file, line)`` it came from.
        Without includes the text is ``source`` unchanged.

    Raises:
        ShaderError: A malformed ``#include``, a missing file, a file that
            includes itself, or an included file with a ``#version`` line.
    """
    lines: list[str] = []
    origin: Origin = []
    for number, line in enumerate(source.split("\n"), 1):
        if not _INCLUDE_LINE.match(line):
            lines.append(line)
            origin.append((str(path), number))
            continue
        m = _INCLUDE.match(line)
        if m is None:
            raise ShaderError(f'{path}:{number}: expected #include "FILE"')
        included = path.parent / m.group(1)
        if included.resolve() in (p.resolve() for p in (*_including, path)):
            raise ShaderError(f"{path}:{number}: {m.group(1)} includes itself")
        text = _read(included, f"{path}:{number}: ")
        v = _VERSION.search(text)
        if v is not None:
            v_line = text.count("\n", 0, v.start()) + 1
            raise ShaderError(f"{included}:{v_line}: an included file has no #version line")
        if text.endswith("\n"):
            text = text[:-1]  # the #include line's own newline ends the last line
        sub_text, sub_origin = expand_includes(text, included, (*_including, path))
        lines.append(sub_text)
        origin.extend(sub_origin)
    return "\n".join(lines), origin


def _location(origin: Origin | None, line: int, path: str) -> str:
    """``FILE:LINE`` of line ``line`` of an expanded source."""
    if not origin or line < 1:
        return f"{path}:{line}"
    if line > len(origin):  # past the end (an unexpected end of file): count on from the last line
        file, last = origin[-1]
        return f"{file}:{last + line - len(origin)}"
    file, n = origin[line - 1]
    return f"{file}:{n}"


def stage_sources(
    source: str, path: str = "<shader>", origin: Origin | None = None, defines: Mapping[str, int] | None = None
) -> dict[str, str]:
    """Split one program file into ``{"vertex_shader": ..., "fragment_shader": ...}``.

    Stages whose define the file never tests are left out. ``origin`` (from
    :func:`expand_includes`) places error messages when ``source`` is expanded.
    ``defines`` are added to every stage (``#define NAME VALUE``, after the stage's own).
    """
    m = _VERSION.search(source)
    if m is None:
        raise ShaderError(f"{path}:1: no #version line")
    version = m.group(0).strip()
    version_line = source.count("\n", 0, m.start()) + 1
    body = source[: m.start()] + source[m.end() :]  # keep the line count
    extra = "".join(f"#define {name} {value}\n" for name, value in (defines or {}).items())
    out = {}
    for stage, define in STAGES.items():
        if f"defined {define}" not in source and f"defined({define})" not in source:
            continue
        out[stage] = f"{version}\n#define {define}\n{extra}#line 1\n{body}"
    if "vertex_shader" not in out:
        raise ShaderError(f"{_location(origin, version_line, path)}: no '#if defined VERTEX_SHADER' stage")
    return out


def _name_lines(log: str, path: str, origin: Origin | None = None) -> str:
    """The driver's log with each ``0:LINE`` reference as ``FILE:LINE:`` (``FILE:LINE:COLUMN:`` from Mesa)."""

    def name(m: re.Match[str]) -> str:
        line = int(m["mesa"] or m["colon"] or m["paren"])
        column = f"{m['column']}:" if m["column"] else ""
        return f"{_location(origin, line, path)}:{column}"

    return _LINE_REF.sub(name, log).strip()


def load_program(ctx: moderngl.Context, name: str, defines: Mapping[str, int] | None = None) -> moderngl.Program:
    """Compile and link ``shaders/NAME.glsl``, with its ``#include`` files (and ``defines``, see :func:`stage_sources`).

    Raises:
        ShaderError: The file is missing, or a compile or link error, with the
            driver's message pointing at ``FILE:LINE`` (of the included file
            when the error is in one).
    """
    path = shader_path(name)
    source, origin = expand_includes(_read(path, ""), path)
    stages = stage_sources(source, str(path), origin, defines)
    try:
        return ctx.program(vertex_shader=stages["vertex_shader"], fragment_shader=stages.get("fragment_shader"))
    except moderngl.Error as e:
        raise ShaderError(f"{path}: {_name_lines(str(e), str(path), origin)}") from None
