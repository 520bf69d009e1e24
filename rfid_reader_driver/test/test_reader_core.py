"""The reader core without ROS: each pointing kind, sharing the base, reconnecting, health."""

from __future__ import annotations

import math

import pytest
from reader_rig import answer_pan, Base, EPC, FakeBackend, Log

from rfid_core.sensor_model import ScanPlan
from rfid_reader_driver.arbitration import Command, MAX_WINDOW, MOVE, STAMP_LEAD, STOP
from rfid_reader_driver.backend import ReadResult, ReadStatus
from rfid_reader_driver.reader_core import (
    Alarm,
    Count,
    ERROR,
    OK,
    PointAntenna,
    ReaderCore,
    Settings,
    TurnBase,
    TurnReport,
    WARN,
)
from rfid_reader_driver.serial_backend import SerialBackend
from rfid_reader_driver.transport import TransportError

PLAN = ScanPlan()
Q = math.pi / 4.0
DT = 0.1


def core_of(pointing='none', backend=None, **settings) -> ReaderCore:
    values = {'scan_when_still': pointing == 'base', 'pan_timeout': 1.0, 'base_turn_duration': 2.0,
              'base_scan_pause': 0.0, **settings}
    return ReaderCore(PLAN, backend or FakeBackend(), pointing, Settings(**values))


def scans(log: Log) -> dict[int, list]:
    out: dict[int, list] = {}
    for r in log.reads:
        out.setdefault(r.slot.scan_id, []).append(r)
    return out


# --- pointing: none ---

def test_fixed_antenna_reads_every_pair_once_per_scan():
    core, log = core_of(), Log()
    for k in range(PLAN.n_reads):
        log.add(core.tick(k * DT))
    reads = log.reads
    assert [(r.slot.i_intensity, r.slot.i_angle) for r in reads] == list(PLAN.read_order())
    assert [r.result.found for r in reads] == [r.slot.intensity_db >= 6.0 for r in reads]
    assert Count('scans') in log.actions and not core.in_scan
    assert not log.of(PointAntenna) and not log.of(TurnBase)


def test_scan_when_still_waits_for_odometry_and_aborts_on_motion():
    core, log = core_of(scan_when_still=True), Log()
    log.add(core.tick(0.0))
    assert not log.reads  # no odometry yet
    log.add(core.on_odom(None, (0.0, 0.0, 0.0)))  # the yaw is not needed without base
    log.add(core.tick(0.1))
    log.add(core.tick(0.2))
    log.add(core.on_odom(0.0, (0.1, 0.0, 0.0)))
    log.add(core.tick(0.3))
    scan = scans(log)[1]
    assert len(scan) == PLAN.n_reads
    assert [r.result.status for r in scan[:2]] == [ReadStatus.OK] * 2
    assert all(r.result.status == ReadStatus.FAILED and 'moved' in r.result.error
               for r in scan[2:])
    assert log.problems('aborted_scans')


@pytest.mark.parametrize('pointing', ['none', 'pan', 'base'])
def test_motion_between_two_ticks_aborts_the_scan(pointing):
    # Odometry queued behind a slow read arrives all at once: the robot moved and stopped
    # again before the next tick. It moved during the scan all the same.
    core, log = core_of(pointing, scan_when_still=True), Log()
    base = Base(core, log)

    def run(t: float, until) -> float:
        for _ in range(500):
            (answer_pan(core, log, t) if pointing == 'pan' else base.step(t))
            t += DT
            if until():
                return t
        raise AssertionError('condition not reached')

    t = run(0.0, lambda: len(log.reads) >= 2)
    log.add(core.on_odom(base.yaw, (0.2, 0.0, 0.0)))
    log.add(core.on_odom(base.yaw, (0.0, 0.0, 0.0)))
    n = len(log.reads)
    run(t, lambda: len(scans(log)[1]) == PLAN.n_reads)
    scan = scans(log)[1]
    assert n < PLAN.n_reads
    assert all(r.result.status == ReadStatus.FAILED and 'moved' in r.result.error
               for r in scan[n:])
    assert log.problems('aborted_scans')
    # The next scan starts afresh.
    run(t + 10.0, lambda: 2 in scans(log) and len(scans(log)[2]) >= 2)
    assert all(r.result.status == ReadStatus.OK for r in scans(log)[2])


