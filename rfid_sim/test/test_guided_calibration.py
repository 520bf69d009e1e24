"""The guided calibration: the fit recovers physical readers' parameters; the file round-trips
and malformed ones are refused; the expansion into the nodes' parameters."""

from dataclasses import replace
import math

import numpy as np
import pytest
import yaml

from rfid_core import guided_calibration as gc
from rfid_core.sensor_model import model_from_params, range_table_for_levels
from rfid_sim.physical_reader import family, PhysicalReader, rician_db_samples

PLAN = range_table_for_levels(8).plan
# The procedure the tests run: the tag 4.5 m ahead (the longest physical preset reaches
# 3.4 m at 12 dB with a strong tag), the default stations and headings otherwise.
PROCEDURE = gc.Procedure(tag_distance=4.5)


def median_fade_ranges(rd: PhysicalReader) -> list[float]:
    """Where P(found) is one half on boresight, in closed form: the fade-free link budget
    plus the median of a Rician fade of the reader's K (a 1e5-sample median), through the
    log-distance law (free space to 1 m, the reader's exponent beyond)."""
    med = float(np.median(rician_db_samples(rd.k_factor, 100_000, np.random.default_rng(0))))
    out = []
    for tx in rd.tx_dbm:
        budget = tx + rd.antenna_gain_dbic + rd.link_db - rd.tag_sensitivity_dbm + med
        at_1m = 20.0 * math.log10(4.0 * math.pi / 0.32764)  # free-space loss at 1 m, 915 MHz
        if budget <= at_1m:
            out.append(10.0 ** ((budget - at_1m) / 20.0))
        else:
            out.append(10.0 ** ((budget - at_1m) / (10.0 * rd.exponent)))
    return out


def median_rssi_at(rd: PhysicalReader, level: int, r: float) -> float:
    """The median RSSI of reads on boresight at ``r``: the fade-free reverse link plus twice
    the median fade (both ways through the same channel)."""
    med = float(np.median(rician_db_samples(rd.k_factor, 100_000, np.random.default_rng(0))))
    j = PLAN.angles.index(0.0)
    _, prx = rd.links(np.array([r]), np.array([0.0]))
    return float(prx[0, level, j]) + 2.0 * med


# Tolerances: each level's fitted range within 30 % of the closed form and the mean of the
# eight within 15 %; the beam's width within 15 deg; the RSSI at 1 m on boresight within 3 dB
# on the careful site and 8 dB in fading rooms (a Rayleigh channel's RSSI is skewed: the
# robust fit sits below its median); cluttered and careful seeds included.
CASES = [('careful', 1), ('careful', 3), ('typical', 0), ('typical', 3), ('cluttered', 0),
         ('cluttered', 2)]


@pytest.mark.parametrize(('preset', 'seed'), CASES)
def test_the_fit_recovers_a_physical_readers_parameters(preset, seed):
    rd = family(preset, PLAN)(np.random.default_rng(seed))
    reads = gc.simulate(PROCEDURE, rd, np.random.default_rng(100 + seed), gc.Odometry())
    fit = gc.fit(reads, PLAN.angles)
    truth = np.array(median_fade_ranges(rd))
    rel = np.asarray(fit.ranges_m) / truth - 1.0
    assert np.all(np.abs(rel) < 0.30), rel
    assert abs(float(np.mean(rel))) < 0.15, rel
    assert abs(math.degrees(fit.hpbw - rd.hpbw)) < 15.0
    # the stddevs are honest in scale: a few per cent, not zero, not the whole range
    assert all(0.01 < s / r < 0.3 for s, r in zip(fit.ranges_stddev_m, fit.ranges_m,
                                                   strict=True))
    level = PLAN.intensities_db.index(3.0)
    rssi = float(fit.rssi_dbm(np.array([level]), np.array([1.0]), np.array([0.0]))[0])
    assert abs(rssi - median_rssi_at(rd, level, 1.0)) < (3.0 if preset == 'careful' else 8.0)


