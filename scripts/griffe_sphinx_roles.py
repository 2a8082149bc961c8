"""A griffe extension for the docs site: the docstrings' Sphinx roles as links.

The docstrings are Google style with Sphinx cross-reference roles
(``:func:`solve_ik```, ``:class:`~ik_viewer.ik.IKSettings```), which
mkdocstrings would show as they are written. This turns each role into an
optional cross-reference: a link where the object is on the site, its name in
code where it is not (a private module, say), never a broken link. ``~`` keeps
the last part of the name only, as in Sphinx. Used by ``mkdocs.yml``.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):`(~?)([\w.]+)(?:\(\))?`")


def full_name(obj: griffe.Object, name: str) -> str:
    """``name`` as a full dotted path, resolved in ``obj``'s scope (as written when it cannot be)."""
    head, _, rest = name.partition(".")
    try:
        path = obj.resolve(head)
    except griffe.NameResolutionError:
        return name
    return f"{path}.{rest}" if rest else path


class SphinxRoles(griffe.Extension):
    """Rewrites the roles of every docstring once the package is loaded."""

    def on_object(self, *, obj: griffe.Object, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        docstring = obj.docstring
        if docstring is None or ":`" not in docstring.value:
            return

        def link(match: re.Match[str]) -> str:
            short, name = match.group(1), match.group(2)
            title = name.rpartition(".")[2] if short else name
            return f'<autoref identifier="{full_name(obj, name)}" optional><code>{title}</code></autoref>'

        docstring.value = ROLE.sub(link, docstring.value)
