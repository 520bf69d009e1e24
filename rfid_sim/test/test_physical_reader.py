"""The physical readers against closed forms that do not come from their code."""

import ast
from dataclasses import replace
import inspect
import math

import numpy as np
import pytest
from scipy import stats
from scipy.special import j0

from rfid_core.sensor_model import range_table_for_levels, ScanPlan
from rfid_sim import physical_reader as pr
from rfid_sim.physical_reader import FAMILIES, family, PhysicalReader

PLAN = range_table_for_levels(8).plan
ONE_ANGLE = ScanPlan((0.0, 3.0, 6.0), (0.0,))


def reader(**kw) -> PhysicalReader:
    """A reader without fades, errors, misses or false reads unless told."""
    base = dict(k_factor=1e6, w_position=0.0, w_angle=0.0, rssi_noise_db=0.0,
                rssi_saturation_dbm=100.0, reader_sensitivity_dbm=-200.0)
    base.update(kw)
    plan = base.pop('plan', PLAN)
    tx = base.pop('tx_dbm', tuple(12.0 + i for i in plan.intensities_db))
    return PhysicalReader(plan, tx, **base)


# -- the antenna ------------------------------------------------------------------------------

@pytest.mark.parametrize('hpbw_deg', [60.0, 70.0, 90.0])
def test_pattern_half_power_points_and_front_to_back(hpbw_deg):
    r = reader(hpbw=math.radians(hpbw_deg), front_to_back_db=18.0, antenna_gain_dbic=8.0)
    half = math.radians(hpbw_deg) / 2.0
    assert float(r.gain_db(0.0)) == pytest.approx(8.0)
    for phi in (half, -half):
        assert float(r.gain_db(phi)) == pytest.approx(8.0 - 10.0 * math.log10(2.0), abs=1e-9)
    assert float(r.gain_db(math.pi)) == pytest.approx(8.0 - 18.0)
    # a roll-off, not a sector: down less than 3 dB inside, more outside, monotone
    phis = np.linspace(0.0, math.pi / 2, 50)
    g = r.gain_db(phis)
    assert np.all(np.diff(g) <= 1e-12)
    assert float(r.gain_db(0.9 * half)) > 5.0 > float(r.gain_db(1.1 * half))


def test_near_field_reads_at_any_angle_and_holds_the_path_loss():
    r = reader(near_field_m=0.1)
    assert float(r.gain_db(math.pi, 0.0)) == pytest.approx(r.antenna_gain_dbic)
    assert float(r.path_loss_db(0.02)) == pytest.approx(float(pr.fspl_db(0.1)))
    found = r.sample(np.array([-0.03]), np.array([0.0]), np.random.default_rng(0))
    assert found[0].all()  # behind the antenna, against it: every level, every angle


# -- the power law ------------------------------------------------------------------------------

def _boresight_range(r: PhysicalReader, level: int) -> float:
    """Where P_tag crosses the sensitivity straight ahead, by bisection on the links."""
    lo, hi = 1e-3, 50.0
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        p_tag, _ = r.links(np.array([mid]), np.array([0.0]))
        lo, hi = (mid, hi) if p_tag[0, level, 1] >= r.tag_sensitivity_dbm else (lo, mid)
    return lo


@pytest.mark.parametrize('n', [1.6, 2.0, 2.4, 3.0])
def test_read_range_ratio_between_levels_follows_the_exponent(n):
    r = reader(exponent=n, reverse_exponent=n)
    ranges = [_boresight_range(r, i) for i in range(PLAN.n_intensities)]
    assert ranges == pytest.approx([r.read_range(i) for i in range(PLAN.n_intensities)],
                                   rel=1e-9)
    levels = PLAN.intensities_db
    for i in range(1, PLAN.n_intensities):
        d = levels[i] - levels[i - 1]
        exp = 20.0 if ranges[i] <= r.break_m else 10.0 * n
        if ranges[i - 1] >= r.break_m or ranges[i] <= r.break_m:
            assert ranges[i] / ranges[i - 1] == pytest.approx(10.0 ** (d / exp), rel=1e-9)
    # free space: x sqrt(2) per 3 dB
    if n == 2.0:
        assert ranges[-1] / ranges[-2] == pytest.approx(math.sqrt(2.0), rel=2e-3)  # 3.01 dB