def test_the_fit_uses_the_geometry_not_the_ranges_it_was_started_from():
    """Two readers 40 % apart in range give fits 40 % apart: the result follows the reads."""
    base = family('careful', PLAN)(np.random.default_rng(1))
    weak = replace(base, tx_dbm=tuple(t - 4.0 for t in base.tx_dbm))
    a = gc.fit(gc.simulate(PROCEDURE, base, np.random.default_rng(5)), PLAN.angles)
    b = gc.fit(gc.simulate(PROCEDURE, weak, np.random.default_rng(5)), PLAN.angles)
    ratio = np.asarray(b.ranges_m[4:]) / np.asarray(a.ranges_m[4:])
    # 4 dB less beyond 1 m at n ~ 2: 10^(-4/20) = 0.63
    assert np.all((ratio > 0.5) & (ratio < 0.78)), ratio


def test_a_procedure_that_cannot_pin_the_ranges_is_refused():
    rd = family('careful', PLAN)(np.random.default_rng(1))
    short = gc.Procedure(tag_distance=1.5)
    with pytest.raises(ValueError, match='beyond the furthest station'):
        gc.fit(gc.simulate(short, rd, np.random.default_rng(1)), PLAN.angles)
    narrow = gc.Procedure(tag_distance=4.5, headings=(0.0,), n_stations=40)
    reads = gc.simulate(narrow, rd, np.random.default_rng(1))
    keep = reads.phi < 0.6
    few = gc.Reads(reads.intensities_db, reads.level[keep], reads.r[keep], reads.phi[keep],
                   reads.found[keep], reads.rssi[keep])
    with pytest.raises(ValueError, match='off the boresight'):
        gc.fit(few, PLAN.angles)
    with pytest.raises(ValueError, match='never read'):
        gc.fit(gc.Reads(few.intensities_db, few.level, few.r + 50.0, few.phi,
                        np.zeros_like(few.found), few.rssi), PLAN.angles)


def test_the_procedure_only_drives_forward_and_ends_facing_the_tag():
    steps = PROCEDURE.steps()
    moves = [s for s in steps if s.kind == 'move']
    assert all(m.distance >= 0.0 and abs(m.heading) <= math.pi for m in moves)
    assert sum(m.distance for m in moves) == pytest.approx(
        PROCEDURE.stations[0] - PROCEDURE.stations[-1])
    assert sum(m.heading for m in moves) == pytest.approx(0.0, abs=1e-9)
    assert sum(s.kind == 'scan' for s in steps) == PROCEDURE.n_scans()
    # a move that drives is taken facing the tag
    facing = 0.0
    for s in steps:
        if s.kind == 'move':
            facing += s.heading
            if s.distance > 0:
                assert facing == pytest.approx(0.0, abs=1e-9)
    for bad in (dict(tag_distance=-1.0), dict(stations=(4.0, 4.5), tag_distance=4.0),
                dict(stations=(3.0, 1.0), tag_distance=4.0), dict(headings=(math.nan,)),
                dict(headings=())):
        with pytest.raises(ValueError):
            gc.Procedure(**bad)


def test_antenna_geometry_in_the_odometry_frame():
    tag = gc.start_tag_xy(2.0, (0.1, 0.0, 0.0))
    assert tag == pytest.approx((2.1, 0.0))
    r, phi = gc.antenna_geometry((0.0, 0.0, 0.0), tag, (0.1, 0.0, 0.0))
    assert (r, phi) == pytest.approx((2.0, 0.0))
    # turned left by 30 deg: the tag 30 deg to the right of the antenna (the mount moved)
    r, phi = gc.antenna_geometry((0.0, 0.0, math.radians(30)), tag, (0.1, 0.0, 0.0))
    ax, ay = 0.1 * math.cos(math.radians(30)), 0.1 * math.sin(math.radians(30))
    assert r == pytest.approx(math.hypot(2.1 - ax, -ay))
    assert phi == pytest.approx(math.radians(30) + math.atan2(ay, 2.1 - ax))
    # a pan unit turned by -30 deg points the antenna back at it
    _, phi = gc.antenna_geometry((0.0, 0.0, math.radians(30)), (5.0, 5.0 * math.tan(0.0)),
                                 antenna_angle=-math.radians(30))
    assert phi == pytest.approx(0.0, abs=1e-12)


