#!/usr/bin/env python3
"""Benchmark the localizer's estimators on simulated scans; prints markdown tables.

Every method sees the very same scans: a tag is placed at random in front of the robot, the
robot scans, drives a third of the way along the true line of sight and scans again, three
scans in all. ``grid`` and ``ml`` estimate each scan on its own; ``fused`` is reported after
its first, second and third scan, and so is ``adaptive`` (fused with the reader's range scale
learnt). Errors are binned by the true distance at scan time.

Scenarios: the truth is the localizer's own model (perfect); the truth misses 5 % of the
reads the localizer's model expects; the truth's read ranges are 10 % longer than the
localizer's; 20 % shorter; 20 % longer (truth readers of rfid_sim.truth_readers).

Then the scale learnt along approaches: the robot starts 4 m from a tag (bearing within
+-60 deg), turns to the true line of sight and drives 0.35 m after every scan; the table
gives the scale error and stddev after each scan of the default localizer (adaptive, fed the
reads' RSSI) and of ``adaptive`` without RSSI, and how often the truth is within two
stddevs.

Last, the update times (median and p99) of ``fused`` and ``adaptive`` on the bench scans and
along the approaches, with the machine's load average: wall-clock times (a load above the
core count inflates them) and CPU times of the calling thread (quote these on a shared
machine).

``--belief robust`` times the link-budget belief of docs/belief.md instead of the range
table (rfid_core.sensor_model.link_budget_for_levels, its grid radius, the RSSI's ceiling,
outlier scans and 3 dB fade); the truths stay the range tables.

Usage (after `source scripts/env.sh`): python3 scripts/bench_localization.py [--tags N]
[--levels N] [--timings-only] [--belief range_table|robust]
"""

from __future__ import annotations

import argparse
from functools import partial
import math
import os
import time

import numpy as np

from rfid_core.cli import nonnegative_int, positive_int
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import (
    BELIEF_RADIUS,
    DEFAULT_LEVELS,
    level_set,
    link_budget_for_levels,
    RangeTableModel,
    ScanPlan,
    SensorModel,
)
from rfid_core.units import wrap_angle
from rfid_eval.evaluate import with_rssi_stream
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import make_estimator
from rfid_sim.truth_readers import TruthReader

BANDS = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0))
N_SCANS = 3


def localizer_model(levels: int = 4, p_miss: float = 0.02,
                    range_factor: float = 1.0) -> RangeTableModel:
    """The model of the system's ``levels`` power levels (:func:`level_set`: 4 is the paper's
    3/6/9/12 dB at 1 to 4 m, 8 adds levels down to 0.25 m), three angles."""
    intensities, ranges = level_set(levels)
    plan = ScanPlan(intensities_db=intensities)
    return RangeTableModel(plan, ranges=tuple(range_factor * r for r in ranges),
                           p_miss=p_miss, p_false=0.01)


def scenarios(levels: int = 4) -> dict[str, SensorModel]:
    base = localizer_model(levels)
    return {
        'perfect model': base,
        '5 % misses': localizer_model(levels, p_miss=0.05),
        'ranges +10 %': localizer_model(levels, range_factor=1.1),
        'ranges -20 %': TruthReader(base, range_scale=0.8),
        'ranges +20 %': TruthReader(base, range_scale=1.2),
    }


APPROACH_SCANS = 11
APPROACH_STEP = 0.35  # m driven toward the tag after each scan


# The fused estimators' settings of the belief benchmarked (--belief robust sets them).
FUSED_SETTINGS: dict[str, object] = {}
ROBUST_SETTINGS: dict[str, object] = {'radius': BELIEF_RADIUS, 'rssi_ceiling_dbm': -32.0,
                                      'rssi_outlier_share': 0.05, 'rssi_fading_db': 3.0,
                                      'range_sd_share': 0.25}