def test_family_puts_the_reference_range_where_it_says():
    for name in FAMILIES:
        nom = family(name, PLAN).nominal()
        i = PLAN.intensities_db.index(3.0)
        assert nom.read_range(i) == pytest.approx(1.0, rel=1e-9)
        # the robot file's power mapping: dBm = 12 + intensity
        assert nom.tx_dbm == pytest.approx(tuple(12.0 + v for v in PLAN.intensities_db))


def test_reverse_link_falls_twice_the_one_way_loss():
    r = reader(exponent=2.0, reverse_exponent=3.0, break_m=1.0)
    _, p1 = r.links(np.array([0.3]), np.array([0.0]))
    _, p2 = r.links(np.array([0.6]), np.array([0.0]))
    assert float(p1[0, 0, 1] - p2[0, 0, 1]) == pytest.approx(40.0 * math.log10(2.0))
    _, p3 = r.links(np.array([2.0]), np.array([0.0]))
    _, p4 = r.links(np.array([4.0]), np.array([0.0]))
    assert float(p3[0, 0, 1] - p4[0, 0, 1]) == pytest.approx(50.0 * math.log10(2.0))
    # the chip's mismatch costs the forward link only; the object's gain loss both ways
    for share in (0.0, 1.0):
        m = replace(r, match_share=share)
        p_tag, p_rx = m.links(np.array([0.6]), np.array([0.0]))
        assert float(p_tag[0, 0, 1]) == pytest.approx(float(r.links(
            np.array([0.6]), np.array([0.0]))[0][0, 0, 1]))
        lost = 2.0 * r.object_loss_db - share * r.object_loss_db
        bare = replace(m, object_loss_db=0.0).links(np.array([0.6]), np.array([0.0]))[1]
        assert float(bare[0, 0, 1] - p_rx[0, 0, 1]) == pytest.approx(lost)


# -- fading -------------------------------------------------------------------------------------

@pytest.mark.parametrize('k', [0.0, 1.0, 3.0, 10.0])
def test_fade_marginal_is_rician(k):
    r = reader(plan=ONE_ANGLE, k_factor=k, w_position=0.0, w_angle=0.0)
    rng = np.random.default_rng(5)
    n = 20000
    f = r.fade_db(np.zeros(n), np.zeros(n), rng)[:, 0, 0]
    g = 10.0 ** (f / 10.0)
    # power: mean 1, variance (1 + 2K) / (1 + K)^2
    assert g.mean() == pytest.approx(1.0, abs=0.03)
    assert g.var() == pytest.approx((1 + 2 * k) / (1 + k) ** 2, rel=0.06)
    # the amplitude's quantiles against scipy's Rice distribution
    amp = stats.rice(math.sqrt(2.0 * k), scale=math.sqrt(1.0 / (2.0 * (k + 1.0))))
    for q in (0.05, 0.25, 0.5, 0.75, 0.95):
        assert np.quantile(np.sqrt(g), q) == pytest.approx(amp.ppf(q), rel=0.03)
    if k == 0.0:  # Rayleigh: the power is exponential, P(g < x) = 1 - exp(-x)
        assert np.mean(g < 0.1) == pytest.approx(1.0 - math.exp(-0.1), abs=0.01)


def _power_corr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1])


