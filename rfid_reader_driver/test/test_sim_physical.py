"""The simulated reader answering as a physical reader (sim.truth physical-*), without rclpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import range_table_for_levels
from rfid_reader_driver.reader_node import check_params, PARAMS
from rfid_reader_driver.sim_backend import sim_truth, SIM_TRUTHS, SimBackend
from rfid_sim.physical_reader import PhysicalReader

MODEL = range_table_for_levels(8)


def test_physical_truths_are_drawn_from_their_seed_at_the_nodes_power():
    assert {'physical-careful', 'physical-typical', 'physical-cluttered'} <= set(SIM_TRUTHS)
    a = sim_truth(MODEL, 'physical-typical', truth_seed=3)
    assert isinstance(a, PhysicalReader) and a.plan == MODEL.plan
    assert a == sim_truth(MODEL, 'physical-typical', truth_seed=3)
    assert a != sim_truth(MODEL, 'physical-typical', truth_seed=4)
    low = sim_truth(MODEL, 'physical-careful', truth_seed=3, power_offset_dbm=6.0)
    high = sim_truth(MODEL, 'physical-careful', truth_seed=3, power_offset_dbm=12.0)
    assert np.allclose(np.subtract(high.tx_dbm, low.tx_dbm), 6.0)
    with pytest.raises(ValueError, match='range_scale must be 1'):
        sim_truth(MODEL, 'physical-typical', 1.2)


def test_the_backend_reads_as_the_physical_reader_with_its_rssi():
    truth = sim_truth(MODEL, 'physical-careful', truth_seed=1)
    backend = SimBackend(MODEL, 0.4, 0.0, 'e2', lambda: Pose2D(), seed=2, truth=truth)
    top = MODEL.plan.intensities_db[-1]
    reads = [backend.read(top, 0.0) for _ in range(30)]
    assert all(r.found for r in reads)
    assert all(r.rssi == round(r.rssi) and r.rssi <= truth.rssi_saturation_dbm for r in reads)
    # far beyond its top level's read range: never found, no RSSI
    far = SimBackend(MODEL, 3.9, 0.0, 'e2', lambda: Pose2D(), seed=2, truth=truth)
    r = far.read(top, 0.0)
    assert not r.found and math.isnan(r.rssi)


def test_the_node_takes_a_physical_truth():
    values = {p.name: p.default for p in PARAMS}
    assert values['sim.truth'] == 'nominal'  # the default is unchanged
    assert check_params({**values, 'sim.truth': 'physical-cluttered'}) is None
    reason = check_params({**values, 'sim.truth': 'physical-typical', 'sim.range_scale': 0.8})
    assert reason.startswith('sim:') and 'range_scale' in reason