def scale_learning(model: SensorModel, book: Codebook, n_tags: int, seed: int,
                   timings: dict[str, list[tuple[float, float]]], quiet: bool = False) -> None:
    """Print the scale-learning estimates' scale error against the scans of an approach (the
    default, fed the reads' RSSI, and without it); time ``fused`` on the same scans."""
    if not quiet:
        print('### scale learnt along approaches\n')
        print('| truth scale | scan | true range (m) med | localizer | found '
              '| scale err med / p95 | scale stddev med | truth within 2 sd |')
        print('|---|---|---|---|---|---|---|---|')
    est = make_estimator('adaptive', model, book, **FUSED_SETTINGS)
    fused = make_estimator('fused', model, book, **FUSED_SETTINGS)
    # the localizer's default: adaptive, fed the reads' RSSI (M100-like, from the truth)
    with_rssi = make_estimator('adaptive', model, book, **FUSED_SETTINGS)
    labels = ('adaptive + rssi (default)', 'adaptive')
    for s_true in (0.8, 1.0, 1.2):
        truth = TruthReader(model, range_scale=s_true)
        rng = np.random.default_rng(seed)
        # RSSI noise from a stream of its own: the codes are those of truth.sample
        reporting = with_rssi_stream(truth, np.random.default_rng([seed, 11]))
        rows = {label: [{'r': [], 'e': [], 'sd': [], 'in': [], 'n': []}
                        for _ in range(APPROACH_SCANS)] for label in labels}
        for _ in range(n_tags):
            b = rng.uniform(-math.pi / 3, math.pi / 3)
            tag = (4.0 * math.cos(b), 4.0 * math.sin(b))
            pose = Pose2D()
            est.reset()
            fused.reset()
            with_rssi.reset()
            for k in range(APPROACH_SCANS):
                lx, ly = pose.to_local(*tag)
                code, rssi = reporting.sample_with_rssi(np.array(lx), np.array(ly), rng)
                plain = timed(timings, 'adaptive update (approaches)',
                              partial(est.update, code, pose))
                timed(timings, 'fused update (approaches)', partial(fused.update, code, pose))
                default = timed(timings, 'adaptive + rssi update (approaches; the default)',
                                partial(with_rssi.update, code, pose, rssi))
                for label, e in zip(labels, (default, plain), strict=True):
                    row = rows[label][k]
                    row['r'].append(math.hypot(lx, ly))
                    row['n'].append(float(e.found))
                    if e.found:
                        err = e.range_scale - s_true
                        row['e'].append(abs(err))
                        row['sd'].append(e.range_scale_stddev)
                        row['in'].append(float(abs(err) <= 2.0 * e.range_scale_stddev))
                step = min(APPROACH_STEP, max(0.0, math.hypot(lx, ly) - 0.1))
                pose = pose.compose_motion(math.atan2(ly, lx), step)
        for label in labels:
            for k, row in enumerate(rows[label]):
                if not row['e'] or quiet:
                    continue
                e = np.asarray(row['e'])
                print(f'| {s_true:g} | {k + 1} | {np.median(row["r"]):.2f} | {label} '
                      f'| {100 * np.mean(row["n"]):.0f} % '
                      f'| {np.median(e):.3f} / {np.percentile(e, 95):.3f} '
                      f'| {np.median(row["sd"]):.3f} | {100 * np.mean(row["in"]):.0f} % |')
    if not quiet:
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


def timed(timings: dict[str, list[tuple[float, float]]], key: str, call):
    """Run ``call``; record its wall-clock and CPU time under ``key``.

    CPU is the calling thread's time: the updates are single-threaded, while the process
    time would also count the BLAS worker threads that spin after another estimator's
    matrix product (``ml``, the codebook), on whichever call comes next.
    """
    t, c = time.perf_counter(), time.thread_time()
    out = call()
    timings[key].append((time.perf_counter() - t, time.thread_time() - c))
    return out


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
    ap.add_argument('--levels', type=positive_int, default=DEFAULT_LEVELS,
                    help='power levels of the scan plan (rfid_core.sensor_model.level_set)')
    ap.add_argument('--timings-only', action='store_true',
                    help='print only the timings (the same scans, no error tables)')
    ap.add_argument('--belief', choices=('range_table', 'robust'), default='range_table',
                    help="the localizer's model: the range table or docs/belief.md's")
    args = ap.parse_args()
    quiet = args.timings_only
    load0 = os.getloadavg()
    if args.belief == 'robust':
        model = link_budget_for_levels(args.levels, p_miss=0.02, p_false=0.01)
        FUSED_SETTINGS.update(ROBUST_SETTINGS)
    else:
        model = localizer_model(args.levels)
    t0 = time.perf_counter()
    book = Codebook.generate(model)
    t_book = time.perf_counter() - t0
    grid = make_estimator('grid', model, book)
    ml = make_estimator('ml', model, book)
    fused = make_estimator('fused', model, book, **FUSED_SETTINGS)
    adaptive = make_estimator('adaptive', model, book, **FUSED_SETTINGS)
    timings: dict[str, list[tuple[float, float]]] = {
        k: [] for k in ('decode (grid)', 'ml update', 'fused update', 'adaptive update',
                        'fused update (approaches)', 'adaptive update (approaches)',
                        'adaptive + rssi update (approaches; the default)')}
    print(f'localizer model: {model.to_params()}')
    print(f'codebook: {len(book.cells)} cells, generated in {t_book:.2f} s\n')
    for name, truth in scenarios(args.levels).items():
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
                for label, key, est in (('grid', 'decode (grid)', grid), ('ml', 'ml update', ml),
                                        (f'fused, scan {k + 1}', 'fused update', fused),
                                        (f'adaptive, scan {k + 1}', 'adaptive update',
                                         adaptive)):
                    out[label] = timed(timings, key, partial(est.update, code, pose))
                if band is None or quiet:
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
        if quiet:
            continue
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
    scale_learning(model, book, max(1, args.tags // 3), args.seed, timings, quiet)
    load1 = os.getloadavg()
    print('### timings\n')
    print(f'{args.levels} levels x {model.plan.n_angles} angles; machine: '
          f'{os.cpu_count()} cores, load average (1, 5, 15 min) at the start '
          f'{load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, at the end '
          f'{load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}\n')
    print('| step | calls | median (ms) | p99 (ms) | max (ms) | CPU median / p99 (ms) |')
    print('|---|---|---|---|---|---|')
    for step, ts in timings.items():
        v = np.asarray(ts).reshape(-1, 2) * 1e3
        w, c = v[:, 0], v[:, 1]
        print(f'| {step} | {w.size} | {np.median(w):.3f} | {np.percentile(w, 99):.3f} '
              f'| {w.max():.3f} | {np.median(c):.3f} / {np.percentile(c, 99):.3f} |')
    print('\n(CPU: the thread time of the call, what the load does not add; wall-clock '
          'figures include the waits for a core.)')


if __name__ == '__main__':
    main()