def test_each_move_says_the_heading_it_ends_at():
    facing = 0.0
    for s in PROCEDURE.steps():
        if s.kind == 'move':
            facing = math.remainder(facing + s.heading, math.tau)
            assert s.facing == pytest.approx(facing, abs=1e-9)


@pytest.mark.parametrize('mount', [(0.0, 0.0, 0.0), (0.15, 0.05, 0.3)])
@pytest.mark.parametrize('facing', [0.0, 1.2, -1.2])
def test_a_turn_to_face_leaves_the_antenna_at_the_heading_asked(mount, facing):
    # a robot turned 0.25 rad further than it was told (a base decelerating after an abort)
    tag = (2.0, 0.5)
    pose = (0.3, -0.2, 0.25 + 0.4)
    turn = gc.turn_to_face(pose, tag, facing, mount)
    x, y, yaw = pose[0], pose[1], pose[2] + turn
    ax = x + mount[0] * math.cos(yaw) - mount[1] * math.sin(yaw)
    ay = y + mount[0] * math.sin(yaw) + mount[1] * math.cos(yaw)
    boresight = yaw + mount[2]
    to_tag = math.atan2(tag[1] - ay, tag[0] - ax)
    assert math.remainder(boresight - to_tag, math.tau) == pytest.approx(facing, abs=1e-6)
    assert abs(turn) <= math.pi


@pytest.fixture(scope='module')
def fitted():
    rd = family('typical', PLAN)(np.random.default_rng(0))
    return gc.fit(gc.simulate(PROCEDURE, rd, np.random.default_rng(100)), PLAN.angles,
                  {'tag_distance': 4.5})


def test_the_file_round_trips(tmp_path, fitted):
    path = tmp_path / 'cal.yaml'
    gc.write_calibration(path, fitted)
    back = gc.load_calibration(path)
    assert back.ranges_m == pytest.approx(fitted.ranges_m, abs=1e-4)
    assert back.hpbw == pytest.approx(fitted.hpbw, abs=1e-4)
    assert back.rssi_offset_db == pytest.approx(fitted.rssi_offset_db, abs=1e-3)
    assert back.angles == pytest.approx(PLAN.angles)
    assert back.procedure == {'tag_distance': 4.5}
    assert back.rssi_ceiling_dbm == fitted.rssi_ceiling_dbm
    assert gc.node_parameters(back) == gc.node_parameters(gc.load_calibration(path))


def test_a_ceiling_found_without_an_rssi_fit_survives_the_file(tmp_path, fitted):
    # too few reads below the ceiling to fit the offset and slope: the ceiling alone is known
    alone = replace(fitted, rssi_offset_db=math.nan, rssi_offset_stddev_db=math.nan,
                    rssi_slope_db_per_decade=math.nan, rssi_slope_stddev_db=math.nan,
                    rssi_residual_db=math.nan, rssi_ceiling_dbm=-31.0)
    path = tmp_path / 'cal.yaml'
    gc.write_calibration(path, alone)
    back = gc.load_calibration(path)
    assert math.isnan(back.rssi_offset_db)
    assert back.rssi_ceiling_dbm == -31.0
    assert gc.node_parameters(back)[gc.LOCALIZER]['fusion.rssi_ceiling_dbm'] == -31.5


def test_a_file_with_the_ceiling_inside_the_rssi_block_still_loads_it(fitted):
    doc = _doc(replace(fitted, rssi_ceiling_dbm=-33.0))
    d = doc[gc.FILE_KEY]
    d['rssi']['ceiling_dbm'] = d.pop('rssi_ceiling_dbm')
    assert gc.from_document(doc).rssi_ceiling_dbm == -33.0


