"""Import layers: the core <- the viewer <- the command line, one way, and no cycle.

* core: every module of ``ik_viewer`` outside the two below (model, readers and
  writers, FK, IK, input loading, and future modules);
* viewer: ``ik_viewer.viewer`` and everything in it;
* command line: ``ik_viewer.cli`` and everything in it, ``ik_viewer.__main__`` and every ``*_cli`` module.

A layer may import its own layer and the ones before it, never a later one;
the core imports only numpy and the standard library. Imports are read from
the source with ``ast``, so one inside a function (a lazy import) counts as
much as one at the top of a module.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from samples import REPO

PACKAGE = "ik_viewer"
LAYERS = ("core", "viewer", "cli")
CORE_EXTERNAL = {"numpy"}


def module_name(path: Path, root: Path) -> str:
    """``root/ik_viewer/ik/chain.py`` -> ``ik_viewer.ik.chain``; a package's ``__init__`` is the package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def find_modules(root: Path) -> dict[str, Path]:
    """Every module of the package under ``root``, by dotted name."""
    return {module_name(p, root): p for p in sorted((root / PACKAGE).rglob("*.py"))}


def layer(module: str) -> str:
    """The layer of one of the package's modules."""
    if (
        module in (f"{PACKAGE}.cli", f"{PACKAGE}.__main__")
        or module.startswith(f"{PACKAGE}.cli.")
        or module.endswith("_cli")
    ):
        return "cli"
    if module == f"{PACKAGE}.viewer" or module.startswith(f"{PACKAGE}.viewer."):
        return "viewer"
    return "core"


Import = tuple[str, tuple[str, ...], int]
"""One import statement: ``(module, names taken from it, line)``; ``import X`` takes no names."""


