"""The simulated reader: its truth reader (sim.*) and its M100-style RSSI, without rclpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.equivalent_models import nominal_read_ranges
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel, ScanPlan
from rfid_reader_driver.backend import ReadStatus
from rfid_reader_driver.reader_node import check_params, PARAMS
from rfid_reader_driver.sim_backend import sim_truth, SimBackend
from rfid_sim.truth_readers import TruthReader

TOP = 12.0  # dB, the default plan's highest level (4 m)


def _backend(x: float, y: float = 0.0, **kwargs) -> SimBackend:
    """A tag at (x, y) seen from the origin."""
    return SimBackend(kwargs.pop('model', RangeTableModel()), x, y, 'e2', lambda: Pose2D(),
                      **kwargs)


def test_default_reads_are_the_models_own_sampling():
    """Defaults: which reads are found is exactly the sensor model's sampling of the seed."""
    model = RangeTableModel(p_miss=0.2, p_false=0.1, edge_width=0.5)
    backend = _backend(2.0, 0.5, model=model, seed=4)
    rng = np.random.default_rng(4)
    for _ in range(40):
        expect = model.sample(np.array([2.0]), np.array([0.5]), rng)[0][2, 1]
        assert backend.read(9.0, 0.0).found == expect


def test_rssi_is_quantised_falls_with_range_and_is_nan_when_not_found():
    means = []
    for r in (0.8, 1.6, 2.4, 3.2):
        backend = _backend(r, seed=1)
        values = []
        for _ in range(60):
            res = backend.read(TOP, 0.0)
            assert res.status == ReadStatus.OK and res.found and res.epc == 'E2'
            assert res.rssi == round(res.rssi) and -128 <= res.rssi <= 127
            values.append(res.rssi)
        assert len(set(values)) > 1  # noisy, not a constant
        means.append(np.mean(values))
        # the M100's reverse link: what the RSSI model predicts for this read
        predicted = backend.rssi.predicted_dbm(np.array([r]), np.array([0.0]))[0][3, 1]
        assert abs(means[-1] - predicted) < 1.0
    assert all(b < a - 3.0 for a, b in zip(means, means[1:], strict=False))
    # 40 dB per decade of range (the path both ways)
    assert means[0] - means[-1] == pytest.approx(40.0 * math.log10(4.0), abs=1.5)
    # a lower level reports less at the same range
    assert _backend(0.8, seed=1).read(3.0, 0.0).rssi < means[0] - 3.0
    out = _backend(5.0).read(TOP, 0.0)
    assert out.status == ReadStatus.OK and not out.found and math.isnan(out.rssi)
    # found only through a wider beam or not at all: the side antenna does not see it
    side = _backend(0.0, -2.0).read(TOP, math.pi / 4.0)
    assert not side.found and math.isnan(side.rssi)


def test_rssi_noise_setting():
    quiet = _backend(2.0, rssi_noise_db=0.01)
    values = {quiet.read(TOP, 0.0).rssi for _ in range(20)}
    assert len(values) == 1
    loud = _backend(2.0, rssi_noise_db=6.0)
    assert np.std([loud.read(TOP, 0.0).rssi for _ in range(200)]) == pytest.approx(6.0, rel=0.2)


def test_a_range_scale_changes_the_reads():
    model = RangeTableModel()
    assert sim_truth(model) is model
    # 4.4 m ahead: beyond the model's 4 m, inside a reader 20 % longer
    assert not any(_backend(4.4).read(TOP, 0.0).found for _ in range(10))
    longer = _backend(4.4, truth=sim_truth(model, range_scale=1.2))
    reads = [longer.read(TOP, 0.0) for _ in range(10)]
    assert all(r.found for r in reads) and all(np.isfinite(r.rssi) for r in reads)
    # 3.5 m: inside the model's range, beyond a reader 20 % shorter
    assert all(_backend(3.5).read(TOP, 0.0).found for _ in range(10))
    shorter = _backend(3.5, truth=sim_truth(model, range_scale=0.8))
    assert not any(shorter.read(TOP, 0.0).found for _ in range(10))
    # a reader reaching further hears the tag louder (its scale acts as a shorter path)
    near = _backend(1.0, truth=sim_truth(model, range_scale=1.2), rssi_noise_db=0.01)
    nominal = _backend(1.0, rssi_noise_db=0.01)
    assert near.read(TOP, 0.0).rssi > nominal.read(TOP, 0.0).rssi