def _doc(fitted):
    return yaml.safe_load(yaml.safe_dump(gc.to_document(fitted)))


@pytest.mark.parametrize(('change', 'reason'), [
    (lambda d: d.pop(gc.FILE_KEY), 'expected one mapping'),
    (lambda d: d.update(other=1), 'expected one mapping'),
    (lambda d: d[gc.FILE_KEY].update(version=2), 'version'),
    (lambda d: d[gc.FILE_KEY]['ranges_m'].pop(), 'ranges_m must be a list of 8'),
    (lambda d: d[gc.FILE_KEY]['ranges_m'].__setitem__(3, -1.0), r'ranges_m\[3\]'),
    (lambda d: d[gc.FILE_KEY]['ranges_m'].__setitem__(3, 'far'), 'must be a number'),
    (lambda d: d[gc.FILE_KEY]['ranges_m'].__setitem__(7, 0.1), 'must grow'),
    (lambda d: d[gc.FILE_KEY]['ranges_m'].__setitem__(7, 200.0), r'ranges_m\[7\]'),
    (lambda d: d[gc.FILE_KEY]['beam'].update(hpbw_rad=float('nan')), 'hpbw'),
    (lambda d: d[gc.FILE_KEY]['beam'].update(hpbw_rad=4.0), 'hpbw'),
    (lambda d: d[gc.FILE_KEY]['beam'].pop('hpbw_rad'), 'missing hpbw_rad'),
    (lambda d: d[gc.FILE_KEY]['edge'].update(p_miss=0.9), 'p_miss'),
    (lambda d: d[gc.FILE_KEY]['edge'].update(fade_db=True), 'fade_db must be a number'),
    (lambda d: d[gc.FILE_KEY]['rssi'].update(offset_db=1e6), 'rssi_offset_db'),
    (lambda d: d[gc.FILE_KEY].update(rssi=[1, 2]), 'rssi must be a mapping'),
    (lambda d: d[gc.FILE_KEY].update(intensities_db=[3.0, 1.0] + [0.0] * 6), 'ascending'),
    (lambda d: d[gc.FILE_KEY].pop('beam'), 'missing beam'),
])
def test_malformed_files_are_refused_with_the_reason(tmp_path, fitted, change, reason):
    doc = _doc(fitted)
    change(doc)
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=reason):
        gc.load_calibration(path)


@pytest.mark.parametrize(('text', 'reason'), [
    ('a: [1\n', 'not valid YAML'),
    ('x: &a 1\ny: *a\n', 'aliases'),
    ('a\0b', 'NUL'),
    ('- 1\n- 2\n', 'expected one mapping'),
    ('#' * (gc.MAX_FILE_BYTES + 1), 'larger than'),
])
def test_files_that_are_no_calibration_are_refused(tmp_path, text, reason):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ValueError, match=reason):
        gc.load_calibration(path)
    with pytest.raises(ValueError, match='cannot read'):
        gc.load_calibration(tmp_path / 'absent.yaml')


def test_node_parameters_are_one_model_for_every_node(fitted):
    params = gc.node_parameters(fitted)
    assert set(params) == {'rfid_reader', 'rfid_localizer', 'rfid_planner'}
    sensor = {k: v for k, v in params['rfid_localizer'].items() if k.startswith('sensor.')}
    assert sensor == params['rfid_reader'] == params['rfid_planner']
    model = model_from_params({k.removeprefix('sensor.'): v for k, v in sensor.items()
                               if k not in ('sensor.reader', 'sensor.levels')})
    assert model.plan == PLAN
    assert model.to_params()['ranges'] == pytest.approx(fitted.ranges_m, abs=1e-4)
    assert sensor['sensor.beam_half_width'] == pytest.approx(0.5 * fitted.hpbw, abs=1e-4)
    assert 0.0 < sensor['sensor.edge_width'] < 1.0
    # the offset is against the localizer's own reverse link for this model
    loc = params['rfid_localizer']
    assert -50.0 <= loc['fusion.rssi_offset_db'] <= 50.0
    assert loc['fusion.rssi_offset_sigma_db'] >= 1.0
    from rfid_core.equivalent_models import rssi_model_for
    j = PLAN.angles.index(0.0)
    predicted = rssi_model_for(model).predicted_dbm(np.array([1.0]), np.array([0.0]))[0, 4, j]
    ours = fitted.rssi_dbm(np.array([4]), np.array([1.0]), np.array([0.0]))[0]
    assert abs(predicted + loc['fusion.rssi_offset_db'] - ours) < 3.0


