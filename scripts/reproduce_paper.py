#!/usr/bin/env python3
"""Regenerate the paper's results (Table 1, Fig. 1(b), Fig. 3, Fig. 4) beside its numbers.

Writes out/report/REPRODUCTION.md and its PNG figures, in the paper's units (cm, degrees,
90 deg ahead), from the project's own models and the headless evaluator; prints the
markdown path and the trajectory table.

Usage: source scripts/env.sh && python3 scripts/reproduce_paper.py [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from rfid_core.cli import output_problem, positive_int
from rfid_eval.report import write_report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--out', type=Path, default=Path('out/report'))
    ap.add_argument('--max-windows', type=positive_int, default=30, help='window budget per run')
    args = ap.parse_args(argv)
    problem = output_problem(args.out, '--out', make_dirs=True)
    if problem:
        ap.error(problem)
    if args.max_windows < 1:
        ap.error('--max-windows must be >= 1')
    t0 = time.perf_counter()
    write_report(args.out, max_windows=args.max_windows)
    text = (args.out / 'REPRODUCTION.md').read_text()
    start = text.index('## Fig. 3 and Fig. 4')
    end = text.index('## Where ours differs')
    print(text[start:end].strip())
    print(f'\nwrote {args.out / "REPRODUCTION.md"} in {time.perf_counter() - t0:.1f} s',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
