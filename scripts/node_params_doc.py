#!/usr/bin/env python3
"""Write the parameter tables of docs/nodes.md from the nodes' own declarations.

Each node module's ``PARAMS`` (the table its node declares, with descriptions and ranges) is
the source; a table sits between ``<!-- params: NODE -->`` and ``<!-- end params -->`` in
docs/nodes.md. ``--check`` exits 1, naming the node, when a table differs from what would be
written (test/test_docs.py checks the names and defaults against the installed YAML).

    source scripts/env.sh
    python3 scripts/node_params_doc.py          # rewrite the tables
    python3 scripts/node_params_doc.py --check  # exit 1 when one is stale
"""

from __future__ import annotations

import argparse
import importlib
import math
from pathlib import Path
import re
import sys
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / 'docs' / 'nodes.md'
# node name -> the module that declares its parameters (PARAMS)
NODES = {
    'rfid_reader': 'rfid_reader_driver.reader_node',
    'rfid_localizer': 'rfid_localizer.localizer_node',
    'rfid_planner': 'rfid_mpc_planner.planner_node',
    'motion_executor': 'rfid_motion.motion_executor',
    'wmr_sim': 'wmr_sim.wmr_sim_node',
    'bag_recorder': 'rfid_bringup.bag_recorder',
    'approach_monitor': 'rfid_bringup.approach_monitor',
}
BLOCK = re.compile(r'(<!-- params: (?P<node>\w+) -->\n)(?P<body>.*?)(<!-- end params -->)',
                   re.S)


def value_text(value: Any) -> str:
    """A default as the table shows it (and as test/test_docs.py compares it with a YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(value_text(v) for v in value) + ']'
    if isinstance(value, str):
        return repr(value) if value == '' else value
    return str(value)


def _range_text(p: Any) -> str:
    if getattr(p, 'choices', None):
        return ' / '.join(c if c else "''" for c in p.choices)
    lo, hi = getattr(p, 'min', None), getattr(p, 'max', None)
    if lo is None and hi is None:
        return ''
    return f'{value_text(lo) if lo is not None else "-inf"} .. ' \
           f'{value_text(hi) if hi is not None else "inf"}'


def table(node: str) -> str:
    """The markdown table of ``node``'s parameters."""
    params = importlib.import_module(NODES[node]).PARAMS
    rows = ['| parameter | default | range | what it does |', '|---|---|---|---|']
    for p in params:
        text = p.description.replace('|', '\\|')
        rows.append(f'| `{p.name}` | `{value_text(p.default)}` | {_range_text(p)} | {text} |')
    return '\n'.join(rows) + '\n'


def render(doc: str) -> str:
    """``doc`` with every parameter block rewritten."""
    return BLOCK.sub(lambda m: m.group(1) + table(m.group('node')) + m.group(4), doc)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--check', action='store_true', help='exit 1 if a table is stale')
    args = ap.parse_args(argv)
    doc = DOC.read_text()
    new = render(doc)
    if args.check:
        stale = [m.group('node') for m in BLOCK.finditer(doc) if m.group('body')
                 != table(m.group('node'))]
        if stale:
            print(f'{DOC}: stale parameter tables: {", ".join(stale)}', file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new)
    return 0


if __name__ == '__main__':
    sys.exit(main())
