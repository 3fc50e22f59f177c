"""The README and docs/ point only at files a user's clone has.

Every Markdown link that is not a URL resolves to a file of the repository (and its
`#anchor` to a heading of that file); no text names a path above the repository
(`../shared/...`, the development machine's folders); every repository path written in
backticks (`config/umis.yaml`, `umis_control/run.py`) exists.
"""
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
TOP_LEVEL = {p.name for p in REPO.iterdir() if p.is_dir() and not p.name.startswith('.')}
LINK = re.compile(r'(?<!!)\[[^\]]*\]\(([^)\s]+)\)')
CODE = re.compile(r'`([^`\n]+)`')


def _ids(paths):
    return [str(p.relative_to(REPO)) for p in paths]


def _inside(path: Path) -> bool:
    try:
        path.resolve().relative_to(REPO)
        return True
    except ValueError:
        return False


def _anchors(md: Path) -> set:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to dashes."""
    out = set()
    for line in md.read_text(encoding='utf-8').splitlines():
        m = re.match(r'^#+\s+(.*)$', line)
        if m:
            slug = re.sub(r'[^\w\- ]', '', m.group(1).strip().lower()).replace(' ', '-')
            out.add(slug)
    return out


@pytest.mark.parametrize('doc', DOCS, ids=_ids(DOCS))
def test_every_relative_link_resolves_inside_the_repository(doc):
    text = doc.read_text(encoding='utf-8')
    for target in LINK.findall(text):
        if re.match(r'^[a-z][a-z0-9+.-]*:', target):          # http:, https:, mailto:
            continue
        path_part, _, anchor = target.partition('#')
        path = (doc.parent / path_part) if path_part else doc
        assert _inside(path), f'{doc.name}: link {target} leaves the repository'
        assert path.exists(), f'{doc.name}: link {target}: {path} does not exist'
        if anchor and path.suffix == '.md':
            assert anchor in _anchors(path), f'{doc.name}: link {target}: no such heading'


@pytest.mark.parametrize('doc', DOCS, ids=_ids(DOCS))
def test_no_path_outside_the_repository(doc):
    text = doc.read_text(encoding='utf-8')
    assert '../shared' not in text and '/work/' not in text, doc.name
    for m in re.finditer(r'(?<![\w./])((?:\.\./)+[\w.-][\w./-]*)', text):
        assert _inside(doc.parent / m.group(1)), f'{doc.name}: {m.group(1)} is outside the repository'


@pytest.mark.parametrize('doc', DOCS, ids=_ids(DOCS))
def test_repository_paths_in_backticks_exist(doc):
    missing = []
    for token in CODE.findall(doc.read_text(encoding='utf-8')):
        token = token.strip()
        if not re.fullmatch(r'[\w.-]+(/[\w.-]+)+/?', token):
            continue                                          # commands, globs, placeholders
        if token.split('/')[0] not in TOP_LEVEL:
            continue                                          # not a path of this repository
        if not ((REPO / token).exists() or (doc.parent / token).exists()):
            missing.append(token)
    assert not missing, f'{doc.name}: no such file in the repository: {missing}'


def test_no_source_or_config_file_points_outside_the_repository():
    offenders = []
    for path in REPO.rglob('*'):
        if path.suffix not in ('.py', '.yaml', '.md', '.xml', '.cfg') or not path.is_file():
            continue
        rel = path.relative_to(REPO)
        if rel.parts[0].startswith('.') or rel.parts[0] in ('build', 'install', 'log') \
                or path.name == Path(__file__).name:
            continue
        text = path.read_text(encoding='utf-8', errors='replace')
        if '../shared' in text or '/work/shared' in text:
            offenders.append(str(rel))
    assert not offenders, offenders
