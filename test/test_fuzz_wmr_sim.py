"""wmr_sim: the differential-drive base fed generated events (see fuzzing.py): velocity
commands of any value (NaN, infinite, huge), at any time, and steps of the simulation."""

from __future__ import annotations

import math

from fuzzing import floats64, FUZZ
from hypothesis import given
from hypothesis import strategies as st

from wmr_sim.diff_drive import DiffDriveBase, DriveLimits, DriveNoise

DT = 0.05

events = st.one_of(
    st.tuples(st.just('cmd'), floats64, floats64),
    st.tuples(st.just('cmd'), st.floats(-1.0, 1.0), st.floats(-4.0, 4.0)),
    st.tuples(st.just('step'), st.integers(1, 30)),
)


@FUZZ
@given(st.lists(events, min_size=1, max_size=30),
       st.builds(DriveNoise, st.floats(0.0, 0.3), st.floats(0.0, 0.3), st.floats(0.0, 0.5),
                 st.floats(0.0, 0.3), st.floats(0.0, 0.3)))
def test_the_base_stays_finite_within_its_wheel_limits_and_stops_when_commands_stop(seq, noise):
    limits = DriveLimits()
    base = DiffDriveBase(limits, noise, seed=1)
    now = 1.0
    last_cmd = -math.inf
    for event in seq:
        if event[0] == 'cmd':
            _, v, w = event
            reason = base.cmd_vel(v, w, now)
            finite = math.isfinite(v) and math.isfinite(w)
            assert (reason is None) == finite
            if finite:
                last_cmd = now
            continue
        for _ in range(event[1]):
            before = base.wheels
            now += DT
            base.step(now, DT)
            for b, a in zip(before, base.wheels, strict=True):
                assert abs(a) <= limits.max_wheel_speed + 1e-9
                assert abs(a - b) <= limits.max_wheel_accel * DT + 1e-9
            for p in (base.true_pose, base.odom_pose):
                assert all(math.isfinite(x) for x in (p.x, p.y, p.yaw))
                assert -math.pi <= p.yaw <= math.pi
            # A silent commander: after the timeout and a stop's worth of deceleration,
            # the base stands still.
            stop_time = limits.max_wheel_speed / limits.max_wheel_accel
            if now - last_cmd > limits.cmd_timeout + stop_time + 2 * DT:
                assert not base.moving
