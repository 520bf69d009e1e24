import math

import pytest

from rfid_core import units


def test_paper_first_case_in_rep103():
    # The paper's (150, 120) cm: 150 cm to the right, 120 cm ahead.
    x, y = units.paper_xy_to_base(150.0, 120.0)
    assert (x, y) == pytest.approx((1.2, -1.5))
    assert units.base_to_paper_xy(x, y) == pytest.approx((150.0, 120.0))


@pytest.mark.parametrize('paper_deg, bearing', [(90.0, 0.0), (45.0, -math.pi / 4),
                                                (135.0, math.pi / 4), (0.0, -math.pi / 2),
                                                (180.0, math.pi / 2), (270.0, -math.pi)])
def test_paper_angles_to_bearings(paper_deg, bearing):
    assert units.paper_angle_to_bearing(paper_deg) == pytest.approx(bearing)


def test_bearing_round_trip():
    for deg in (-80.0, 10.0, 90.0, 170.0, 260.0):
        back = units.bearing_to_paper_angle(units.paper_angle_to_bearing(deg))
        assert back == pytest.approx(deg)


def test_heading_sign_is_flipped():
    # u_theta > 0 turns right in the paper; a right turn is negative in REP 103.
    assert units.paper_heading_to_turn(30.0) == pytest.approx(-math.radians(30.0))
    assert units.turn_to_paper_heading(math.radians(-30.0)) == pytest.approx(30.0)


def test_wrap_angle_range():
    for a in (-7.0, -math.pi, 0.0, math.pi, 7.0, 100.0):
        w = units.wrap_angle(a)
        assert -math.pi <= w < math.pi
        assert math.cos(w) == pytest.approx(math.cos(a))
        assert math.sin(w) == pytest.approx(math.sin(a))
