"""The evaluator with a robot that has a body: the planner stops eps from the footprint's
edge, and a collision is the edge's closeness to the tag."""

from __future__ import annotations

from dataclasses import replace
import math

import pytest

from rfid_eval.evaluate import Evaluator, Scenario

TARGET = (1.2, -1.5)  # the paper's tag (m, REP 103)


@pytest.mark.parametrize('radius', [0.17, 0.3])
def test_a_robot_with_a_body_arrives_from_its_edge_and_never_touches(radius):
    scenario = Scenario(footprint_radius=radius)
    assert scenario.planner_settings().mpc.footprint_radius == radius
    result = Evaluator(scenario).run(TARGET, seed=1)
    assert result.success, result.reason
    # Both from the edge: inside eps of it, never within the collision distance.
    assert result.final_range < scenario.eps
    assert result.closest_approach >= scenario.collision
    centre = math.hypot(TARGET[0] - result.final_pose[0], TARGET[1] - result.final_pose[1])
    assert centre == pytest.approx(result.final_range + radius)


def test_with_guard_body_a_body_the_reads_cannot_clear_stops_short_and_never_touches():
    # 0.3 m: no level's miss keeps the tag 0.35 m (body and clearance) from the antenna
    # within the last metre, so the guard lets no step follow there (docs/guard.md).
    scenario = Scenario(footprint_radius=0.3, guard_body=True)
    result = Evaluator(scenario).run(TARGET, seed=1)
    assert not result.success and result.outcome == 'max windows'
    assert result.closest_approach >= scenario.collision
    assert result.final_range < 1.0


class _PointPlanner(Scenario):
    """A scenario whose planner ignores the footprint the run is judged with."""

    def planner_settings(self):
        settings = super().planner_settings()
        return replace(settings, mpc=replace(settings.mpc, footprint_radius=0.0))


def test_a_body_planned_for_as_a_point_collides():
    result = Evaluator(_PointPlanner(footprint_radius=0.3)).run(TARGET, seed=1)
    assert result.closest_approach < Scenario().collision
    assert not result.success


@pytest.mark.parametrize('index', [4, 9, 16])
def test_an_antenna_on_the_front_edge_brings_a_body_to_the_tag_the_centre_one_hits(index):
    # A careful site's reader written from physics, a 0.17 m body: with the antenna at the
    # centre the reads bound the tag from there and the body's front runs into it; on the
    # front edge, the planner told the mount, the same tag is reached without a touch.
    from rfid_eval.evaluate import random_targets
    from rfid_eval.montecarlo import PRESETS, strategy_by_name
    preset = PRESETS['physical-careful']
    target = random_targets(30, preset.seed)[index]  # the draw depends on the count
    seed = preset.seed + index
    centre = strategy_by_name('default, offset learnt, body 0.17').scenario(preset)
    front = strategy_by_name('default, offset learnt, body 0.17, antenna on its front edge'
                             ).scenario(preset)
    assert front.planner_settings().mpc.antenna_x == 0.17
    hit = Evaluator(centre).run(target, seed)
    assert hit.closest_approach < centre.collision
    result = Evaluator(front).run(target, seed)
    assert result.success, result.reason
    assert result.closest_approach >= front.collision and result.final_range < front.eps


def test_the_localizer_works_in_the_antenna_frame_and_the_planner_in_the_base_frame():
    # An exact oracle seeing the tag from an antenna 0.17 m ahead: the estimate the planner
    # gets is of the base's centre.
    from rfid_core.kinematics import Pose2D
    tag = (1.6, 0.4)
    ev = Evaluator(Scenario(footprint_radius=0.17, antenna_x=0.17, method='oracle',
                            oracle_error=0.0))
    est = ev.sensing(0).scan(Pose2D(), Pose2D(), tag)
    assert est.found
    assert est.range == pytest.approx(math.hypot(*tag))
    assert est.bearing == pytest.approx(math.atan2(tag[1], tag[0]))
    # and from a turned base somewhere else
    pose = Pose2D(0.5, -0.2, 0.7)
    est = ev.sensing(0).scan(pose, pose, tag)
    x, y = pose.to_local(*tag)
    assert (est.range, est.bearing) == pytest.approx((math.hypot(x, y), math.atan2(y, x)))


def test_a_base_pointed_antenna_off_the_centre_reads_each_angle_from_where_it_swung():
    # The base turns to +45 deg: an antenna 0.17 m ahead of the centre is then at
    # (0.12, 0.12), looking along +45 deg. A tag d along that line reads, at that angle, as a
    # tag d straight along the 45 deg beam of an antenna that turns about itself.
    from rfid_core.kinematics import Pose2D
    scenario = Scenario(antenna_x=0.17, pointing='base')
    sensing = Evaluator(scenario).sensing(0)
    assert sensing.swing == pytest.approx((-math.pi / 4, 0.0, math.pi / 4))
    left = 2
    for d in (0.2, 0.3, 0.45, 0.8, 1.2):
        c = math.cos(math.pi / 4)
        tag = (0.17 * c + d * c, 0.17 * c + d * c)
        code, _ = sensing._swung(Pose2D(), tag)
        alone, _ = sensing._reads(d * c, d * c)
        assert list(code[:, left]) == list(alone[:, left])
    # and from the antenna as if it turned about itself, that tag reads otherwise
    d = 0.3
    tag = (0.17 * c + d * c, 0.17 * c + d * c)
    code, _ = sensing._swung(Pose2D(), tag)
    fixed, _ = sensing._reads(*Pose2D(0.17, 0.0, 0.0).to_local(*tag))
    assert list(code[:, left]) != list(fixed[:, left])
