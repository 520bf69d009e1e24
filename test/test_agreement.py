"""The headless evaluator and planner_node decide alike: same estimates in, same commands out.

The evaluator drives the approach core planner_node adapts. Here its runs, nominal and with
read misses, model mismatch and actuation noise, are recorded (every estimate the core was
given, every command it returned) and replayed into a core made the way the node makes its
own: settings from the node's parameter values (the declared defaults, with the scenario's
values, its scan plan's sensor.levels included, set as parameters), estimates as
TargetEstimate messages and the motion executor's reports of the windows as MotionResult
messages, converted by the node's conversions, on the node's clock: the same events at the
same times. A window ends when its motion does (the executor's report), or, with the paper's
fixed windows, after its full duration; both agree window for window.
"""

from __future__ import annotations

from dataclasses import fields

import pytest

from rfid_eval.evaluate import DEFAULT_LEVELS, Evaluator, Scenario
from rfid_interfaces.msg import MotionResult, TargetEstimate
from rfid_mpc_planner.approach import ApproachCore, Command, PlannerEstimate, WindowReport
from rfid_mpc_planner.planner_node import (
    PARAMS,
    planner_settings,
    REASONS,
    STATUSES,
    window_report,
)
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
    "paper's fixed windows": {'mode': 'paper', 'alpha': 0.5, 'window_end': 'duration'},
}
TARGETS = ((1.2, -1.5), (0.5, -1.5), (2.5, 1.8), (3.2, -0.4))


class RecordingCore(ApproachCore):
    """The evaluator's core, keeping what it was given and what it returned."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # In order: ('estimate', estimate, now, scan start, command or None) and
        # ('result', report, now).
        self.seen: list[tuple] = []

    def estimate(self, estimate, now, stamp_, scan_start, scan_id=0, token=None):
        actions = super().estimate(estimate, now, stamp_, scan_start, scan_id, token)
        cmd = next((a for a in actions if isinstance(a, Command)), None)
        self.seen.append(('estimate', estimate, now, scan_start, cmd))
        return actions

    def motion_result(self, report, now=None):
        self.seen.append(('result', report, now))
        return super().motion_result(report, now)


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


def _message(e: PlannerEstimate, t: float, start: float, scan_id: int) -> TargetEstimate:
    msg = TargetEstimate(found=e.found, range=e.range, bearing=e.bearing,
                         range_stddev=e.range_stddev, bearing_stddev=e.bearing_stddev,
                         range_lower=e.range_lower, scan_id=scan_id,
                         range_scale=e.range_scale, range_scale_stddev=e.range_scale_stddev,
                         code=[bool(b) for b in e.code])  # the evidence of arrival
    msg.header.stamp = stamp(t)
    msg.scan_start = stamp(start)
    return msg


_STATUS_CODE = {v: k for k, v in STATUSES.items()}
_REASON_CODE = {v: k for k, v in REASONS.items()}


def _result_message(r: WindowReport, t: float) -> MotionResult:
    """The executor's report as motion_executor publishes it, stamped ``t``."""
    msg = MotionResult(status=_STATUS_CODE[r.status], reason=_REASON_CODE[r.reason],
                       scan_id=r.scan_id, distance=r.distance, executed_turn=r.executed_turn,
                       executed_distance=r.executed_distance, elapsed=r.elapsed)
    msg.header.stamp = stamp(t)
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
        # The node's clock: a robot started at some wall-clock time; each report arrives 5 ms
        # after it was stamped (the window's end), each estimate at its stamp (the command
        # goes out then, as in the evaluator, so a fixed window ends at the same time).
        t0 = 1.7e9 + 0.25
        node = _node_core(scenario, t0)
        k = 0
        for event in ev.recorded.seen:
            if event[0] == 'result':
                _, report, now = event
                msg = _result_message(report, t0 + now)
                node.motion_result(window_report(msg), t0 + now + 0.005)
                continue
            _, estimate, now, start, cmd = event
            k += 1
            msg = _message(estimate, t0 + now, t0 + start, k)
            actions = node.estimate(PlannerEstimate.of(msg), t0 + now,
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
        assert node.ready_at - t0 == pytest.approx(ev.recorded.ready_at, abs=1e-6)
    assert moves > len(TARGETS) and stops >= 1


def test_a_window_ends_when_its_motion_does():
    """The evaluator's scans start once the executor reports the window, not after its 10 s,
    and its clock counts them; with the paper's fixed windows every window lasts its 10 s."""
    target = (1.2, -1.5)
    motion = Evaluator(Scenario()).run(target)
    fixed = Evaluator(Scenario(window_end='duration')).run(target)
    assert motion.windows == fixed.windows
    starts = [w.time for w in motion.log]
    assert all(b - a < Scenario().window for a, b in zip(starts, starts[1:], strict=False))
    assert motion.travel_time < fixed.travel_time - 3.0 * (motion.windows - 1)
    assert fixed.travel_time == pytest.approx(
        motion.windows * Scenario().window + motion.scan_time, abs=1e-6)
    assert motion.scan_time == pytest.approx((motion.windows + 1) * 2.4)