def test_a_read_of_another_tag_is_not_found_and_found_reads_name_their_tag():
    other = FakeBackend(lambda i, a: ReadResult(ReadStatus.OK, True, 'E2 00 99', -50.0))
    core = ReaderCore(PLAN, other, 'none', Settings(scan_when_still=False), target_epc=EPC)
    log = Log()
    log.add(core.tick(0.0))
    assert not log.reads[0].result.found
    anonymous = FakeBackend(lambda i, a: ReadResult(ReadStatus.OK, True, '', -50.0))
    core, log = core_of(backend=anonymous), Log()
    log.add(core.tick(0.0))
    assert log.reads[0].result.status == ReadStatus.FAILED


def test_a_reader_that_scans_while_moving_does_not_wait_for_the_robot_to_stand_still():
    assert core_of(scan_when_still=False).status(0.0) == (OK, 'between scans')
    assert 'stand still' in core_of(scan_when_still=True).status(0.0)[1]


# --- pointing: pan ---

def test_pan_points_at_each_angle_and_waits_for_its_state():
    core, log = core_of('pan'), Log()
    log.add(core.tick(0.0))
    assert log.of(PointAntenna) == [PointAntenna(PLAN.angles[0])] and not log.reads
    log.add(core.tick(0.1))
    assert not log.reads  # no state yet
    log.add(core.on_antenna(PLAN.angles[0] + 0.01))
    t = 0.2
    while core.in_scan or not log.reads:
        answer_pan(core, log, t)
        t += DT
    assert [a.angle for a in log.of(PointAntenna)] == list(PLAN.angles)
    assert all(r.result.status == ReadStatus.OK for r in log.reads)
    assert core.status(t)[0] == OK  # no problem on the way


def test_pan_timeout_fails_the_rest_of_the_scan():
    core, log = core_of('pan', pan_timeout=0.5), Log()
    for k in range(7):
        log.add(core.tick(k * DT))
    scan = scans(log)[1]
    assert len(scan) == PLAN.n_reads
    assert all('antenna did not reach' in r.result.error for r in scan)
    assert log.problems('pan_timeouts')
    log.add(core.on_antenna(math.nan))
    assert log.problems('bad_antenna_state')


def test_a_pan_unit_that_never_answers_is_an_error():
    core, log = core_of('pan', pan_timeout=0.5, failure_window=1.0), Log()
    levels = []
    for k in range(40):
        log.add(core.tick(k * DT))
        levels.append(core.status(k * DT)[0])
    # Timeouts at 0.5, 1.0, 1.5... s: an error once they have gone on for 1 s.
    assert levels[3] == OK and levels[6] == WARN and levels[-1] == ERROR
    assert 'antenna did not reach' in core.status(39 * DT)[1]


# --- pointing: base ---

def run_base(core: ReaderCore, log: Log, base: Base, t0: float, until) -> float:
    t = t0
    for _ in range(500):
        base.step(t)
        t += DT
        if until():
            return t
    raise AssertionError('condition not reached')


def test_base_turns_to_each_angle_and_back_before_the_last_read():
    core, log = core_of('base'), Log()
    base = Base(core, log, yaw=0.3)
    run_base(core, log, base, 0.0, lambda: Count('scans') in log.actions)
    assert [t.heading for t in base.turns] == pytest.approx([-Q, Q, Q, -Q])
    assert base.yaw == pytest.approx(0.3)
    assert all(r.result.status == ReadStatus.OK for r in log.reads)
    # The own commands, received back, were neither foreign nor refused.
    assert not log.problems('aborted_scans') and not log.problems('bad_commands')


def test_base_timeout_fails_the_rest_of_the_scan():
    core, log = core_of('base', pan_timeout=0.5), Log()
    base = Base(core, log, obey=False)
    run_base(core, log, base, 0.0, lambda: len(log.reads) >= PLAN.n_reads)
    assert all('robot did not reach' in r.result.error for r in log.reads[:PLAN.n_reads])
    assert log.problems('base_timeouts')


def test_a_planner_stop_stamped_like_the_own_turn_is_foreign():
    """The planner's STOP in the same clock tick as the reader's turn aborts the scan."""
    core, log = core_of('base'), Log()
    base = Base(core, log)
    t = run_base(core, log, base, 0.0, lambda: len(log.reads) >= 2)
    turn = base.turns[-1]
    stamp = t - DT  # the stamp the turn was sent with
    log.add(core.on_command(Command(STOP, stamp), t))
    base.step(t)
    scan = scans(log)[1]
    assert len(scan) == PLAN.n_reads
    assert 'another node commanded the base (STOP)' in scan[-1].result.error
    # A copy of the turn from someone else, with the nonce removed, is foreign too.
    core, log = core_of('base'), Log()
    base = Base(core, log)
    t = run_base(core, log, base, 0.0, lambda: len(log.reads) >= 2)
    turn = base.turns[-1]
    log.add(core.on_command(Command(MOVE, t, turn.heading, 0.0, turn.duration, turn.scan_id,
                                    'planner'), t))
    base.step(t)
    assert 'another node commanded the base (MOVE)' in scans(log)[1][-1].result.error


