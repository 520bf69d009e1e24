from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from rfid_core.sensor_model import LinkBudgetModel, model_from_params, RangeTableModel
from rfid_localizer.calibration import (
    empirical_codebook,
    fit_model,
    load_params_yaml,
    main,
    read_recordings,
    Recordings,
    write_params_yaml,
    write_recordings,
)
from rfid_localizer.codebook import Codebook

TRUE_RANGES = (0.8, 1.7, 2.6, 3.5)


def simulate(model, n, seed, r_max=4.5):
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(0.0, r_max ** 2, n))
    b = rng.uniform(-math.pi, math.pi, n)
    x, y = r * np.cos(b), r * np.sin(b)
    return Recordings(x, y, model.sample(x, y, rng))


@pytest.mark.parametrize('seed', [0, 1])
def test_recovers_range_table_ranges(seed):
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    rec = simulate(truth, 3000, seed)
    result = fit_model(rec, RangeTableModel())  # starts from the default 1, 2, 3, 4 m
    fitted = result.model
    assert isinstance(fitted, RangeTableModel)
    np.testing.assert_allclose(fitted.ranges, TRUE_RANGES, atol=0.04)
    assert fitted.beam_half_width == pytest.approx(math.pi / 4, abs=0.03)
    assert fitted.p_miss == pytest.approx(0.05, abs=0.02)
    assert fitted.p_false == pytest.approx(0.02, abs=0.01)
    assert result.neg_log_likelihood < result.initial_neg_log_likelihood


def test_fit_only_selected_parameters():
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05)
    rec = simulate(truth, 3000, 3)
    fitted = fit_model(rec, RangeTableModel(p_miss=0.05), fit=['ranges']).model
    assert fitted.beam_half_width == math.pi / 4 and fitted.p_miss == 0.05
    np.testing.assert_allclose(fitted.ranges, TRUE_RANGES, atol=0.05)
    with pytest.raises(ValueError):
        fit_model(rec, RangeTableModel(), fit=['softness_db'])


def test_link_budget_fit_improves_likelihood():
    truth = LinkBudgetModel(offset_dbm=3.0, p_miss=0.03, p_false=0.01)
    rec = simulate(truth, 1500, 4)
    result = fit_model(rec, LinkBudgetModel(), fit=['offset_dbm', 'p_miss', 'p_false'])
    assert result.model.offset_dbm == pytest.approx(3.0, abs=0.5)
    assert result.neg_log_likelihood < result.initial_neg_log_likelihood


def test_csv_round_trip_and_bad_files(tmp_path):
    truth = RangeTableModel(ranges=TRUE_RANGES)
    rec = simulate(truth, 50, 5)
    path = tmp_path / 'rec.csv'
    write_recordings(path, rec)
    header = path.read_text().splitlines()[0]
    assert header == 'x,y,' + ','.join(f's{k}' for k in range(12))
    again = read_recordings(path)
    np.testing.assert_array_equal(again.codes, rec.codes)
    np.testing.assert_allclose(again.x, rec.x)
    lines = path.read_text().splitlines()
    bad = {
        'header.csv': ['x,y,z'] + lines[1:],
        'flag.csv': [lines[0], lines[1].rsplit(',', 1)[0] + ',2'],
        'short.csv': [lines[0], '1.0,2.0,1'],
        'nan.csv': [lines[0], 'nan,0' + ',0' * 12],
        'empty.csv': [lines[0]],
    }
    for name, content in bad.items():
        (tmp_path / name).write_text('\n'.join(content) + '\n')
        with pytest.raises(ValueError):
            read_recordings(tmp_path / name)


def test_params_yaml_round_trip(tmp_path):
    model = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.04)
    path = tmp_path / 'params.yaml'
    write_params_yaml(path, model, 'localizer')
    doc = yaml.safe_load(path.read_text())
    assert doc['localizer']['ros__parameters']['ranges'] == list(TRUE_RANGES)
    assert model_from_params(load_params_yaml(path)).to_params() == model.to_params()


