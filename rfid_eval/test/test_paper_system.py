"""The paper's system: the paper reader, the grid localizer, paper mode with the paper's cost."""

import pytest

from rfid_core.readers import DEFAULT, PAPER
from rfid_core.units import paper_xy_to_base
from rfid_eval.evaluate import Evaluator, Scenario


def _run(alpha, target_cm, reader=PAPER, gate_heading=False):
    s = Scenario(mode='paper', alpha=alpha, method='grid', reader=reader,
                 gate_heading=gate_heading)
    return Evaluator(s).run(paper_xy_to_base(*target_cm), seed=0)


@pytest.mark.parametrize('target_cm', [(150.0, 120.0), (150.0, 50.0)])
def test_conservative_grid_approach_stops_inside_eps_without_touching(target_cm):
    r = _run(0.3, target_cm)
    assert r.success and r.outcome == 'arrived'
    assert r.final_range < 0.30 and r.closest_approach >= 0.05


def test_the_default_reader_grid_never_arrives():
    # its innermost cell spans 0 to 1 m: the estimate never says "inside eps"
    r = _run(0.3, (150.0, 120.0), reader=DEFAULT, gate_heading=True)
    assert not r.success


def test_conservative_takes_more_windows_than_aggressive():
    slow = _run(0.3, (150.0, 120.0))
    fast = _run(0.7, (150.0, 120.0))
    assert slow.windows > fast.windows
    # the aggressive split reaches the tag: the paper's Fig. 4(b) failure
    assert not fast.success and fast.closest_approach < 0.05


def test_active_planner_on_the_paper_reader_uses_its_read_ranges():
    s = Scenario(mode='active', reader=PAPER)
    assert s.planner_settings().mpc.probe_edges == pytest.approx((0.1, 0.5, 2.0, 4.0))
    assert Scenario(mode='active').planner_settings().mpc.probe_edges == (1.0, 2.0, 3.0, 4.0)
    with pytest.raises(ValueError, match='reader'):
        Evaluator(Scenario(reader='nope'))
