import math

import numpy as np
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import RangeTableModel, ScanPlan
from rfid_reader_driver.backend import ReadStatus
from rfid_reader_driver.scanner import Scanner
from rfid_reader_driver.sim_backend import SimBackend


def test_a_scan_visits_every_pair_angle_major():
    plan = ScanPlan()
    scanner = Scanner(plan)
    scan_id = scanner.start()
    slots = []
    while scanner.in_scan:
        slots.append(scanner.next_read())
    assert [s.index for s in slots] == list(range(12))
    assert {(s.i_intensity, s.i_angle) for s in slots} == {(i, j) for i in range(4)
                                                          for j in range(3)}
    # The antenna angle changes only between blocks of four intensities.
    angles = [s.angle for s in slots]
    assert sum(a != b for a, b in zip(angles, angles[1:], strict=False)) == 2
    assert all(s.scan_id == scan_id and s.count == 12 for s in slots)
    assert scanner.next_read() is None


def test_abort_returns_the_rest_and_ids_advance():
    scanner = Scanner(ScanPlan())
    first = scanner.start()
    for _ in range(5):
        scanner.next_read()
    rest = scanner.abort()
    assert [s.index for s in rest] == list(range(5, 12))
    assert not scanner.in_scan
    assert scanner.start() == first + 1
    with pytest.raises(RuntimeError):
        scanner.start()


def test_sim_backend_reads_by_the_model_in_the_robot_frame():
    model = RangeTableModel()
    # Robot at (1, 0) facing +y; tag at (1, 1.5): 1.5 m straight ahead of it.
    pose = Pose2D(1.0, 0.0, math.pi / 2)
    backend = SimBackend(model, 1.0, 1.5, 'abcd', lambda: pose)
    found = {(i, a): backend.read(i, a).found for i in model.plan.intensities_db
             for a in model.plan.angles}
    expected = model.expected_code(np.array([1.5]), np.array([0.0]))[0]
    for (i, a), f in found.items():
        row = model.plan.intensities_db.index(i)
        col = model.plan.angles.index(a)
        assert f == bool(expected[row, col])
    ok = backend.read(12.0, 0.0)
    assert ok.status == ReadStatus.OK and ok.epc == 'ABCD' and math.isfinite(ok.rssi)


def test_sim_backend_fails_without_a_pose_or_outside_the_plan():
    backend = SimBackend(RangeTableModel(), 1.0, 0.0, 'ab', lambda: None)
    assert backend.read(12.0, 0.0).status == ReadStatus.FAILED
    assert not backend.health().connected
    backend = SimBackend(RangeTableModel(), 1.0, 0.0, 'ab', lambda: Pose2D())
    assert backend.read(7.0, 0.0).status == ReadStatus.FAILED
    assert backend.health().connected
