"""Committed results explain themselves: every folder of benchmarks/results/ has a README, and the index's links resolve."""

from __future__ import annotations

import re
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
INDEX = RESULTS / "README.md"
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")  # [text](target)


def folders() -> list[Path]:
    return sorted(path for path in RESULTS.iterdir() if path.is_dir())


def relative_links(markdown: str) -> list[str]:
    """The link targets of ``markdown`` that point into the repository (no URL, no bare anchor), anchors cut."""
    targets = (match.group(1) for match in LINK.finditer(markdown))
    return [target.split("#")[0] for target in targets if not re.match(r"[a-z][a-z0-9+.-]*:|#", target)]


def test_every_results_folder_has_a_readme() -> None:
    missing = [path.name for path in folders() if not (path / "README.md").is_file()]
    assert folders() and not missing, f"benchmarks/results/ folders without a README.md: {missing}"


def test_every_relative_link_of_the_index_resolves() -> None:
    links = relative_links(INDEX.read_text(encoding="utf-8"))
    broken = [link for link in links if not (RESULTS / link).exists()]
    assert links and not broken, f"links in benchmarks/results/README.md that point nowhere: {broken}"


def test_the_index_links_every_folder_readme() -> None:
    linked = {(RESULTS / link).resolve() for link in relative_links(INDEX.read_text(encoding="utf-8"))}
    unlinked = [path.name for path in folders() if (path / "README.md").resolve() not in linked]
    assert not unlinked, f"benchmarks/results/README.md does not link these folders' READMEs: {unlinked}"


def test_every_relative_link_of_a_folder_readme_resolves() -> None:
    broken = [
        f"{readme.parent.name}: {link}"
        for readme in sorted(RESULTS.glob("*/README.md"))
        for link in relative_links(readme.read_text(encoding="utf-8"))
        if not (readme.parent / link).exists()
    ]
    assert not broken, f"links in benchmarks/results/*/README.md that point nowhere: {broken}"