def read_imports(module: str, source: str, is_package: bool) -> list[Import]:
    """Every import statement in ``source``, at any depth, with relative names made absolute."""
    here = module.split(".") if is_package else module.split(".")[:-1]
    out: list[Import] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(a.name, (), node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((target, tuple(a.name for a in node.names), node.lineno))
    return out


def _is_internal(name: str) -> bool:
    return name == PACKAGE or name.startswith(PACKAGE + ".")


def internal_edges(modules: dict[str, Path]) -> dict[str, dict[str, int]]:
    """``{module: {imported module of the package: first line}}``, self-imports left out.

    ``from X import a`` is an edge to the module ``X.a`` when there is one, else
    to ``X`` (whose ``__init__`` defines ``a``). ``import X.Y`` is an edge to
    the longest prefix of ``X.Y`` that is a module.
    """
    edges: dict[str, dict[str, int]] = {m: {} for m in modules}
    for m, path in modules.items():
        for target, names, line in read_imports(m, path.read_text(encoding="utf-8"), path.name == "__init__.py"):
            if not _is_internal(target):
                continue
            found = []
            for n in names:
                sub = f"{target}.{n}"
                found.append(sub if sub in modules else target)
            if not names:
                found.append(target)
            for t in found:
                while t not in modules and "." in t:
                    t = t.rpartition(".")[0]
                if t in modules and t != m:
                    edges[m].setdefault(t, line)
    return edges


def find_cycles(edges: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def layer_violations(edges: dict[str, dict[str, int]]) -> list[str]:
    """Every import of a later layer: ``"core ik_viewer.x imports cli ik_viewer.cli (line 3)"``."""
    bad = []
    for m, targets in edges.items():
        for t, line in targets.items():
            if LAYERS.index(layer(t)) > LAYERS.index(layer(m)):
                bad.append(f"{layer(m)} {m} imports {layer(t)} {t} (line {line})")
    return sorted(bad)


def core_external_imports(modules: dict[str, Path]) -> list[str]:
    """Imports of the core that are neither the package, numpy nor the standard library."""
    bad = []
    for m, path in modules.items():
        if layer(m) != "core":
            continue
        for name, _, line in read_imports(m, path.read_text(encoding="utf-8"), path.name == "__init__.py"):
            top = name.split(".")[0]
            if top == PACKAGE or top in CORE_EXTERNAL or top in sys.stdlib_module_names:
                continue
            bad.append(f"{m} imports {name} (line {line})")
    return sorted(set(bad))


@pytest.fixture(scope="module")
def modules() -> dict[str, Path]:
    return find_modules(REPO)


@pytest.fixture(scope="module")
def edges(modules: dict[str, Path]) -> dict[str, dict[str, int]]:
    return internal_edges(modules)


# -- the package ---------------------------------------------------------------------------------
def test_every_layer_has_modules_and_the_known_imports_are_seen(modules, edges) -> None:  # type: ignore[no-untyped-def]
    layers = {layer(m) for m in modules}
    assert layers == set(LAYERS)
    # A few imports that must be there, or the reader sees nothing.
    assert "ik_viewer.viewer.intents" in edges["ik_viewer.viewer.app"]  # from . import intents as it
    assert "ik_viewer.viewer.app" in edges["ik_viewer.cli.view"]  # lazy, inside a function
    assert "ik_viewer.formats.inputs" in edges["ik_viewer.viewer.render.offscreen"]
    assert "ik_viewer.ik" in edges["ik_viewer"]  # the package's __init__


def test_no_import_cycle(edges) -> None:  # type: ignore[no-untyped-def]
    assert find_cycles(edges) == []


def test_no_layer_imports_a_later_one(edges) -> None:  # type: ignore[no-untyped-def]
    assert layer_violations(edges) == []


def test_the_core_imports_only_numpy_and_the_standard_library(modules) -> None:  # type: ignore[no-untyped-def]
    assert core_external_imports(modules) == []


def test_only_the_command_modules_read_argparse(modules) -> None:  # type: ignore[no-untyped-def]
    """The core, the viewer and the batch runner take typed arguments (``cli/batch/`` a ``BatchOptions``), never
    a namespace: only the parser and the command modules above them import argparse."""
    readers = {
        m
        for m, path in modules.items()
        for name, _, _ in read_imports(m, path.read_text(encoding="utf-8"), path.name == "__init__.py")
        if name.split(".")[0] == "argparse"
    }
    assert "ik_viewer.cli.common" in readers and "ik_viewer.cli.edit" in readers  # the check sees them
    below = sorted(m for m in readers if layer(m) != "cli" or m.startswith(f"{PACKAGE}.cli.batch"))
    assert below == []


def test_importing_every_core_module_and_the_cli_loads_no_gl_or_ui(modules) -> None:  # type: ignore[no-untyped-def]
    wanted = [m for m in modules if layer(m) == "core" or layer(m) == "cli" and m != "ik_viewer.__main__"]
    code = (
        "import importlib, sys\n"
        f"for m in {wanted!r}: importlib.import_module(m)\n"
        "bad = [m for m in ('moderngl', 'glfw', 'imgui_bundle', 'OpenGL') if m in sys.modules]\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stdout + out.stderr


# -- the checker itself, on a made-up package -------------------------------------------------------
def write_package(root: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        p = root / PACKAGE / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text), encoding="utf-8")
    return find_modules(root)


def test_the_checker_sees_lazy_relative_and_package_imports(tmp_path: Path) -> None:
    mods = write_package(
        tmp_path,
        {
            "__init__.py": "from .model import Thing\n",
            "model.py": "import numpy as np\n\ndef late():\n    from .viewer import app\n",
            "tool_cli.py": "from ik_viewer import Thing\n",
            "viewer/__init__.py": "",
            "viewer/app.py": "import moderngl\nfrom . import scene\nfrom ..tool_cli import run\n",
            "viewer/scene.py": "def f():\n    import ik_viewer.model\n",
        },
    )
    e = internal_edges(mods)
    assert e["ik_viewer"] == {"ik_viewer.model": 1}
    assert e["ik_viewer.model"] == {"ik_viewer.viewer.app": 4}  # inside a function
    assert e["ik_viewer.tool_cli"] == {"ik_viewer": 1}  # a name from the package's __init__
    assert e["ik_viewer.viewer.app"] == {"ik_viewer.viewer.scene": 2, "ik_viewer.tool_cli": 3}
    assert e["ik_viewer.viewer.scene"] == {"ik_viewer.model": 2}
    assert layer_violations(e) == [
        "core ik_viewer.model imports viewer ik_viewer.viewer.app (line 4)",
        "viewer ik_viewer.viewer.app imports cli ik_viewer.tool_cli (line 3)",
    ]
    # model -> app -> scene -> model, and app -> tool_cli -> the package -> model -> app.
    assert find_cycles(e) == [
        ["ik_viewer", "ik_viewer.model", "ik_viewer.tool_cli", "ik_viewer.viewer.app", "ik_viewer.viewer.scene"]
    ]
    assert core_external_imports(mods) == []  # numpy is allowed; moderngl is in the viewer
    mods = write_package(tmp_path, {"model.py": "import numpy\nimport moderngl\n"})
    assert core_external_imports(mods) == ["ik_viewer.model imports moderngl (line 2)"]
