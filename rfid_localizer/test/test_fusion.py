from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import RangeTableModel, ScanPlan
from rfid_localizer.fusion import FusionConfig, SUBSAMPLES, TagBelief


def omni_model(p_miss=0.2, p_false=0.1):
    # one read, an all-round beam: the likelihood depends on the range only
    plan = ScanPlan(intensities_db=(0.0,), angles=(0.0,))
    return RangeTableModel(plan, ranges=(1.03,), beam_half_width=math.pi, p_miss=p_miss,
                           p_false=p_false)


def inside_mass(belief, pose, r):
    x, y, p = belief.probabilities()
    return float(p[np.hypot(x - pose.x, y - pose.y) <= r].sum())


def test_bayes_update_matches_hand_computation():
    model = omni_model()
    cfg = FusionConfig(cell_size=0.1, radius=2.03, floor=1e-3)
    belief = TagBelief(model, cfg)
    pose = Pose2D()
    found = np.ones((1, 1), dtype=bool)
    assert belief.update(found, pose).initialized
    x, y, _ = belief.probabilities()
    # P(found) of a cell is averaged over SUBSAMPLES x SUBSAMPLES points of its area
    k = ((np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES - 0.5) * 0.1
    share = np.mean([np.hypot(x + a, y + b) <= 1.03 for a in k for b in k], axis=0)
    q = 0.1 + 0.7 * share
    prior = (np.hypot(x, y) <= 2.03).astype(float)
    prior /= prior.sum()
    inside = np.hypot(x, y) <= 1.03

    def mass(p):
        return float(p[inside].sum() / p.sum())

    # first scan: found
    post = prior * q
    assert inside_mass(belief, pose, 1.03) == pytest.approx(mass(post), rel=1e-9)
    # second scan, no motion: predict mixes in the floor, then a miss
    post = post / post.sum()
    pred = (1 - 1e-3) * post + 1e-3 * prior
    result = belief.update(np.zeros((1, 1), dtype=bool), pose)
    assert not result.reset
    assert inside_mass(belief, pose, 1.03) == pytest.approx(mass(pred * (1 - q)), rel=1e-9)


def test_all_false_first_scan_starts_no_belief():
    belief = TagBelief(RangeTableModel())
    result = belief.update(np.zeros((4, 3), dtype=bool), Pose2D())
    assert not result.initialized and not belief.initialized
    assert math.isnan(belief.summary(Pose2D()).range)


def test_motion_is_accounted_for():
    model = RangeTableModel(p_miss=0.05, p_false=0.01)
    belief = TagBelief(model, FusionConfig(cell_size=0.05))
    tag = (2.0, 0.5)
    poses = [Pose2D(), Pose2D(0.5, 0.0, 0.3), Pose2D(1.0, 0.3, 0.6)]
    for pose in poses:
        lx, ly = pose.to_local(*tag)
        belief.update(model.expected_code(np.array(lx), np.array(ly)), pose)
    pose = poses[-1]
    s = belief.summary(pose)
    lx, ly = pose.to_local(*tag)
    assert math.hypot(s.x - lx, s.y - ly) < 0.35
    assert s.range == pytest.approx(math.hypot(s.x, s.y))


def test_reset_when_scans_contradict_the_belief():
    model = RangeTableModel(p_miss=0.05, p_false=0.01)
    belief = TagBelief(model, FusionConfig(cell_size=0.05))
    pose = Pose2D()
    near_right = model.expected_code(np.array(0.5), np.array(-0.4))
    for _ in range(3):
        r = belief.update(near_right, pose)
        assert not r.reset
    far_left = model.expected_code(np.array(1.0), np.array(3.2))
    r = belief.update(far_left, pose)
    assert r.reset and r.log_ratio < -6.9
    s = belief.summary(pose)
    assert s.y > 2.0
    # a contradicting all-false scan after a reset drops the belief altogether
    belief.update(near_right, pose)
    belief.update(near_right, pose)
    r = belief.update(np.zeros((4, 3), dtype=bool), pose)
    assert not r.initialized and not belief.initialized


def test_no_wipe_out_under_read_errors():
    model = RangeTableModel()  # p_miss = p_false = 0: only the clipping keeps it alive
    belief = TagBelief(model, FusionConfig(reset_log_ratio=1e9))
    pose = Pose2D()
    belief.update(model.expected_code(np.array(0.5), np.array(0.1)), pose)
    belief.update(model.expected_code(np.array(-1.0), np.array(3.0)), pose)
    _, _, p = belief.probabilities()
    assert np.all(np.isfinite(p)) and p.sum() == pytest.approx(1.0)


@pytest.mark.parametrize('kwargs', [{'cell_size': 0.0}, {'radius': -1.0}, {'floor': 0.0},
                                    {'drift_per_m': -0.1}, {'reset_log_ratio': float('nan')},
                                    {'cell_size': 'a'}])
def test_bad_config_refused(kwargs):
    with pytest.raises(ValueError):
        FusionConfig(**kwargs)


def test_bad_inputs_refused():
    belief = TagBelief(RangeTableModel())
    with pytest.raises(ValueError):
        belief.update(np.zeros((4, 3), dtype=bool), Pose2D(math.nan, 0.0, 0.0))
    with pytest.raises(ValueError):
        belief.update(np.zeros((2, 3), dtype=bool), Pose2D())
    with pytest.raises(ValueError):
        TagBelief('model')


def test_a_tag_close_to_the_robot_is_never_ruled_out():
    # Approach tags ahead, halving the distance to the belief each scan: in the last half
    # metre beam edges cut the 5 cm cells; the cell holding the tag must keep its share.
    model = RangeTableModel()
    rng = np.random.default_rng(7)
    worst = 1.0
    for _ in range(12):
        tag = np.array([rng.uniform(0.8, 2.0), rng.uniform(-0.4, 0.4)])
        belief = TagBelief(model)
        pose = Pose2D()
        for _ in range(7):
            lx, ly = pose.to_local(*tag)
            belief.update(model.expected_code(np.array([lx]), np.array([ly]))[0], pose)
            if not belief.initialized:
                break
            x, y, p = belief.probabilities()
            near = np.hypot(x - tag[0], y - tag[1]) < 0.06
            if math.hypot(lx, ly) < 0.5:
                worst = min(worst, float(p[near].sum()))
            s = belief.summary(pose)
            yaw = pose.yaw + s.bearing
            step = 0.5 * max(0.0, s.range - 0.1)
            pose = Pose2D(pose.x + step * math.cos(yaw), pose.y + step * math.sin(yaw), yaw)
    assert worst > 1e-3


def test_a_ring_belief_never_reports_a_lower_bound_beyond_its_range():
    # found within 1 m, not within 0.5 m, all round: a ring about the robot, whose mean point
    # is at the robot while nearly all its mass is beyond 0.5 m
    plan = ScanPlan(intensities_db=(0.0, 3.0), angles=(0.0,))
    model = RangeTableModel(plan, ranges=(0.5, 1.0), beam_half_width=math.pi)
    belief = TagBelief(model, FusionConfig(cell_size=0.05, radius=1.5))
    assert belief.update(np.array([[False], [True]]), Pose2D()).initialized
    s = belief.summary(Pose2D())
    assert s.range < 0.2
    assert 0.0 <= s.range_lower <= s.range
