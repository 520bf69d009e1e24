#!/usr/bin/env python3
"""Monte Carlo benchmark of the approach strategies; prints a markdown table.

Every strategy of ``rfid_eval.montecarlo.STRATEGIES`` (the paper's fixed split at alpha 0.3,
0.5 and 0.7 with the single-scan grid and with the fused localizer, the naive "aim and drive"
baseline, robust mode) meets the same N tags under the same disturbances (a named preset:
'benchmark', 'noise-free', 'realistic' (a real deployment's reader, drawn per tag), 'short20'
or 'long20' (the benchmark with read ranges 20 % shorter / longer than the model), or
'physical-careful', 'physical-typical', 'physical-cluttered' (readers written from the link
budget, rfid_sim.physical_reader, drawn per tag)). Writes
out/bench/MONTECARLO.md, out/bench/montecarlo.json and out/bench/success_vs_time.png (success
rate against mean travel time per strategy).

The runs go to a Dask cluster (rfid_eval.batch): by default a local one of one worker process
per core (``--workers N``; 1 runs them in this process), or a running cluster's scheduler
(``--scheduler tcp://host:port``, its workers importing the same rfid_eval); the results are
the same wherever they run. Progress goes to stderr (``--progress`` also when it is not a
terminal); the last line gives the throughput and the machine's load.

Usage: source scripts/env.sh && python3 scripts/bench_montecarlo.py [--runs N] [--preset P]
       [--strategy NAME ...] [--workers N | --scheduler ADDRESS] [--progress]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import os
from pathlib import Path
import sys
import time

from rfid_core.cli import nonnegative_int, output_problem, positive_int
from rfid_eval.batch import default_workers, ProgressLine, RunFailed
from rfid_eval.evaluate import summarize
from rfid_eval.montecarlo import (
    markdown_table,
    plot_success_vs_time,
    PRESETS,
    run_benchmark,
    STRATEGIES,
    strategy_by_name,
    to_json,
)


def machine_load() -> str:
    """The load averages, for throughput figures: '1.2 / 0.9 / 0.7' (1 / 5 / 15 min)."""
    try:
        return ' / '.join(f'{v:.1f}' for v in os.getloadavg())
    except OSError:
        return 'unknown'


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--runs', type=positive_int, default=500, help='tags per strategy')
    ap.add_argument('--preset', default='benchmark', choices=sorted(PRESETS))
    ap.add_argument('--seed', type=nonnegative_int, help="override the preset's seed")
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--workers', type=positive_int, default=None,
                       help='local worker processes (default one per core; 1: this process)')
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='run on this Dask cluster (tcp://host:port) instead')
    ap.add_argument('--progress', action='store_true',
                    help='show progress on stderr even when it is not a terminal')
    ap.add_argument('--strategy', action='append', metavar='NAME',
                    help='run only these strategies (repeatable); default all')
    ap.add_argument('--out', type=Path, default=Path('out/bench'))
    args = ap.parse_args(argv)
    problem = output_problem(args.out, '--out', make_dirs=True)
    if problem:
        ap.error(problem)
    if args.runs < 1 or (args.workers is not None and args.workers < 1):
        ap.error('--runs and --workers must be >= 1')
    preset = PRESETS[args.preset]
    if args.seed is not None:
        preset = replace(preset, seed=args.seed)
    try:
        strategies = ([strategy_by_name(n) for n in args.strategy] if args.strategy
                      else list(STRATEGIES))
    except ValueError as err:
        ap.error(str(err))
    load_before = machine_load()
    t0 = time.perf_counter()
    try:
        results = run_benchmark(preset, strategies, args.runs, args.workers,
                                ProgressLine() if args.progress else None,
                                scheduler=args.scheduler)
    except RunFailed as err:
        print(f'bench_montecarlo: {err}', file=sys.stderr)
        return 1
    except (OSError, TimeoutError) as err:
        if args.scheduler is None:
            raise
        print(f'bench_montecarlo: the Dask cluster at {args.scheduler}: '
              f'{type(err).__name__}: {err}', file=sys.stderr)
        return 1
    elapsed = time.perf_counter() - t0
    where = (f'the Dask cluster at {args.scheduler}' if args.scheduler else
             f'{args.workers or default_workers()} local process(es)')
    scenarios = {s.name: s.scenario(preset) for s in strategies}
    summaries = {name: summarize(rs, scenarios[name].collision, scenarios[name].eps)
                 for name, rs in results.items()}
    collision = scenarios[strategies[0].name].collision
    table = markdown_table(summaries)
    args.out.mkdir(parents=True, exist_ok=True)
    plot_success_vs_time(summaries, str(args.out / 'success_vs_time.png'),
                         f'{args.runs} tags per strategy, preset {preset.name}')
    p = preset
    header = (f'# Monte Carlo benchmark\n\n'
              f'Preset `{p.name}`: {args.runs} tags uniform by area in the field (0.5 to 4 m, '
              f'+-90 deg, seed {p.seed}); truth reader `{p.truth}`, '
              f'p_miss {p.p_miss}, model mismatch {p.mismatch} '
              f'(truth read ranges x {1 + p.mismatch:g}), distance noise {p.distance_noise} '
              f'(scale stddev), heading noise {p.heading_noise} rad per window; at most '
              f'{p.max_windows} windows of at most 10 s, each over when its motion is (the '
              f"executor's report); time to the tag in seconds of the simulated clock, scans "
              f'(a read per 0.1 s) included. Success: arrived, final true range < eps '
              f'(0.30 m), never closer than {collision} m to the tag. '
              f'{len(strategies) * args.runs} runs on {where} in {elapsed:.0f} s.\n\n')
    outcomes = '\n'.join(f'- {name}: ' + ', '.join(f'{k} {v}' for k, v in s['outcomes'].items())
                         for name, s in summaries.items())
    md = (header + table + '\n\nOutcomes:\n\n' + outcomes
          + '\n\n![success vs time](success_vs_time.png)\n')
    (args.out / 'MONTECARLO.md').write_text(md)
    (args.out / 'montecarlo.json').write_text(json.dumps(
        to_json(preset, strategies, results, summaries, elapsed_s=elapsed, ran_on=where,
                workers=args.workers, scheduler=args.scheduler, cpus=os.cpu_count()),
        indent=1))
    print(table)
    runs = len(strategies) * args.runs
    print(f'\n{runs} runs in {elapsed:.1f} s ({runs / elapsed:.1f} approaches/s) on {where}; '
          f'machine load (1 / 5 / 15 min, {os.cpu_count()} cores) {load_before} before, '
          f'{machine_load()} after; wrote {args.out}/', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
