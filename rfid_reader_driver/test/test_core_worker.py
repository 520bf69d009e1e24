"""CoreWorker: the core's reads on a worker thread, every other event queued behind a read in
progress and given to the core after it, in order (ROS-free; bounded waits on events)."""

from __future__ import annotations

import threading

import pytest
from reader_rig import EPC, FakeBackend

from rfid_core.sensor_model import ScanPlan
from rfid_reader_driver.backend import ReadResult, ReadStatus
from rfid_reader_driver.core_worker import CoreWorker
from rfid_reader_driver.reader_core import (
    Count,
    OK,
    Problem,
    PublishRead,
    ReaderCore,
    Settings,
)

WAIT = 10.0  # s: a bound, never a timing expectation


class GatedBackend(FakeBackend):
    """Each read waits until the test opens the gate, as a serial exchange waits for the
    reader's answer."""

    def __init__(self) -> None:
        super().__init__()
        self.gate = threading.Event()
        self.reading = threading.Event()

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        self.reading.set()
        assert self.gate.wait(WAIT), 'the test never let the read end'
        self.reading.clear()
        return super().read(intensity_db, angle)


class Notified:
    def __init__(self) -> None:
        self.event = threading.Event()
        self.calls = 0

    def __call__(self) -> None:
        self.calls += 1
        self.event.set()


@pytest.fixture
def rig():
    backend = GatedBackend()
    core = ReaderCore(ScanPlan((3.0, 6.0), (0.0,)), backend, 'none',
                      Settings(scan_when_still=True))
    notified = Notified()
    worker = CoreWorker(core, notified)
    yield worker, backend, notified
    backend.gate.set()
    worker.close()


def _still(worker: CoreWorker) -> list:
    return worker.on_odom(0.0, (0.0, 0.0, 0.0))


def test_events_run_at_once_while_the_core_is_free(rig):
    worker, backend, _ = rig
    assert _still(worker) == []
    assert worker.core._still  # given to the core on this thread, now
    assert worker.on_odom(0.0, (float('nan'),))[0].counter == 'bad_odom'


def test_a_read_in_progress_holds_up_no_event_and_the_core_sees_them_after_it(rig):
    worker, backend, notified = rig
    _still(worker)
    assert worker.tick(1.0) == []
    assert backend.reading.wait(WAIT)
    # The read waits: odometry (a robot now moving) and a bad sample are taken without
    # waiting, and the core has not seen them yet.
    for _ in range(20):
        assert worker.on_odom(0.0, (0.5, 0.0, 0.0)) == []
    assert worker.on_odom(0.0, (float('nan'),)) == []
    assert worker.core._still
    assert worker.busy and worker.tick(1.1) == []  # a period during the read is skipped
    backend.gate.set()
    assert notified.event.wait(WAIT)
    actions = worker.take()
    reads = [a for a in actions if isinstance(a, PublishRead)]
    # The read was made while the base moved: it fails, and the rest of the scan with it.
    assert [r.result.status for r in reads] == [ReadStatus.FAILED] * 2
    assert reads[0].result.error == 'robot moved during the scan'
    # The queued events reached the core after the read, in order: the bad sample last.
    assert [a.counter for a in actions if isinstance(a, Problem)] == [
        'failed_reads', 'failed_reads', 'aborted_scans', 'bad_odom']
    assert not worker.core._still and not worker.busy
    assert len(backend.reads) == 1


@pytest.mark.parametrize('moving', [False, True])
def test_the_base_moving_during_the_last_read_fails_the_scan(rig, moving):
    # The last read of a scan completes it: odometry queued behind that read reaches the core
    # only after it. What the node heard during the read must fail it even so.
    worker, backend, notified = rig
    _still(worker)
    backend.gate.set()
    worker.tick(1.0)
    assert notified.event.wait(WAIT)
    notified.event.clear()
    backend.gate.clear()
    first = worker.take()
    worker.tick(1.1)
    assert backend.reading.wait(WAIT)
    speed = 0.2 if moving else 0.0
    assert worker.on_odom(0.0, (speed, 0.0, 0.0)) == []  # queued behind the read
    backend.gate.set()
    assert notified.event.wait(WAIT)
    actions = first + worker.take()
    reads = [a for a in actions if isinstance(a, PublishRead)]
    assert [r.slot.index for r in reads] == [0, 1]
    assert reads[0].result.status == ReadStatus.OK
    counts = [a.counter for a in actions if isinstance(a, Count)]
    if moving:
        assert reads[1].result.status == ReadStatus.FAILED
        assert reads[1].result.error == 'robot moved during the scan'
        assert 'scans' not in counts
        assert 'aborted_scans' in [a.counter for a in actions if isinstance(a, Problem)]
    else:
        assert reads[1].result.status == ReadStatus.OK
        assert 'scans' in counts
    assert not worker.in_scan


