"""The paper's trade-off measured: success rate against mean time to arrival over alpha.

The paper's conclusion is a curve: a conservative first window (small alpha) is robust, an
aggressive one fast. :func:`run_sweep` draws it with the Monte Carlo benchmark
(:func:`rfid_eval.montecarlo.run_benchmark`, its presets' tags and disturbances) for every
alpha of :data:`ALPHAS` on every curve of :data:`CURVES`, plus the project's default system
as a point (:data:`POINTS`), under each preset asked for:

* ``grid, paper reader``: the paper's system, the single-scan grid localizer on the ``paper``
  reader (:mod:`rfid_core.readers`), paper mode with the paper's cost as printed (the heading
  term is kept inside eps, ``gate_heading=False``);
* ``grid + near-edge clamp, paper reader``: the same with the planner's near-edge clamp
  (:data:`NEAR_EDGE`);
* ``fused, paper reader``: the same planner and reader with the fused localizer;
* ``fused, default reader``: the project's paper mode (its own cost) on the default reader;
* ``active (default)``: the project's default planner (active mode, fused, default reader).

Per strategy: the success rate with its 95 % Wilson interval, and the mean time to arrival
(windows times the window, over the successful runs) with a 95 % interval of the mean
(normal, 1.96 standard errors).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import math
from typing import Any

import numpy as np

from rfid_eval.evaluate import AS_PRINTED, PAPER_TIMING, RunResult, summarize
from rfid_eval.montecarlo import Preset, PRESETS, run_benchmark, Strategy

ALPHAS: tuple[float, ...] = tuple(round(0.1 * k, 1) for k in range(1, 10))
SWEEP_PRESETS: tuple[str, ...] = ('benchmark', 'noise-free')

# The planner's near-edge clamp (ApproachSettings.use_range_lower) as the paper's system
# takes it: a window never ends nearer the tag than the grid cell's inner edge less 5 cm
# (min_distance; the 5 cm that count as touching), and where the cell reaches the robot (its
# inner edge at 0: the side cells beyond the 3 dB beams) the robot turns to the estimate
# without driving (creep 0) and looks again, the tag then ahead, where the 3 dB beam tells
# the band from the innermost cells. The planner node takes the same three values.
NEAR_EDGE: dict[str, Any] = {'use_range_lower': True, 'min_distance': 0.05, 'creep': 0.0}

# The curves reproduce the paper's system: its four power levels (levels=4), whatever the
# project's default plan, and no near-edge clamp unless named; the point is the project's
# default system as shipped.
CURVES: Mapping[str, Mapping[str, Any]] = {
    'grid, paper reader': {'mode': 'paper', 'method': 'grid', 'reader': 'paper',
                           'gate_heading': False, **AS_PRINTED},
    'grid + near-edge clamp, paper reader': {'mode': 'paper', 'method': 'grid',
                                             'reader': 'paper', 'gate_heading': False,
                                             **AS_PRINTED, **NEAR_EDGE},
    'fused, paper reader': {'mode': 'paper', 'method': 'fused', 'reader': 'paper',
                            'gate_heading': False, **AS_PRINTED},
    'fused, default reader': {'mode': 'paper', 'method': 'fused', **AS_PRINTED},
}
POINTS: Mapping[str, Mapping[str, Any]] = {
    'active (default)': {'mode': 'active', 'method': 'fused'},
}


def strategy_name(curve: str, alpha: float) -> str:
    """The name of one alpha's strategy on a curve."""
    return f'{curve}, a={alpha:.1f}'


def sweep_strategies(alphas: Sequence[float] = ALPHAS,
                     curves: Mapping[str, Mapping[str, Any]] = CURVES,
                     points: Mapping[str, Mapping[str, Any]] = POINTS) -> list[Strategy]:
    """One strategy per (curve, alpha), then the points, all on the paper's clock
    (:data:`~rfid_eval.evaluate.PAPER_TIMING`: fixed windows, scans in no time, so the
    times compare with the paper's); ValueError for an alpha not in [0, 1]."""
    for a in alphas:
        if isinstance(a, bool) or not (isinstance(a, (int, float)) and 0.0 <= a <= 1.0):
            raise ValueError(f'alpha must be in [0, 1], got {a!r}')
    out = [Strategy(strategy_name(c, a), {**PAPER_TIMING, **settings, 'alpha': float(a)})
           for c, settings in curves.items() for a in alphas]
    out += [Strategy(name, {**PAPER_TIMING, **settings}) for name, settings in points.items()]
    return out


def arrival_time(results: Sequence[RunResult]) -> tuple[float, float, float]:
    """Mean time to arrival (s) over the successful runs, and its 95 % interval (NaN: none)."""
    t = np.array([r.travel_time for r in results if r.success], dtype=float)
    if t.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(t.mean())
    half = 1.96 * float(t.std(ddof=1)) / math.sqrt(t.size) if t.size > 1 else 0.0
    return mean, mean - half, mean + half


