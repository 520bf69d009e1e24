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
(strategy, target, seed): the same in one process, on a local pool of any size or on any Dask
cluster (:mod:`rfid_eval.batch` runs the batches).

A :class:`Strategy` is a name and the :class:`rfid_eval.evaluate.Scenario` fields it sets; the
table :data:`STRATEGIES` holds them all, so adding a strategy is adding a row.

Success is the evaluator's: the planner said "arrived", the final true range is below eps, the
robot never came closer than the collision distance, all within the window budget.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, TYPE_CHECKING

from rfid_eval.batch import batch_client, Job, ProgressArg, run_batch
from rfid_eval.batch import run_one as run_one  # re-exported: one approach, evaluator kept
from rfid_eval.evaluate import (
    AS_PRINTED,
    Evaluator,
    models_of,
    random_targets,
    RunResult,
    Scenario,
    scenario_json,
)
from rfid_eval.truths import NOMINAL, PHYSICAL, REALISTIC

if TYPE_CHECKING:
    from distributed import Client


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
    # A real deployment (rfid_sim.truth_readers.Realistic over the belief: a link-budget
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
    # Readers written from the link budget (rfid_sim.physical_reader: a careful site, a
    # typical room, a cluttered one; every run draws its reader, antenna, room and tag), the
    # shipped belief (no misses) and the benchmark's actuation noise.
    **{spec: Preset(spec, distance_noise=0.05, heading_noise=0.05, truth=spec)
       for spec in PHYSICAL},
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


# The localizer as it was before the default learnt the reader: fused (the scale fixed),
# no RSSI, a belief without false reads. The rows that name it keep their earlier figures.
FIXED_MODEL: dict[str, Any] = {'method': 'fused', 'rssi': False, 'belief_p_false': None}

# The robot's RSSI settings (rfid_bringup's robot.yaml): the module's offset learnt across
# scans from a prior of 0 +- 6 dB.
LEARN_RSSI_OFFSET: dict[str, Any] = {'learn_rssi_offset': True, 'rssi_offset_sigma_db': 6.0}

# The robust belief's parts (docs/belief.md): reports at -32 dBm or more left out of the
# RSSI term (the physical readers saturate at -25 to -30 dBm); 5 % of scans' RSSI allowed
# to be outliers; a fade of 3 dB each way; a quarter of the range added to the stddev.
RSSI_CEILING: dict[str, Any] = {'rssi_ceiling_dbm': -32.0}
ROBUST_BELIEF: dict[str, Any] = {'belief_model': 'link_budget', **RSSI_CEILING,
                                 'rssi_outlier_share': 0.05, 'rssi_fading_db': 3.0,
                                 'range_sd_share': 0.25}

