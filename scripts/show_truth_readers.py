#!/usr/bin/env python3
"""Print how the truth readers of rfid_sim.truth_readers differ from the default belief.

Per truth: the boresight read ranges (m) of the centre antenna at each intensity, and for the
per-run factories the spread of the longest read range over N draws (5th, 50th, 95th
percentile of truth / belief). Then the RSSI the belief predicts on boresight.

    python3 scripts/show_truth_readers.py [--draws 400] [--seed 1]
"""

from __future__ import annotations

import argparse

import numpy as np

from rfid_core.cli import nonnegative_int, positive_int
from rfid_core.equivalent_models import (
    boresight_read_ranges,
    link_budget_like,
    nominal_read_ranges,
    rssi_model_for,
    with_edges,
)
from rfid_core.sensor_model import RangeTableModel
from rfid_sim.truth_readers import PerTagScale, Realistic, TruthReader


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--draws', type=positive_int, default=400, help='draws per reader')
    ap.add_argument('--seed', type=nonnegative_int, default=1, help='seed of the draws')
    args = ap.parse_args()
    belief = RangeTableModel()
    fixed = {
        'belief (range table)': belief,
        'range x 0.85': TruthReader(belief, range_scale=0.85),
        'range x 1.25': TruthReader(belief, range_scale=1.25),
        'angles x (0.8, 1, 1.2)': TruthReader(belief, angle_scale=(0.8, 1.0, 1.2)),
        'soft edges 0.3 m': with_edges(belief, edge_width=0.3),
        'link budget like it': link_budget_like(belief, softness_db=1.0),
    }
    print('boresight read ranges (m), centre antenna, per intensity:')
    for name, model in fixed.items():
        ranges = boresight_read_ranges(model)[:, 1]
        print(f'  {name:26s} ' + ' '.join(f'{r:5.2f}' for r in ranges))
    factories = {
        'per tag, log-normal 2 dB': PerTagScale(belief, 'lognormal', sigma_db=2.0),
        'per tag, dipole +-45 deg': PerTagScale(belief, 'dipole'),
        'realistic': Realistic(belief),
    }
    print(f'longest read range / belief over {args.draws} draws (p5, p50, p95):')
    for name, f in factories.items():
        rng = np.random.default_rng(args.seed)
        ratio = [nominal_read_ranges(f(rng))[-1, 1] / belief.ranges[-1]
                 for _ in range(args.draws)]
        p5, p50, p95 = np.percentile(ratio, [5, 50, 95])
        print(f'  {name:26s} {p5:5.2f} {p50:5.2f} {p95:5.2f}')
    rm = rssi_model_for(belief)
    r = np.array([0.5, 1.0, 2.0, 4.0])
    pred = rm.predicted_dbm(r, np.zeros_like(r))[:, :, 1]
    print('predicted RSSI (dBm) on boresight, rows 0.5 / 1 / 2 / 4 m, columns per intensity:')
    for ri, row in zip(r, pred, strict=True):
        print(f'  {ri:4.1f} m ' + ' '.join(f'{v:7.1f}' for v in row))


if __name__ == '__main__':
    main()
