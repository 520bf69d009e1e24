"""BaseCore: which commands the base executes, when it stops, two commanders (ROS-free)."""

from __future__ import annotations

import math

import pytest

from wmr_sim.base_core import (
    ALERT,
    BaseConfig,
    BaseCore,
    Command,
    ERROR,
    MOVE,
    OK,
    PROBLEM,
    STOP,
    WARN,
)
from wmr_sim.robot import SimRobot

DT = 0.05
PLANNER = b'planner'
READER = b'reader'
OTHER = b'second planner'


def core(**config) -> BaseCore:
    return BaseCore(SimRobot(), BaseConfig(**config))


def move(stamp: float, heading: float = 0.0, distance: float = 1.0, duration: float = 10.0,
         writer: bytes = PLANNER) -> Command:
    return Command(MOVE, stamp, heading, distance, duration, writer)


def run(c: BaseCore, start: float, seconds: float) -> float:
    """Tick from ``start`` for ``seconds``; the time reached."""
    t = start
    for _ in range(int(round(seconds / DT))):
        t += DT
        c.tick(t, DT)
    return t


def travelled(c: BaseCore) -> float:
    p = c.robot.true_pose
    return math.hypot(p.x, p.y)


def refused(notes) -> list[str]:
    return [n.message for n in notes if n.kind == PROBLEM and n.counter == 'rejected_commands']


def test_a_fresh_move_is_executed_and_the_base_stands_still_after_it():
    c = core()
    assert not refused(c.command(move(10.0, distance=0.5), 10.0))
    run(c, 10.0, 10.0)
    assert travelled(c) == pytest.approx(0.5)
    assert not c.robot.moving and c.status() == (OK, 'standing still')


@pytest.mark.parametrize('stamp', [10.0 + 1e6, float(2**31 - 1), 10.0 + 0.6])
def test_a_move_stamped_in_the_future_is_refused_and_counted(stamp):
    c = core(max_future=0.5)
    reasons = refused(c.command(move(stamp), 10.0))
    assert reasons and 'in the future' in reasons[0]
    run(c, 10.0, 5.0)
    assert travelled(c) == 0.0 and c.rejected == 1
    # Counted, not latched: the node's Health reports WARN while the problem is recent.
    assert c.status()[0] == OK


def test_a_move_stamped_a_little_ahead_runs_from_now():
    c = core(max_future=0.5)
    assert not refused(c.command(move(10.4, distance=2.0, duration=4.0), 10.0))
    assert c.robot.window.end == pytest.approx(14.0)


@pytest.mark.parametrize('stamp', [10.0 - 1.01, -(2.0**31), 0.0, -5.0])
def test_a_stale_move_is_refused(stamp):
    c = core(max_command_age=1.0)
    reasons = refused(c.command(move(stamp), 10.0))
    assert reasons and 'stale' in reasons[0]
    assert not c.robot.moving


def test_a_late_move_runs_in_its_own_window_and_ends_when_its_commander_expects():
    """Delivered 3 s after its stamp (a loaded machine at 20x real time), the window still
    ends at stamp + duration: the planner scans again at that time."""
    c = core(max_command_age=20.0)
    assert not refused(c.command(move(7.0, distance=0.5, duration=10.0), 10.0))
    assert c.robot.window.end == pytest.approx(17.0)
    run(c, 10.0, 10.0)
    assert travelled(c) == pytest.approx(0.5)


def test_a_move_whose_window_is_over_is_refused_whatever_the_age_limit():
    c = core(max_command_age=60.0)
    reasons = refused(c.command(move(10.0, duration=10.0), 20.0))
    assert reasons and 'window ended' in reasons[0]


def test_a_move_longer_than_max_window_is_refused():
    """The hung commander of the probe: one 40 s, 10 m MOVE must not drive for 40 s."""
    c = core(max_window=15.0)
    reasons = refused(c.command(move(10.0, distance=10.0, duration=40.0), 10.0))
    assert reasons and 'max_window' in reasons[0]
    run(c, 10.0, 20.0)
    assert travelled(c) == 0.0
    assert not refused(c.command(move(30.0, distance=10.0, duration=15.0), 30.0))
    run(c, 30.0, 40.0)
    assert travelled(c) == pytest.approx(0.25 * 15.0)


@pytest.mark.parametrize('bad', [
    dict(heading=math.nan), dict(heading=4.0), dict(distance=-0.1), dict(distance=math.inf),
    dict(duration=0.0), dict(duration=-1.0), dict(duration=math.nan)])
def test_a_bad_move_is_refused_and_does_not_cancel_the_window_in_progress(bad):
    c = core()
    c.command(move(10.0, distance=1.0), 10.0)
    t = run(c, 10.0, 1.0)
    assert refused(c.command(move(t, **bad), t))
    run(c, t, 10.0)
    assert travelled(c) == pytest.approx(1.0)