def test_fade_correlation_across_levels_and_angles_as_configured():
    fam = family('typical', PLAN, k_factor=(0.0, 0.0))
    w_pos, w_ang = fam.w_position, fam.w_angle
    rng = np.random.default_rng(2)
    gs = []
    for _ in range(3000):  # the position term's ensemble is over readers
        r = fam(rng)
        x, y = rng.uniform(-3, 3, 1), rng.uniform(-3, 3, 1)
        gs.append(10.0 ** (r.fade_db(x, y, rng)[0] / 10.0))
    g = np.array(gs)
    # Rayleigh: two jointly complex Gaussian gains of correlation rho have powers that
    # correlate as |rho|^2
    same_angle = _power_corr(g[:, 2, 1], g[:, 6, 1])
    other_angle = _power_corr(g[:, 2, 0], g[:, 6, 2])
    assert same_angle == pytest.approx((w_pos + w_ang) ** 2, abs=0.06)
    assert other_angle == pytest.approx(w_pos ** 2, abs=0.06)
    # per read only: independent
    r = reader(k_factor=0.0, w_position=0.0, w_angle=0.0)
    f = 10.0 ** (r.fade_db(np.zeros(3000), np.zeros(3000), rng) / 10.0)
    assert abs(_power_corr(f[:, 2, 1], f[:, 6, 1])) < 0.06


def test_position_field_is_fixed_by_position_and_decorrelates_with_distance():
    fam = family('typical', PLAN)
    rng = np.random.default_rng(3)
    r = fam(rng)
    x, y = np.array([1.0]), np.array([0.2])
    assert r.position_field(x, y) == pytest.approx(r.position_field(x, y))
    # Clarke: E[h(p) h*(p + d)] = J0(2 pi d / lambda); over readers
    d = 0.3 * pr.WAVELENGTH
    prods = []
    for _ in range(3000):
        rr = fam(rng)
        h0 = rr.position_field(x, y)[0]
        h1 = rr.position_field(x + d, y)[0]
        prods.append(h0 * np.conj(h1))
    assert float(np.mean(prods).real) == pytest.approx(float(j0(2 * math.pi * 0.3)), abs=0.06)


# -- RSSI ---------------------------------------------------------------------------------------

def test_rssi_is_the_reverse_link_in_whole_dbm_saturated_and_floored():
    r = reader(rssi_saturation_dbm=-30.0)
    x, y = np.array([0.2, 0.8]), np.array([0.0, 0.1])
    found, rssi = r.sample_with_rssi(x, y, np.random.default_rng(1))
    _, p_rx = r.links(x, y)
    assert np.all(np.isnan(rssi[~found]))
    assert np.all(rssi[found] == np.round(rssi[found]))
    want = np.round(np.minimum(p_rx, -30.0))
    assert np.array_equal(rssi[found], want[found])
    assert (rssi[found] == -30.0).any()  # close and loud: saturated
    # a reverse link below the module's sensitivity is not heard, even where the tag powers up
    deaf = reader(reader_sensitivity_dbm=-20.0)
    p_tag, p_rx = deaf.links(x, y)
    f2 = deaf.sample(x, y, np.random.default_rng(1))
    assert np.array_equal(f2, (p_tag >= deaf.tag_sensitivity_dbm) & (p_rx >= -20.0))
    assert ((p_tag >= deaf.tag_sensitivity_dbm) & ~f2).any()


def test_codes_do_not_depend_on_rssi_and_the_offset_adds():
    r = family('typical', PLAN)(np.random.default_rng(4))
    x, y = np.array([0.6, 1.5]), np.array([0.1, -0.4])
    a = r.sample(x, y, np.random.default_rng(9))
    b, rssi = r.with_rssi(np.random.default_rng(10)).sample_with_rssi(
        x, y, np.random.default_rng(9))
    assert np.array_equal(a, b)
    noiseless = replace(r, rssi_noise_db=0.0, p_false=0.0)
    _, r0 = noiseless.sample_with_rssi(x, y, np.random.default_rng(9))
    _, r6 = noiseless.with_rssi(offset_db=6.0).sample_with_rssi(x, y, np.random.default_rng(9))
    ok = ~np.isnan(r0) & (r6 < noiseless.rssi_saturation_dbm)
    assert ok.any() and np.all(r6[ok] - r0[ok] == 6.0)


