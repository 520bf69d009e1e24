"""The planner node's probe edges come from its sensor.* parameters (the localizer's model)."""

from __future__ import annotations

import pytest

from rfid_core.sensor_model import level_set
from rfid_mpc_planner.planner_node import _check, PARAMS, planner_settings

DEFAULTS = {p.name: p.default for p in PARAMS}


def test_probe_edges_are_no_parameter_of_their_own():
    names = {p.name for p in PARAMS}
    assert 'probe_edges' not in names and 'scan_angles' not in names
    assert {'sensor.levels', 'sensor.ranges', 'confirm_arrival'} <= names


@pytest.mark.parametrize('n', [0, 6, 8])
def test_the_levels_give_the_probe_edges(n):
    mpc = planner_settings({**DEFAULTS, 'sensor.levels': n}).mpc
    assert mpc.probe_edges == level_set(n or 4)[1]
    assert mpc.scan_angles == tuple(DEFAULTS['sensor.angles'])


def test_a_link_budget_belief_gives_its_read_ranges():
    # the paper's intensities (the lists as given): 3 dB reads 1.38 m in the link budget
    mpc = planner_settings({**DEFAULTS, 'sensor.model': 'link_budget', 'sensor.levels': 0}).mpc
    assert mpc.probe_edges[0] == pytest.approx(1.38, abs=0.01)
    # the default level set: its lowest level reads closer
    lowest = planner_settings({**DEFAULTS, 'sensor.model': 'link_budget'}).mpc.probe_edges[0]
    assert lowest < 0.5 * mpc.probe_edges[0]


@pytest.mark.parametrize('change, reason', [
    ({'sensor.levels': 3}, 'levels'),
    ({'sensor.levels': 0, 'sensor.ranges': [1.0, 1.0, 3.0, 4.0]}, 'grow'),
    ({'sensor.ranges': [1.0, 2.0]}, 'ranges'),
])
def test_a_sensor_set_the_planner_cannot_use_is_refused_with_a_reason(change, reason):
    problem = _check({**DEFAULTS, **change})
    assert problem is not None and reason in problem
