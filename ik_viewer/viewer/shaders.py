"""Loading the ``.glsl`` programs: one file per program, stages chosen by defines.

A file holds every stage; ``#if defined VERTEX_SHADER`` and
``#if defined FRAGMENT_SHADER`` pick them. The loader moves the ``#version``
line first, adds the stage's define and a ``#line`` directive, so the driver's
line numbers are the file's, and a compile error names the file and the line.
"""

from __future__ import annotations

import re
from pathlib import Path

import moderngl

from ik_viewer.errors import IKViewerError
from ik_viewer.resources import shader_dir

PROGRAMS = ("capsule", "sphere", "grid", "lines")
STAGES = {"vertex_shader": "VERTEX_SHADER", "fragment_shader": "FRAGMENT_SHADER"}

_VERSION = re.compile(r"^\s*#version\s+.*$", re.MULTILINE)
# Mesa: "0:12(5): error: ..."; NVIDIA/AMD: "ERROR: 0:12: ..." or "0(12) : error".
_LINE_REFS = (
    re.compile(r"\b0:(\d+)\((\d+)\)"),
    re.compile(r"\b0:(\d+):"),
    re.compile(r"\b0\((\d+)\)"),
)


class ShaderError(IKViewerError):
    """A shader file that is missing or does not compile."""


def shader_path(name: str) -> Path:
    """Path of ``shaders/NAME.glsl`` (source checkout or installed wheel)."""
    return shader_dir() / f"{name}.glsl"


def stage_sources(source: str, path: str = "<shader>") -> dict[str, str]:
    """Split one program file into ``{"vertex_shader": ..., "fragment_shader": ...}``.

    Stages whose define the file never tests are left out.
    """
    m = _VERSION.search(source)
    if m is None:
        raise ShaderError(f"{path}:1: no #version line")
    version = m.group(0).strip()
    version_line = source.count("\n", 0, m.start()) + 1
    body = source[: m.start()] + source[m.end() :]  # keep the line count
    out = {}
    for stage, define in STAGES.items():
        if f"defined {define}" not in source and f"defined({define})" not in source:
            continue
        out[stage] = f"{version}\n#define {define}\n#line 1\n{body}"
    if "vertex_shader" not in out:
        raise ShaderError(f"{path}:{version_line}: no '#if defined VERTEX_SHADER' stage")
    return out


def _name_lines(log: str, path: str) -> str:
    for pattern in _LINE_REFS:
        log = pattern.sub(lambda m: f"{path}:{m.group(1)}:", log)
    return log.strip()


def load_program(ctx: moderngl.Context, name: str) -> moderngl.Program:
    """Compile and link ``shaders/NAME.glsl``.

    Raises:
        ShaderError: The file is missing, or a compile or link error, with the
            driver's message pointing at ``FILE:LINE``.
    """
    path = shader_path(name)
    try:
        source = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ShaderError(f"cannot read shader {path}: {e.strerror or e}") from None
    stages = stage_sources(source, str(path))
    try:
        return ctx.program(vertex_shader=stages["vertex_shader"], fragment_shader=stages.get("fragment_shader"))
    except moderngl.Error as e:
        raise ShaderError(f"{path}: {_name_lines(str(e), str(path))}") from None