def summary_of(results: Sequence[RunResult], preset: Preset) -> dict[str, Any]:
    """The Monte Carlo summary plus the time to arrival and its interval."""
    s = summarize(results)
    mean, lo, hi = arrival_time(results)
    return {**s, 'arrival_time_mean': mean, 'arrival_time_ci95': [lo, hi]}


def run_sweep(n: int, presets: Sequence[str] = SWEEP_PRESETS,
              strategies: Sequence[Strategy] | None = None, workers: int = 2,
              progress: Callable[[str, int, int], None] | None = None
              ) -> dict[str, dict[str, dict[str, Any]]]:
    """``{preset: {strategy: summary}}`` over ``n`` tags of each preset."""
    strategies = list(strategies) if strategies is not None else sweep_strategies()
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name in presets:
        if name not in PRESETS:
            raise ValueError(f'unknown preset {name!r}; known: {sorted(PRESETS)}')
        preset = PRESETS[name]
        cb = None if progress is None else (lambda d, t, _n=name: progress(_n, d, t))
        results = run_benchmark(preset, strategies, n, workers, cb)
        out[name] = {s.name: summary_of(results[s.name], preset) for s in strategies}
    return out


def _split(name: str) -> tuple[str, float | None]:
    curve, sep, tail = name.rpartition(', a=')
    return (curve, float(tail)) if sep else (name, None)


def markdown_table(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """One row per strategy: success rate, its interval, mean time to arrival, its interval,
    collisions, false arrivals, runs that ran out of windows."""
    lines = ['| localizer, reader | alpha | success | 95 % CI | time to arrival (s) | 95 % CI '
             '| collisions | false arrivals | out of windows |',
             '|' + '---|' * 9]
    for name, s in summaries.items():
        curve, alpha = _split(name)
        lo, hi = s['success_ci95']
        tlo, thi = s['arrival_time_ci95']
        mean = s['arrival_time_mean']
        t = '-' if math.isnan(mean) else f'{mean:.0f}'
        ti = '-' if math.isnan(mean) else f'{tlo:.0f} to {thi:.0f}'
        lines.append(f"| {curve} | {'-' if alpha is None else f'{alpha:.1f}'} "
                     f"| {100 * s['success_rate']:.1f} % | {100 * lo:.0f} to {100 * hi:.0f} % "
                     f"| {t} | {ti} | {s['collisions']} | {s['false_arrivals']} "
                     f"| {s['outcomes'].get('max windows', 0)} |")
    return '\n'.join(lines)


def plot_tradeoff(sweeps: Mapping[str, Mapping[str, Mapping[str, Any]]], path: str,
                  n: int | None = None) -> None:
    """Success rate against mean time to arrival, one panel per preset, one line per curve
    (labelled by alpha), the points as markers; both with 95 % intervals. A strategy no run
    of which arrived has no time and is left out of the figure (not of the table)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sweeps), figsize=(7.0 * len(sweeps), 5.2), squeeze=False)
    colours = plt.get_cmap('tab10').colors
    for ax, (preset, summaries) in zip(axes[0], sweeps.items(), strict=True):
        curves: dict[str, list[tuple[float | None, Mapping[str, Any]]]] = {}
        for name, s in summaries.items():
            curve, alpha = _split(name)
            curves.setdefault(curve, []).append((alpha, s))
        for k, (curve, rows) in enumerate(curves.items()):
            c = colours[k % len(colours)]
            xs, ys = [], []
            for alpha, s in rows:
                rate = 100 * s['success_rate']
                lo, hi = s['success_ci95']
                t = s['arrival_time_mean']
                tlo, thi = s['arrival_time_ci95']
                if math.isnan(t):
                    continue  # no run arrived: no time to draw (the table has the rate)
                x = t
                xerr = [[t - tlo], [thi - t]]
                ax.errorbar([x], [rate], xerr=xerr, yerr=[[rate - 100 * lo], [100 * hi - rate]],
                            fmt='s' if alpha is None else 'o', color=c, capsize=2, ms=5,
                            label=curve if not xs else None)
                if alpha is not None:
                    ax.annotate(f'{alpha:.1f}', (x, rate), textcoords='offset points',
                                xytext=(4, 3), fontsize=7, color=c)
                xs.append(x)
                ys.append(rate)
            if len(xs) > 1:
                ax.plot(xs, ys, '-', color=c, lw=0.8)
        ax.set_xlabel('mean time to arrival of the successful runs (s), 95 % interval')
        ax.set_ylabel('success rate (%), 95 % interval')
        ax.set_ylim(-3, 103)
        ax.grid(True, lw=0.3)
        ax.set_title(f'{preset}' + (f', {n} tags' if n else '') + ' (labels: alpha)')
        ax.legend(fontsize=8, loc='lower right')
    fig.suptitle('The trade-off of the first window: robust (small alpha) against fast')
    fig.savefig(path, dpi=110, bbox_inches='tight')
    plt.close(fig)
