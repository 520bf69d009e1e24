#!/usr/bin/env python3
"""Regenerate the paper's results (Table 1, Fig. 1(b), Fig. 3, Fig. 4, the trade-off) beside
its numbers.

Writes out/report/REPRODUCTION.md and its PNG figures, in the paper's units (cm, degrees,
90 deg ahead), from the project's own models and the headless evaluator: the default reader's
sections as before, then the paper reader's (rfid_core.readers 'paper': its grid, Fig. 3 and
Fig. 4 with the grid, the oracle and the fused localizer, other starting points), the
trade-off over alpha 0.1 to 0.9 under the benchmark and noise-free presets
(rfid_eval.sweep, --tags tags each; its figure also to docs/paper_tradeoff.png, which the
README shows) and the "paper | ours | why they differ" table. Prints the markdown path and
the trajectory table.

Usage: source scripts/env.sh && python3 scripts/reproduce_paper.py [--tags N] [--out DIR]
(400 tags: the figures of record; 20 to 50 while developing; --tags 0 skips the sweep)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import shutil
import sys
import time

from rfid_core.cli import nonnegative_int, output_problem, positive_int
from rfid_eval.report import write_report
from rfid_eval.sweep import plot_tradeoff, run_sweep, SWEEP_PRESETS

DOCS_FIGURE = Path('docs/paper_tradeoff.png')


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--out', type=Path, default=Path('out/report'))
    ap.add_argument('--max-windows', type=positive_int, default=30, help='window budget per run')
    ap.add_argument('--tags', type=nonnegative_int, default=400,
                    help='tags per preset of the trade-off sweep (0: no sweep)')
    ap.add_argument('--workers', type=positive_int, default=2, help='processes of the sweep')
    ap.add_argument('--presets', nargs='+', default=list(SWEEP_PRESETS),
                    help='Monte Carlo presets of the sweep')
    ap.add_argument('--docs-figure', type=lambda text: Path(text) if text else None,
                    default=DOCS_FIGURE,
                    help="where the trade-off figure is copied for the README ('': nowhere)")
    args = ap.parse_args(argv)
    problem = output_problem(args.out, '--out', make_dirs=True)
    if problem:
        ap.error(problem)
    if args.max_windows < 1:
        ap.error('--max-windows must be >= 1')
    if args.tags < 0 or args.workers < 1:
        ap.error('--tags must be >= 0 and --workers >= 1')
    t0 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    sweeps = None
    png = None
    if args.tags:
        def progress(preset: str, done: int, total: int) -> None:
            if done % max(1, total // 20) == 0 or done == total:
                print(f'\r{preset}: {done}/{total} runs', end='', file=sys.stderr, flush=True)
        try:
            sweeps = run_sweep(args.tags, args.presets, workers=args.workers,
                               progress=progress)
        except ValueError as err:
            ap.error(str(err))
        print(file=sys.stderr)
        png = 'tradeoff.png'
        plot_tradeoff(sweeps, str(args.out / png), args.tags)
        (args.out / 'tradeoff.json').write_text(json.dumps(
            {'tags': args.tags, 'presets': args.presets, 'summaries': sweeps}, indent=1))
        if args.docs_figure:
            args.docs_figure.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(args.out / png, args.docs_figure)
    write_report(args.out, max_windows=args.max_windows, sweeps=sweeps, n_tags=args.tags,
                 tradeoff_png=png)
    text = (args.out / 'REPRODUCTION.md').read_text()
    start = text.index('## Fig. 3 and Fig. 4')
    end = text.index('## Where ours differs')
    print(text[start:end].strip())
    print(f'\nwrote {args.out / "REPRODUCTION.md"} in {time.perf_counter() - t0:.1f} s',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
