"""Mode 'robust': a first window that is safe for every plausible tag position.

The estimate ``(r, b)`` comes with standard deviations. Deterministic sigma-point scenarios
(the centre, ``r +- k sr``, ``b +- k sb`` and the four corners, ``k = scenario_sigma``) stand
for the plausible tag positions. The heading of the first window is the nominal (free-mode)
optimum; its distance is the nominal one capped so that, in every scenario, the tag is not
passed (it is still ahead or abeam, so still inside the reader's front half) and the robot
does not end closer than ``min_distance``. The cap has a closed form, so the first window is
long when the estimate is sharp and short while it is vague. The later windows are
re-planned from the nominal state after the capped first window.

:func:`robust_controls` is a mode like those of :mod:`rfid_mpc_planner.modes`, on the same
typed :class:`~rfid_mpc_planner.solver.Problem`.
"""

from __future__ import annotations

import numpy as np

from rfid_core.kinematics import relative_after
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.geometry import entry_distance, track
from rfid_mpc_planner.solver import Problem, solve


def scenarios(r: float, bearing: float, range_stddev: float, bearing_stddev: float,
              k: float) -> tuple[np.ndarray, np.ndarray]:
    """Sigma-point tag positions ``(ranges, bearings)``; ranges are clipped at zero."""
    dr = (0.0, k * range_stddev, -k * range_stddev)
    db = (0.0, k * bearing_stddev, -k * bearing_stddev)
    rs = np.array([r + a for a in dr for _ in db])
    bs = np.array([bearing + c for _ in dr for c in db])
    return np.maximum(rs, 0.0), bs


def safe_distance(ranges: np.ndarray, bearings: np.ndarray, heading: float,
                  min_distance: float) -> float:
    """Longest drive after turning by ``heading`` that passes no scenario and keeps clear.

    For a drive no longer than the along-track distance of a tag, the closest point of the
    drive to it is its end, so both conditions reduce to one bound per scenario. Negative
    when some scenario is already behind or too close: then the window must not drive.
    """
    along, cross2 = track(ranges, bearings - heading)
    return float(np.min(entry_distance(along, cross2, min_distance)))


def robust_controls(prob: Problem, config: MpcConfig, r: float, b: float, range_stddev: float,
                    bearing_stddev: float) -> tuple[np.ndarray, np.ndarray]:
    """Headings and distances of the robust plan (see the module doc).

    The scenarios reach ``config.scenario_sigma`` standard deviations; ``prob`` must have
    the drive limits ('robust' mode's problem does).
    """
    h, d = solve(prob, r, b, None)
    rs, bs = scenarios(r, b, range_stddev, bearing_stddev, config.scenario_sigma)
    limit = safe_distance(rs, bs, float(h[0]), prob.min_distance)
    d1 = float(np.clip(min(float(d[0]), limit), 0.0, prob.max_distance))
    if d1 >= float(d[0]):
        return h, d
    r1, b1 = relative_after(r, b, float(h[0]), d1)
    th, td = solve(prob.tail(1), float(r1), float(b1), None)
    return np.concatenate([[h[0]], th]), np.concatenate([[d1], td])
