"""The approach core: goal, window gate, typed outcomes, watchdog, as events and actions."""

from __future__ import annotations

from dataclasses import replace
import math

import pytest

from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_mpc_planner.approach import (
    ApproachCore,
    ApproachSettings,
    CANCELLED,
    Command,
    Count,
    Feedback,
    GateSettings,
    Log,
    Outcome,
    PlannerEstimate,
    PlannerSettings,
    Problem,
    Result,
    STATUS_ERROR,
)
from rfid_mpc_planner.config import DEFAULT_MODE, MODES, MpcConfig, with_model_edges
from rfid_mpc_planner.watchdog import WatchdogConfig

FAR = PlannerEstimate(True, 3.0, 0.2, 0.05, 0.05)
NEAR = PlannerEstimate(True, 0.1, 0.0, 0.0, 0.0)


def _core(**gate) -> ApproachCore:
    core = ApproachCore(PlannerSettings(gate=GateSettings(**gate)), now=0.0)
    assert core.start(0.0) == []
    return core


def _commands(actions) -> list[Command]:
    return [a for a in actions if isinstance(a, Command)]


def _results(actions) -> list[Result]:
    return [a for a in actions if isinstance(a, Result)]


def _scan(core: ApproachCore, t: float, estimate: PlannerEstimate = FAR, start: float | None =
          None, scan_id: int = 1):
    return core.estimate(estimate, t, t, t if start is None else start, scan_id, token=scan_id)


def test_one_default_mode_and_one_list_of_modes():
    assert DEFAULT_MODE == 'active' and MpcConfig().mode == DEFAULT_MODE
    assert DEFAULT_MODE in MODES


def test_a_move_lasts_the_planners_window_and_plans_only_from_a_scan_after_it():
    core = _core()
    window = core.settings.mpc.window
    first = _commands(_scan(core, 1.0))
    assert len(first) == 1 and first[0].move and first[0].duration == window
    assert first[0].outcome is Outcome.NONE
    # A scan that started during the window is not planned from, even when it ends after.
    assert _scan(core, 1.0 + window + 0.5, start=1.0 + window - 0.5) == [
        Count('scans_before_window_end')]
    again = _commands(_scan(core, 1.0 + window + 0.5, start=1.0 + window))
    assert len(again) == 1 and again[0].move and core.windows == 2


def test_a_stop_ends_the_wait_for_the_window_at_once():
    core = _core()
    _scan(core, 1.0)
    core.accept_goal(0.0)
    stop = _commands(core.cancel(2.0))
    assert stop == [Command(False, Outcome.CANCELED, CANCELLED)]
    assert core.ready_at == 2.0


def test_arrival_ends_with_the_typed_outcome_and_the_token_of_its_estimate():
    core = _core()
    actions = _scan(core, 1.0, NEAR, scan_id=7)
    (stop,) = _commands(actions)
    assert not stop.move and stop.outcome is Outcome.ARRIVED and stop.scan_id == 7
    (result,) = _results(actions)
    assert result.success and result.outcome is Outcome.ARRIVED and result.token == 7
    assert not core.active and core.reason == 'arrived'
    # Over: later scans command nothing.
    assert _commands(_scan(core, 50.0)) == []


def test_a_goal_stop_radius_overrides_eps_and_a_second_goal_is_refused():
    core = ApproachCore(now=0.0)
    assert core.accept_goal(1.0) is None
    assert 'another approach goal' in core.accept_goal(1.0)
    core.start(0.0, 1.0)
    assert core.stop_radius == 1.0
    (stop,) = _commands(_scan(core, 1.0, PlannerEstimate(True, 0.8, 0.0, 0.01, 0.01)))
    assert stop.outcome is Outcome.ARRIVED
    core.release_goal()
    assert core.accept_goal(0.0) is None and core.stop_radius == core.settings.mpc.eps


def test_cancel_stops_at_once_and_ends_canceled_on_completion():
    core = ApproachCore(now=0.0)
    assert core.cancel(1.0) == []   # no goal: nothing to cancel
    core.accept_goal(0.0)
    core.start(0.0)
    _scan(core, 1.0)
    core.cancel(2.0)
    # While the cancel completes, estimates plan nothing.
    assert _commands(_scan(core, 30.0)) == []
    (result,) = _results(core.complete_cancel(3.0))
    assert result.outcome is Outcome.CANCELED and not result.success and result.windows == 1


def test_a_watched_status_whose_name_says_fail_holds_and_never_ends_the_approach():
    name = 'failing: failed'
    core = _core(fault_statuses=(name,))
    _scan(core, 1.0)
    actions = core.statuses([(name, STATUS_ERROR, 'fail')], 2.0)
    (stop,) = _commands(actions)
    assert stop.outcome is Outcome.HOLD and 'fail' in stop.reason
    assert _results(actions) == [] and core.active
    assert core.statuses([(name, 0, 'ok')], 3.0)
    assert _commands(_scan(core, 20.0))[0].move


