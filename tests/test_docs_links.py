"""Every relative link of the README and the documentation resolves: the file it names exists,
and the heading its anchor names is in that file (GitHub's anchors: the heading lowercased,
punctuation but hyphens and underscores dropped, spaces made hyphens)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", REPO / "CHANGELOG.md", *sorted((REPO / "docs").rglob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
SCHEME = re.compile(r"^[a-z][a-z0-9+.-]*:", re.I)


def anchors(page: Path) -> set[str]:
    """The anchors GitHub gives the headings of a Markdown page (a repeated one gets -1, -2...)."""
    seen, out = {}, set()
    in_code = False
    for line in page.read_text().splitlines():
        if line.startswith("```"):
            in_code = not in_code
        if in_code or not line.startswith("#"):
            continue
        text = line.lstrip("#").strip().lower()
        slug = re.sub(r"[^\w\- ]", "", text.replace("`", "")).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def links(page: Path):
    in_code = False
    for number, line in enumerate(page.read_text().splitlines(), 1):
        if line.startswith("```"):
            in_code = not in_code
        if in_code:
            continue
        for target in LINK.findall(re.sub(r"`[^`]*`", "", line)):
            if not SCHEME.match(target):
                yield number, target


def broken(page: Path) -> list[str]:
    out = []
    for number, target in links(page):
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        if not linked.exists():
            out.append(f"{page.relative_to(REPO)}:{number}: {target} (no such file)")
        elif anchor and linked.suffix == ".md" and anchor not in anchors(linked):
            out.append(f"{page.relative_to(REPO)}:{number}: {target} (no heading #{anchor} in {linked.name})")
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(page):
    assert broken(page) == []


def test_the_checker_finds_a_missing_file_and_a_missing_heading(tmp_path):
    page = tmp_path / "page.md"
    (tmp_path / "other.md").write_text("# A heading, with `code`\n\n## Twice\n\n## Twice\n")
    page.write_text("[ok](other.md#a-heading-with-code) [ok](other.md#twice-1) [url](https://x.y/z#q)\n"
                    "[gone](missing.md) [bad](other.md#nowhere) `[code](missing.md)`\n")
    global REPO
    saved, REPO = REPO, tmp_path
    try:
        assert broken(page) == ["page.md:2: missing.md (no such file)",
                                "page.md:2: other.md#nowhere (no heading #nowhere in other.md)"]
    finally:
        REPO = saved


def test_the_scenario_table_is_the_scenarios():
    """docs/model.md's scenario table: one row per scenario of SCENARIOS, as the scenario says."""
    from spherical_robot.model.scenarios import RANDOM_T_END, SCENARIOS
    text = (REPO / "docs" / "model.md").read_text()
    for s in SCENARIOS.values():
        servo = "on" if s.parameters.get("servo") else "off"
        assert f"| `{s.name}` | {s.description} | {s.t_end:g} s | {servo} |" in text, s.name
    assert f"| `random:SEED:INDEX` | A drawn manoeuvre" in text and f"| {RANDOM_T_END:g} s | on |" in text
