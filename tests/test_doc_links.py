"""The repository's markdown links point at files and headings that exist.

README's index of design choices links into ``docs/design-choices.md`` by
heading anchor; a renamed heading would leave a dead link without this test.
"""
import re
from pathlib import Path
from typing import List, Set, Tuple

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", REPO / "BENCHMARKS.md"] + sorted((REPO / "docs").glob("*.md"))
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def heading_anchors(markdown: str) -> Set[str]:
    """GitHub's anchors of the headings of ``markdown``: lower case, punctuation dropped, spaces to '-'."""
    anchors = set()
    for line in FENCE.sub("", markdown).splitlines():
        match = re.match(r"^#{1,6}\s+(.*?)\s*$", line)
        if match:
            text = re.sub(r"[^\w\- ]", "", match.group(1).lower())
            anchors.add(text.replace(" ", "-"))
    return anchors


def local_links(doc: Path) -> List[Tuple[str, str]]:
    """(target file, anchor) of every link of ``doc`` that is not a web address."""
    out = []
    for target in LINK.findall(FENCE.sub("", doc.read_text())):
        if re.match(r"^[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        out.append((path, anchor))
    return out


def test_heading_anchors_follow_github_rules():
    text = "# Title\n## Meeting objective (eq. 5)\n```\n# not a heading\n```\n### A way home off the robot's map\n"
    assert heading_anchors(text) == {"title", "meeting-objective-eq-5", "a-way-home-off-the-robots-map"}


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_local_links_resolve(doc):
    broken = []
    for path, anchor in local_links(doc):
        target = (doc.parent / path).resolve() if path else doc
        if not target.exists():
            broken.append(f"{path}: no such file")
        elif anchor and target.suffix == ".md" and anchor not in heading_anchors(target.read_text()):
            broken.append(f"{path}#{anchor}: no such heading")
    assert not broken, f"{doc.name}: " + "; ".join(broken)


def test_readme_indexes_every_design_choice():
    """Each section of docs/design-choices.md has its line in README's index."""
    choices = (REPO / "docs" / "design-choices.md").read_text()
    sections = {a for a in heading_anchors(re.sub(r"^(#|##) .*$", "", choices, flags=re.M))}
    indexed = {anchor for path, anchor in local_links(REPO / "README.md") if path == "docs/design-choices.md" and anchor}
    assert sections and sections == indexed
