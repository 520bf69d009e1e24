import json
import math
import pickle

import numpy as np
import pytest

from rfid_core.equivalent_models import nominal_read_ranges
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel
from rfid_eval.evaluate import (
    Evaluator,
    main,
    MAX_WINDOWS,
    nominal_model,
    random_targets,
    RunResult,
    Scenario,
    scenario_json,
    summarize,
)
from rfid_eval.truths import parse_truth, Term, truth_factory
from rfid_mpc_planner.approach import Approach, Outcome, PlannerEstimate
from rfid_sim.truth_readers import Fixed, PerTagScale, Realistic, TruthReader


def test_same_seed_same_result():
    s = Scenario(p_miss=0.05, distance_noise=0.05, heading_noise=0.05)
    a = Evaluator(s).run((1.2, -1.5), seed=7)
    b = Evaluator(s).run((1.2, -1.5), seed=7)
    assert a == b


@pytest.mark.parametrize('rssi', [False, True])
def test_a_replay_of_a_runs_poses_commands_its_windows(rssi):
    """Scans where a run's robot stood give the run's windows, then its arrival."""
    s = Scenario(rssi=rssi, rssi_noise_db=0.0)
    ev = Evaluator(s)
    for k, target in enumerate(random_targets(4, seed=5)):
        run = ev.run(target, seed=k)
        poses = [Pose2D(*w.pose) for w in run.log] + [Pose2D(*run.final_pose)]
        commands = ev.replay(target, poses, seed=k)
        assert [(c.heading, c.distance) for c in commands[:-1]] == [
            (w.heading, w.distance) for w in run.log]
        assert not commands[-1].move and commands[-1].outcome == run.outcome


def test_a_replay_from_elsewhere_commands_otherwise():
    ev = Evaluator(Scenario())
    target = (1.2, -1.5)
    run = ev.run(target)
    poses = [Pose2D(*w.pose) for w in run.log]
    moved = [poses[0], Pose2D(poses[1].x + 0.3, poses[1].y, poses[1].yaw), *poses[2:]]
    # (the heading too: the planner's guard may cap both distances alike)
    other = ev.replay(target, moved)[1]
    assert (other.heading, other.distance) != pytest.approx(
        (run.log[1].heading, run.log[1].distance), abs=1e-3)
    # It stops at the first command that is no move.
    assert len(ev.replay(target, poses + [Pose2D(*run.final_pose)] * 3)) == len(poses) + 1


def test_the_paper_case_arrives_without_touching_the_tag():
    r = Evaluator(Scenario()).run((1.2, -1.5))
    assert r.success and r.outcome is Outcome.ARRIVED
    assert r.final_range < 0.30 and r.closest_approach > 0.05
    assert r.windows == len(r.log)
    # Seconds to the tag: every scan (24 reads at 0.1 s) and the windows' motion, each window
    # over when the executor reports it, well before its 10 s.
    assert r.scan_time == pytest.approx(2.4 * (r.windows + 1))
    assert r.scan_time < r.travel_time < r.scan_time + 10.0 * r.windows - 10.0
    # The first window aims at the first estimate, as the paper's planner does.
    assert r.log[0].heading == pytest.approx(r.log[0].est_bearing)


@pytest.mark.parametrize('target', [(1.2, -1.5), (0.5, -1.5)])
def test_robust_mode_arrives_from_the_paper_cases(target):
    r = Evaluator(Scenario(mode='robust')).run(target)
    assert r.success, (r.outcome, r.windows, r.final_range)


def test_a_tag_out_of_reach_is_reported_not_found():
    r = Evaluator(Scenario(max_windows=60)).run((-8.0, 0.0))
    assert not r.success and r.outcome is Outcome.NOT_FOUND and r.reason == 'tag not found'


def test_random_targets_lie_in_the_field():
    targets = random_targets(200, seed=1)
    assert len(targets) == 200
    for x, y in targets:
        assert 0.5 - 1e-9 <= math.hypot(x, y) <= 4.0 + 1e-9
        assert x >= -1e-9
    assert random_targets(200, seed=1) == targets
    assert random_targets(200, seed=2) != targets


