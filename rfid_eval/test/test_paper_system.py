"""The paper's system: the paper reader, the grid localizer, paper mode with the paper's cost."""

import pytest

from rfid_core.readers import DEFAULT, PAPER
from rfid_core.sensor_model import level_set
from rfid_core.units import paper_xy_to_base
from rfid_eval.evaluate import DEFAULT_LEVELS, Evaluator, Scenario


def _run(alpha, target_cm, reader=PAPER, gate_heading=False, levels=4, **scenario):
    s = Scenario(mode='paper', alpha=alpha, method='grid', reader=reader,
                 gate_heading=gate_heading, levels=levels,
                 **{'use_range_lower': False, **scenario})
    return Evaluator(s).run(paper_xy_to_base(*target_cm), seed=0)


@pytest.mark.parametrize('target_cm', [(150.0, 120.0), (150.0, 50.0)])
def test_conservative_grid_approach_stops_inside_eps_without_touching(target_cm):
    r = _run(0.3, target_cm)
    assert r.success and r.outcome == 'arrived'
    assert r.final_range < 0.30 and r.closest_approach >= 0.05


def test_the_default_reader_grid_never_arrives_with_the_papers_four_levels():
    # its innermost cell spans 0 to 1 m: the estimate never says "inside eps"
    r = _run(0.3, (150.0, 120.0), reader=DEFAULT, gate_heading=True)
    assert not r.success
    # with the default plan's 8 levels the innermost read range is 0.25 m, inside eps
    r = _run(0.3, (150.0, 120.0), reader=DEFAULT, gate_heading=True, levels=0)
    assert r.success and r.final_range < 0.30


def test_conservative_takes_more_windows_than_aggressive():
    slow = _run(0.3, (150.0, 120.0))
    fast = _run(0.7, (150.0, 120.0))
    assert slow.windows > fast.windows
    # the aggressive split reaches the tag: the paper's Fig. 4(b) failure
    assert not fast.success and fast.closest_approach < 0.05


def test_active_planner_on_the_paper_reader_uses_its_read_ranges():
    s = Scenario(mode='active', reader=PAPER)
    assert s.planner_settings().mpc.probe_edges == pytest.approx((0.1, 0.5, 2.0, 4.0))
    assert Scenario(mode='active', levels=4).planner_settings().mpc.probe_edges \
        == (1.0, 2.0, 3.0, 4.0)
    # the default plan: the level set's read ranges, down to 0.25 m
    assert Scenario(mode='active').planner_settings().mpc.probe_edges \
        == level_set(DEFAULT_LEVELS)[1]
    assert len(level_set(DEFAULT_LEVELS)[1]) == 8
    with pytest.raises(ValueError, match='reader'):
        Evaluator(Scenario(reader='nope'))


def test_the_paper_system_at_alpha_half_hits_the_tag_crossing_the_blind_band():
    # the band's estimate stays 31.5 to 33.5 cm out: a 9 cm step from just past 10 cm
    r = _run(0.5, (150.0, 120.0))
    assert r.closest_approach < 0.05


@pytest.mark.parametrize('alpha', [0.3, 0.5])
@pytest.mark.parametrize('target_cm', [(150.0, 120.0), (150.0, 50.0)])
def test_with_the_near_edge_clamp_the_paper_system_stops_inside_eps_untouched(alpha, target_cm):
    from rfid_eval.sweep import NEAR_EDGE
    r = _run(alpha, target_cm, **NEAR_EDGE)
    assert r.success and r.outcome == 'arrived'
    assert r.final_range < 0.30 and r.closest_approach >= 0.05


def test_with_the_near_edge_clamp_conservative_still_takes_more_windows():
    from rfid_eval.sweep import NEAR_EDGE
    slow = _run(0.3, (150.0, 120.0), **NEAR_EDGE)
    fast = _run(0.7, (150.0, 120.0), **NEAR_EDGE)
    assert slow.success and fast.success and slow.windows > fast.windows
