"""Monte Carlo benchmark of approach strategies over random tags, with the headless evaluator.

A :class:`Preset` fixes the distribution a benchmark draws from: ``n`` tags uniform by area in
the reader's field (0.5 to 4 m, +-90 deg, :func:`rfid_eval.evaluate.random_targets` with the
preset's seed), and the disturbances every run of every strategy shares: read misses
(``p_miss``), a reader that reaches further than the localizer believes (``mismatch``: truth
read ranges = belief ranges * (1 + mismatch)), the truth reader (``truth``: a spec of
:mod:`rfid_eval.truths`, e.g. ``realistic``; drawn per run where it varies) and actuation noise
(per-window distance scale and heading errors). Run ``i`` uses seed ``seed + i`` for its reads,
its actuation and its truth (``default_rng([seed + i, 7])``), so every strategy meets the same
tags, the same readers and the same random streams, and a run's result depends only on its
(strategy, target, seed): the same in one process or in a pool of any size.

A :class:`Strategy` is a name and the :class:`rfid_eval.evaluate.Scenario` fields it sets; the
table :data:`STRATEGIES` holds them all, so adding a strategy is adding a row.

Success is the evaluator's: the planner said "arrived", the final true range is below eps, the
robot never came closer than the collision distance, all within the window budget.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
import multiprocessing
from typing import Any

from rfid_eval.evaluate import (
    Evaluator,
    models_of,
    random_targets,
    RunResult,
    Scenario,
    scenario_json,
)
from rfid_eval.truths import NOMINAL, REALISTIC


@dataclass(frozen=True)
class Preset:
    """The distribution of one benchmark: tags, read errors, model mismatch, actuation noise."""

    name: str
    p_miss: float = 0.0
    mismatch: float = 0.0
    distance_noise: float = 0.0
    heading_noise: float = 0.0
    seed: int = 1
    max_windows: int = 30
    truth: str = NOMINAL           # a spec of rfid_eval.truths

    def scenario_fields(self) -> dict[str, Any]:
        return {'p_miss': self.p_miss, 'mismatch': self.mismatch,
                'distance_noise': self.distance_noise, 'heading_noise': self.heading_noise,
                'max_windows': self.max_windows, 'truth': self.truth}


PRESETS: dict[str, Preset] = {
    # 5 % of reads missed, the reader reaching 10 % further than its model, 5 % distance scale
    # error and 0.05 rad (2.9 deg) heading error per window.
    'benchmark': Preset('benchmark', p_miss=0.05, mismatch=0.10, distance_noise=0.05,
                        heading_noise=0.05),
    'noise-free': Preset('noise-free'),
    # A real deployment (rfid_core.reader_truth.Realistic over the belief: a link-budget
    # reader with soft edges, tag orientation and spread, power-step, surroundings and beam
    # errors drawn per run, 2 dB fading per read, 5 % misses, 1 % false reads) with the
    # benchmark's belief (5 % misses) and actuation noise.
    'realistic': Preset('realistic', p_miss=0.05, distance_noise=0.05, heading_noise=0.05,
                        truth=REALISTIC),
    # The benchmark with a reader whose read ranges are 20 % shorter / longer than the model.
    'short20': Preset('short20', p_miss=0.05, mismatch=-0.20, distance_noise=0.05,
                      heading_noise=0.05),
    'long20': Preset('long20', p_miss=0.05, mismatch=0.20, distance_noise=0.05,
                     heading_noise=0.05),
}


@dataclass(frozen=True)
class Strategy:
    """A named set of Scenario fields (mode, alpha, method, ...)."""

    name: str
    settings: Mapping[str, Any] = field(default_factory=dict)

    def scenario(self, preset: Preset) -> Scenario:
        """The scenario of this strategy under ``preset``; ValueError for an unknown field."""
        known = {f.name for f in fields(Scenario)}
        unknown = sorted(set(self.settings) - known)
        if unknown:
            raise ValueError(f'strategy {self.name}: unknown Scenario field(s) {unknown}')
        # A strategy's own fields win over the preset's (e.g. a strategy without misses).
        return replace(Scenario(), **{**preset.scenario_fields(), **dict(self.settings)})


STRATEGIES: tuple[Strategy, ...] = (
    *(Strategy(f'paper a={a} grid', {'mode': 'paper', 'alpha': a, 'method': 'grid'})
      for a in (0.3, 0.5, 0.7)),
    *(Strategy(f'paper a={a} fused', {'mode': 'paper', 'alpha': a, 'method': 'fused'})
      for a in (0.3, 0.5, 0.7)),
    Strategy('naive fused', {'mode': 'naive', 'method': 'fused'}),
    Strategy('robust fused', {'mode': 'robust', 'method': 'fused'}),
    Strategy('active fused', {'mode': 'active', 'method': 'fused'}),
    Strategy('active fused, lower bound', {'mode': 'active', 'method': 'fused',
                                           'use_range_lower': True}),
    Strategy('active fused, stand-off 0.10', {'mode': 'active', 'method': 'fused',
                                              'standoff': 0.10, 'min_distance': 0.05}),
    Strategy('active adaptive', {'mode': 'active', 'method': 'adaptive'}),
    # More power levels (rfid_core.sensor_model.level_set): read ranges down to 0.25 m.
    *(Strategy(f'active {m}, {n} levels', {'mode': 'active', 'method': m, 'levels': n})
      for m in ('fused', 'adaptive') for n in (6, 8)),
)


def strategy_by_name(name: str) -> Strategy:
    for s in STRATEGIES:
        if s.name == name:
            return s
    raise ValueError(f'unknown strategy {name!r}; known: {[s.name for s in STRATEGIES]}')


# -- running -------------------------------------------------------------------------------

_EVALUATORS: dict[Scenario, Evaluator] = {}
# The scenarios of the batch a pool worker runs (set once per worker: a scenario whose truth
# is a model object would otherwise arrive as a new object, and miss the cache, every job).
_BATCH: list[Scenario] = []


def run_one(scenario: Scenario, target: tuple[float, float], seed: int) -> RunResult:
    """One approach, without its per-window log (an evaluator is cached per scenario)."""
    ev = _EVALUATORS.get(scenario)
    if ev is None:
        ev = _EVALUATORS[scenario] = Evaluator(scenario)
    r = ev.run(target, seed)
    r.log = []
    return r


def _init_batch(scenarios: Sequence[Scenario]) -> None:
    _BATCH[:] = scenarios


def _job(args: tuple[int, int, tuple[float, float], int]) -> tuple[int, RunResult]:
    key, k, target, seed = args
    return key, run_one(_BATCH[k], target, seed)


def run_benchmark(preset: Preset, strategies: Sequence[Strategy], n: int, workers: int = 2,
                  progress: Callable[[int, int], None] | None = None
                  ) -> dict[str, list[RunResult]]:
    """``n`` runs of every strategy on the preset's tags; results in run order per strategy.

    ``workers`` > 1 uses a process pool of that size; results do not depend on it.
    """
    if n < 1:
        raise ValueError(f'n must be >= 1, got {n}')
    targets = random_targets(n, preset.seed)
    scenarios = [s.scenario(preset) for s in strategies]
    for sc in scenarios:
        models_of(sc)  # a bad scenario fails here, with its reason, not in a worker
    jobs = [(k * n + i, k, targets[i], preset.seed + i)
            for k in range(len(scenarios)) for i in range(n)]
    out: list[RunResult | None] = [None] * len(jobs)
    if workers > 1:
        ctx = multiprocessing.get_context('spawn')
        with ctx.Pool(workers, initializer=_init_batch, initargs=(scenarios,)) as pool:
            for done, (key, r) in enumerate(pool.imap_unordered(_job, jobs, chunksize=4), 1):
                out[key] = r
                if progress:
                    progress(done, len(jobs))
    else:
        _init_batch(scenarios)
        for done, job in enumerate(jobs, 1):
            key, r = _job(job)
            out[key] = r
            if progress:
                progress(done, len(jobs))
    return {s.name: list(out[k * n:(k + 1) * n]) for k, s in enumerate(strategies)}




def markdown_table(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """One row per strategy."""
    head = ('| strategy | success | 95 % CI | windows mean / median / p95 '
            '| time (s) mean / median / p95 | path (m) mean / median / p95 '
            '| closest (m) min / median | collisions | false arrivals |')
    lines = [head, '|' + '---|' * 9]
    for name, s in summaries.items():
        lo, hi = s['success_ci95']
        lines.append(
            f"| {name} | {100 * s['success_rate']:.1f} % | {100 * lo:.1f} to {100 * hi:.1f} % "
            f"| {s['windows_mean']:.1f} / {s['windows_median']:.0f} / {s['windows_p95']:.0f} "
            f"| {s['time_mean']:.0f} / {s['time_median']:.0f} / {s['time_p95']:.0f} "
            f"| {s['path_mean']:.2f} / {s['path_median']:.2f} / {s['path_p95']:.2f} "
            f"| {s['closest_min']:.3f} / {s['closest_median']:.3f} | {s['collisions']} "
            f"| {s['false_arrivals']} |")
    return '\n'.join(lines)


def plot_success_vs_time(summaries: Mapping[str, Mapping[str, Any]], path: str,
                         title: str = '') -> None:
    """Success rate against mean travel time, one labelled point per strategy."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for k, (name, s) in enumerate(summaries.items()):
        lo, hi = s['success_ci95']
        rate = 100 * s['success_rate']
        ax.errorbar([s['time_mean']], [rate], yerr=[[rate - 100 * lo], [100 * hi - rate]],
                    fmt='o', capsize=3)
        ax.annotate(name, (s['time_mean'], rate), textcoords='offset points',
                    xytext=(6, 6 - 11 * (k % 3)),
                    fontsize=8)
    ax.set_xlabel('mean travel time (s)')
    ax.set_ylabel('success rate (%), 95 % interval')
    ax.set_ylim(-3, 103)
    ax.grid(True, lw=0.3)
    ax.set_title(title or 'robustness against speed')
    fig.savefig(path, dpi=120, bbox_inches='tight')
    plt.close(fig)


def to_json(preset: Preset, strategies: Sequence[Strategy],
            results: Mapping[str, Sequence[RunResult]],
            summaries: Mapping[str, Mapping[str, Any]], **extra: Any) -> dict[str, Any]:
    """Everything needed to redo or re-analyse a benchmark."""
    return {
        'preset': asdict(preset),
        'strategies': [{'name': s.name, 'scenario': scenario_json(s.scenario(preset))}
                       for s in strategies],
        'summaries': dict(summaries),
        'runs': {name: [asdict(r) for r in rs] for name, rs in results.items()},
        **extra,
    }
