#!/usr/bin/env python3
"""How the localizer learns an uncalibrated module's RSSI offset, approach after approach.

Sequences of approaches, each to a new tag, by one localizer that learns the module's RSSI
offset (``fusion.learn_rssi_offset``, a prior of 0 +- 6 dB: the robot's configuration) and
keeps it from one approach to the next, against a module whose RSSI is ``--offset`` dB off
the model. Per approach in the sequence: the success rate, the collisions, the mean windows
and the learnt offset afterwards (median and the 10th / 90th percentile over the sequences,
and its median stddev). Beside it, on the same tags: the localizer told the offset exactly
(``default``, what a calibration gives) and told nothing (the module taken as the model).

Usage: source scripts/env.sh && python3 scripts/bench_rssi_learning.py [--preset P]
       [--offset DB] [--sequences N] [--length L] [--workers N]
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np

from rfid_core.cli import positive_int
from rfid_eval.evaluate import summarize
from rfid_eval.montecarlo import (
    LEARN_RSSI_OFFSET,
    learning_sequences,
    PRESETS,
    run_benchmark,
    Strategy,
)


def _row(label: str, runs: list, collision: float) -> str:
    s = summarize(runs, collision=collision)
    return (f'| {label} | {100 * s["success_rate"]:.1f} % | {s["collisions"]} '
            f'| {s["false_arrivals"]} | {s["windows_mean"]:.2f} |')


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--preset', default='realistic', choices=sorted(PRESETS))
    ap.add_argument('--offset', type=float, default=-6.0,
                    help="the module's RSSI minus the model's (dB)")
    ap.add_argument('--sequences', type=positive_int, default=40)
    ap.add_argument('--length', type=positive_int, default=10, help='approaches per sequence')
    ap.add_argument('--workers', type=positive_int, default=2)
    args = ap.parse_args(argv)
    if not (np.isfinite(args.offset) and abs(args.offset) <= 50.0):
        print(f'--offset must be within +-50 dB, got {args.offset}', file=sys.stderr)
        return 2
    preset = PRESETS[args.preset]
    module = {'rssi_offset_db': float(args.offset)}
    learning = Strategy('offset learnt', {**module, **LEARN_RSSI_OFFSET})
    sequences = learning_sequences(preset, learning, args.sequences, args.length,
                                   workers=args.workers)
    n = args.sequences * args.length
    others = run_benchmark(preset, [Strategy('offset known (calibrated)', {}),
                                    Strategy('offset taken as 0', module)], n,
                           workers=args.workers)
    collision = learning.scenario(preset).collision
    print(f'{preset.name}: a module {args.offset:+.1f} dB off the model; {args.sequences} '
          f'sequences of {args.length} approaches (tags and seeds of the Monte Carlo runs '
          f'0..{n - 1})\n')
    print('| approach | success | collisions | false arrivals | windows | offset learnt: '
          'median (p10 / p90), stddev |')
    print('|---|---|---|---|---|---|')
    for k in range(args.length):
        runs = [seq[k] for seq in sequences]
        means = sorted(r.rssi_offset[0] for r in runs if r.rssi_offset is not None)
        sds = [r.rssi_offset[1] for r in runs if r.rssi_offset is not None]
        learnt = (f'{statistics.median(means):+.2f} ({means[len(means) // 10]:+.2f} / '
                  f'{means[(9 * len(means)) // 10]:+.2f}), {statistics.median(sds):.2f} dB'
                  if means else 'none')
        print(_row(str(k + 1), runs, collision) + f' {learnt} |')
    print('\n| localizer | success | collisions | false arrivals | windows |')
    print('|---|---|---|---|---|')
    print(_row('offset learnt, kept across approaches', [r for seq in sequences for r in seq],
               collision))
    for name, runs in others.items():
        print(_row(name, runs, collision))
    return 0


if __name__ == '__main__':
    sys.exit(main())
