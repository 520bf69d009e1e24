#!/usr/bin/env python3
"""Benchmark the localizer's estimators on simulated scans; prints markdown tables.

Every method sees the very same scans: a tag is placed at random in front of the robot, the
robot scans, drives a third of the way along the true line of sight and scans again, three
scans in all. ``grid`` and ``ml`` estimate each scan on its own; ``fused`` is reported after
its first, second and third scan, and so is ``adaptive`` (fused with the reader's range scale
learnt). Errors are binned by the true distance at scan time.

Scenarios: the truth is the localizer's own model (perfect); the truth misses 5 % of the
reads the localizer's model expects; the truth's read ranges are 10 % longer than the
localizer's; 20 % shorter; 20 % longer (truth readers of rfid_core.reader_truth).

Then the scale learnt along approaches: the robot starts 4 m from a tag (bearing within
+-60 deg), turns to the true line of sight and drives 0.35 m after every scan; the table
gives the adaptive estimate's scale error and stddev after each scan, and how often the
truth is within two stddevs.

Usage: PYTHONPATH=rfid_core:rfid_localizer python scripts/bench_localization.py [--tags N]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from rfid_core.cli import nonnegative_int, positive_int
from rfid_core.kinematics import Pose2D
from rfid_core.reader_truth import TruthReader
from rfid_core.sensor_model import RangeTableModel, SensorModel
from rfid_core.units import wrap_angle
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import make_estimator

BANDS = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0))
N_SCANS = 3


def localizer_model() -> RangeTableModel:
    return RangeTableModel(p_miss=0.02, p_false=0.01)


def scenarios() -> dict[str, SensorModel]:
    base = localizer_model()
    return {
        'perfect model': base,
        '5 % misses': RangeTableModel(p_miss=0.05, p_false=0.01),
        'ranges +10 %': RangeTableModel(ranges=tuple(1.1 * r for r in base.ranges),
                                        p_miss=0.02, p_false=0.01),
        'ranges -20 %': TruthReader(base, range_scale=0.8),
        'ranges +20 %': TruthReader(base, range_scale=1.2),
    }


APPROACH_SCANS = 11
APPROACH_STEP = 0.35  # m driven toward the tag after each scan


def scale_learning(model: SensorModel, book: Codebook, n_tags: int, seed: int,
                   timings: list[float]) -> None:
    """Print the adaptive estimate's scale error against the scans of an approach."""
    print('### scale learnt along approaches\n')
    print('| truth scale | scan | true range (m) med | found | scale err med / p95 '
          '| scale stddev med | truth within 2 sd |')
    print('|---|---|---|---|---|---|---|')
    est = make_estimator('adaptive', model, book)
    for s_true in (0.8, 1.0, 1.2):
        truth = TruthReader(model, range_scale=s_true)
        rng = np.random.default_rng(seed)
        rows: list[dict[str, list[float]]] = [
            {'r': [], 'e': [], 'sd': [], 'in': [], 'n': []} for _ in range(APPROACH_SCANS)]
        for _ in range(n_tags):
            b = rng.uniform(-math.pi / 3, math.pi / 3)
            tag = (4.0 * math.cos(b), 4.0 * math.sin(b))
            pose = Pose2D()
            est.reset()
            for k in range(APPROACH_SCANS):
                lx, ly = pose.to_local(*tag)
                code = truth.sample(np.array(lx), np.array(ly), rng)
                t = time.perf_counter()
                e = est.update(code, pose)
                timings.append(time.perf_counter() - t)
                row = rows[k]
                row['r'].append(math.hypot(lx, ly))
                row['n'].append(float(e.found))
                if e.found:
                    err = e.range_scale - s_true
                    row['e'].append(abs(err))
                    row['sd'].append(e.range_scale_stddev)
                    row['in'].append(float(abs(err) <= 2.0 * e.range_scale_stddev))
                step = min(APPROACH_STEP, max(0.0, math.hypot(lx, ly) - 0.1))
                pose = pose.compose_motion(math.atan2(ly, lx), step)
        for k, row in enumerate(rows):
            if not row['e']:
                continue
            e = np.asarray(row['e'])
            print(f'| {s_true:g} | {k + 1} | {np.median(row["r"]):.2f} '
                  f'| {100 * np.mean(row["n"]):.0f} % '
                  f'| {np.median(e):.3f} / {np.percentile(e, 95):.3f} '
                  f'| {np.median(row["sd"]):.3f} | {100 * np.mean(row["in"]):.0f} % |')
    print()