def test_false_reads_and_misses_at_their_rates():
    r = reader(p_false=0.02, reader_sensitivity_dbm=-70.0, reflection_loss_db=6.0)
    n = 20000
    # behind the antenna (direct link 20 dB down) but within the reflected path's reach
    behind = (np.full(n, -0.6), np.zeros(n))
    found, rssi = r.sample_with_rssi(*behind, np.random.default_rng(6))
    direct_tag, _ = r.links(*behind)
    echo_tag, echo_rx = r.links(*behind, reflected=True)
    possible = (direct_tag < r.tag_sensitivity_dbm) & (echo_tag >= r.tag_sensitivity_dbm)
    assert possible[0].sum() >= 6  # several levels reach it only by the reflector
    rate = found[:, possible[0]].mean()
    sd = math.sqrt(0.02 * 0.98 / found[:, possible[0]].size)
    assert abs(rate - 0.02) < 4 * sd
    assert not found[:, ~possible[0] & (direct_tag[0] < r.tag_sensitivity_dbm)].any()
    assert np.array_equal(rssi[found], np.broadcast_to(np.round(echo_rx), found.shape)[found])
    # far beyond any reach: never, reflection or not
    assert not r.sample(np.full(n, 200.0), np.zeros(n), np.random.default_rng(6)).any()
    m = reader(p_miss=0.05)
    found = m.sample(np.full(n, 0.05), np.zeros(n), np.random.default_rng(7))
    assert abs(1.0 - found.mean() - 0.05) < 4 * math.sqrt(0.05 * 0.95 / found.size)


# -- apart from the belief ---------------------------------------------------------------------

def test_module_imports_nothing_of_the_belief_but_the_plan():
    tree = ast.parse(inspect.getsource(pr))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported |= {f'{node.module}.{a.name}' for a in node.names}
        elif isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
    rfid = {m for m in imported if m.startswith('rfid')}
    assert rfid == {'rfid_core.sensor_model.ScanPlan'}


def test_reads_without_the_belief(monkeypatch):
    from rfid_core import rssi, sensor_model
    from rfid_sim import truth_readers

    def boom(*a, **k):
        raise AssertionError('the physical reader called the belief')

    for cls in (sensor_model.RangeTableModel, sensor_model.LinkBudgetModel):
        for name in ('_p_inside', 'p_found', 'sample', 'margin_db', 'read_range'):
            if hasattr(cls, name):
                monkeypatch.setattr(cls, name, boom)
    monkeypatch.setattr(sensor_model.SensorModel, 'sample', boom)
    monkeypatch.setattr(sensor_model.SensorModel, 'p_found', boom)
    monkeypatch.setattr(truth_readers.TruthReader, 'sample_with_rssi', boom)
    monkeypatch.setattr(truth_readers, 'sample_with_rssi', boom)
    monkeypatch.setattr(rssi.RssiModel, 'observe', boom)
    monkeypatch.setattr(rssi.RssiModel, 'predicted_rb', boom)
    for name in FAMILIES:
        r = family(name, PLAN)(np.random.default_rng(0))
        found, level = r.sample_with_rssi(np.array([0.5]), np.array([0.0]),
                                          np.random.default_rng(1))
        assert found.shape == (1,) + PLAN.shape and found.any()


def test_families_are_distributions_and_refuse_bad_values():
    fam = family('cluttered', PLAN)
    rng = np.random.default_rng(8)
    a, b = fam(rng), fam(rng)
    assert a != b and a.tx_dbm != b.tx_dbm and a.exponent != b.exponent
    assert 2.8 <= a.exponent <= 3.0 and a.p_false == 0.02
    assert fam(np.random.default_rng(8)) == fam(np.random.default_rng(8))
    with pytest.raises(ValueError, match='unknown physical reader'):
        family('lab', PLAN)
    with pytest.raises(ValueError, match='tx_dbm needs one power'):
        PhysicalReader(PLAN, (10.0,))
    with pytest.raises(ValueError, match='w_position'):
        reader(w_position=0.8, w_angle=0.5)
    with pytest.raises(ValueError, match='exponent'):
        reader(exponent=float('nan'))


def test_analysis_gives_the_levels_ranges():
    rows = pr.analysis(PLAN, range_table_for_levels(8).ranges)
    top = rows[-1]
    assert top['tx_dbm'] == pytest.approx(24.0)
    assert top['careful_m'] == pytest.approx(2.0 * math.sqrt(2.0), rel=0.02)
    assert top['typical_m'] < top['careful_m'] < top['belief_m'] == 4.0
