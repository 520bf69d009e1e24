import json
import math

import pytest

from rfid_eval.evaluate import Evaluator, main, random_targets, Scenario, summarize
from rfid_mpc_planner.approach import Approach, Outcome, PlannerEstimate


def test_same_seed_same_result():
    s = Scenario(p_miss=0.05, distance_noise=0.05, heading_noise=0.05)
    a = Evaluator(s).run((1.2, -1.5), seed=7)
    b = Evaluator(s).run((1.2, -1.5), seed=7)
    assert a == b


def test_the_paper_case_arrives_without_touching_the_tag():
    r = Evaluator(Scenario()).run((1.2, -1.5))
    assert r.success and r.outcome is Outcome.ARRIVED
    assert r.final_range < 0.30 and r.closest_approach > 0.05
    assert r.windows == len(r.log) and r.travel_time == pytest.approx(10.0 * r.windows)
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
    wins = sum(r['success'] for r in data['runs'])
    assert data['summary']['successes'] == wins
    assert data['summary']['success_rate'] == pytest.approx(wins / 3)
    assert sum(data['summary']['outcomes'].values()) == 3
    assert {r['outcome'] for r in data['runs']} == set(data['summary']['outcomes'])
    printed = json.loads(capsys.readouterr().out)
    assert printed == data['summary']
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
    assert [w.true_range for w in c.log] != [w.true_range for w in a.log]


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