def test_no_scan_until_a_foreign_window_is_over():
    core, log = core_of('base'), Log()
    base = Base(core, log)
    log.add(core.on_command(Command(MOVE, 0.0, 0.1, 0.5, 3.0), 0.0))
    t = run_base(core, log, base, 0.0, lambda: bool(log.reads))
    assert t >= 3.0


def test_a_foreign_window_is_over_once_the_executor_reports_it():
    # The planner's 10 s window whose motion took 1.5 s: the next scan starts then.
    core, log = core_of('base'), Log()
    base = Base(core, log)
    log.add(core.on_command(Command(MOVE, 0.0, 0.1, 0.5, 10.0, scan_id=4), 0.0))
    for t in (0.5, 1.0):
        log.add(core.tick(t))
    assert not log.reads
    # Reports of other windows (another command, a malformed one) do not end it...
    for report in (TurnReport('done', 0.0, 3, 0.1, 0.5, 10.0),
                   TurnReport('done', 0.2, 4, 0.1, 0.5, 10.0),
                   TurnReport('done', math.nan, 4, 0.1, 0.5, 10.0)):
        log.add(core.on_motion_result(report, 1.5))
    log.add(core.tick(1.6))
    assert not log.reads
    # ...its own does.
    log.add(core.on_motion_result(TurnReport('aborted', 0.0, 4, 0.1, 0.5, 10.0), 1.5))
    assert Count('window_reports') in log.actions
    t = run_base(core, log, base, 1.6, lambda: bool(log.reads))
    assert t < 3.0


def test_a_window_report_does_not_end_the_pause_after_a_scan():
    core, log = core_of('base', base_scan_pause=2.0), Log()
    base = Base(core, log)
    t = run_base(core, log, base, 0.0, lambda: Count('scans') in log.actions)
    n = len(log.reads)
    log.add(core.on_command(Command(MOVE, t, 0.1, 0.5, 10.0, scan_id=1), t))
    log.add(core.on_motion_result(TurnReport('done', t, 1, 0.1, 0.5, 10.0), t + 0.1))
    after = run_base(core, log, base, t + 0.1, lambda: len(log.reads) > n)
    assert after >= t + 2.0


@pytest.mark.parametrize('stamp', [1e6, 2.0**31 - 1 + 0.999999999], ids=['1e6_ahead', 'max'])
def test_a_move_stamped_in_the_future_is_refused_and_does_not_stop_the_scans(stamp):
    core, log = core_of('base'), Log()
    base = Base(core, log)
    log.add(core.on_command(Command(MOVE, stamp, 0.1, 0.5, 10.0), 0.0))
    assert log.problems('future_commands')
    run_base(core, log, base, 0.0, lambda: Count('scans') in log.actions)
    # ...and in the middle of a scan it does not abort it.
    n = len(log.problems('future_commands'))
    run_base(core, log, base, 100.0, lambda: core.in_scan)
    log.add(core.on_command(Command(MOVE, 100.0 + STAMP_LEAD + 0.5, 0.1, 0.5, 10.0), 100.0))
    assert len(log.problems('future_commands')) == n + 1
    run_base(core, log, base, 100.1, lambda: not core.in_scan)
    assert not log.problems('aborted_scans')


@pytest.mark.parametrize('duration', [0.0, -1.0, math.nan, math.inf, MAX_WINDOW * 2])
def test_a_move_with_a_bad_duration_is_refused(duration):
    core, log = core_of('base'), Log()
    log.add(core.on_command(Command(MOVE, 0.0, 0.1, 0.5, duration), 0.0))
    log.add(core.on_command(Command(7, 0.0), 0.0))
    assert len(log.problems('bad_commands')) == 2


def test_a_moved_scan_turns_back_and_pauses():
    core, log = core_of('base'), Log()
    base = Base(core, log)
    run_base(core, log, base, 0.0, lambda: len(log.reads) >= 2)  # at the first angle, -pi/4
    log.add(core.on_odom(base.yaw, (0.2, 0.0, 0.0)))
    t = 10.0
    base.step(t)
    assert 'moved' in log.reads[-1].result.error
    assert [turn.heading for turn in base.turns] == pytest.approx([-Q, Q])  # and back
    reads = len(log.reads)
    base.step(t + 1.0)
    assert len(log.reads) == reads  # no new scan during the turn back


# --- reconnect ---

