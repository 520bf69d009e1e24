"""The evaluator and the Monte Carlo with more power levels."""

from __future__ import annotations

import pytest

from rfid_core.sensor_model import level_set
from rfid_eval.evaluate import Evaluator, main, Scenario
from rfid_eval.montecarlo import PRESETS, strategy_by_name


@pytest.mark.parametrize('n', [4, 6, 8])
def test_the_levels_set_the_belief_the_reader_and_the_probe_edges(n):
    ev = Evaluator(Scenario(levels=n))
    intensities, ranges = level_set(n)
    assert ev.belief.plan.intensities_db == intensities and ev.belief.ranges == ranges
    assert ev.truth_of(0).plan == ev.belief.plan
    assert ev.config.probe_edges == ranges
    assert len(ev.codebook.plan.intensities_db) == n


def test_with_a_level_inside_eps_the_approach_arrives_on_evidence():
    ev = Evaluator(Scenario(levels=6))
    for seed, target in enumerate([(1.2, 0.4), (2.5, -1.0)]):
        r = ev.run(target, seed)
        assert r.success, r
        # arrived where the 0.25 m level reads it: inside that range, not just inside eps
        assert r.final_range <= level_set(6)[1][0] + 1e-6


def test_the_command_line_takes_and_checks_levels(capsys):
    assert main(['--target', '1.0', '0.2', '--levels', '6', '--quiet']) == 0
    assert '"successes": 1' in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(['--target', '1.0', '0.2', '--levels', '3'])
    assert '--levels' in capsys.readouterr().err


def test_strategies_with_more_levels():
    s = strategy_by_name('active fused, 6 levels').scenario(PRESETS['benchmark'])
    assert s.levels == 6 and s.method == 'fused' and s.mode == 'active' and s.p_miss == 0.05
    assert strategy_by_name('default, 8 levels').scenario(PRESETS['realistic']).levels == 8
