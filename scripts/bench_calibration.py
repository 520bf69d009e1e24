#!/usr/bin/env python3
"""The default on the physical readers before and after the guided calibration.

For each physical preset and each of its Monte Carlo tags (the tags and seeds of
``scripts/bench_physical.py`` and ``bench_montecarlo.py --preset P``): the shipped default as
the robot file configures it (``default, offset learnt``) with the shipped model, then the
same run with the sensor model, RSSI offset and RSSI ceiling a guided calibration of that
run's reader gives (:mod:`rfid_core.guided_calibration`, the procedure simulated on the same
physical reader with a wheel odometry's drift; a procedure the fit refuses is run again with
the tag further away, as the refusal asks). Prints a markdown table (the columns of
``bench_physical.py``) and the calibration's errors: the fitted boresight read ranges against
where P(found) is one half (per level, median |relative error|), the beam width's error.

Usage: source scripts/env.sh && python3 scripts/bench_calibration.py [--runs N]
       [--preset P ...] [--tag-distance M] [--strategy NAME]

``--strategy``: the Monte Carlo strategy calibrated (default ``default, offset learnt``;
e.g. ``default, offset learnt, body 0.17, antenna on its front edge`` for a body).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from rfid_core import guided_calibration as gc
from rfid_core.cli import positive_int
from rfid_eval.evaluate import calibrated as calibrated_scenario
from rfid_eval.evaluate import Evaluator, nominal_model, random_targets, truth_rng
from rfid_eval.montecarlo import PRESETS, strategy_by_name
from rfid_eval.truths import PHYSICAL, physical_factory
from rfid_sim.physical_reader import rician_db_samples

STRATEGY = 'default, offset learnt'
sys.path.insert(0, __file__.rsplit('/', 1)[0])
from bench_physical import HEAD, row  # noqa: E402


def median_ranges(rd) -> np.ndarray:
    """Where P(found) is one half on boresight: the fade-free budget plus the median fade."""
    med = float(np.median(rician_db_samples(rd.k_factor, 50_000, np.random.default_rng(0))))
    return np.array([rd._range_for_loss(tx + rd.antenna_gain_dbic + rd.link_db
                                        - rd.tag_sensitivity_dbm + med, rd.exponent)
                     for tx in rd.tx_dbm])


def calibrate(rd, seed: int, tag_distance: float) -> tuple[gc.GuidedFit | None, int]:
    """The guided calibration of ``rd``, done again as each refusal asks (the tag 1.5 m
    further, or the stations closer to it), three times at most (None: refused three times);
    and how many procedures were refused."""
    closest = 0.12
    for attempt in range(3):
        procedure = gc.Procedure(tag_distance=tag_distance, closest=closest)
        reads = gc.simulate(procedure, rd, np.random.default_rng([seed, 7, attempt]),
                            gc.Odometry())
        try:
            return gc.fit(reads, rd.plan.angles), attempt
        except ValueError as err:
            if 'closer' in str(err):
                closest = max(0.6 * closest, 0.05)
            else:
                tag_distance += 1.5
    return None, 3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--runs', type=positive_int, default=30, help='tags per preset')
    ap.add_argument('--preset', action='append', choices=PHYSICAL)
    ap.add_argument('--tag-distance', type=float, default=4.0)
    ap.add_argument('--strategy', default=STRATEGY, help='the strategy calibrated')
    args = ap.parse_args(argv)
    rows, errors = [], []
    for name in args.preset or PHYSICAL:
        preset = PRESETS[name]
        base = strategy_by_name(args.strategy).scenario(preset)
        family = physical_factory(preset.truth, nominal_model(base))
        targets = random_targets(args.runs, preset.seed)
        before, after, rel, beam, retries, failed = [], [], [], [], 0, 0
        for i, target in enumerate(targets):
            seed = preset.seed + i
            before.append(Evaluator(base).run(target, seed))
            rd = family(truth_rng(seed))
            fit, attempt = calibrate(rd, seed, args.tag_distance)
            retries += attempt
            if fit is None:  # not calibrated: the shipped model, as the robot would run
                failed += 1
                after.append(before[-1])
                continue
            rel.append(np.asarray(fit.ranges_m) / median_ranges(rd) - 1.0)
            beam.append(math.degrees(fit.hpbw - rd.hpbw))
            # the robot file's prior beside the calibration (docs/calibration.md, step 5):
            # the calibration's offset stddev, at least 2 dB
            params = gc.node_parameters(fit)
            sigma = max(params[gc.LOCALIZER].get('fusion.rssi_offset_sigma_db', 6.0), 2.0)
            calibrated = calibrated_scenario(base, params, rssi_offset_sigma_db=sigma)
            after.append(Evaluator(calibrated).run(target, seed))
            print(f'{name} {i + 1}/{args.runs}: before {before[-1].outcome}, after '
                  f'{after[-1].outcome}', file=sys.stderr, flush=True)
        rows += [row(name, args.strategy, before),
                 row(name, f'{args.strategy}, calibrated', after)]
        r = np.abs(np.array(rel))
        errors.append(f'| {name} | {args.runs} | {100 * np.median(r):.1f} % | '
                      f'{100 * np.quantile(r, 0.9):.1f} % | '
                      f'{np.median(np.abs(beam)):.1f} deg | {retries} | {failed} |')
    print(HEAD)
    print('\n'.join(rows))
    print('\n| preset | readers | range error, median | range error, p90 | beam error, median '
          '| procedures refused, then redone | readers not calibrated |\n'
          '|---|---|---|---|---|---|---|')
    print('\n'.join(errors))
    return 0


if __name__ == '__main__':
    sys.exit(main())