class DeadTransport:
    """A port that can never be opened."""

    def __init__(self, port: str, baudrate: int) -> None:
        self.opens = 0

    def open(self) -> None:
        self.opens += 1
        raise TransportError('cannot open bogus://x: protocol not known')

    def close(self) -> None:
        pass


def test_a_lost_reader_is_probed_at_the_backends_own_backoff():
    clock = [0.0]
    backend = SerialBackend('bogus://x', clock=lambda: clock[0], backoff_initial=0.5,
                            backoff_max=4.0, transport_factory=DeadTransport)
    core, log = core_of(backend=backend), Log()
    for k in range(1, 121):
        clock[0] = k * DT
        log.add(core.tick(clock[0]))
    # Attempts at 0 (construction), 0.5, 1.5, 3.5, 7.5, 11.5 s: the backend's schedule.
    assert backend.health().counters['connect_failures'] == 6
    assert not log.reads
    alarms = log.of(Alarm)
    assert alarms and 'bogus://x' in alarms[0].message
    assert core.status(clock[0])[0] == ERROR


def test_a_reconnected_reader_scans_again():
    backend = FakeBackend(connected=False, reconnects=True)
    core, log = core_of(backend=backend), Log()
    log.add(core.tick(0.0))
    assert backend.reconnect_calls == 1 and log.of(Alarm) and not log.reads
    backend.come_back = True
    log.add(core.tick(0.1))
    log.add(core.tick(0.2))
    assert log.reads


# --- health ---

def failing(i: float, a: float) -> ReadResult:
    return ReadResult.failed('read back power: bad_checksum')


def test_every_read_failing_for_the_window_is_an_error_and_recovery_clears_it():
    answer = [failing]
    backend = FakeBackend(lambda i, a: answer[0](i, a))
    core, log = core_of(backend=backend, failure_window=2.0), Log()
    levels = []
    for k in range(40):
        t = k * DT
        log.add(core.tick(t))
        levels.append(core.status(t)[0])
    assert levels[0] == WARN and levels[19] == WARN  # failing, but not for 2 s yet
    assert levels[20:] == [ERROR] * 20
    assert 'every read failed' in core.status(t)[1] and 'bad_checksum' in core.status(t)[1]
    answer[0] = FakeBackend().answer
    log.add(core.tick(4.0))
    assert core.status(4.0)[0] == WARN  # the failures are recent
    for k in range(41, 70):
        log.add(core.tick(k * DT))
    assert core.status(6.9)[0] == OK  # no problem in the last 2 s: WARN does not latch


def test_failed_reads_of_aborted_scans_are_no_error():
    core, log = core_of(scan_when_still=True, failure_window=1.0), Log()
    t = 0.0
    for _ in range(30):  # the robot stops for a tick and moves again, again and again
        log.add(core.on_odom(0.0, (0.0, 0.0, 0.0)))
        log.add(core.tick(t))
        log.add(core.on_odom(0.0, (0.3, 0.0, 0.0)))
        log.add(core.tick(t + DT))
        t += 2 * DT
        assert core.status(t)[0] != ERROR
    assert log.problems('aborted_scans')


def test_bad_inputs_are_counted():
    core, log = core_of('base'), Log()
    log.add(core.on_odom(math.nan, (0.0, 0.0, 0.0)))
    log.add(core.on_odom(0.0, (math.inf, 0.0, 0.0)))
    log.add(core.on_truth(None))
    assert len(log.problems('bad_odom')) == 2 and log.problems('bad_truth')
    with pytest.raises(ValueError):
        core_of(pan_timeout=math.nan)
    with pytest.raises(ValueError):
        core_of('sideways')


# --- base pointing with a motion executor that reports its windows ---