def test_new_settings_leave_the_ready_actions_to_take_in_order(rig):
    worker, backend, notified = rig
    _still(worker)
    worker.tick(1.0)
    assert backend.reading.wait(WAIT)
    settings = Settings(scan_when_still=True, pan_timeout=2.0)
    assert worker.configure(settings) is None  # queued behind the read
    backend.gate.set()
    assert notified.event.wait(WAIT)
    notified.event.clear()
    # The first read's actions wait for take(); settings given now (the core free, at once)
    # neither hand them out nor reorder them.
    assert worker.configure(settings) is None
    assert worker.core.settings == settings
    actions = worker.tick(1.1)  # the next read starts; the ready actions come out
    assert notified.event.wait(WAIT)
    actions += worker.take()
    reads = [a for a in actions if isinstance(a, PublishRead)]
    assert [r.slot.index for r in reads] == [0, 1]


def test_stop_waits_for_the_read_and_ends_the_scan(rig):
    worker, backend, notified = rig
    _still(worker)
    worker.tick(1.0)
    assert backend.reading.wait(WAIT)
    stopped: list = []
    stopper = threading.Thread(target=lambda: stopped.extend(worker.stop(2.0)))
    stopper.start()
    stopper.join(0.2)
    assert stopper.is_alive() and not stopped  # it waits for the read
    backend.gate.set()
    stopper.join(WAIT)
    assert not stopper.is_alive()
    # The read's own result first, then the rest of the scan as failed reads.
    reads = [a for a in worker.take() + stopped if isinstance(a, PublishRead)]
    assert [r.slot.index for r in reads] == [0, 1]
    assert reads[0].result.status == ReadStatus.OK
    assert reads[1].result.status == ReadStatus.FAILED
    assert any(isinstance(a, Count) and a.counter == 'stopped_scans' for a in stopped)


def test_stop_gives_up_after_its_bound(rig):
    worker, backend, _ = rig
    _still(worker)
    worker.tick(1.0)
    assert backend.reading.wait(WAIT)
    with pytest.raises(TimeoutError):
        worker.stop(2.0, wait=0.05)


def test_queued_target_change_aborts_the_scan_after_the_read(rig):
    worker, backend, notified = rig
    _still(worker)
    worker.tick(1.0)
    assert backend.reading.wait(WAIT)
    assert worker.set_target(EPC, 1.5) == []
    backend.gate.set()
    assert notified.event.wait(WAIT)
    reads = [a for a in worker.take() if isinstance(a, PublishRead)]
    assert [(r.slot.index, r.result.status) for r in reads] == [
        (0, ReadStatus.OK), (1, ReadStatus.FAILED)]
    assert worker.target == EPC


def test_a_failing_event_is_counted_and_the_worker_lives_on(rig):
    worker, backend, notified = rig
    _still(worker)
    worker.tick(1.0)
    assert backend.reading.wait(WAIT)
    worker.set_target('not hex', 1.5)  # raises in the core, after the read
    backend.gate.set()
    assert notified.event.wait(WAIT)
    assert any(isinstance(a, Problem) and a.counter == 'core_errors' for a in worker.take())
    notified.event.clear()
    worker.tick(2.0)
    assert notified.event.wait(WAIT)
    assert any(isinstance(a, PublishRead) for a in worker.take())


def test_close_ends_the_worker(rig):
    worker, backend, notified = rig
    worker.close()
    assert not worker._thread.is_alive()
    assert worker.tick(1.0) == [] and not worker.busy


def test_a_core_method_it_does_not_name_is_an_event_too(rig):
    worker, backend, notified = rig
    calls: list[str] = []
    worker.core.on_something = lambda x: calls.append(x) or [Count('something')]
    assert [a.counter for a in worker.on_something('now')] == ['something']
    _still(worker)
    worker.tick(1.0)
    assert backend.reading.wait(WAIT)
    assert worker.on_something('later') == [] and calls == ['now']  # queued behind the read
    assert worker.status(1.0)[0] == OK  # a query runs at once
    backend.gate.set()
    assert notified.event.wait(WAIT)
    assert calls == ['now', 'later']
    assert any(isinstance(a, Count) and a.counter == 'something' for a in worker.take())
