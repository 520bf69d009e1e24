#!/usr/bin/env python3
"""Why approaches fail on the physical readers: each run's ending and its last estimates.

Runs one strategy (default: the robot file's ``default, offset learnt``) on the Monte Carlo's
physical presets, the same tags and seeds as ``scripts/bench_physical.py``, in this process
(the per-window log is kept), and prints per preset: how the runs ended (success, collision,
false arrival, max windows, other stops), and over every run's last two windows the range and
bearing errors of the estimate (estimate minus truth: a positive range error overstates the
range), their z-scores against the reported stddevs, and the same split by collision and by
success. Then the first window's errors (the belief before any approach).

Usage: source scripts/env.sh && python3 scripts/diagnose_physical.py [--runs N]
       [--preset P ...] [--strategy NAME]
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from rfid_core.cli import positive_int
from rfid_core.units import wrap_angle
from rfid_eval.evaluate import Evaluator, random_targets, RunResult, Scenario
from rfid_eval.montecarlo import PRESETS, strategy_by_name
from rfid_eval.truths import PHYSICAL
from rfid_mpc_planner.approach import Outcome


def ending(r: RunResult, collision: float = Scenario.collision,
           eps: float = Scenario.eps) -> str:
    """One word for how a run ended."""
    if r.closest_approach < collision:
        return 'collision'
    if r.success:
        return 'success'
    if r.outcome == Outcome.ARRIVED and not r.final_range < eps:
        return 'false arrival'
    return str(r.outcome)


def errors(runs: list[RunResult], last: int = 2, first: bool = False) -> dict[str, float]:
    """Median / mean errors and z-scores of the windows kept (the last ``last`` or the
    first)."""
    er, eb, zr, zb, tr = [], [], [], [], []
    for r in runs:
        recs = r.log[:1] if first else r.log[-last:]
        for w in recs:
            if not (math.isfinite(w.est_range) and math.isfinite(w.est_range_stddev)):
                continue
            er.append(w.est_range - w.true_range)
            eb.append(wrap_angle(w.est_bearing - w.true_bearing))
            zr.append((w.est_range - w.true_range) / max(w.est_range_stddev, 1e-9))
            zb.append(wrap_angle(w.est_bearing - w.true_bearing)
                      / max(w.est_bearing_stddev, 1e-9))
            tr.append(w.true_range)
    if not er:
        return {'n': 0}
    a = {k: np.asarray(v) for k, v in (('er', er), ('eb', eb), ('zr', zr), ('zb', zb),
                                       ('tr', tr))}
    return {'n': len(er), 'true_r_med': float(np.median(a['tr'])),
            'range_err_med': float(np.median(a['er'])),
            'range_err_mad': float(np.median(np.abs(a['er']))),
            'over_share': float(np.mean(a['er'] > 0)),
            'bearing_err_mad_deg': math.degrees(float(np.median(np.abs(a['eb'])))),
            'cov1_range': float(np.mean(np.abs(a['zr']) <= 1)),
            'cov2_range': float(np.mean(np.abs(a['zr']) <= 2)),
            'cov1_bearing': float(np.mean(np.abs(a['zb']) <= 1)),
            'cov2_bearing': float(np.mean(np.abs(a['zb']) <= 2)),
            'z_range_med': float(np.median(a['zr']))}


def fmt(d: dict[str, float]) -> str:
    if not d.get('n'):
        return 'n 0'
    return (f"n {d['n']:3d}  true r {d['true_r_med']:.2f}  range err med {d['range_err_med']:+.3f}"
            f" |med| {d['range_err_mad']:.3f} over {100 * d['over_share']:.0f} %  z med "
            f"{d['z_range_med']:+.2f}  cov r {100 * d['cov1_range']:.0f}/"
            f"{100 * d['cov2_range']:.0f} %  bearing |med| {d['bearing_err_mad_deg']:.1f} deg"
            f"  cov b {100 * d['cov1_bearing']:.0f}/{100 * d['cov2_bearing']:.0f} %")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=positive_int, default=50, help='tags per preset')
    ap.add_argument('--preset', action='append', choices=PHYSICAL)
    ap.add_argument('--strategy', default='default, offset learnt')
    args = ap.parse_args(argv)
    strategy = strategy_by_name(args.strategy)
    for p in args.preset or PHYSICAL:
        preset = PRESETS[p]
        ev = Evaluator(strategy.scenario(preset))
        targets = random_targets(args.runs, preset.seed)
        runs = [ev.run(targets[i], preset.seed + i) for i in range(args.runs)]
        kinds: dict[str, list[RunResult]] = {}
        for r in runs:
            kinds.setdefault(ending(r), []).append(r)
        print(f'## {p}, {strategy.name}, {args.runs} tags')
        print('endings: ' + ', '.join(f'{k} {len(v)}' for k, v in sorted(kinds.items())))
        print('all, last two windows:   ' + fmt(errors(runs)))
        print('all, first window:       ' + fmt(errors(runs, first=True)))
        for k, v in sorted(kinds.items()):
            print(f'{k + ", last two:":25s}' + fmt(errors(v)))
        offs = [r.rssi_offset[0] for r in runs if r.rssi_offset is not None]
        if offs:
            print(f'learnt rssi offset: median {np.median(offs):+.1f} dB, '
                  f'10-90 % {np.quantile(offs, 0.1):+.1f} .. {np.quantile(offs, 0.9):+.1f}')
        print(flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