def test_summary_and_json_output(tmp_path, capsys):
    out = tmp_path / 'runs.json'
    assert main(['--random', '3', '--seed', '4', '--json', str(out), '--quiet']) == 0
    data = json.loads(out.read_text())
    assert data['summary']['runs'] == 3 and len(data['runs']) == 3
    assert sum(data['summary']['outcomes'].values()) == 3
    assert {r['outcome'] for r in data['runs']} == set(data['summary']['outcomes'])
    printed = json.loads(capsys.readouterr().out)
    assert printed == data['summary']
    assert summarize([])['runs'] == 0


def test_the_summary_of_known_runs():
    runs = [RunResult((1.0, 0.0), 0, Outcome.ARRIVED, success=True, windows=2,
                      travel_time=20.0, closest_approach=0.10, final_range=0.10),
            # arrived as it said, but 0.4 m off: a false arrival, and it touched the tag
            RunResult((1.0, 0.0), 1, Outcome.ARRIVED, windows=4, travel_time=40.0,
                      closest_approach=0.03, final_range=0.40),
            RunResult((1.0, 0.0), 2, MAX_WINDOWS, windows=9, travel_time=90.0,
                      closest_approach=0.50, final_range=0.60)]
    s = summarize(runs)
    assert (s['runs'], s['successes'], s['collisions'], s['false_arrivals']) == (3, 1, 1, 1)
    assert s['success_rate'] == pytest.approx(1 / 3)
    assert (s['windows_mean'], s['windows_median']) == (pytest.approx(5.0), 4.0)
    assert (s['time_mean'], s['closest_min']) == (pytest.approx(50.0), 0.03)
    assert s['outcomes'] == {str(Outcome.ARRIVED): 2, MAX_WINDOWS: 1}
    assert summarize([])['runs'] == 0


@pytest.mark.parametrize('settings', [{'method': 'grid', 'alpha': 0.3}, {'mode': 'naive'},
                                      {'mode': 'robust'}])
def test_same_seed_same_result_in_every_mode(settings):
    s = Scenario(p_miss=0.05, mismatch=0.1, distance_noise=0.05, heading_noise=0.05,
                 max_windows=12, **settings)
    a = Evaluator(s).run((2.0, 1.0), seed=3)
    b = Evaluator(s).run((2.0, 1.0), seed=3)
    assert a == b
    c = Evaluator(s).run((2.0, 1.0), seed=4)
    # the path: the range at each window's start and where the run ended (a run that
    # arrives in one window has one logged range, the same start for every seed)
    assert [w.true_range for w in c.log] + [c.final_range] \
        != [w.true_range for w in a.log] + [a.final_range]


def test_naive_aims_at_the_estimate_and_drives_all_the_way():
    s = Scenario(mode='naive')
    r = Evaluator(s).run((3.5, 0.5))
    reach = s.planner_max_speed * s.window
    assert r.log, 'the naive strategy must have moved'
    for w in r.log:
        assert w.heading == pytest.approx(w.est_bearing)
        assert w.distance == pytest.approx(min(w.est_range - 0.5 * s.eps, reach))
    # from 3.5 m the first window is clipped to one window's reach
    assert r.log[0].distance == pytest.approx(reach)
    # it stopped because the last estimate said "inside eps", with no confidence margin
    assert r.outcome == 'arrived'


def test_naive_decision_cases():
    ev = Evaluator(Scenario(mode='naive'))
    approach = Approach()
    d = ev.naive_decision(approach, PlannerEstimate(True, 0.25, 0.3, 0.5, 0.5), ev.planner)
    assert d.stop and d.outcome is Outcome.ARRIVED and d.reason == 'arrived'
    d = ev.naive_decision(approach, PlannerEstimate(True, 1.0, 0.4, 0.9, 0.5), ev.planner)
    # no safety clamp: the near edge of a vague estimate does not shorten the window
    assert not d.stop and d.plan.headings[0] == pytest.approx(0.4)
    assert d.plan.distances[0] == pytest.approx(0.85)
    d = ev.naive_decision(approach, PlannerEstimate(True, 1.0, 4.0), ev.planner)
    assert d.plan.headings[0] == pytest.approx(math.pi)
    for bad in (PlannerEstimate(True, math.nan, 0.0), PlannerEstimate(True, 1.0, math.inf),
                PlannerEstimate(True, -1.0, 0.0)):
        d = ev.naive_decision(approach, bad, ev.planner)
        assert d.stop and d.plan is None and d.outcome is Outcome.FAILED
    d = ev.naive_decision(approach, PlannerEstimate(False), ev.planner)
    assert not d.stop and d.plan.distances[0] >= 0.0   # the planner's search


