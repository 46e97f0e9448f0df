"""The documentation a user reads first: README.md is a front page (under 12 KB), every relative
link of README.md and docs/ resolves (files and heading anchors), every case file has its page,
and user-facing text cites no tracker numbers (a reader cannot see the tracker)."""
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), ROOT / "benchmarks" / "README.md",
         *sorted((ROOT / "benchmarks" / "investigations").glob("*.md"))]
# generated reports (python -m warpvofdp paper) are records of a run, not pages written by hand
PAGES = [p for p in PAGES if "docs/paper/" not in p.as_posix()]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def anchors(page: pathlib.Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    out = set()
    for line in page.read_text().splitlines():
        m = re.match(r"#+\s+(.*)", line)
        if m:
            text = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower())
            out.add(text.replace(" ", "-"))
    return out


def test_readme_is_a_front_page():
    assert (ROOT / "README.md").stat().st_size < 12 * 1024


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)   # code blocks hold no links
    missing = []
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):      # http(s):, mailto: ...
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            missing.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            missing.append(target)
    assert not missing, missing


def test_every_case_has_its_page():
    cases = {p.stem for p in (ROOT / "cases").glob("*.py")}
    pages = {p.stem for p in (ROOT / "docs" / "cases").glob("*.md")}
    assert cases <= pages, sorted(cases - pages)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_tracker_numbers(page):
    hits = re.findall(r"\b[Ii]ssues? #?\d+|\(#\d+\)", page.read_text())
    assert not hits, hits
