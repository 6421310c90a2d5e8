"""Every relative link and #anchor in README.md and docs/*.md resolves (GitHub's heading slugs)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
LINK = re.compile(r'!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
FENCE = re.compile(r'^(```|~~~)')


def prose(text: str) -> list[str]:
    """The lines outside fenced code blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line.lstrip()):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped (but - and _), spaces to hyphens."""
    text = re.sub(r'<[^>]+>', '', heading).strip().lower()
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', text)  # a link in a heading keeps its text
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


def anchors(path: Path) -> set[str]:
    """The anchors of a page's headings, repeated ones numbered -1, -2, ... as GitHub does."""
    seen: dict[str, int] = {}
    found = set()
    for line in prose(path.read_text()):
        match = re.match(r'#{1,6}\s+(.*?)\s*#*\s*$', line)
        if match:
            base = slug(match[1])
            count = seen.get(base, 0)
            seen[base] = count + 1
            found.add(base if count == 0 else f'{base}-{count}')
    return found


def links(path: Path) -> list[str]:
    """The relative link targets of a page (not http(s), mailto), inline code removed first."""
    targets = []
    for line in prose(path.read_text()):
        for target in LINK.findall(re.sub(r'`[^`]*`', '', line)):
            if not re.match(r'[a-z][a-z0-9+.-]*:', target):
                targets.append(target)
    return targets


@pytest.mark.parametrize('heading, expected', [
    ('`flop_analyze`: metrics and plots', 'flop_analyze-metrics-and-plots'),
    ('Time: real time, sim time, lockstep', 'time-real-time-sim-time-lockstep'),
    ('Control and observation (Eq. 23)', 'control-and-observation-eq-23'),
    ('The `flop` command-line tool', 'the-flop-command-line-tool'),
    ('What it emulates', 'what-it-emulates'),
])
def test_slugs_are_githubs(heading, expected):
    assert slug(heading) == expected


def test_repeated_headings_are_numbered(tmp_path):
    page = tmp_path / 'page.md'
    page.write_text('# A\n## Output\n```\n# not a heading\n```\n## Output\n')
    assert anchors(page) == {'a', 'output', 'output-1'}


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    broken = []
    for target in links(page):
        file_part, _, anchor = target.partition('#')
        destination = (page.parent / file_part).resolve() if file_part else page
        if not destination.exists():
            broken.append(f'{target} (no file {destination.relative_to(ROOT)})')
        elif anchor and destination.suffix == '.md' and anchor not in anchors(destination):
            broken.append(f'{target} (no heading #{anchor} in {destination.relative_to(ROOT)})')
    assert not broken, f'{page.relative_to(ROOT)}: broken links: {broken}'


def test_the_readme_leads_to_every_docs_page():
    linked = {(ROOT / t.partition('#')[0]).resolve() for t in links(ROOT / 'README.md') if t.partition('#')[0]}
    missing = [p.name for p in PAGES[1:] if p.resolve() not in linked]
    assert not missing, f'README.md does not link {missing}'