class ReportingExecutor:
    """A motion executor as rfid_motion's: a turn lands a little short on the reader's
    tolerance, stands still there a while (settling), then corrects on its own tighter
    tolerance and only then reports the window done."""

    def __init__(self, core: ReaderCore, log: Log, yaw: float = 0.3, short: float = 0.015,
                 settle_ticks: int = 3, land: float = 0.0) -> None:
        self.core, self.log, self.yaw = core, log, yaw
        self.short, self.settle_ticks, self.land = short, settle_ticks, land
        self.turns: list[TurnBase] = []
        self.reads_while_correcting = 0
        self._turn: TurnBase | None = None
        self._phase = 0
        core.executor_reports(True)
        log.add(core.on_odom(yaw, (0.0, 0.0, 0.0)))

    def _odom(self, moving: bool) -> None:
        self.log.add(self.core.on_odom(self.yaw, (0.0, 0.0, 0.4 if moving else 0.0)))

    def step(self, now: float) -> None:
        n_reads = len(self.log.reads)
        for a in self.log.add(self.core.tick(now)):
            if isinstance(a, TurnBase):
                self.turns.append(a)
                self.log.add(self.core.on_command(
                    Command(MOVE, a.stamp, a.heading, 0.0, a.duration, a.scan_id, a.reason), now))
                self._turn, self._phase, self._start = a, 0, self.yaw
        t = self._turn
        if t is None:
            self._odom(False)  # a base publishes odometry all the time
            return
        sign = 1.0 if t.heading >= 0.0 else -1.0
        self._phase += 1
        if self._phase == 1:  # the turn, short of its mark
            self.yaw = self._start + t.heading - sign * self.short
            self._odom(True)
        elif self._phase <= 1 + self.settle_ticks:  # settling: still, within the tolerance
            self._odom(False)
        elif self._phase == 2 + self.settle_ticks:  # the correction
            if self.core.pointing.pointer._reached:
                self.reads_while_correcting += len(self.log.reads) - n_reads
            self.yaw = self._start + t.heading + self.land
            self._odom(True)
        else:
            self._odom(False)
            self.log.add(self.core.on_motion_result(
                TurnReport('done', t.stamp, t.scan_id, t.heading, 0.0, t.duration), now))
            self._turn = None


def test_base_pointing_waits_for_the_executors_report_not_its_first_still_sample():
    core, log = core_of('base', pan_tolerance=0.03, pan_timeout=3.0), Log()
    base = ReportingExecutor(core, log)
    t = 0.0
    while Count('scans') not in log.actions:
        base.step(t)
        t += DT
        assert t < 30.0
    # Every read of the scan was made, none aborted by the executor's own correction.
    assert all(r.result.status == ReadStatus.OK for r in log.reads)
    assert not log.problems('aborted_scans') and base.reads_while_correcting == 0
    assert len(log.of(Count)) and Count('turn_reports') in log.actions
    assert base.yaw == pytest.approx(0.3)


def test_a_report_of_another_command_does_not_end_the_turn_but_its_window_does():
    core, log = core_of('base', pan_timeout=5.0, base_turn_duration=1.0), Log()
    core.executor_reports(True)
    log.add(core.on_odom(0.0, (0.0, 0.0, 0.0)))
    (turn,) = log.add(core.tick(0.0))[:1]
    assert isinstance(turn, TurnBase) and turn.stamp == 0.0
    log.add(core.on_odom(turn.heading, (0.0, 0.0, 0.0)))  # there, still: but not reported
    log.add(core.on_motion_result(
        TurnReport('done', turn.stamp + 0.5, turn.scan_id, turn.heading, 0.0, turn.duration),
        0.1))
    log.add(core.on_motion_result(
        TurnReport('done', turn.stamp, turn.scan_id, turn.heading, 0.4, turn.duration), 0.1))
    log.add(core.tick(0.1))
    assert not log.reads
    log.add(core.on_motion_result(TurnReport(9, turn.stamp, turn.scan_id, turn.heading, 0.0,
                                             turn.duration), 0.2))
    assert log.problems('bad_motion_results')
    log.add(core.on_odom(turn.heading, (0.0, 0.0, 0.0)))
    log.add(core.tick(0.9))
    assert not log.reads
    # The window is over: the executor acts on it no more.
    log.add(core.tick(1.0))
    assert len(log.reads) == 1 and log.reads[0].result.status == ReadStatus.OK


def test_a_turn_the_executor_ended_off_the_angle_is_commanded_again():
    core, log = core_of('base', pan_tolerance=0.02, pan_timeout=3.0), Log()
    base = ReportingExecutor(core, log, short=0.1, settle_ticks=0, land=-0.05)
    t = 0.0
    while len(base.turns) < 2:
        base.step(t)
        t += DT
        assert t < 3.0
    assert base.turns[1].heading == pytest.approx(0.05) and not log.reads
    assert Count('base_turn_retries') in log.actions


def test_a_reached_angle_is_disturbed_by_motion_beyond_the_tolerance_of_where_it_stood():
    core, log = core_of('base', pan_tolerance=0.03), Log()
    base = Base(core, log)
    t = run_base(core, log, base, 0.0, lambda: len(log.reads) >= 2)
    # A drift within the tolerance of where it stood: the scan goes on.
    log.add(core.on_odom(base.yaw + 0.02, (0.0, 0.0, 0.0)))
    t = run_base(core, log, base, t, lambda: len(log.reads) >= 3)
    log.add(core.on_odom(base.yaw + 0.07, (0.0, 0.0, 0.0)))
    log.add(core.tick(t))
    assert 'moved' in scans(log)[1][-1].result.error
