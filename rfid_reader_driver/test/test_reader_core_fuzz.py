"""The reader core fed hostile events in any order (hypothesis): it never raises, every
command it emits is safe, every read it publishes is of the plan, and whatever came before,
a cooperative robot gets a complete scan again (nothing blocks the scans for good)."""

from __future__ import annotations

import math
import os

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from reader_rig import Base, EPC, FakeBackend, Log

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import ScanPlan
from rfid_reader_driver.arbitration import Command, MAX_WINDOW, MOVE, STAMP_LEAD, STOP
from rfid_reader_driver.backend import ReadResult, ReadStatus
from rfid_reader_driver.reader_core import (
    Count,
    ERROR,
    OK,
    PointAntenna,
    PublishRead,
    ReaderCore,
    Settings,
    TurnBase,
    WARN,
)

FUZZ = settings(max_examples=int(os.environ.get('RFID_FUZZ_EXAMPLES', '150')), deadline=None,
                derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
PLAN = ScanPlan()
SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324)
floats = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-10.0, 10.0))
# Clock readings: near the start, far ones, and the extremes of a stamp (sec up to 2^31 - 1).
times = st.one_of(st.floats(0.0, 100.0), st.sampled_from([0.0, 1e6, 2.0**31 - 1, 1e9]),
                  st.floats(-1e3, 3e9))
garbage = st.one_of(floats, st.none(), st.text(max_size=5), st.booleans(), st.integers())
stamps = st.one_of(times, floats, st.sampled_from([-2.0**31, 2.0**31 - 1 + 0.999999999]))
reasons = st.one_of(st.just(''), st.text(max_size=12), st.just('reader turn 00-1'))


@st.composite
def commands(draw) -> Command:
    mode = draw(st.one_of(st.sampled_from([MOVE, STOP]), st.integers(0, 255)))
    return Command(mode, draw(stamps), draw(floats), draw(floats),
                   draw(st.one_of(floats, st.floats(0.01, 30.0))),
                   draw(st.integers(0, 2**32 - 1)), draw(reasons))


results = st.one_of(
    st.builds(lambda f, r: ReadResult(ReadStatus.OK, f, EPC if f else '', r),
              st.booleans(), floats),
    st.builds(ReadResult.failed, st.text(max_size=10)),
    st.builds(lambda e, r: ReadResult(ReadStatus.OK, True, e, r), st.text(max_size=8), floats),
    st.just('not a result'), st.just(ValueError('device gone')))

events = st.one_of(
    st.tuples(st.just('tick'), times),
    st.tuples(st.just('odom'), st.tuples(garbage, st.lists(floats, max_size=4))),
    st.tuples(st.just('still'), floats),
    st.tuples(st.just('truth'), st.one_of(st.none(), st.builds(Pose2D, floats, floats,
                                                               floats))),
    st.tuples(st.just('antenna'), garbage),
    st.tuples(st.just('command'), st.tuples(commands(), times)),
    st.tuples(st.just('connected'), st.booleans()),
)


class ScriptedBackend(FakeBackend):
    """Answers from a drawn list of results (a raised exception, a wrong type...)."""

    def __init__(self, answers: list) -> None:
        super().__init__(reconnects=True)
        self.answers = answers or [ReadResult(ReadStatus.OK, False)]
        self.come_back = True

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        self.reads.append((intensity_db, angle))
        answer = self.answers[len(self.reads) % len(self.answers)]
        if isinstance(answer, Exception):
            raise answer
        return answer


def check(actions) -> None:
    for a in actions:
        if isinstance(a, TurnBase):
            assert math.isfinite(a.heading) and -math.pi <= a.heading <= math.pi, a
            assert math.isfinite(a.duration) and a.duration > 0.0, a
            assert a.reason.startswith('reader turn '), a
        elif isinstance(a, PointAntenna):
            assert a.angle in PLAN.angles, a
        elif isinstance(a, PublishRead):
            s, r = a.slot, a.result
            assert (s.i_intensity, s.i_angle) == PLAN.read_order()[s.index]
            assert s.count == PLAN.n_reads
            assert r.status in (ReadStatus.OK, ReadStatus.FAILED)
            if r.found:
                assert r.status == ReadStatus.OK and r.epc


def feed(core: ReaderCore, backend: ScriptedBackend, log: Log, script) -> float:
    """Apply the events; returns the latest clock reading seen."""
    latest = 0.0
    for kind, value in script:
        if kind == 'tick':
            out = core.tick(value)
            latest = max(latest, value)
        elif kind == 'odom':
            out = core.on_odom(*value)
        elif kind == 'still':
            out = core.on_odom(value, (0.0, 0.0, 0.0))
        elif kind == 'truth':
            out = core.on_truth(value)
        elif kind == 'antenna':
            out = core.on_antenna(value)
        elif kind == 'command':
            out = core.on_command(*value)
            latest = max(latest, value[1])
        else:
            backend.connected = value
            out = []
        check(log.add(out))
        assert core.status(latest)[0] in (OK, WARN, ERROR)
    return latest


def test_core_survives_hostile_events_and_recovers():
    @FUZZ
    @given(st.sampled_from(['none', 'pan', 'base']), st.lists(events, max_size=30),
           st.lists(results, max_size=5))
    def run(pointing, script, answers):
        backend = ScriptedBackend(answers)
        core = ReaderCore(PLAN, backend, pointing,
                          Settings(scan_when_still=pointing == 'base', pan_timeout=1.0,
                                   base_turn_duration=1.0, base_scan_pause=0.0), target_epc='')
        log = Log()
        latest = feed(core, backend, log, script)
        # Recovery: a good reader, a robot that obeys, an antenna that answers, and only the
        # longest window anyone may still hold the base for.
        backend.connected = True
        backend.answers = [ReadResult(ReadStatus.OK, False)]
        t = latest + MAX_WINDOW + STAMP_LEAD + 1.0
        log = Log()
        base = Base(core, log, yaw=0.0)
        for _ in range(400):
            check(base.step(t))
            for a in log.actions:
                if isinstance(a, PointAntenna):
                    core.on_antenna(a.angle)
            t += 0.1
            if Count('scans') in log.actions:
                break
        assert Count('scans') in log.actions, 'no scan completed after the hostile events'
    run()
