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
    targets = [a or b for a, b in LINK.findall(text)] + re.findall(r"`(\.\./[^`\s]+)`", text)  # and `../paths`
    return [t for t in targets if not re.match(r"[a-z]+:", t) and not t.startswith("#")]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_resolve_inside_the_repository(page: Path) -> None:
    links = relative_links(page)
    resolved = {link: (page.parent / link.split("#", 1)[0]).resolve() for link in links}
    outside = [link for link, path in resolved.items() if not path.is_relative_to(ROOT)]
    assert not outside, f"{page.name} links outside the repository (a clone has no such file): {outside}"
    broken = [link for link, path in resolved.items() if not path.exists()]
    assert not broken, f"{page.name} links to files that do not exist: {broken}"
    anchored = [(link, path) for link, path in resolved.items() if "#" in link and path.suffix == ".md"]
    missing = [link for link, path in anchored if link.split("#", 1)[1] not in anchors(path)]
    assert not missing, f"{page.name} links to headings that do not exist: {missing}"


def anchors(page: Path) -> set[str]:
    """GitHub's anchors of a page's headings: their text (a link's text only), lower case, punctuation dropped,
    spaces as hyphens."""
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    headings = [re.sub(r"\[([^]]*)\]\([^)]*\)", r"\1", h) for h in re.findall(r"^#+ (.+)$", text, flags=re.M)]
    return {re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-") for heading in headings}


def test_the_link_pattern_finds_both_kinds_and_anchors_follow_github(tmp_path: Path) -> None:
    assert LINK.findall('[a](docs/x.md#y) <img src="m.gif">') == [("docs/x.md#y", ""), ("", "m.gif")]
    (tmp_path / "y.md").write_text("a state oracle reaches 60 % (`../shared/docs/calibration.md`)\n")
    assert relative_links(tmp_path / "y.md") == ["../shared/docs/calibration.md"]
    (tmp_path / "x.md").write_text("## Per env: what a run reaches, and `how` long ([`a/`](a/README.md))\n")
    assert anchors(tmp_path / "x.md") == {"per-env-what-a-run-reaches-and-how-long-a"}