def test_an_empty_fault_status_list_watches_nothing():
    core = _core(fault_statuses=())
    _scan(core, 1.0)
    assert core.statuses([('rfid_localizer: localizer', STATUS_ERROR, 'down')], 2.0) == []
    assert not core.holding


def test_an_estimate_before_the_clock_is_set_is_not_planned_from_nor_timed():
    core = ApproachCore(now=None)
    core.start(None)
    assert core.estimate(FAR, None, 0.0, 0.0) == [Count('estimates_before_clock')]
    # A planner whose clock starts late (simulated time at 50.5 s): no timeout it could not
    # have met, and it plans from the first scan it can time.
    assert core.tick(50.5) == []
    assert core.tick(51.0) == [] and not core.holding
    assert _commands(_scan(core, 51.2))[0].move


def test_a_late_started_approach_times_out_from_its_own_start():
    settings = PlannerSettings(watchdog=WatchdogConfig(estimate_timeout=15.0))
    core = ApproachCore(settings, now=0.0)
    # The localizer is heard (the approach is not running yet) ...
    core.estimate(FAR, 1.0, 1.0, 1.0)
    core.start(45.0)
    # ... but the approach began at 45 s: the timeout counts from its own estimates only.
    assert core.tick(50.5) == [] and core.tick(70.0) == [] and not core.holding
    assert _commands(_scan(core, 71.0))[0].move
    assert core.tick(85.5) == []
    (stop,) = _commands(core.tick(86.5))
    assert stop.outcome is Outcome.HOLD and 'no estimate for 15.5 s' in stop.reason


@pytest.mark.parametrize('stamp, start', [(100.0, 10.0), (10.0, 100.0)])
def test_an_estimate_from_the_future_is_refused(stamp, start):
    core = _core()
    actions = core.estimate(FAR, 10.0, stamp, start)
    assert [a.key for a in actions] == ['future_estimates'] and isinstance(actions[0], Problem)


def test_a_fault_budget_abort_ends_failed():
    settings = PlannerSettings(watchdog=WatchdogConfig(estimate_timeout=15.0, fault_budget=5.0))
    core = ApproachCore(settings, now=0.0)
    core.start(0.0)
    _scan(core, 1.0)
    core.writer(False, 2.0)
    actions = core.tick(8.0)
    assert _commands(actions)[0].outcome is Outcome.FAILED
    assert _results(actions)[0].outcome is Outcome.FAILED and not core.active


def test_an_error_in_the_caller_stops_and_fails_the_approach():
    core = _core()
    actions = core.error('somewhere', RuntimeError('boom'), 1.0)
    assert _commands(actions)[0].outcome is Outcome.FAILED
    assert _results(actions)[0].outcome is Outcome.FAILED and 'boom' in core.reason


def test_feedback_follows_each_move():
    core = _core()
    actions = _scan(core, 1.0, scan_id=3)
    (cmd,) = _commands(actions)
    assert Feedback(1, cmd, 3) in actions


def test_runtime_settings_change_the_window_of_the_next_move():
    core = _core()
    core.configure(replace(core.settings, mpc=replace(core.settings.mpc, window=4.0)))
    assert _commands(_scan(core, 1.0))[0].duration == 4.0


def test_settings_refuse_a_timeout_shorter_than_the_window():
    with pytest.raises(ValueError, match='estimate_timeout'):
        PlannerSettings(mpc=MpcConfig(window=20.0))


def test_outcomes_name_every_message_constant():
    assert {o.name for o in Outcome} == {'NONE', 'ARRIVED', 'NOT_FOUND', 'FAILED', 'HOLD',
                                         'CANCELED', 'SHUTDOWN'}
    assert math.isnan(PlannerEstimate.of(PlannerEstimate(False, 1.0)).range)


def test_a_turn_where_the_reads_allow_no_step_is_counted_and_said():
    mpc = with_model_edges(MpcConfig(mode='active', footprint_radius=0.17),
                           range_table_for_levels(DEFAULT_LEVELS))
    core = ApproachCore(PlannerSettings(mpc=mpc, approach=ApproachSettings(guard_body=True)),
                        now=0.0)
    assert core.start(0.0) == []
    n_angles = len(mpc.scan_angles)
    # heard straight ahead from the third level up: the tag beyond 0.177 m of the antenna,
    # which a 0.17 m body and its 0.05 m clearance already reach
    code = tuple(i >= 2 and j == n_angles // 2 for i in range(len(mpc.probe_edges))
                 for j in range(n_angles))
    est = PlannerEstimate(True, 0.8, 0.0, 0.05, 0.02, range_lower=0.7, code=code)
    actions = _scan(core, 1.0, est)
    (move,) = _commands(actions)
    assert move.move and move.distance == 0.0
    assert Count('guard_blocked_windows') in actions
    (said,) = [a for a in actions if isinstance(a, Log)]
    assert said.level == 'info' and 'the reads allow no step nearer the tag' in said.text
    assert not [a for a in actions if isinstance(a, Problem)]