def test_a_realistic_truth_is_drawn_from_its_seed():
    model = RangeTableModel()
    a = sim_truth(model, 'realistic', truth_seed=3)
    b = sim_truth(model, 'realistic', truth_seed=3)
    c = sim_truth(model, 'realistic', truth_seed=4)
    assert isinstance(a, TruthReader) and isinstance(a.base, LinkBudgetModel)
    np.testing.assert_array_equal(a.scales, b.scales)
    assert not np.array_equal(a.scales, c.scales)
    scaled = sim_truth(model, 'realistic', 1.2, truth_seed=3)
    np.testing.assert_allclose(nominal_read_ranges(scaled), 1.2 * nominal_read_ranges(a))
    # the same backend seed and truth seed: the same reads and RSSI
    one = _backend(2.0, 0.4, truth=a, seed=2)
    two = _backend(2.0, 0.4, truth=b, seed=2)
    for _ in range(30):
        ra, rb = one.read(TOP, 0.0), two.read(TOP, 0.0)
        assert ra.found == rb.found
        assert (math.isnan(ra.rssi) and math.isnan(rb.rssi)) or ra.rssi == rb.rssi
        assert ra.found == math.isfinite(ra.rssi)


@pytest.mark.parametrize('kwargs, reason', [
    ({'truth': 'perfect'}, 'sim.truth must be one of'),
    ({'range_scale': 0.0}, 'sim.range_scale must be'),
    ({'range_scale': math.nan}, 'sim.range_scale must be'),
    ({'range_scale': True}, 'sim.range_scale must be'),
])
def test_sim_truth_refuses_bad_settings(kwargs, reason):
    with pytest.raises(ValueError, match=reason):
        sim_truth(RangeTableModel(), **kwargs)


def test_a_truth_of_another_plan_is_refused():
    other = RangeTableModel(ScanPlan((3.0, 6.0), (0.0,)), ranges=(1.0, 2.0))
    with pytest.raises(ValueError, match='plan'):
        _backend(1.0, truth=other)


def test_the_node_checks_the_sim_settings():
    values = {p.name: p.default for p in PARAMS}
    assert check_params(values) is None
    assert check_params({**values, 'sim.truth': 'realistic', 'sim.range_scale': 0.8}) is None
    reason = check_params({**values, 'sim.truth': 'perfect'})
    assert reason.startswith('sim:') and 'sim.truth' in reason
    # the serial backend does not build the simulated reader
    assert check_params({**values, 'backend': 'serial', 'sim.truth': 'perfect'}) is None


def test_a_scan_costs_a_read_period_per_read_and_a_turn_per_angle_step():
    from rfid_core.sensor_model import level_set, ScanPlan
    from rfid_reader_driver.sim_backend import scan_time
    assert scan_time(ScanPlan()) == pytest.approx(1.2)
    assert scan_time(ScanPlan(level_set(6)[0])) == pytest.approx(1.8)
    assert scan_time(ScanPlan(level_set(8)[0]), 0.1, 5.0) == pytest.approx(2.4 + 10.0)
    for bad in ((-0.1, 0.0), (0.1, math.inf)):
        with pytest.raises(ValueError):
            scan_time(ScanPlan(), *bad)


def test_a_six_level_model_is_read_at_its_short_levels():
    from rfid_core.kinematics import Pose2D
    from rfid_core.sensor_model import level_set, range_table_for_levels
    from rfid_reader_driver.sim_backend import SimBackend
    model = range_table_for_levels(6)
    backend = SimBackend(model, 0.2, 0.0, 'E200', lambda: Pose2D())
    low = level_set(6)[0][0]
    assert backend.read(low, 0.0).found
    far = SimBackend(model, 0.3, 0.0, 'E200', lambda: Pose2D())
    assert not far.read(low, 0.0).found and far.read(level_set(6)[0][1], 0.0).found
