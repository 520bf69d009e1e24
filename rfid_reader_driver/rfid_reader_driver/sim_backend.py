"""The simulated reader: a truth reader, the tag's true position and the robot's true pose.

The reads come from a *truth* reader (:func:`sim_truth`): the node's sensor model as it is
(``nominal``, the default) or a real deployment's reader over it (``realistic``:
:class:`rfid_sim.truth_readers.Realistic`, one draw from its seed), with every read range
times ``range_scale``; or a reader written from the link budget instead of the model
(``physical-careful``, ``physical-typical``, ``physical-cluttered``:
:mod:`rfid_sim.physical_reader`, one draw from its seed, at the node's transmit powers; its
RSSI is its own reverse link, and ``range_scale`` must stay 1). A found read carries RSSI
the way the M100 reports it: the received backscatter power of the read's transmit level
and geometry plus noise, whole dBm (:mod:`rfid_core.rssi`); NaN when not found.

What a scan costs: the reads of a plan are ``n_intensities * n_angles`` (12 with the paper's
four levels, 18 with six, 24 with eight), each taking the reader node's ``read_period``
(0.1 s by default; an M100 read is a set-power and a single-poll exchange, tens of ms at
115200 baud, so the period is the budget), plus the antenna's turns between angles
(:func:`scan_time`). The simulated backend answers at once; the node's read timer paces it
as it paces a real reader, so a simulated scan takes as long as a real one.
"""

from __future__ import annotations

from collections.abc import Callable
import math

import numpy as np

from rfid_core.equivalent_models import rssi_model_for
from rfid_core.kinematics import Pose2D
from rfid_core.rssi import RssiModel
from rfid_core.sensor_model import ScanPlan, SensorModel
from rfid_reader_driver.backend import BackendHealth, ReadResult, ReadStatus
from rfid_sim.physical_reader import family, PhysicalReader, ROBOT_POWER_OFFSET_DBM
from rfid_sim.truth_readers import Realistic, TruthReader

NOMINAL = 'nominal'
REALISTIC = 'realistic'
PHYSICAL_PREFIX = 'physical-'
SIM_TRUTHS = (NOMINAL, REALISTIC, *(PHYSICAL_PREFIX + n for n in ('careful', 'typical',
                                                                  'cluttered')))
SimTruth = SensorModel | PhysicalReader


def scan_time(plan: ScanPlan, read_period: float = 0.1, turn_time: float = 0.0) -> float:
    """Duration of one scan (s): every read of ``plan`` at ``read_period`` each, and
    ``turn_time`` per turn of the antenna between its angles (0 for a fixed antenna; the
    reader node's ``base_turn_duration`` when the base turns it). With the defaults: 1.2 s
    for the paper's 4 levels, 1.8 s for 6, 2.4 s for 8."""
    if not isinstance(plan, ScanPlan):
        raise ValueError('plan must be a ScanPlan')
    period, turn = float(read_period), float(turn_time)
    if not (math.isfinite(period) and period >= 0.0 and math.isfinite(turn) and turn >= 0.0):
        raise ValueError(f'read_period and turn_time must be finite and >= 0, got '
                         f'{read_period!r}, {turn_time!r}')
    return plan.n_reads * period + (plan.n_angles - 1) * turn


def sim_truth(model: SensorModel, truth: str = NOMINAL, range_scale: float = 1.0,
              truth_seed: int = 0, power_offset_dbm: float = ROBOT_POWER_OFFSET_DBM
              ) -> SimTruth:
    """The reader the simulation reads with, over the sensor ``model`` (a physical one scans
    its plan at ``power_offset_dbm`` + intensity); ValueError with the reason. Defaults: the
    model itself."""
    if truth not in SIM_TRUTHS:
        raise ValueError(f'sim.truth must be one of {SIM_TRUTHS}, got {truth!r}')
    s = float(range_scale)
    if isinstance(range_scale, bool) or not (math.isfinite(s) and s > 0.0):
        raise ValueError(f'sim.range_scale must be a finite number > 0, got {range_scale!r}')
    if truth.startswith(PHYSICAL_PREFIX):
        if s != 1.0:
            raise ValueError(f'sim.range_scale must be 1 with {truth} (its ranges are its own)')
        fam = family(truth[len(PHYSICAL_PREFIX):], model.plan,
                     power_offset_dbm=float(power_offset_dbm))
        return fam(np.random.default_rng(int(truth_seed)))
    out = model
    if truth == REALISTIC:
        out = Realistic(model)(np.random.default_rng(int(truth_seed)))
    if s != 1.0:
        out = TruthReader(out, range_scale=s)
    return out


