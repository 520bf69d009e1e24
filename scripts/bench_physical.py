#!/usr/bin/env python3
"""The default on the physical readers: success, collisions, closest approach, coverage.

Runs the shipped default as the robot file configures it (``default, offset learnt``: RSSI on,
the module's offset learnt from 0 +- 6 dB) and the simulation's default (``default``: the
offset known to be 0) on the Monte Carlo presets ``physical-careful``, ``physical-typical``
and ``physical-cluttered`` (:mod:`rfid_sim.physical_reader`; the same tags and seeds as
``scripts/bench_montecarlo.py --preset P``), or summarises ``montecarlo.json`` files that
script wrote (``--json``). Prints a markdown table: success, collisions (closer than 5 cm),
false arrivals, mean windows, the closest approach's 10 % / median, the share of runs within
10 cm, and how often the reported range stddev covers the truth at 1 and 2 sigma over each
run's last two windows (:func:`rfid_eval.evaluate.range_coverage`). Then the default plan's
read ranges against the link budget's (:func:`rfid_sim.physical_reader.analysis`).

Usage: source scripts/env.sh && python3 scripts/bench_physical.py [--runs N] [--workers N]
       [--preset P ...] [--strategy NAME ...] | --json out/bench/montecarlo.json ...
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
from typing import Any

import numpy as np

from rfid_core.cli import positive_int
from rfid_core.run_record import WindowRecord
from rfid_core.sensor_model import range_table_for_levels
from rfid_eval.evaluate import range_coverage, RunResult, summarize
from rfid_eval.montecarlo import PRESETS, run_benchmark, strategy_by_name
from rfid_eval.truths import PHYSICAL
from rfid_sim.physical_reader import analysis

STRATEGIES = ('default, offset learnt', 'default')


def _result(d: dict[str, Any]) -> RunResult:
    d = dict(d)
    d['log'] = [WindowRecord(**w) for w in d.get('log', [])]
    return RunResult(**d)


def row(preset: str, strategy: str, runs: list[RunResult]) -> str:
    s = summarize(runs)
    cov = range_coverage(runs)
    closest = np.array([r.closest_approach for r in runs])
    return (f"| {preset} | {strategy} | {100 * s['success_rate']:.1f} % | {s['collisions']} "
            f"| {s['false_arrivals']} | {s['windows_mean']:.1f} "
            f"| {np.quantile(closest, 0.1):.3f} / {np.median(closest):.3f} "
            f"| {100 * np.mean(closest < 0.05):.1f} % / {100 * np.mean(closest < 0.10):.1f} % "
            f"| {100 * cov['1sigma']:.0f} % / {100 * cov['2sigma']:.0f} % ({cov['n']}) |")


HEAD = ('| preset | strategy | success | collisions | false arrivals | windows mean '
        '| closest (m) p10 / median | within 5 / 10 cm | 1 / 2 sigma coverage, last two '
        'windows (n) |\n|' + '---|' * 9)


def ranges_table() -> str:
    belief = range_table_for_levels(8)
    rows = analysis(belief.plan, belief.ranges)
    lines = ['| level (dB) | dBm | belief (m) | careful (m) | typical (m) | cluttered (m) '
             '| free space, tag in the open (m) |', '|' + '---|' * 7]
    for r in rows:
        lines.append(f"| {r['intensity_db']:g} | {r['tx_dbm']:.2f} | {r['belief_m']:.2f} "
                     f"| {r['careful_m']:.2f} | {r['typical_m']:.2f} | {r['cluttered_m']:.2f} "
                     f"| {r['free_space_no_object_m']:.2f} |")
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=positive_int, default=100, help='tags per preset')
    ap.add_argument('--workers', type=positive_int, default=1)
    ap.add_argument('--preset', action='append', choices=PHYSICAL)
    ap.add_argument('--strategy', action='append')
    ap.add_argument('--json', action='append', type=Path,
                    help="summarise bench_montecarlo's montecarlo.json instead of running")
    args = ap.parse_args(argv)
    print(HEAD)
    if args.json:
        for path in args.json:
            data = json.loads(path.read_text())
            for name, runs in data['runs'].items():
                print(row(data['preset']['name'], name, [_result(r) for r in runs]))
    else:
        try:
            strategies = [strategy_by_name(n) for n in (args.strategy or STRATEGIES)]
        except ValueError as err:
            ap.error(str(err))
        for p in args.preset or PHYSICAL:
            out = run_benchmark(PRESETS[p], strategies, args.runs, args.workers)
            for name, runs in out.items():
                print(row(p, name, runs), flush=True)
    print("\nRead ranges of the default plan (the belief) and of each preset's median reader "
          "(fade-free, boresight), at the robot file's 12 dBm + intensity:\n")
    print(ranges_table())
    return 0


if __name__ == '__main__':
    sys.exit(main())