# `default` is the nodes' shipped configuration (the Scenario's defaults: the active planner,
# the adaptive localizer with RSSI and false reads allowed for, DEFAULT_LEVELS, the near-edge
# clamp). The `paper ...` rows are the paper's system: its four power levels (levels=4), no
# near-edge clamp, no RSSI (AS_PRINTED). The others change one thing each.
STRATEGIES: tuple[Strategy, ...] = (
    *(Strategy(f'paper a={a} {m}', {'mode': 'paper', 'alpha': a, 'method': m, **AS_PRINTED})
      for m in ('grid', 'fused') for a in (0.3, 0.5, 0.7)),
    Strategy('default', {}),
    # The paper's fixed windows: every window lasts its full 10 s (the rule before issue 24).
    Strategy('default, fixed windows', {'window_end': 'duration'}),
    Strategy('default, no rssi', {'rssi': False}),
    Strategy('default, no false reads', {'belief_p_false': None}),
    Strategy('default, fused', {'method': 'fused'}),
    # A module whose RSSI is 6 dB off the model's (not calibrated), and the same with the
    # localizer told that its offset is unknown (fusion.rssi_offset_sigma_db 3 dB).
    *(Strategy(f'default, module rssi {d:+d} dB', {'rssi_offset_db': float(d)}) for d in (6, -6)),
    *(Strategy(f'default, module rssi {d:+d} dB, offset sigma 3', {
        'rssi_offset_db': float(d), 'rssi_offset_sigma_db': 3.0}) for d in (6, -6)),
    # ... and the localizer learning it from its scans, from a prior of 0 +- 6 dB
    # (fusion.learn_rssi_offset; the robot's configuration). Each run starts from the prior:
    # the first approach. learning_sequences carries the offset from one approach to the next.
    *(Strategy(f'default, module rssi {d:+d} dB, offset learnt', {
        'rssi_offset_db': float(d), **LEARN_RSSI_OFFSET}) for d in (6, -6)),
    Strategy('default, offset learnt', dict(LEARN_RSSI_OFFSET)),
    # The belief that survives physical readers (docs/belief.md), part by part: the link
    # budget's read ranges, gain pattern and soft edges; then the RSSI's ceiling, its
    # outlier scans and a fade of 3 dB each way.
    Strategy('default, offset learnt, link-budget belief', {
        **LEARN_RSSI_OFFSET, 'belief_model': 'link_budget'}),
    Strategy('default, offset learnt, link-budget belief, rssi ceiling', {
        **LEARN_RSSI_OFFSET, 'belief_model': 'link_budget', **RSSI_CEILING}),
    Strategy('default, offset learnt, robust belief', {**LEARN_RSSI_OFFSET, **ROBUST_BELIEF}),
    Strategy('default, offset learnt, robust belief, belief stddev', {
        **LEARN_RSSI_OFFSET, **ROBUST_BELIEF, 'range_sd_share': 0.0}),
    Strategy('default, offset learnt, robust belief, no rssi', {
        **LEARN_RSSI_OFFSET, **ROBUST_BELIEF, 'rssi': False}),
    Strategy('default, no lower bound', {'use_range_lower': False}),
    # Without the guard on what the reads allow (ApproachSettings.guard_factor 0).
    Strategy('default, no guard', {'guard_factor': 0.0}),
    Strategy('default, offset learnt, no guard', {**LEARN_RSSI_OFFSET, 'guard_factor': 0.0}),
    # A body like a TurtleBot 4's (0.17 m in radius: eps, the stand-off and collisions from
    # its edge), the antenna at its centre, and on its front edge with the planner told the
    # mount (docs/guard.md, "What a body costs").
    Strategy('default, offset learnt, body 0.17', {**LEARN_RSSI_OFFSET,
                                                   'footprint_radius': 0.17}),
    Strategy('default, offset learnt, body 0.17, antenna on its front edge', {
        **LEARN_RSSI_OFFSET, 'footprint_radius': 0.17, 'antenna_x': 0.17}),
    # ... with the base turned to each scan angle (the robot file's pointing: base), which
    # swings an antenna off the centre along a circle; the localizer takes a scan from one pose.
    Strategy('default, offset learnt, body 0.17, base pointing', {
        **LEARN_RSSI_OFFSET, 'footprint_radius': 0.17, 'pointing': 'base'}),
    Strategy('default, offset learnt, body 0.17, antenna on its front edge, base pointing', {
        **LEARN_RSSI_OFFSET, 'footprint_radius': 0.17, 'antenna_x': 0.17, 'pointing': 'base'}),
    Strategy('naive fused', {'mode': 'naive', **FIXED_MODEL}),
    Strategy('robust fused', {'mode': 'robust', **FIXED_MODEL}),
    Strategy('active fused', {'mode': 'active', **FIXED_MODEL}),
    Strategy('active fused, no lower bound', {'mode': 'active', **FIXED_MODEL,
                                              'use_range_lower': False}),
    Strategy('active fused, stand-off 0.10', {'mode': 'active', **FIXED_MODEL,
                                              'standoff': 0.10, 'min_distance': 0.05}),
    # RSSI and the scale learnt, one at a time, on the fixed model's belief.
    Strategy('active fused, rssi', {'mode': 'active', **FIXED_MODEL, 'rssi': True}),
    Strategy('active adaptive', {'mode': 'active', **FIXED_MODEL, 'method': 'adaptive'}),
    Strategy('active adaptive, rssi', {'mode': 'active', **FIXED_MODEL, 'method': 'adaptive',
                                       'rssi': True}),
    # Power levels (rfid_core.sensor_model.level_set): the paper's 4, and 6 and 8 with read
    # ranges down to 0.25 m; with the fixed model and with the default's localizer.
    *(Strategy(f'active fused, {n} levels', {'mode': 'active', **FIXED_MODEL, 'levels': n})
      for n in (4, 6, 8)),
    *(Strategy(f'default, {n} levels', {'levels': n}) for n in (4, 6, 8)),
)


def strategy_by_name(name: str) -> Strategy:
    for s in STRATEGIES:
        if s.name == name:
            return s
    raise ValueError(f'unknown strategy {name!r}; known: {[s.name for s in STRATEGIES]}')


# -- running -------------------------------------------------------------------------------

