"""The reader core's part of the node's lifecycle, without ROS: stopping (deactivate) ends the
scan and homes the antenna; a new target ends the scan and filters the next ones."""

from __future__ import annotations

import math

import pytest
from reader_rig import answer_pan, Base, EPC, FakeBackend, Log

from rfid_core.sensor_model import ScanPlan
from rfid_reader_driver.backend import ReadStatus
from rfid_reader_driver.reader_core import (
    Count,
    OK,
    PointAntenna,
    Problem,
    ReaderCore,
    Settings,
    TurnBase,
)

PLAN = ScanPlan()
Q = math.pi / 4.0
DT = 0.1


def core_of(pointing='none', backend=None, target='', **settings) -> ReaderCore:
    values = {'scan_when_still': pointing == 'base', 'pan_timeout': 1.0, 'base_turn_duration': 2.0,
              'base_scan_pause': 0.0, **settings}
    return ReaderCore(PLAN, backend or FakeBackend(), pointing, Settings(**values), target)


class TargetBackend(FakeBackend):
    """A backend that filters by tag itself, as the serial one does."""

    def __init__(self) -> None:
        super().__init__()
        self.targets: list[str] = []

    def set_target(self, epc: str) -> None:
        self.targets.append(epc)


def test_stop_mid_scan_fails_the_rest_without_a_problem():
    core, log = core_of(), Log()
    for k in range(3):
        log.add(core.tick(k * DT))
    actions = log.add(core.stop(1.0))
    reads = log.reads
    assert len(reads) == PLAN.n_reads and not core.in_scan
    assert [r.slot.index for r in reads] == list(range(PLAN.n_reads))
    rest = reads[3:]
    assert all(r.result.status == ReadStatus.FAILED
               and r.result.error == 'the reader stopped scanning' for r in rest)
    assert not [a for a in actions if isinstance(a, Problem)]
    assert Count('stopped_scans') in actions
    # Not a problem of the reader: its health stays OK.
    assert core.status(1.0)[0] == OK


def test_stop_between_scans_publishes_nothing():
    core, log = core_of(), Log()
    for k in range(PLAN.n_reads):
        log.add(core.tick(k * DT))
    n = len(log.reads)
    assert log.add(core.stop(5.0)) == []
    assert len(log.reads) == n


def test_stop_homes_the_pan_unit_after_the_scan_ends():
    core, log = core_of('pan'), Log()
    for k in range(4):
        answer_pan(core, log, k * DT)
    assert any(p.angle != 0.0 for p in log.of(PointAntenna))
    actions = log.add(core.stop(1.0))
    assert actions[-1] == PointAntenna(0.0)
    # The next scan points at its first angle again (the pointer forgot the old one).
    log.add(core.tick(2.0))
    assert log.of(PointAntenna)[-1].angle == pytest.approx(PLAN.angles[0])


def test_stop_turns_a_base_pointed_robot_back_to_the_scans_heading():
    core, log = core_of('base'), Log()
    base = Base(core, log, yaw=0.3)
    t = 0.0
    while not base.turns:
        base.step(t)
        t += DT
    assert base.turns[-1].heading == pytest.approx(-Q)
    actions = log.add(core.stop(t))
    turns = [a for a in actions if isinstance(a, TurnBase)]
    assert [a.heading for a in turns] == pytest.approx([Q])
    assert not [a for a in actions if isinstance(a, Problem)]


def test_a_new_target_ends_the_scan_and_filters_the_next():
    backend = TargetBackend()
    core, log = core_of(backend=backend), Log()
    for k in range(3):
        log.add(core.tick(k * DT))
    assert any(r.result.found for r in log.reads)
    actions = log.add(core.set_target('e2:80 11', 1.0))
    assert core.target == 'E28011' and backend.targets == ['E28011']
    assert Count('target_changes') in actions and Count('target_aborts') in actions
    assert not core.in_scan and len(log.reads) == PLAN.n_reads
    assert all(r.result.error == 'the target tag changed' for r in log.reads[3:])
    # The fake backend answers EPC, not the new target: no read is found any more.
    for k in range(PLAN.n_reads):
        log.add(core.tick(2.0 + k * DT))
    after = log.reads[PLAN.n_reads:]
    assert len(after) == PLAN.n_reads
    assert all(r.result.status == ReadStatus.OK and not r.result.found for r in after)
    # Back to EPC: found again.
    log.add(core.set_target(EPC, 5.0))
    for k in range(PLAN.n_reads):
        log.add(core.tick(6.0 + k * DT))
    assert any(r.result.found for r in log.reads[2 * PLAN.n_reads:])


def test_the_same_target_changes_nothing_and_a_bad_one_is_refused():
    backend = TargetBackend()
    core, log = core_of(backend=backend, target=EPC), Log()
    log.add(core.tick(0.0))
    assert core.set_target(EPC.lower(), 0.5) == [] and core.in_scan
    with pytest.raises(ValueError):
        core.set_target('not hex', 0.5)
    assert core.target == EPC and backend.targets == [] and core.in_scan
