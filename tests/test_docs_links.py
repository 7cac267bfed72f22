"""Every relative link of README.md and docs/*.md points at a file or folder of the repository."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: markdown links ``[text](target)`` and html ``src="target"``
LINK = re.compile(r"\]\(([^)\s]+)\)|src=\"([^\"]+)\"")


def relative_links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # code blocks hold commands, not links
    targets = [a or b for a, b in LINK.findall(text)]
    return [t for t in targets if not re.match(r"[a-z]+:", t) and not t.startswith("#")]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_resolve_inside_the_repository(page: Path) -> None:
    links = relative_links(page)
    resolved = {link: (page.parent / link.split("#", 1)[0]).resolve() for link in links}
    outside = [link for link, path in resolved.items() if not path.is_relative_to(ROOT)]
    assert not outside, f"{page.name} links outside the repository (a clone has no such file): {outside}"
    broken = [link for link, path in resolved.items() if not path.exists()]
    assert not broken, f"{page.name} links to files that do not exist: {broken}"


def test_the_link_pattern_finds_both_kinds() -> None:
    assert LINK.findall('[a](docs/x.md#y) <img src="m.gif">') == [("docs/x.md#y", ""), ("", "m.gif")]