def test_empirical_codebook_matches_generated():
    truth = RangeTableModel(ranges=TRUE_RANGES)
    rec = simulate(truth, 4000, 6)
    book = empirical_codebook(rec, truth)
    generated = Codebook.generate(truth, dr=0.02, dbearing=math.radians(1.0))
    assert {c.code for c in book.cells} == {c.code for c in generated.cells}


def test_main_writes_params_and_codebook(tmp_path, capsys):
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    write_recordings(tmp_path / 'rec.csv', simulate(truth, 4000, 7, r_max=4.0))
    out, cb = tmp_path / 'p.yaml', tmp_path / 'cb.yaml'
    rc = main([str(tmp_path / 'rec.csv'), '--out', str(out), '--codebook', str(cb)])
    assert rc == 0
    fitted = model_from_params(load_params_yaml(out))
    np.testing.assert_allclose(fitted.ranges, TRUE_RANGES, atol=0.05)
    # every real code is a cell; a rare read-error variant may survive as a small one
    generated = {c.code for c in Codebook.generate(truth, dr=0.02, dbearing=0.02).cells}
    empirical = Codebook.from_yaml(cb).cells
    assert generated <= {c.code for c in empirical}
    extras = [c for c in empirical if c.code not in generated]
    assert len(extras) <= 4 and sum(c.frequency for c in extras) < 0.02
    assert main([str(tmp_path / 'missing.csv'), '--out', str(out)]) == 2
    assert 'error' in capsys.readouterr().err


TAG = (2.0, 1.0)  # world position of the tag in the bag tests (m)