def benchmark_jobs(preset: Preset, strategies: Sequence[Strategy], n: int) -> list[Job]:
    """The jobs of :func:`run_benchmark`: strategy by strategy, run ``i`` on the preset's
    ``i``-th tag with seed ``preset.seed + i`` (ValueError for a bad scenario, with its
    reason, here rather than in a worker)."""
    if n < 1:
        raise ValueError(f'n must be >= 1, got {n}')
    targets = random_targets(n, preset.seed)
    jobs = []
    for s in strategies:
        sc = s.scenario(preset)
        models_of(sc)
        jobs += [Job(sc, targets[i], preset.seed + i, s.name) for i in range(n)]
    return jobs


def run_benchmark(preset: Preset, strategies: Sequence[Strategy], n: int,
                  workers: int | None = None, progress: ProgressArg = None, *,
                  client: Client | None = None, scheduler: str | None = None
                  ) -> dict[str, list[RunResult]]:
    """``n`` runs of every strategy on the preset's tags; results in run order per strategy.

    Runs with :func:`rfid_eval.batch.run_batch`: on ``client``, on the Dask cluster of
    ``scheduler`` (``tcp://host:port``), else on ``workers`` local processes (1: this
    process; default one per core); the results do not depend on where.
    """
    jobs = benchmark_jobs(preset, strategies, n)
    out = run_batch(jobs, client=client, scheduler=scheduler, workers=workers,
                    progress=progress)
    return {s.name: out[k * n:(k + 1) * n] for k, s in enumerate(strategies)}


def _sequence(args: tuple[Scenario, list[tuple[float, float]], list[int]]) -> list[RunResult]:
    scenario, targets, seeds = args
    out: list[RunResult] = []
    for target, seed in zip(targets, seeds, strict=True):
        run = Evaluator(scenario).run(target, seed)
        out.append(run)
        if run.rssi_offset is not None:
            mean, sd = run.rssi_offset
            scenario = replace(scenario, belief_rssi_offset_db=mean, rssi_offset_sigma_db=sd)
    return out


def learning_sequences(preset: Preset, strategy: Strategy, n_sequences: int, length: int,
                       workers: int = 1) -> list[list[RunResult]]:
    """``n_sequences`` sequences of ``length`` approaches, each to the next of the preset's
    tags (run ``i`` of :func:`run_benchmark` with as many runs: its tag, its seed), by one
    localizer that carries its learnt RSSI offset from an approach to the next, as a node
    does from one goal to the next. ``strategy`` must learn it (``learn_rssi_offset``).
    ``workers``: 1 runs them in this process, more on the batches' local Dask cluster
    (:func:`rfid_eval.batch.batch_client`), a sequence per task, each one in order.
    """
    if n_sequences < 1 or length < 1:
        raise ValueError(f'n_sequences and length must be >= 1, got {n_sequences}, {length}')
    scenario = strategy.scenario(preset)
    if not scenario.learn_rssi_offset:
        raise ValueError(f'strategy {strategy.name} does not learn the RSSI offset')
    n = n_sequences * length
    targets = random_targets(n, preset.seed)
    jobs = [(scenario, targets[k * length:(k + 1) * length],
             [preset.seed + i for i in range(k * length, (k + 1) * length)])
            for k in range(n_sequences)]
    if workers <= 1:
        return [_sequence(j) for j in jobs]
    with batch_client(workers=workers) as client:
        return client.gather(client.map(_sequence, jobs, pure=False))


def markdown_table(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """One row per strategy."""
    head = ('| strategy | success | 95 % CI | windows mean / median / p95 '
            '| time to the tag (s) mean / median / p95 | of it scanning (s) mean '
            '| path (m) mean / median / p95 '
            '| closest (m) min / median | collisions | false arrivals |')
    lines = [head, '|' + '---|' * 10]
    for name, s in summaries.items():
        lo, hi = s['success_ci95']
        lines.append(
            f"| {name} | {100 * s['success_rate']:.1f} % | {100 * lo:.1f} to {100 * hi:.1f} % "
            f"| {s['windows_mean']:.1f} / {s['windows_median']:.0f} / {s['windows_p95']:.0f} "
            f"| {s['time_mean']:.0f} / {s['time_median']:.0f} / {s['time_p95']:.0f} "
            f"| {s['scan_time_mean']:.0f} "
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
        # max(0, ...): at 0 or 100 % the interval's bound can round to the far side of the rate
        yerr = [[max(0.0, rate - 100 * lo)], [max(0.0, 100 * hi - rate)]]
        ax.errorbar([s['time_mean']], [rate], yerr=yerr,
                    fmt='o', capsize=3)
        ax.annotate(name, (s['time_mean'], rate), textcoords='offset points',
                    xytext=(6, 6 - 11 * (k % 3)),
                    fontsize=8)
    ax.set_xlabel('mean time to the tag, scans included (s)')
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
