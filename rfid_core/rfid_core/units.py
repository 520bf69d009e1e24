"""The one place where the paper's convention meets REP 103.

The paper works in centimetres and degrees, in a robot frame with y forward and x to the
right, angles counter-clockwise from +x (so 90 deg is straight ahead). Everything else in
this project is REP 103: metres, radians, x forward, y left, counter-clockwise positive,
bearing 0 straight ahead. Config files, docs and the reproduction tables may speak the
paper's language; they convert here and nowhere else.
"""

from __future__ import annotations

import math

PAPER_AHEAD_DEG = 90.0
CM_PER_M = 100.0


def cm_to_m(value_cm: float) -> float:
    """Centimetres to metres."""
    return value_cm / CM_PER_M


def m_to_cm(value_m: float) -> float:
    """Metres to centimetres."""
    return value_m * CM_PER_M


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def paper_angle_to_bearing(theta_deg: float) -> float:
    """Paper target/antenna angle (deg, 90 = ahead, CCW) to a REP 103 bearing (rad)."""
    return wrap_angle(math.radians(theta_deg - PAPER_AHEAD_DEG))


def bearing_to_paper_angle(bearing: float) -> float:
    """REP 103 bearing (rad) to the paper's angle (deg, 90 = ahead), in [-90, 270)."""
    return math.degrees(wrap_angle(bearing)) + PAPER_AHEAD_DEG


def paper_heading_to_turn(u_theta_deg: float) -> float:
    """Paper heading control u_theta (deg, positive turns right) to a REP 103 turn (rad)."""
    return -math.radians(u_theta_deg)


def turn_to_paper_heading(turn: float) -> float:
    """REP 103 turn (rad, CCW positive) to the paper's u_theta (deg, positive turns right)."""
    return -math.degrees(turn)


def paper_xy_to_base(x_cm: float, y_cm: float) -> tuple[float, float]:
    """Paper robot-frame point (cm; x right, y forward) to REP 103 base frame (m)."""
    return cm_to_m(y_cm), -cm_to_m(x_cm)


def base_to_paper_xy(x_m: float, y_m: float) -> tuple[float, float]:
    """REP 103 base-frame point (m) to the paper's robot frame (cm; x right, y forward)."""
    return -m_to_cm(y_m), m_to_cm(x_m)
