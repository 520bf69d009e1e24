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
