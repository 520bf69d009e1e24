import math

import pytest

from rfid_eval.evaluate import PAPER_TIMING, RunResult
from rfid_eval.sweep import (
    ALPHAS,
    arrival_time,
    CURVES,
    markdown_table,
    plot_tradeoff,
    POINTS,
    run_sweep,
    strategy_name,
    sweep_strategies,
)


def test_strategies_cover_every_alpha_of_every_curve():
    ss = sweep_strategies()
    assert len({s.name for s in ss}) == len(ss)
    # Each curve is its settings at every alpha of the sweep, in order, and nothing else;
    # the alphas span (0, 1) and are distinct, so a curve is a curve.
    assert len(set(ALPHAS)) == len(ALPHAS) >= 3 and all(0.0 < a < 1.0 for a in ALPHAS)
    for curve, settings in CURVES.items():
        mine = [s for s in ss if s.name.startswith(f'{curve}, a=')]
        # on the paper's clock: fixed windows, scans in no time
        assert [s.settings for s in mine] == [{**PAPER_TIMING, **settings, 'alpha': a}
                                              for a in ALPHAS]
        assert [s.name for s in mine] == [strategy_name(curve, a) for a in ALPHAS]
    assert [s.name for s in ss[-len(POINTS):]] == list(POINTS)
    # the paper's system keeps the paper's four power levels
    assert PAPER_TIMING == {'window_end': 'duration', 'read_period': 0.0}
    assert all(s.settings['window_end'] == 'duration' for s in ss)
    assert all(c['levels'] == 4 for c in CURVES.values())
    # the paper's planner as printed has no near-edge clamp; the one curve that has it says so
    assert [name for name, c in CURVES.items() if c['use_range_lower']] \
        == ['grid + near-edge clamp, paper reader']
    with pytest.raises(ValueError):
        sweep_strategies((0.5, 1.5))


def test_arrival_time_counts_successful_runs_only():
    rs = [RunResult((1.0, 0.0), 0, success=True, travel_time=40.0),
          RunResult((1.0, 0.0), 1, success=True, travel_time=60.0),
          RunResult((1.0, 0.0), 2, success=False, travel_time=300.0)]
    mean, lo, hi = arrival_time(rs)
    assert mean == pytest.approx(50.0) and lo < 50.0 < hi
    assert hi - mean == pytest.approx(1.96 * math.sqrt(200.0) / math.sqrt(2))
    assert all(math.isnan(v) for v in arrival_time(rs[2:]))


def test_small_sweep_table_and_figure(tmp_path):
    ss = sweep_strategies((0.3, 0.7), {'grid, paper reader': CURVES['grid, paper reader']}, {})
    out = run_sweep(3, ('noise-free',), ss, workers=1)
    summaries = out['noise-free']
    assert list(summaries) == [s.name for s in ss]
    for s in summaries.values():
        # every tag of the preset ran once, and the time to arrival is over the arrivals
        assert s['runs'] == 3 == sum(s['outcomes'].values())
        lo, hi = s['arrival_time_ci95']
        if s['successes']:
            assert lo <= s['arrival_time_mean'] <= hi
        else:
            assert math.isnan(s['arrival_time_mean']) and math.isnan(lo) and math.isnan(hi)
    # each strategy's alpha reaches its planner: the two alphas drive differently
    low, high = (summaries[strategy_name('grid, paper reader', a)] for a in (0.3, 0.7))
    assert (low['windows_mean'], low['path_mean']) != (high['windows_mean'], high['path_mean'])
    md = markdown_table(summaries)
    assert md.count('\n') == 1 + len(ss) and '| grid, paper reader | 0.3 |' in md
    plot_tradeoff(out, str(tmp_path / 't.png'), 3)
    assert (tmp_path / 't.png').read_bytes()[:4] == b'\x89PNG'
    with pytest.raises(ValueError, match='preset'):
        run_sweep(1, ('nope',), ss, workers=1)
