import math

import numpy as np
import pytest

from rfid_core import units
from rfid_core.kinematics import polar_to_xy, Pose2D, relative_after


def paper_step(r_cm: float, theta_deg: float, u_r_cm: float, u_theta_deg: float,
               reexpress: bool = True) -> tuple[float, float]:
    """The paper's (2.3) in its own units and frame (cm, deg, 90 = ahead): the reference
    the REP 103 kinematics are checked against.

    With ``reexpress`` false this is (2.3) exactly as printed: the new target angle in the
    frame of step k. With it true the angle is re-expressed in the turned robot's frame by
    adding ``u_theta`` (a right turn makes the target appear further left), which is what
    the next window must act on.
    """
    th = math.radians(theta_deg)
    a = math.radians(90.0 - u_theta_deg)
    r_next = math.sqrt(max(0.0, r_cm ** 2 + u_r_cm ** 2
                           - 2.0 * r_cm * u_r_cm * math.cos(th + math.radians(u_theta_deg)
                                                           - math.pi / 2.0)))
    theta_next = math.degrees(math.atan2(r_cm * math.sin(th) - u_r_cm * math.sin(a),
                                         r_cm * math.cos(th) - u_r_cm * math.cos(a)))
    if reexpress:
        theta_next += u_theta_deg
    return r_next, theta_next


def test_paper_step_straight_ahead_by_hand():
    # Target 200 cm ahead (90 deg), drive 50 cm straight (u_theta = 0): 150 cm, still ahead.
    r, th = paper_step(200.0, 90.0, 50.0, 0.0)
    assert r == pytest.approx(150.0)
    assert th == pytest.approx(90.0)


def test_paper_step_right_turn_by_hand():
    # Target at (100, 100) cm (x right, y ahead): r = 141.42, theta = 45 deg. Turn right by
    # 45 deg and drive 100 cm: the robot ends at (70.71, 70.71), the target is then at
    # (29.29, 29.29) in the unturned frame: r = 41.42, theta = 45 deg; in the turned frame
    # (2.3 re-expressed) the target is dead ahead, 90 deg.
    r0 = math.hypot(100.0, 100.0)
    r, th = paper_step(r0, 45.0, 100.0, 45.0, reexpress=False)
    assert r == pytest.approx(r0 - 100.0)
    assert th == pytest.approx(45.0)
    r, th = paper_step(r0, 45.0, 100.0, 45.0, reexpress=True)
    assert th == pytest.approx(90.0)


def test_rep103_matches_paper_convention():
    rng = np.random.default_rng(3)
    for _ in range(50):
        r_cm, th, u_r, u_th = rng.uniform(20, 400), rng.uniform(-90, 270), \
            rng.uniform(0, 300), rng.uniform(-180, 180)
        r_p, th_p = paper_step(r_cm, th, u_r, u_th)
        r_m, b = relative_after(units.cm_to_m(r_cm), units.paper_angle_to_bearing(th),
                                units.paper_heading_to_turn(u_th), units.cm_to_m(u_r))
        assert float(r_m) == pytest.approx(units.cm_to_m(r_p), abs=1e-9)
        assert units.wrap_angle(float(b)) == pytest.approx(
            units.paper_angle_to_bearing(th_p), abs=1e-9)


def test_relative_after_by_hand_rep103():
    # Tag 1 m ahead and 1 m left; turn left 45 deg, drive sqrt(2)/2: halfway, dead ahead.
    r, b = relative_after(math.sqrt(2.0), math.pi / 4, math.pi / 4, math.sqrt(2.0) / 2)
    assert float(r) == pytest.approx(math.sqrt(2.0) / 2)
    assert float(b) == pytest.approx(0.0, abs=1e-12)
    # Driving past it puts it behind.
    r, b = relative_after(1.0, 0.0, 0.0, 1.5)
    assert float(r) == pytest.approx(0.5)
    assert abs(float(b)) == pytest.approx(math.pi)


def test_pose_composition_and_frames():
    p = Pose2D().compose_motion(math.pi / 2, 2.0)
    assert (p.x, p.y, p.yaw) == pytest.approx((0.0, 2.0, math.pi / 2))
    # A world point 1 m beyond the robot along its heading is 1 m ahead in its frame.
    assert p.to_local(0.0, 3.0) == pytest.approx((1.0, 0.0))
    assert p.to_world(1.0, 0.0) == pytest.approx((0.0, 3.0))


def test_polar_round_trip_vectorised():
    r = np.array([0.5, 1.0, 2.0])
    b = np.array([-1.0, 0.0, 2.5])
    x, y = polar_to_xy(r, b)
    r2, b2 = np.hypot(x, y), np.arctan2(y, x)
    assert np.allclose(r2, r) and np.allclose(b2, b)


def test_yaw_from_quaternion_round_trip():
    from rfid_core.kinematics import yaw_from_quaternion
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.0):
        assert yaw_from_quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)) == \
            pytest.approx(yaw)
