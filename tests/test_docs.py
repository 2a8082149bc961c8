"""The README and the docs site cannot drift from the repository: the README stays short, every relative link
points at a file that exists, and the command line's page names exactly the parser's subcommands.

Plain text checks (no mkdocs needed); `.ci/run` also builds the site with ``mkdocs build --strict``, which checks
the links' anchors and the API reference against the code.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ik_viewer.cli import build_parser

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
PAGES = sorted(DOCS.glob("*.md"))
README_MAX_LINES = 200

#: ``[text](target)`` and ``![alt](target)``; the target ends at the first blank or closing parenthesis.
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
INLINE_CODE = re.compile(r"`[^`\n]*`")


def prose(markdown: str) -> str:
    """The text outside code blocks and code spans (where a ``[x](y)`` is code, not a link)."""
    return INLINE_CODE.sub("", FENCE.sub("", markdown))


def relative_links(markdown: str) -> list[str]:
    """The link targets that name a file of the repository: no scheme, no mail, no bare anchor."""
    targets = (m.group(1) for m in LINK.finditer(prose(markdown)))
    return [t for t in targets if not re.match(r"[a-z][a-z0-9+.-]*:", t, re.I) and not t.startswith("#")]


def test_the_readme_is_at_most_200_lines():
    lines = (REPO / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines; the manual goes in docs/"


def test_there_are_pages_to_check():
    names = {p.name for p in PAGES}
    assert {"index.md", "cli.md", "api.md", "ARCHITECTURE.md"} <= names, names


@pytest.mark.parametrize("page", [REPO / "README.md", *PAGES], ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_points_at_a_file_that_exists(page: Path):
    text = page.read_text(encoding="utf-8")
    missing = []
    for target in relative_links(text):
        path = target.split("#", 1)[0].split("?", 1)[0]
        if not (page.parent / path).exists():
            missing.append(target)
    assert not missing, f"{page.relative_to(REPO)} links to files that do not exist: {missing}"


def test_the_link_reader_finds_links_and_skips_code():
    text = "see [IK](ik.md#goals), ![shot](a.png) and [site](https://x.org) [top](#top)\n`[no](code.md)`\n"
    text += "```\n[no](block.md)\n```\n"
    assert relative_links(text) == ["ik.md#goals", "a.png"]


def parser_subcommands() -> set[str]:
    parser = build_parser()
    (sub,) = (a for a in parser._actions if a.choices and a.dest == "command")
    assert isinstance(sub.choices, dict)
    return set(sub.choices)


def subcommands_named(markdown: str) -> set[str]:
    """Every ``ik-viewer WORD`` in the code of a page (code blocks and spans), the word not an option."""
    code = "\n".join(m.group(0) for m in FENCE.finditer(markdown))
    code += "\n" + "\n".join(m.group(0) for m in INLINE_CODE.finditer(FENCE.sub("", markdown)))
    return set(re.findall(r"\bik-viewer ([a-z][a-z-]*)", code))


def test_the_cli_page_names_every_subcommand_of_the_parser_and_no_other():
    named = subcommands_named((DOCS / "cli.md").read_text(encoding="utf-8"))
    commands = parser_subcommands()
    assert commands, "the parser has no subcommands"
    assert named - commands == set(), f"docs/cli.md names commands the parser lacks: {sorted(named - commands)}"
    assert commands - named == set(), f"docs/cli.md leaves out: {sorted(commands - named)}"


def test_the_subcommand_reader_reads_code_only():
    text = "ik-viewer is a program.\n`ik-viewer fk --json`\n```bash\nik-viewer clean-feet A M\nik-viewer --help\n```\n"
    assert subcommands_named(text) == {"fk", "clean-feet"}
