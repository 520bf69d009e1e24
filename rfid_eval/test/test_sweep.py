import math

import pytest

from rfid_eval.evaluate import RunResult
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
    assert ALPHAS == (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
    ss = sweep_strategies()
    assert len(ss) == len(ALPHAS) * len(CURVES) + len(POINTS)
    assert len({s.name for s in ss}) == len(ss)
    grid = next(s for s in ss if s.name == strategy_name('grid, paper reader', 0.3))
    # the paper's system keeps the paper's four power levels
    assert grid.settings == {'mode': 'paper', 'method': 'grid', 'reader': 'paper',
                             'gate_heading': False, 'levels': 4, 'use_range_lower': False,
                             'rssi': False, 'belief_p_false': None, 'alpha': 0.3,
                             # on the paper's clock: fixed windows, scans in no time
                             'window_end': 'duration', 'read_period': 0.0}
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
        assert s['runs'] == 3 and 0.0 <= s['success_rate'] <= 1.0
        assert len(s['arrival_time_ci95']) == 2
    md = markdown_table(summaries)
    assert md.count('\n') == 1 + len(ss) and '| grid, paper reader | 0.3 |' in md
    plot_tradeoff(out, str(tmp_path / 't.png'), 3)
    assert (tmp_path / 't.png').read_bytes()[:4] == b'\x89PNG'
    with pytest.raises(ValueError, match='preset'):
        run_sweep(1, ('nope',), ss, workers=1)
