"""The evaluator's belief: the range table, or the link-budget belief with its own grid."""

from __future__ import annotations

import math

import pytest

from rfid_core.sensor_model import BELIEF_RADIUS, LinkBudgetModel, RangeTableModel
from rfid_eval.evaluate import Evaluator, Scenario
from rfid_eval.montecarlo import PRESETS, strategy_by_name


def test_the_link_budget_belief_has_the_power_law_ranges_and_its_grid():
    s = strategy_by_name('default, offset learnt, robust belief').scenario(
        PRESETS['physical-typical'])
    ev = Evaluator(s)
    assert isinstance(ev.belief, LinkBudgetModel)
    top = [ev.belief.read_range(i) for i in ev.belief.plan.intensities_db[-3:]]
    assert top == pytest.approx([math.sqrt(2.0), 2.0, 2.0 * math.sqrt(2.0)], rel=5e-3)
    belief = ev.sensing(0).estimator.belief
    assert belief.radius == BELIEF_RADIUS
    assert belief.config.rssi_ceiling_dbm == -32.0
    assert belief.config.rssi_outlier_share == 0.05
    assert belief.config.range_sd_share == 0.25
    # the planner's probe edges stay the nominal reader's
    assert isinstance(Evaluator(Scenario()).belief, RangeTableModel)


def test_an_unknown_belief_is_refused():
    with pytest.raises(ValueError, match='belief_model'):
        Evaluator(Scenario(belief_model='sector'))
