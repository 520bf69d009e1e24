"""The planner's modes 'paper', 'free' and 'active' on a typed :class:`Problem` (ROS-free).

Each mode is a function ``(prob, config, r, b, range_stddev, bearing_stddev) -> (headings,
distances)`` that decides what is fixed and calls :func:`rfid_mpc_planner.solver.solve`;
'robust' is the same kind of function in :mod:`rfid_mpc_planner.robust`.
:func:`rfid_mpc_planner.mpc.plan` picks one by ``config.mode``.

* 'paper' fixes the distances by the split (4.1), applied to ``r - standoff`` so that the plan
  stops short of the tag, strictly inside the stop circle (:func:`split_distances`), and
  optimises the headings.
* 'free' optimises headings and distances within the limits.
* 'active' fixes the distances and optimises the headings like 'paper', but while the
  estimate is vague its first window is a probe (:func:`probe_distance`); once the estimate
  is sharp the first window drives as far toward the stand-off as one window allows.
"""

from __future__ import annotations

import numpy as np

from rfid_core.settings import real
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.solver import Problem, solve

# A probe shorter than this (m) is not worth a window, which costs a whole scan: the plan
# drives on instead.
MIN_PROBE = 0.02

Controls = tuple[np.ndarray, np.ndarray]


def split_distances(r: float, config: MpcConfig) -> tuple[float, ...]:
    """The paper's split (4.1) applied to ``r - standoff``.

    The first window travels ``alpha`` of it; the remaining windows share the rest equally.
    """
    r = real('r', r)
    total = max(0.0, r - config.standoff)
    first = config.alpha * total
    rest = (total - first) / (config.horizon - 1)
    return (first,) + (rest,) * (config.horizon - 1)


def probe_distance(r: float, range_stddev: float, config: MpcConfig) -> float | None:
    """First-window drive that puts one of ``config.probe_edges`` on the estimated tag.

    The reader's read ranges are where its answers change, so a scan from a pose that has an
    edge through the middle of the belief halves the range uncertainty whichever way the
    answer goes (and aiming at the estimate does the same for the bearing, with the beam edge
    straight ahead). Of the drives that do so the longest within ``max_distance`` and short of
    the stand-off is taken, except that the innermost edge waits for ``probe_inner_sharp``
    while another is in reach: crossing it fixes the range for the rest of the approach, so
    it should be crossed by a short step. None when the estimate is already sharp
    (``range_stddev <= probe_sharp``) or no edge is in reach: then the plan simply drives on.
    """
    if range_stddev <= config.probe_sharp:
        return None
    limit = min(config.max_distance, r - config.standoff)
    edges = [e for e in config.probe_edges if MIN_PROBE < r - e <= limit]
    if not edges:
        return None
    if (edges[0] == config.probe_edges[0] and len(edges) > 1
            and range_stddev > config.probe_inner_sharp):
        edges = edges[1:]
    return r - edges[0]


def paper_controls(prob: Problem, config: MpcConfig, r: float, b: float,
                   range_stddev: float, bearing_stddev: float) -> Controls:
    """Distances by the split, headings optimised (the standard deviations are unused)."""
    return solve(prob, r, b, np.array(split_distances(r, config)))


def free_controls(prob: Problem, config: MpcConfig, r: float, b: float,
                  range_stddev: float, bearing_stddev: float) -> Controls:
    """Headings and distances optimised within the limits."""
    return solve(prob, r, b, None)


def active_controls(prob: Problem, config: MpcConfig, r: float, b: float,
                    range_stddev: float, bearing_stddev: float) -> Controls:
    """A probe (or as far toward the stand-off as one window goes), then the rest shared.

    Headings are optimised, so the robot keeps facing the estimate and every scan also has
    the beam edge ahead splitting the bearing.
    """
    n = config.horizon
    probe = probe_distance(r, range_stddev, config)
    first = probe if probe is not None else min(config.max_distance,
                                                max(0.0, r - config.standoff))
    rest = min(config.max_distance, max(0.0, r - config.standoff - first) / (n - 1))
    return solve(prob, r, b, np.array([first] + [rest] * (n - 1)))