def test_naive_mode_on_the_command_line(capsys):
    assert main(['--mode', 'naive', '--paper-target', '150', '120', '--quiet',
                 '--progress']) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)['runs'] == 1
    assert '1/1' in out.err


# -- truth readers ---------------------------------------------------------------------------

def _run(scenario, target=(2.0, 1.0), seed=3):
    return Evaluator(scenario).run(target, seed=seed)


NOISY = {'p_miss': 0.05, 'distance_noise': 0.05, 'heading_noise': 0.05, 'max_windows': 10}


def test_a_unit_scale_truth_and_a_model_truth_change_nothing():
    base = _run(Scenario(**NOISY))
    assert _run(Scenario(truth='scale:1', **NOISY)) == base
    # the Python API: the nominal reader as a model, and a factory that draws (from its own
    # stream) a scale of exactly 1: neither moves the reads' stream
    nominal = nominal_model(Scenario(), p_miss=0.05)  # the default plan's reader
    assert _run(Scenario(truth=nominal, **NOISY)) == base
    unit = PerTagScale(nominal, 'uniform', low=1.0, high=1.0)
    assert _run(Scenario(truth=unit, **NOISY)) == base
    # mismatch is a range scale on the truth
    assert _run(Scenario(mismatch=0.1, **NOISY)) == _run(Scenario(truth='scale:1.1', **NOISY))


def test_a_truth_changes_the_reads():
    nominal = Evaluator(Scenario()).truth_of(0)
    short = Evaluator(Scenario(truth='scale:0.8')).truth_of(0)
    # 3.5 m straight ahead: inside the nominal 4 m range of the highest level, outside the
    # shorter reader's 3.2 m
    x, y = np.array([3.5]), np.array([0.0])
    assert nominal.p_found(x, y)[0, -1, 1] == 1.0 and short.p_found(x, y)[0, -1, 1] == 0.0
    np.testing.assert_allclose(nominal_read_ranges(short), 0.8 * nominal_read_ranges(nominal))
    # there the nominal reader's first scan finds the tag, the shorter one's does not
    a = _run(Scenario(), target=(3.5, 0.0))
    b = _run(Scenario(truth='scale:0.8'), target=(3.5, 0.0))
    assert math.isfinite(a.log[0].est_range) and math.isnan(b.log[0].est_range)
    lb = Evaluator(Scenario(truth='link-budget')).truth_of(0)
    assert isinstance(lb, TruthReader) and isinstance(lb.base, LinkBudgetModel)


def test_per_run_truths_are_drawn_from_the_seed():
    ev = Evaluator(Scenario(truth='realistic'))
    again = Evaluator(Scenario(truth='realistic'))
    a, b, c = ev.truth_of(5), again.truth_of(5), ev.truth_of(6)
    np.testing.assert_array_equal(a.scales, b.scales)
    assert a.beam_scale == b.beam_scale
    assert not np.array_equal(a.scales, c.scales)
    s = Scenario(truth='realistic', max_windows=4)
    assert _run(s, seed=5) == _run(s, seed=5)
    # a per-tag spread: the run's reader is the nominal one times its tag's scale
    tag = Evaluator(Scenario(truth='per-tag:3')).truth_of(5)
    scale = PerTagScale(RangeTableModel(), sigma_db=3.0).draw_scale(np.random.default_rng([5, 7]))
    np.testing.assert_allclose(tag.scales, scale)


def test_scenarios_with_truths_pickle_and_hash():
    for truth in ('realistic+scale:0.8', Realistic(RangeTableModel()), RangeTableModel()):
        s = Scenario(truth=truth)
        hash(s)
        copy = pickle.loads(pickle.dumps(s))
        a = Evaluator(s).truth_of(2)
        b = Evaluator(copy).truth_of(2)
        np.testing.assert_array_equal(a.p_found(np.array([2.0]), np.array([0.3])),
                                      b.p_found(np.array([2.0]), np.array([0.3])))
        json.dumps(scenario_json(s))
    assert scenario_json(Scenario(truth='fade:2'))['truth'] == 'fade:2'