def test_an_unknown_mode_is_refused_and_a_stop_is_always_obeyed():
    c = core()
    assert refused(c.command(Command('mode 7', 10.0, 0.0, 1.0, 10.0), 10.0))
    c.command(move(10.0, distance=1.0), 10.0)
    t = run(c, 10.0, 1.0)
    # A STOP from anyone, stamped anything, stops.
    c.command(Command(STOP, -(2.0**31)), t)
    assert not c.robot.moving
    run(c, t, 5.0)
    assert travelled(c) < 0.3


def test_the_last_writer_lost_pauses_the_window_and_a_writer_back_lets_it_finish():
    c = core()
    c.liveliness(1, 1)
    c.command(move(10.0, distance=1.0, duration=10.0), 10.0)
    t = run(c, 10.0, 1.0)
    notes = c.liveliness(0, -1)
    assert [n.counter for n in notes if n.kind == PROBLEM] == ['commanders_lost']
    assert not c.robot.moving and c.status() == (WARN, 'stopped: no live writer of cmd_motion')
    paused_at = travelled(c)
    t = run(c, t, 2.0)
    assert travelled(c) == paused_at
    c.liveliness(1, 1)
    assert c.robot.moving and c.status()[0] == OK
    run(c, t, 10.0)
    assert travelled(c) == pytest.approx(1.0)


def test_a_window_that_ended_while_no_writer_was_alive_is_not_resumed():
    c = core()
    c.liveliness(1, 1)
    c.command(move(10.0, distance=2.0, duration=4.0), 10.0)
    t = run(c, 10.0, 1.0)
    c.liveliness(0, -1)
    stopped_at = travelled(c)
    t = run(c, t, 5.0)
    c.liveliness(1, 1)
    assert not c.robot.moving
    run(c, t, 5.0)
    assert travelled(c) == stopped_at


def test_two_planners_driving_are_an_error_the_readers_turns_are_not():
    c = core(conflict_window=30.0)
    c.liveliness(2, 2)
    c.command(move(10.0, writer=PLANNER), 10.0)
    # The reader in `pointing: base`: heading-only turns on the same topic.
    c.command(move(12.0, heading=0.5, distance=0.0, writer=READER), 12.0)
    c.command(Command(STOP, 13.0, writer=OTHER), 13.0)
    assert not c.conflict and c.status()[0] != ERROR
    notes = c.command(move(14.0, writer=OTHER), 14.0)
    assert [n.counter for n in notes if n.kind == ALERT] == ['conflicts']
    assert c.conflict and c.commanders == 2 and c.status()[0] == ERROR
    # The conflict is reported once per onset, not once per command.
    assert not [n for n in c.command(move(15.0, writer=PLANNER), 15.0) if n.kind == ALERT]
    # The second planner falls silent: after conflict_window it is forgotten.
    run(c, 15.0, 29.0)
    assert c.conflict
    c.command(move(44.5, writer=PLANNER), 44.5)
    run(c, 44.5, 1.0)
    assert not c.conflict and c.commanders == 1


def test_a_writer_lost_forgets_the_commanders_so_a_restarted_planner_is_no_conflict():
    c = core()
    c.liveliness(1, 1)
    c.command(move(10.0, writer=PLANNER), 10.0)
    c.liveliness(0, -1)
    c.liveliness(1, 1)
    c.command(move(20.0, writer=OTHER), 20.0)
    assert not c.conflict and c.commanders == 1


@pytest.mark.parametrize('bad', [
    dict(max_window=0.0), dict(max_command_age=-1.0), dict(max_future=math.nan),
    dict(conflict_window=0.0), dict(max_window=math.inf)])
def test_the_config_refuses_values_that_would_break_the_base(bad):
    with pytest.raises(ValueError):
        BaseConfig(**bad)


def test_writer_tracks_tell_interleaved_writers_apart_by_their_sequence_numbers():
    c = core()
    planner = [c.writer_of(n, MOVE, 0.5, 10.0 + n) for n in (1, 2)]
    reader = [c.writer_of(n, MOVE, 0.0, 13.0 + n) for n in (1, 2, 3)]
    # A message lost in between (4 never arrived) still continues the planner's track.
    planner += [c.writer_of(n, MOVE, 0.5, 20.0 + n) for n in (3, 5)]
    reader.append(c.writer_of(4, MOVE, 0.0, 30.0))
    assert len(set(planner)) == 1 and len(set(reader)) == 1 and planner[0] != reader[0]
    assert c.writer_of(None, MOVE, 0.5, 31.0) == b''


def test_drives_from_two_sequence_tracks_are_a_conflict_end_to_end():
    c = core()
    c.liveliness(2, 2)
    for n, t in ((1, 10.0), (1, 11.0), (2, 22.0), (2, 23.0)):
        c.command(Command(MOVE, t, 0.0, 0.5, 10.0, c.writer_of(n, MOVE, 0.5, t)), t)
    assert c.conflict