def simulate(truth: SensorModel, n_tags: int, rng: np.random.Generator):
    """Per tag: the codes and the true relative position and pose of each scan."""
    runs = []
    for _ in range(n_tags):
        r, b = rng.uniform(0.3, 4.0), rng.uniform(-0.45 * math.pi, 0.45 * math.pi)
        tag = (r * math.cos(b), r * math.sin(b))
        pose = Pose2D()
        scans = []
        for _ in range(N_SCANS):
            lx, ly = pose.to_local(*tag)
            code = truth.sample(np.array(lx), np.array(ly), rng)
            scans.append((code, pose, lx, ly))
            pose = pose.compose_motion(math.atan2(ly, lx), math.hypot(lx, ly) / 3.0)
        runs.append(scans)
    return runs


def stats(values: list[float]) -> str:
    if not values:
        return '- / - / -'
    v = np.asarray(values)
    return f'{np.median(v):.2f} / {np.percentile(v, 95):.2f} / {v.max():.2f}'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--tags', type=positive_int, default=300, help='tags per scenario')
    ap.add_argument('--seed', type=nonnegative_int, default=2012, help='seed of the tags')
    args = ap.parse_args()
    model = localizer_model()
    t0 = time.perf_counter()
    book = Codebook.generate(model)
    t_book = time.perf_counter() - t0
    grid = make_estimator('grid', model, book)
    ml = make_estimator('ml', model, book)
    fused = make_estimator('fused', model, book)
    adaptive = make_estimator('adaptive', model, book)
    timings: dict[str, list[float]] = {'decode (grid)': [], 'ml update': [], 'fused update': [],
                                       'adaptive update': [],
                                       'adaptive update (approaches)': []}
    print(f'localizer model: {model.to_params()}')
    print(f'codebook: {len(book.cells)} cells, generated in {t_book:.2f} s\n')
    for name, truth in scenarios().items():
        rng = np.random.default_rng(args.seed)
        runs = simulate(truth, args.tags, rng)
        # rows: (method label, band) -> lists of errors; found counts
        errs: dict[tuple[str, int], dict[str, list[float]]] = {}
        counts: dict[tuple[str, int], list[int]] = {}
        for scans in runs:
            fused.reset()
            adaptive.reset()
            for k, (code, pose, lx, ly) in enumerate(scans):
                r_true, b_true = math.hypot(lx, ly), math.atan2(ly, lx)
                band = next((i for i, (lo, hi) in enumerate(BANDS) if lo <= r_true < hi), None)
                out = {}
                t = time.perf_counter()
                out['grid'] = grid.update(code, pose)
                timings['decode (grid)'].append(time.perf_counter() - t)
                t = time.perf_counter()
                out['ml'] = ml.update(code, pose)
                timings['ml update'].append(time.perf_counter() - t)
                t = time.perf_counter()
                out[f'fused, scan {k + 1}'] = fused.update(code, pose)
                timings['fused update'].append(time.perf_counter() - t)
                t = time.perf_counter()
                out[f'adaptive, scan {k + 1}'] = adaptive.update(code, pose)
                timings['adaptive update'].append(time.perf_counter() - t)
                if band is None:
                    continue
                for label, e in out.items():
                    key = (label, band)
                    c = counts.setdefault(key, [0, 0])
                    c[1] += 1
                    if not e.found:
                        continue
                    c[0] += 1
                    d = errs.setdefault(key, {'r': [], 'b': [], 'p': []})
                    d['r'].append(abs(e.range - r_true))
                    d['b'].append(abs(wrap_angle(e.bearing - b_true)))
                    d['p'].append(math.hypot(e.x - lx, e.y - ly))
        print(f'### {name}\n')
        print('| method | true range (m) | scans | found | range err (m) med/p95/max '
              '| bearing err (rad) med/p95/max | position err (m) med/p95/max |')
        print('|---|---|---|---|---|---|---|')
        labels = (['grid', 'ml'] + [f'fused, scan {k + 1}' for k in range(N_SCANS)]
                  + [f'adaptive, scan {k + 1}' for k in range(N_SCANS)])
        for label in labels:
            for band, (lo, hi) in enumerate(BANDS):
                key = (label, band)
                if key not in counts:
                    continue
                found, total = counts[key]
                d = errs.get(key, {'r': [], 'b': [], 'p': []})
                print(f'| {label} | {lo:g}-{hi:g} | {total} | {100.0 * found / total:.0f} % '
                      f'| {stats(d["r"])} | {stats(d["b"])} | {stats(d["p"])} |')
        print()
    scale_learning(model, book, max(1, args.tags // 3), args.seed,
                   timings['adaptive update (approaches)'])
    print('### timings\n')
    print('| step | calls | median (ms) | p99 (ms) |')
    print('|---|---|---|---|')
    for step, ts in timings.items():
        v = np.asarray(ts) * 1e3
        print(f'| {step} | {v.size} | {np.median(v):.3f} | {np.percentile(v, 99):.3f} |')


if __name__ == '__main__':
    main()