def test_truth_specs_parse_in_order():
    assert parse_truth('nominal') == ()
    assert parse_truth('realistic+scale:0.8') == (Term('realistic'), Term('scale', 0.8))
    assert parse_truth(' per-tag:2 + beam:1.5 ') == (Term('per-tag', 2.0), Term('beam', 1.5))
    f = truth_factory('soft:0.2+scale:1.5', RangeTableModel(), RangeTableModel())
    # no per-run term: one fixed reader, with both terms applied
    assert isinstance(f, Fixed) and f.model.base.edge_width == 0.2
    np.testing.assert_allclose(f.model.scales, 1.5)


@pytest.mark.parametrize('argv, reason', [
    (['--truth', 'bogus'], "unknown truth term 'bogus'"),
    (['--truth', 'scale:0'], 'scale: a range scale must be in [0.1, 10]'),
    (['--truth', 'scale:nan'], 'must be in'),
    (['--truth', 'scale'], 'scale needs a range scale'),
    (['--truth', 'beam:x'], 'beam needs'),
    (['--truth', 'per-tag:-1'], 'per-tag'),
    (['--truth', 'miss:0.5'], 'miss'),
    (['--truth', 'link-budget:2'], 'link-budget takes no value'),
    (['--truth', 'nominal+scale:1.1'], "'nominal' stands on its own"),
    (['--truth', ''], 'non-empty'),
    (['--truth', 'link-budget+soft:0.3'], 'softness_db'),
    (['--p-false', '0.5'], '--p-false must be in [0, 0.5)'),
    (['--p-miss', '-0.1'], '--p-miss must be in [0, 0.5)'),
    (['--mismatch', '-1'], '--mismatch must be a finite number > -1'),
    (['--heading-noise', 'nan'], '--heading-noise must be'),
    (['--random', '0'], 'must be an integer in [1, 100000], got 0'),
])
def test_the_command_line_refuses_bad_values(argv, reason, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv + ['--quiet'])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert reason in last and 'error:' in last
    assert 'Traceback' not in err


def test_the_command_line_takes_a_truth(tmp_path, capsys):
    out = tmp_path / 'runs.json'
    assert main(['--random', '2', '--truth', 'per-tag:2+fade:1', '--p-false', '0.01',
                 '--max-windows', '5', '--quiet', '--json', str(out)]) == 0
    data = json.loads(out.read_text())
    assert data['scenario']['truth'] == 'per-tag:2+fade:1'
    assert data['scenario']['p_false'] == 0.01 and data['summary']['runs'] == 2


def test_a_scan_takes_its_reads_and_with_base_pointing_its_turns():
    from rfid_eval.evaluate import scan_duration, turn_duration
    plan = Evaluator(Scenario()).belief.plan
    assert scan_duration(Scenario(), plan) == pytest.approx(0.1 * plan.n_reads)
    assert scan_duration(Scenario(read_period=0.0), plan) == 0.0
    quarter = turn_duration(math.pi / 4, Scenario())
    assert 0.785 < quarter < 3.0 and turn_duration(0.0, Scenario()) == 0.0
    # to -45 deg, to 0, to +45 deg and back: four quarter turns
    assert scan_duration(Scenario(pointing='base'), plan) == pytest.approx(
        0.1 * plan.n_reads + 4 * quarter)
    slow = Evaluator(Scenario(pointing='base')).run((1.2, -1.5))
    fast = Evaluator(Scenario()).run((1.2, -1.5))
    assert slow.windows == fast.windows and slow.travel_time > fast.travel_time


@pytest.mark.parametrize('field, value', [('read_period', -0.1), ('read_period', math.nan),
                                          ('pointing', 'tilt'), ('window_end', 'never')])
def test_bad_timing_fields_are_refused(field, value):
    with pytest.raises(ValueError):
        Evaluator(Scenario(**{field: value}))
