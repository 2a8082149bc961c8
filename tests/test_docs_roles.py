"""The docs site's griffe extension (``scripts/griffe_sphinx_roles.py``) turns the docstrings' Sphinx roles into
optional cross-references, resolved to full names. Needs griffe (the ``docs`` extra, which ``.ci/run`` installs)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def package():
    griffe = pytest.importorskip("griffe", reason="the docs extra: pip install -e '.[docs]'")
    spec = importlib.util.spec_from_file_location("griffe_sphinx_roles", REPO / "scripts" / "griffe_sphinx_roles.py")
    assert spec is not None and spec.loader is not None
    roles = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(roles)
    extensions = griffe.load_extensions(roles.SphinxRoles())
    return griffe.load("ik_viewer", search_paths=[str(REPO)], extensions=extensions, resolve_aliases=False)


def test_a_relative_role_becomes_a_reference_to_the_full_name(package):
    doc = package["ik"]["batch"]["solve_ik_batch"].docstring.value
    assert ":func:" not in doc
    ref = '<autoref identifier="ik_viewer.ik.batch.solve_ik_lanes" optional><code>solve_ik_lanes</code></autoref>'
    assert ref in doc, doc


def test_a_tilde_role_keeps_the_last_name_only(package):
    doc = package["edit"]["keys"]["solve_key"].docstring.value
    assert '<autoref identifier="ik_viewer.solve_ik" optional><code>solve_ik</code></autoref>' in doc, doc
    falloffs = '<autoref identifier="ik_viewer.edit.falloff.FALLOFFS" optional><code>FALLOFFS</code></autoref>'
    assert falloffs in doc, doc
    assert not any(role in doc for role in (":func:", ":data:", ":class:"))
