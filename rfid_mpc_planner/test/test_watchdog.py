"""The planner's watchdog: stop and hold on a fault, resume when sound, give up on budget."""

import math

import pytest

from rfid_mpc_planner.watchdog import (
    ABORT,
    Action,
    NONE,
    RESUME,
    STOP,
    Watchdog,
    WatchdogConfig,
)


def _dog(timeout: float = 15.0, budget: float = 60.0) -> Watchdog:
    dog = Watchdog(WatchdogConfig(estimate_timeout=timeout, fault_budget=budget))
    assert dog.start(100.0) == Action()
    return dog


@pytest.mark.parametrize('field, value', [('estimate_timeout', 0.0),
                                          ('estimate_timeout', math.nan),
                                          ('fault_budget', -1.0), ('fault_budget', math.inf)])
def test_bad_limits_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        WatchdogConfig(**{field: value})


def test_regular_estimates_never_stop():
    dog = _dog()
    for t in range(101, 200):
        assert dog.estimate(float(t)).kind == NONE
        assert dog.tick(t + 0.5).kind == NONE
    assert not dog.holding


def test_no_estimate_for_longer_than_the_timeout_stops_once_then_resumes():
    dog = _dog(timeout=15.0)
    assert dog.estimate(100.0).kind == NONE
    assert dog.tick(115.0).kind == NONE
    action = dog.tick(115.5)
    assert action.kind == STOP and 'no estimate for 15.5 s' in action.reason
    assert dog.holding
    assert dog.tick(116.0).kind == NONE, 'one STOP per hold'
    action = dog.estimate(120.0)
    assert action.kind == RESUME and '4.5 s' in action.reason
    assert not dog.holding


def test_a_lost_writer_holds_until_a_writer_is_alive_and_estimates_flow():
    dog = _dog(timeout=15.0)
    dog.estimate(100.5)
    action = dog.writer(False, 101.0)
    assert action == Action(STOP, 'hold: estimate publisher lost')
    assert dog.tick(120.0).kind == NONE
    assert dog.holding
    # The localizer is back, but nothing has arrived for 19 s: still held.
    assert dog.writer(True, 120.0).kind == NONE
    assert dog.holding and 'no estimate' in dog.reason
    assert dog.estimate(121.0).kind == RESUME


def test_an_estimate_proves_the_writer_alive():
    dog = _dog()
    assert dog.writer(False, 101.0).kind == STOP
    assert dog.estimate(102.0).kind == RESUME


def test_an_error_status_holds_until_it_is_no_longer_error():
    dog = _dog()
    action = dog.status('rfid_reader: reader', True, 101.0)
    assert action.kind == STOP and 'rfid_reader: reader reports ERROR' in action.reason
    assert dog.estimate(102.0).kind == NONE, 'estimates do not clear a reported fault'
    assert dog.status('rfid_localizer: localizer', False, 103.0).kind == NONE
    assert dog.holding
    assert dog.status('rfid_reader: reader', False, 104.0).kind == RESUME


def test_all_faults_must_clear_before_resuming():
    dog = _dog()
    assert dog.status('a', True, 101.0).kind == STOP
    assert dog.writer(False, 102.0).kind == NONE
    assert dog.reason == 'a reports ERROR; estimate publisher lost'
    assert dog.status('a', False, 103.0).kind == NONE
    assert dog.holding
    assert dog.writer(True, 104.0).kind == RESUME


def test_a_hold_longer_than_the_budget_aborts_the_approach():
    dog = _dog(timeout=15.0, budget=30.0)
    assert dog.writer(False, 110.0).kind == STOP
    assert dog.tick(140.0).kind == NONE
    action = dog.tick(140.5)
    assert action.kind == ABORT
    assert 'fault_budget 30 s' in action.reason and 'estimate publisher lost' in action.reason
    assert 'fail' in action.reason
    assert not dog.active and not dog.holding
    assert dog.tick(500.0).kind == NONE


def test_the_budget_counts_one_continuous_hold():
    dog = _dog(timeout=100.0, budget=30.0)
    assert dog.writer(False, 110.0).kind == STOP
    assert dog.estimate(130.0).kind == RESUME
    assert dog.writer(False, 135.0).kind == STOP
    assert dog.tick(160.0).kind == NONE
    assert dog.tick(165.5).kind == ABORT


def test_faults_outlive_an_approach_and_hold_the_next_from_its_start():
    dog = _dog()
    dog.end()
    assert dog.status('rfid_localizer: localizer', True, 150.0).kind == NONE, 'idle: no STOP'
    assert not dog.holding
    assert dog.tick(500.0).kind == NONE, 'idle: no timeout'
    action = dog.start(600.0)
    assert action.kind == STOP and 'localizer' in action.reason
    assert dog.status('rfid_localizer: localizer', False, 601.0).kind == RESUME


def test_a_new_approach_restarts_the_estimate_timer():
    dog = _dog(timeout=15.0)
    dog.estimate(100.0)
    assert dog.tick(120.0).kind == STOP
    dog.end()
    assert dog.start(200.0).kind == NONE
    dog.estimate(201.0)
    assert dog.tick(215.0).kind == NONE
    assert dog.tick(216.5).kind == STOP


def test_no_estimate_yet_is_no_fault_the_timer_starts_at_the_first():
    # Nothing has been commanded before the first estimate: a slow localizer is waited for.
    dog = Watchdog(WatchdogConfig(estimate_timeout=15.0))
    assert dog.start(None).kind == NONE
    assert dog.tick(1000.0).kind == NONE
    assert dog.tick(5000.0).kind == NONE
    assert not dog.holding
    assert dog.estimate(5001.0).kind == NONE
    assert dog.tick(5016.0).kind == NONE
    assert dog.tick(5016.5).kind == STOP


def test_a_fault_standing_before_the_clock_is_set_stops_at_the_first_tick():
    dog = Watchdog()
    dog.writer(False, 0.0)
    assert dog.start(None).kind == NONE
    action = dog.tick(1000.0)
    assert action.kind == STOP and 'publisher lost' in action.reason
    assert dog.estimate(1001.0).kind == RESUME