class SimBackend:
    """Answers reads as the ``truth`` reader (default: ``model``) would for a tag at
    (tag_x, tag_y).

    ``pose`` returns the robot's true pose in the world frame, or None while unknown (then
    the read fails: without a pose there is nothing honest to answer). ``rssi_noise_db``:
    the RSSI's noise (dB). The read outcomes come from ``seed``; for a truth that is a plain
    sensor model the RSSI noise comes from a stream of its own, so which reads are found is
    the model's sampling exactly (a TruthReader draws both from one stream, because its fade
    decides the read and the RSSI together).
    """

    def __init__(self, model: SensorModel, tag_x: float, tag_y: float, epc: str,
                 pose: Callable[[], Pose2D | None], seed: int = 0,
                 truth: SimTruth | None = None, rssi_noise_db: float = 2.0) -> None:
        self.model = model
        self.truth = model if truth is None else truth
        if self.truth.plan != model.plan:
            raise ValueError('the truth reader must scan the plan of the sensor model')
        self.tag_x = tag_x
        self.tag_y = tag_y
        self.epc = epc.upper()
        self._pose = pose
        self._rng = np.random.default_rng(seed)
        self._rssi_rng = np.random.default_rng([seed, 1])
        self.rssi: RssiModel | None = None
        if isinstance(self.truth, PhysicalReader):
            # its RSSI is its reverse link, its noise its receiver's; the noise apart
            self.truth = self.truth.with_rssi(self._rssi_rng)
        elif isinstance(self.truth, TruthReader):
            self.rssi = rssi_model_for(self.truth.base, noise_db=rssi_noise_db)
            self.truth = self.truth.replace(rssi=self.rssi)
        else:
            self.rssi = rssi_model_for(self.truth, noise_db=rssi_noise_db)
        self._health = BackendHealth(connected=True, hardware='simulated reader')

    def _pair(self, intensity_db: float, angle: float) -> tuple[int, int] | None:
        plan = self.model.plan
        for i, value in enumerate(plan.intensities_db):
            if abs(value - intensity_db) < 1e-6:
                for j, a in enumerate(plan.angles):
                    if abs(a - angle) < 1e-6:
                        return i, j
        return None

    def sample(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        """(found, rssi) of every read of a scan for a tag at ``x, y`` in the antenna's frame
        (plan.shape each; rssi NaN where not found)."""
        xa, ya = np.array([x]), np.array([y])
        if isinstance(self.truth, (TruthReader, PhysicalReader)):
            code, rssi = self.truth.sample_with_rssi(xa, ya, self._rng)
        else:
            assert self.rssi is not None
            code = self.truth.sample(xa, ya, self._rng)
            rssi = self.rssi.sample(xa, ya, code, self._rssi_rng)
        return code[0], rssi[0]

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
        code, rssi = self.sample(x, y)
        if not code[pair]:
            return ReadResult(ReadStatus.OK, False)
        return ReadResult(ReadStatus.OK, True, self.epc, float(rssi[pair]))

    def health(self) -> BackendHealth:
        """Connected once the robot's true pose is known."""
        self._health.connected = self._pose() is not None
        self._health.last_error = '' if self._health.connected else 'no ground-truth pose yet'
        return self._health

    def close(self) -> None:
        """Nothing to release."""
