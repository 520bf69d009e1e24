"""The headless evaluator and planner_node decide alike: same estimates in, same commands out.

The evaluator drives the approach core planner_node adapts. Here its runs, nominal and with
read misses, model mismatch and actuation noise, are recorded (every estimate the core was
given, every command it returned) and replayed into a core made the way the node makes its
own: settings from the node's parameter values (the declared defaults, with the scenario's
values, its scan plan's sensor.levels included, set as parameters), estimates as
TargetEstimate messages converted by the node's conversion, stamped on the node's clock with
the scans starting when the last window ended.
"""

from __future__ import annotations

from dataclasses import fields

import pytest

from rfid_eval.evaluate import DEFAULT_LEVELS, Evaluator, Scenario
from rfid_interfaces.msg import TargetEstimate
from rfid_mpc_planner.approach import ApproachCore, Command, PlannerEstimate
from rfid_mpc_planner.planner_node import PARAMS, planner_settings
from rfid_ros.convert import seconds, stamp

CASES = {
    'nominal': {},
    'misses': {'p_miss': 0.15},
    'mismatch': {'mismatch': 0.15},
    'actuation noise': {'distance_noise': 0.08, 'heading_noise': 0.08},
    'all, paper': {'mode': 'paper', 'alpha': 0.3, 'p_miss': 0.05, 'mismatch': 0.1,
                   'distance_noise': 0.05, 'heading_noise': 0.05},
    'all, robust': {'mode': 'robust', 'p_miss': 0.05, 'mismatch': 0.1,
                    'distance_noise': 0.05, 'heading_noise': 0.05},
}
TARGETS = ((1.2, -1.5), (0.5, -1.5), (2.5, 1.8), (3.2, -0.4))


class RecordingCore(ApproachCore):
    """The evaluator's core, keeping what it was given and what it returned."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.seen: list[tuple[PlannerEstimate, float, Command | None]] = []

    def estimate(self, estimate, now, stamp_, scan_start, scan_id=0, token=None):
        actions = super().estimate(estimate, now, stamp_, scan_start, scan_id, token)
        cmd = next((a for a in actions if isinstance(a, Command)), None)
        self.seen.append((estimate, now, cmd))
        return actions


class RecordingEvaluator(Evaluator):
    def core(self) -> ApproachCore:
        self.recorded = RecordingCore(self.planner, 0.0, super().core().decide)
        self.recorded.start(0.0)
        return self.recorded


# The one planner parameter the scenario names otherwise: its max_speed is the base's.
RENAMED = {'max_speed': 'planner_max_speed'}


def _node_core(s: Scenario, t0: float) -> ApproachCore:
    """A core made as planner_node makes its own: its declared defaults, with each parameter
    the scenario also has (by name) set to the scenario's value, and its scan plan's levels."""
    scenario = {f.name: getattr(s, f.name) for f in fields(s)}
    values = {p.name: scenario.get(RENAMED.get(p.name, p.name), p.default) for p in PARAMS}
    # the scenario's scan plan (its probe edges are the plan's read ranges)
    values['sensor.levels'] = s.levels or DEFAULT_LEVELS
    core = ApproachCore(planner_settings(values), t0)
    core.start(t0)
    return core


def _message(e: PlannerEstimate, t: float, scan_id: int) -> TargetEstimate:
    msg = TargetEstimate(found=e.found, range=e.range, bearing=e.bearing,
                         range_stddev=e.range_stddev, bearing_stddev=e.bearing_stddev,
                         range_lower=e.range_lower, scan_id=scan_id,
                         range_scale=e.range_scale, range_scale_stddev=e.range_scale_stddev,
                         code=[bool(b) for b in e.code])  # the evidence of arrival
    msg.header.stamp = stamp(t)
    msg.scan_start = stamp(t)
    return msg


# Every planner value of a scenario off its default (the ranges the node accepts).
OFF_DEFAULT = {'mode': 'robust', 'alpha': 0.3, 'eps': 0.25, 'window': 8.0,
               'planner_max_speed': 0.15, 'min_distance': 0.08, 'creep': 0.0,
               'use_range_lower': False, 'arrival_confidence': 0.8, 'confirm_step': 0.1}


@pytest.mark.parametrize('values', [{}, OFF_DEFAULT], ids=['defaults', 'off_default'])
def test_the_node_derives_the_evaluators_planner_settings(values):
    s = Scenario(**values)
    node = _node_core(s, 0.0).settings
    ours = s.planner_settings()
    assert (node.mpc, node.approach, node.search, node.gate.max_estimate_age) == (
        ours.mpc, ours.approach, ours.search, ours.gate.max_estimate_age)


@pytest.mark.parametrize('case', list(CASES))
def test_same_estimates_in_same_commands_out(case):
    scenario = Scenario(**CASES[case])
    ev = RecordingEvaluator(scenario)
    moves = stops = 0
    for i, target in enumerate(TARGETS):
        run = ev.run(target, seed=11 + i)
        # The node's clock: a robot started at some wall-clock time, scans 0.5 s long.
        t0 = 1.7e9 + 0.25
        node = _node_core(scenario, t0)
        for k, (estimate, _now, cmd) in enumerate(ev.recorded.seen, 1):
            # Each scan starts when the last window is over: its estimate arrives 0.5 s
            # later, the command goes out at once and its window runs from then.
            start = t0 + (k - 1) * (scenario.window + 0.5)
            msg = _message(estimate, start, k)
            actions = node.estimate(PlannerEstimate.of(msg), start + 0.5,
                                    seconds(msg.header.stamp), seconds(msg.scan_start), k,
                                    msg)
            ours = next((a for a in actions if isinstance(a, Command)), None)
            assert (ours is None) == (cmd is None), (case, target, k)
            assert ours.move == cmd.move and ours.outcome is cmd.outcome, (case, target, k)
            if cmd.move:
                moves += 1
                assert (ours.heading, ours.distance, ours.duration) == pytest.approx(
                    (cmd.heading, cmd.distance, cmd.duration), abs=1e-9), (case, target, k)
            else:
                stops += 1
                assert ours.reason == cmd.reason == run.reason
        assert node.windows == run.windows
    assert moves > len(TARGETS) and stops >= 1
