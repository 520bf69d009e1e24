"""The README and docs/ stay navigable and true to the code: every relative link and image
resolves (to a file, and to a heading where it names one), the parameter tables of
docs/nodes.md list exactly each node's installed defaults, and the test command the README
gives is the one CI runs."""

from __future__ import annotations

import importlib.util
from pathlib import Path
import re

from ament_index_python.packages import get_package_share_directory
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
# Pages written on other branches at the same time as this test; the README links them
# already. Only these may be absent, and only until they are merged.
PENDING = {'docs/belief.md', 'docs/guard.md', 'docs/calibration.md', 'docs/time-to-tag.md',
           'docs/llrp.md', 'docs/testing.md'}
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')
# node -> (package, installed YAML) of the nodes whose parameters docs/nodes.md tables
YAMLS = {
    'rfid_reader': ('rfid_reader_driver', 'reader_node.yaml'),
    'rfid_localizer': ('rfid_localizer', 'localizer_node.yaml'),
    'rfid_planner': ('rfid_mpc_planner', 'planner_node.yaml'),
    'motion_executor': ('rfid_motion', 'motion_executor.yaml'),
    'wmr_sim': ('wmr_sim', 'wmr_sim_node.yaml'),
    'bag_recorder': ('rfid_bringup', 'bag_recorder.yaml'),
}


def _generator():
    spec = importlib.util.spec_from_file_location(
        'node_params_doc', ROOT / 'scripts' / 'node_params_doc.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and inline code, where brackets are not links."""
    text = re.sub(r'^```.*?^```', '', text, flags=re.S | re.M)
    return re.sub(r'`[^`\n]*`', '', text)


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    body = re.sub(r'^```.*?^```', '', path.read_text(), flags=re.S | re.M)
    for m in re.finditer(r'^#{1,6} (.+)$', body, flags=re.M):
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f'{base}-{n}')
    return out


def broken_links(page: Path) -> list[str]:
    """The relative links of ``page`` whose file or heading does not exist."""
    bad = []
    for target in LINK.findall(_prose(page.read_text())):
        if re.match(r'[a-z][a-z0-9+.-]*:', target):  # http:, https:, mailto:
            continue
        file, _, anchor = target.partition('#')
        dest = (page.parent / file).resolve() if file else page
        relative = dest.relative_to(ROOT).as_posix() if dest.is_relative_to(ROOT) else None
        if not dest.exists():
            if relative not in PENDING:
                bad.append(target)
            continue
        if anchor and dest.suffix == '.md' and anchor not in anchors(dest):
            bad.append(target)
    return bad


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page):
    assert not broken_links(page), f'{page.name}: broken links {broken_links(page)}'


def test_a_broken_link_is_found(tmp_path):
    page = tmp_path / 'page.md'
    page.write_text('# Title\n\n[ok](#title) [gone](missing.md) [no heading](#nowhere)\n'
                    '![figure](missing.png) `[code](not-a-link.md)` [web](https://x.org/)\n')
    assert broken_links(page) == ['missing.md', '#nowhere', 'missing.png']


def test_slugs_are_githubs():
    assert slug("The paper's own system: `--reader paper`") == \
        'the-papers-own-system---reader-paper'
    assert slug('Dependencies, and why each is there') == 'dependencies-and-why-each-is-there'


def test_every_doc_page_has_a_title_and_an_introduction():
    for page in PAGES[1:]:
        lines = page.read_text().split('\n')
        assert lines[0].startswith('# '), f'{page.name}: no title'
        assert lines[1] == '' and lines[2] and not lines[2].startswith('#'), \
            f'{page.name}: no introduction under the title'


def _table(doc: str, node: str) -> dict[str, str]:
    m = re.search(rf'<!-- params: {node} -->\n(.*?)<!-- end params -->', doc, flags=re.S)
    assert m, f'docs/nodes.md has no parameter table for {node}'
    rows = re.findall(r'^\| `([^`]+)` \| `([^`]*)` \|', m.group(1), flags=re.M)
    return dict(rows)


@pytest.mark.parametrize('node', sorted(YAMLS))
def test_the_parameter_tables_hold_the_installed_defaults(node):
    package, config = YAMLS[node]
    path = Path(get_package_share_directory(package)) / 'config' / config
    values = yaml.safe_load(path.read_text())[f'/**/{node}']['ros__parameters']
    text = _generator().value_text
    documented = _table((ROOT / 'docs' / 'nodes.md').read_text(), node)
    assert documented == {k: text(v) for k, v in values.items()}, (
        f'docs/nodes.md: the {node} table differs from {config}; '
        'rerun python3 scripts/node_params_doc.py')


def test_the_readme_gives_the_test_command_ci_runs():
    ci = (ROOT / '.ci' / 'run').read_text()
    command = re.search(r'^exec bash (\S+)', ci, flags=re.M).group(1)
    quick = (ROOT / 'README.md').read_text().split('## Quick start', 1)[1].split('\n## ')[0]
    block = re.search(r'^```\n(.*?)^```', quick, flags=re.S | re.M).group(1)
    assert command in block.split(), f'README quick start: {block!r}; .ci/run: {command}'
