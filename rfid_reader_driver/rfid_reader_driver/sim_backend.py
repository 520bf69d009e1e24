"""The simulated reader: the sensor model, the tag's true position and the robot's true pose."""

from __future__ import annotations

from collections.abc import Callable
import math

import numpy as np

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import SensorModel
from rfid_reader_driver.backend import BackendHealth, ReadResult, ReadStatus


class SimBackend:
    """Answers reads as the sensor model says a tag at (tag_x, tag_y) would.

    ``pose`` returns the robot's true pose in the world frame, or None while unknown (then
    the read fails: without a pose there is nothing honest to answer).
    """

    def __init__(self, model: SensorModel, tag_x: float, tag_y: float, epc: str,
                 pose: Callable[[], Pose2D | None], seed: int = 0,
                 rssi_at_1m: float = -45.0) -> None:
        self.model = model
        self.tag_x = tag_x
        self.tag_y = tag_y
        self.epc = epc.upper()
        self._pose = pose
        self._rng = np.random.default_rng(seed)
        self._rssi_at_1m = rssi_at_1m
        self._health = BackendHealth(connected=True, hardware='simulated reader')

    def _pair(self, intensity_db: float, angle: float) -> tuple[int, int] | None:
        plan = self.model.plan
        for i, value in enumerate(plan.intensities_db):
            if abs(value - intensity_db) < 1e-6:
                for j, a in enumerate(plan.angles):
                    if abs(a - angle) < 1e-6:
                        return i, j
        return None

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        """One read; fails (never raises) for an unknown pose or a pair outside the plan."""
        pose = self._pose()
        pair = self._pair(intensity_db, angle)
        if pose is None or pair is None:
            counters = self._health.counters
            counters['failed_reads'] = counters.get('failed_reads', 0) + 1
            return ReadResult.failed('robot pose unknown' if pose is None
                                     else f'no model for {intensity_db} dB at {angle} rad')
        x, y = pose.to_local(self.tag_x, self.tag_y)
        found = bool(self.model.sample(np.array([x]), np.array([y]), self._rng)[0][pair])
        if not found:
            return ReadResult(ReadStatus.OK, False)
        r = max(math.hypot(x, y), 0.05)
        # Free-space falloff from a nominal level: informative only, never used to localize.
        rssi = self._rssi_at_1m - 20.0 * math.log10(r) + intensity_db
        return ReadResult(ReadStatus.OK, True, self.epc, rssi)

    def health(self) -> BackendHealth:
        """Connected once the robot's true pose is known."""
        self._health.connected = self._pose() is not None
        self._health.last_error = '' if self._health.connected else 'no ground-truth pose yet'
        return self._health

    def close(self) -> None:
        """Nothing to release."""
