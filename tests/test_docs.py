"""The manuals' relative links point at files that exist (a moved results folder breaks them silently)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MANUALS = sorted([ROOT / "README.md", ROOT / "benchmarks" / "README.md", *(ROOT / "docs").rglob("*.md")])
LINK = re.compile(r"\]\(([^)\s]+)\)")  # [text](target) and ![alt](target)


def relative_links(markdown: str) -> list[str]:
    """Link targets that are paths in this repository: no scheme, no pure anchor; the anchor dropped."""
    targets = (match.group(1) for match in LINK.finditer(markdown))
    return [t.split("#", 1)[0] for t in targets if not re.match(r"[a-z]+:", t) and not t.startswith("#")]


def test_link_pattern_finds_paths_and_skips_urls() -> None:
    text = "[a](docs/x.md#part) ![b](fig.png) [c](https://example.org) [d](#anchor)"
    assert relative_links(text) == ["docs/x.md", "fig.png"]


@pytest.mark.parametrize("manual", MANUALS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(manual: Path) -> None:
    missing = [t for t in relative_links(manual.read_text()) if not (manual.parent / t).exists()]
    assert not missing, f"{manual.relative_to(ROOT)} links to missing files: {missing}"