def write_bag(path, model, n, seed, storage='mcap', moving=(), corrupt=(), future=()):
    """A bag of simulated scans: per scan a ground-truth pose, 12 reads, the pose again.

    Scans listed in ``moving`` get a different pose halfway through; in ``corrupt`` one extra
    read with a NaN angle; in ``future`` a read of another scan stamped 1e6 s after it was
    received goes before it. Returns the recordings the bag should give.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    from rfid_core.bag import make_typestore
    from rfid_localizer.calibration import POSE_STAMPED, RFID_READ

    store = make_typestore()
    types = store.types
    rng = np.random.default_rng(seed)
    plan = model.plan
    order = plan.read_order()
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    xs, ys, codes = [], [], []

    def header(t):
        sec = int(t)
        stamp = types['builtin_interfaces/msg/Time'](sec=sec, nanosec=int(round((t - sec) * 1e9)))
        return types['std_msgs/msg/Header'](stamp=stamp, frame_id='base_link')

    def pose(t, x, y, yaw):
        msg = types[POSE_STAMPED](
            header=header(t),
            pose=types['geometry_msgs/msg/Pose'](
                position=types['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
                orientation=types['geometry_msgs/msg/Quaternion'](
                    x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))))
        return store.serialize_cdr(msg, POSE_STAMPED)

    def read(t, scan_id, k, found, angle=None):
        i, j = order[k]
        msg = types[RFID_READ](
            header=header(t), scan_id=scan_id, index=k, count=plan.n_reads,
            intensity_db=plan.intensities_db[i],
            angle=plan.angles[j] if angle is None else angle, status=0, found=bool(found),
            epc='E2' if found else '', rssi=math.nan, error='', reported=0, antenna_port=0,
            tx_power_dbm=math.nan, phase=math.nan, channel=0, frequency_hz=math.nan,
            doppler_hz=math.nan, reader_stamp=header(t).stamp)
        return store.serialize_cdr(msg, RFID_READ)

    with Writer(path, version=9, storage_plugin=plugin) as w:
        reads = w.add_connection('/rfid/reads', RFID_READ, typestore=store)
        poses = w.add_connection('/ground_truth/pose', POSE_STAMPED, typestore=store)
        t = 1.0
        for s in range(n):
            r = math.sqrt(rng.uniform(0.0, 4.5 ** 2))
            b, yaw = rng.uniform(-math.pi, math.pi, 2)
            # the robot where the tag is at (r, b) in its frame
            rx = TAG[0] - r * math.cos(b + yaw)
            ry = TAG[1] - r * math.sin(b + yaw)
            code = model.sample(np.array([r * math.cos(b)]), np.array([r * math.sin(b)]),
                                rng)[0]
            w.write(poses, int(t * 1e9), pose(t, rx, ry, yaw))
            if s in future:
                w.write(reads, int(t * 1e9), read(t + 1e6, 10_000 + s, 0, True))
            for k, (i, j) in enumerate(order):
                t += 0.01
                w.write(reads, int(t * 1e9), read(t, s + 1, k, code[i, j]))
                if s in corrupt and k == 3:
                    w.write(reads, int(t * 1e9), read(t, s + 1, k + 1, True, angle=math.nan))
                if s in moving and k == 6:
                    rx += 0.2
                    w.write(poses, int(t * 1e9), pose(t + 0.005, rx, ry, yaw))
            t += 0.01
            w.write(poses, int(t * 1e9), pose(t, rx, ry, yaw))
            if s not in moving:
                xs.append(r * math.cos(b))
                ys.append(r * math.sin(b))
                codes.append(code)
            t += 1.0
    return Recordings(np.array(xs), np.array(ys), np.array(codes, dtype=bool))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bag_gives_the_recorded_scans(tmp_path, storage):
    from rfid_localizer.calibration import read_bag_recordings

    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    expected = write_bag(tmp_path / 'bag', truth, 30, 8, storage, moving={4}, corrupt={7},
                         future={2})
    rec, skipped = read_bag_recordings(tmp_path / 'bag', TAG, truth.plan)
    assert skipped['moved'] == 1 and skipped['dropped.non_finite'] == 1
    # a read stamped far ahead of the bag's clock is refused, not taken for the newest scan
    # (which would make every later read look late)
    assert skipped['dropped.future_stamp'] == 1
    np.testing.assert_array_equal(rec.codes, expected.codes)
    np.testing.assert_allclose(rec.x, expected.x, atol=1e-6)
    np.testing.assert_allclose(rec.y, expected.y, atol=1e-6)


def test_bag_with_wrong_topics_is_refused(tmp_path):
    from rfid_localizer.calibration import read_bag_recordings

    write_bag(tmp_path / 'bag', RangeTableModel(), 2, 9)
    with pytest.raises(ValueError, match='needs'):
        read_bag_recordings(tmp_path / 'bag', TAG, pose_topic='odom')
    with pytest.raises(ValueError):
        read_bag_recordings(tmp_path / 'missing', TAG)


def test_main_fits_ranges_from_a_bag(tmp_path, capsys):
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    write_bag(tmp_path / 'bag', truth, 3000, 10)
    out, csv_path = tmp_path / 'p.yaml', tmp_path / 'rec.csv'
    assert main([str(tmp_path / 'bag'), '--out', str(out)]) == 2  # no --tag
    assert '--tag' in capsys.readouterr().err
    rc = main([str(tmp_path / 'bag'), '--out', str(out), '--tag', str(TAG[0]), str(TAG[1]),
               '--save-csv', str(csv_path)])
    assert rc == 0
    fitted = model_from_params(load_params_yaml(out))
    np.testing.assert_allclose(fitted.ranges, TRUE_RANGES, atol=0.05)
    assert read_recordings(csv_path).codes.shape == (3000, 4, 3)


def _main_refuses(tmp_path, capsys, rec, says, *extra):
    path = tmp_path / 'rec.csv'
    write_recordings(path, rec)
    out = tmp_path / 'cal.yaml'
    assert main([str(path), '--out', str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert says in err and 'Traceback' not in err, err
    assert not out.exists()


def test_calibrate_refuses_too_few_scans(tmp_path, capsys):
    rec = simulate(RangeTableModel(ranges=TRUE_RANGES), 1, 11)
    _main_refuses(tmp_path, capsys, rec, '1 scan(s): a calibration needs at least 30')


def test_calibrate_refuses_recordings_that_do_not_vary(tmp_path, capsys):
    # 50 times the same scan: the fit once came out at a beam half-width of 3.09 rad.
    one = simulate(RangeTableModel(ranges=TRUE_RANGES), 1, 12)
    same = Recordings(np.repeat(one.x, 50), np.repeat(one.y, 50), np.repeat(one.codes, 50, 0))
    _main_refuses(tmp_path, capsys, same, '1 distinct tag position(s)')
    spread = simulate(RangeTableModel(ranges=TRUE_RANGES), 50, 13)
    flat = Recordings(spread.x, spread.y, np.zeros_like(spread.codes))
    _main_refuses(tmp_path, capsys, flat, 'every scan has the same code')


def test_calibrate_refuses_a_tag_at_the_antenna_or_out_of_reach(tmp_path, capsys):
    rec = simulate(RangeTableModel(ranges=TRUE_RANGES), 200, 14)
    for x, says in ((0.0, "at the robot's origin"), (1e308, 'beyond 100 m')):
        bad = Recordings(np.r_[rec.x[:-1], x], np.r_[rec.y[:-1], 0.0], rec.codes)
        _main_refuses(tmp_path, capsys, bad, says)


def test_a_fit_that_ends_at_a_bound_is_refused():
    from rfid_localizer.calibration import bound_problem, FitResult
    stuck = RangeTableModel(ranges=TRUE_RANGES, beam_half_width=3.13, p_false=0.449)
    problem = bound_problem(FitResult(stuck, 1.0, 2.0, 100, True, ''))
    assert 'beam_half_width 3.13 at its upper bound' in problem
    assert 'p_false 0.449 at its upper bound' in problem
    # No misses, no false reads, a hard edge: answers, not failures.
    clean = RangeTableModel(ranges=TRUE_RANGES, p_miss=1e-4, p_false=1e-4, edge_width=0.01)
    assert bound_problem(FitResult(clean, 1.0, 2.0, 100, True, '')) is None


def test_a_csv_with_a_byte_order_mark_is_read(tmp_path):
    rec = simulate(RangeTableModel(ranges=TRUE_RANGES), 40, 15)
    path = tmp_path / 'rec.csv'
    write_recordings(path, rec)
    path.write_bytes(b'\xef\xbb\xbf' + path.read_bytes())  # as a spreadsheet saves it
    np.testing.assert_array_equal(read_recordings(path).codes, rec.codes)


def test_the_localizers_own_yaml_is_an_init(tmp_path):
    from rfid_core.sensor_model import DEFAULT_LEVELS
    from rfid_localizer.calibration import installed_model
    from rfid_ros.sensor_params import BELIEF_SENSOR_PARAMS
    values = {p.name: list(p.default) if isinstance(p.default, tuple) else p.default
              for p in BELIEF_SENSOR_PARAMS}
    doc = {'/**/rfid_localizer': {'ros__parameters': {
        'method': 'fused', 'grid_resolution': 0.05, **values}}}
    path = tmp_path / 'localizer.yaml'
    path.write_text(yaml.safe_dump(doc))
    model = model_from_params(load_params_yaml(path))
    assert model.plan.n_intensities == DEFAULT_LEVELS
    assert model.to_params() == installed_model().to_params()


def test_calibrate_reads_a_bag_of_the_shipped_8_level_system_without_init(tmp_path, capsys):
    from rfid_localizer.calibration import installed_model
    truth = installed_model()
    assert truth.plan.n_intensities == 8
    write_bag(tmp_path / 'bag', truth, 400, 16)
    out = tmp_path / 'cal.yaml'
    rc = main([str(tmp_path / 'bag'), '--out', str(out), '--tag', str(TAG[0]), str(TAG[1]),
               '--fit', 'ranges,p_miss'])
    err = capsys.readouterr().err
    assert rc == 0, err
    fitted = model_from_params(load_params_yaml(out))
    assert fitted.plan.shape == truth.plan.shape
    np.testing.assert_allclose(fitted.ranges, truth.ranges, atol=0.15)


def test_calibrate_reads_a_csv_of_the_shipped_8_level_system_without_init(tmp_path, capsys):
    from rfid_localizer.calibration import installed_model
    truth = installed_model()
    path, out = tmp_path / 'rec.csv', tmp_path / 'cal.yaml'
    write_recordings(path, simulate(truth, 400, 17), truth.plan)
    assert main([str(path), '--out', str(out), '--fit', 'ranges,p_miss']) == 0, \
        capsys.readouterr().err
    assert model_from_params(load_params_yaml(out)).plan.shape == truth.plan.shape