def test_a_receiver_that_saturates_is_found_and_its_ceiling_left_out_by_the_localizer(fitted):
    # The typical reader saturates at -30 dBm, inside the procedure's reach: its reports pile
    # up there. The localizer leaves every report at the ceiling out (a whole dBm).
    rd = family('typical', PLAN)(np.random.default_rng(0))
    assert fitted.rssi_ceiling_dbm == rd.rssi_saturation_dbm
    local = gc.node_parameters(fitted)[gc.LOCALIZER]
    assert local['fusion.rssi_ceiling_dbm'] == rd.rssi_saturation_dbm - 0.5
    # the same reader with a receiver that never saturates in reach: no ceiling, none given
    open_top = replace(rd, rssi_saturation_dbm=10.0)
    fit = gc.fit(gc.simulate(PROCEDURE, open_top, np.random.default_rng(100)), PLAN.angles)
    assert math.isnan(fit.rssi_ceiling_dbm)
    assert 'fusion.rssi_ceiling_dbm' not in gc.node_parameters(fit)[gc.LOCALIZER]


@pytest.mark.parametrize(('preset', 'seed'), [('typical', 0), ('cluttered', 1)])
def test_reports_at_the_ceiling_are_censored_not_left_out(preset, seed):
    # Left out, the reports at the ceiling take with them the reads that faded up near the
    # antenna and leave the ones that faded down: the offset came out 4.5 and 7.3 dB below
    # the same reader's with a receiver that never saturates. Censored (the link was at
    # least at the ceiling), within a dB of it.
    rd = family(preset, PLAN)(np.random.default_rng(seed))
    saturating = gc.fit(gc.simulate(PROCEDURE, rd, np.random.default_rng(100 + seed)),
                        PLAN.angles)
    open_top = gc.fit(gc.simulate(PROCEDURE, replace(rd, rssi_saturation_dbm=10.0),
                                  np.random.default_rng(100 + seed)), PLAN.angles)
    assert saturating.rssi_ceiling_dbm == rd.rssi_saturation_dbm
    assert math.isnan(open_top.rssi_ceiling_dbm)
    diff = saturating.rssi_offset_db - open_top.rssi_offset_db
    assert abs(diff) < 1.5
    assert abs(diff) < 3.0 * math.hypot(saturating.rssi_offset_stddev_db,
                                        open_top.rssi_offset_stddev_db)
    assert abs(saturating.rssi_slope_db_per_decade
               - open_top.rssi_slope_db_per_decade) < 5.0
    # the censored reads count among the RSSI's reads
    assert saturating.n_rssi_reads > open_top.n_rssi_reads / 2


def test_a_ceiling_is_a_pile_up_at_the_top_not_a_thin_tail():
    rng = np.random.default_rng(4)
    tail = np.round(rng.normal(-60.0, 8.0, 2000))
    assert math.isnan(gc.rssi_ceiling(tail))  # its top value is reported by a few reads
    clipped = np.minimum(tail, -55.0)
    assert gc.rssi_ceiling(clipped) == -55.0
    assert math.isnan(gc.rssi_ceiling(clipped[:5]))  # too few reads to tell
    assert math.isnan(gc.rssi_ceiling(np.array([np.nan] * 50)))
