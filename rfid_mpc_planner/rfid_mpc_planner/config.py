"""The planner's settings (ROS-free): one frozen dataclass, validated on construction.

Each field carries its description and range (:func:`rfid_core.settings.setting`); the
planner node declares its parameters from them and the evaluator's scenarios start from
their defaults, so this is the one place the planner's settings are stated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
import math
import numbers

import numpy as np

from rfid_core.equivalent_models import nominal_read_ranges
from rfid_core.geometry import (
    antenna_x_setting,
    antenna_y_setting,
    antenna_yaw_setting,
    footprint_setting,
)
from rfid_core.sensor_model import SensorModel
from rfid_core.settings import freeze_sequences, reals, setting, validate

# The planner's modes, in the order the documentation lists them.
MODES = ('paper', 'free', 'robust', 'active')
DEFAULT_MODE = 'active'


def _weights(name: str, value: object) -> tuple[float, ...]:
    out = reals(name, value, may_be_empty=True)
    if any(v < 0.0 for v in out):
        raise ValueError(f'{name} must be non-negative, got {out}')
    return out


def extend_weights(weights: Sequence[float], horizon: int) -> tuple[float, ...]:
    """Per-window weights for ``horizon`` windows.

    A shorter sequence is padded with its last value; a longer one keeps its first
    ``horizon - 1`` entries and its terminal weight, so the last window is weighted as before.
    """
    values = _weights('weights', weights)
    if isinstance(horizon, bool) or not isinstance(horizon, numbers.Integral) or horizon < 1:
        raise ValueError(f'horizon must be a positive integer, got {horizon!r}')
    if not values:
        raise ValueError('weights must not be empty')
    if len(values) >= horizon:
        return values[:horizon - 1] + values[-1:]
    return values + values[-1:] * (horizon - len(values))


def read_range_edges(model: SensorModel) -> tuple[float, ...]:
    """The sensor model's nominal read ranges straight ahead (m, one per intensity): the
    active mode's ``probe_edges`` (:func:`rfid_core.equivalent_models.nominal_read_ranges`, the
    column of the antenna angle nearest 0 rad). ValueError if they do not grow strictly
    with power (two levels with one range are one edge to the planner)."""
    angles = np.abs(np.asarray(model.plan.angles))
    column = nominal_read_ranges(model)[:, int(np.argmin(angles))]
    edges = tuple(float(e) for e in column)
    if any(b <= a for a, b in zip(edges, edges[1:], strict=False)):
        raise ValueError(f'the read ranges straight ahead must grow with power, got {edges}')
    return edges


def with_model_edges(config: MpcConfig, model: SensorModel) -> MpcConfig:
    """``config`` with its probe edges (:func:`read_range_edges`) and scan angles from the
    sensor model."""
    return replace(config, probe_edges=read_range_edges(model),
                   scan_angles=tuple(model.plan.angles))


# The largest stop radius about the base's centre (m): eps's upper bound.
MAX_STOP_RADIUS = 10.0


def about_centre(config: MpcConfig, eps: float | None = None) -> MpcConfig:
    """``config`` with its radii from the base's centre, the frame of the estimates and of the
    plans: the stop radius (``eps``, None: the config's own), the stand-off and the clearance
    ``min_distance``, all from the footprint's edge, each grow by ``footprint_radius`` (then
    0). With no footprint this is ``config`` (with ``eps``) as it is."""
    eps = config.eps if eps is None else eps
    grow = config.footprint_radius
    if grow == 0.0:
        return config if eps == config.eps else replace(config, eps=eps)
    return replace(config, eps=eps + grow, standoff=config.standoff + grow,
                   min_distance=config.min_distance + grow, footprint_radius=0.0)


@dataclass(frozen=True)
class MpcConfig:
    """Planner settings; validated on construction (ValueError with the reason).

    ``w_theta`` and ``w_r`` hold one weight per window (see :meth:`with_horizon`);
    ``gate_heading`` switches the heading term off inside the gate radius; ``scenario_sigma``
    is how many standard deviations the robust scenarios reach.
    """

    mode: str = setting(
        DEFAULT_MODE,
        'paper: split fixed by alpha, headings optimised; free: distances and headings '
        'optimised within the limits; robust: first window chosen over the estimate spread; '
        'active: while the estimate is vague the first window puts a read range of the '
        'reader on it (probe_edges), then drives to the stand-off.', choices=MODES)
    alpha: float = setting(0.5, 'Share of the distance the first window travels (paper mode).',
                           0.0, 1.0)
    eps: float = setting(0.30, 'Stop radius: the approach ends once the tag is closer (m) to '
                         "the footprint's edge.", 0.01, 10.0)
    standoff: float = setting(0.15, 'Distance short of the tag the plan aims at (m), < eps.',
                              0.0, 10.0)
    horizon: int = setting(2, 'Number of control windows planned.', 2, 10)
    w_theta: tuple[float, ...] = setting((1.0, 1.0), 'Heading-error weight per window.',
                                         0.0, 1e6)
    w_r: tuple[float, ...] = setting((0.0, 1.0), 'Distance weight per window.', 0.0, 1e6)
    window: float = setting(10.0, 'Duration of one control window (s).', 0.1, 600.0)
    max_speed: float = setting(
        0.2, 'Top speed the planner may use (m/s; free and robust modes).', 0.001, 5.0)
    max_turn: float = setting(math.pi, 'Largest turn of one window (rad).', 0.01, math.pi)
    min_distance: float = setting(
        0.10, 'Never plan to end closer than this to the estimate (m).', 0.0, 10.0)
    gate_heading: bool = setting(
        True, 'Switch the heading term off inside the gate radius (the paper keeps it).')
    # One sigma: with two, a fused estimate's stddev near the tag (about 0.1 m) keeps the robot
    # 2 sigma + min_distance away, outside eps, and the approach never ends.
    scenario_sigma: float = setting(
        1.0, 'robust mode: how many stddevs of range and bearing its scenarios reach.',
        0.0, 5.0)
    # 'active' mode: the reader's read ranges (m, ascending; the default reader's at 3, 6, 9
    # and 12 dB) and the range stddev (m) below which the estimate counts as sharp.
    probe_edges: tuple[float, ...] = setting(
        (1.0, 2.0, 3.0, 4.0),
        "active mode: the reader's read ranges straight ahead (m, ascending), one per "
        "intensity; the planner node and the evaluator set them from the sensor model "
        '(read_range_edges).', 0.01, 100.0)
    # The scan plan's antenna angles (rad, ascending), set with the probe edges from the
    # sensor model: a code's reads are level-major over them (rfid_core.sensor_model), so the
    # planner can tell which read of a level looked straight ahead.
    scan_angles: tuple[float, ...] = setting(
        (-math.pi / 4.0, 0.0, math.pi / 4.0),
        "The scan plan's antenna angles (rad, ascending; set from the sensor model).",
        -math.pi, math.pi)
    probe_sharp: float = setting(
        0.06, 'active mode: range stddev (m) below which the estimate is sharp and no probe '
        'is made.', 0.0, 10.0)
    # Inside the innermost edge nothing tells ranges apart any more, so that edge is crossed
    # only once the range stddev is below this (m) while an outer edge can still be used.
    probe_inner_sharp: float = setting(
        0.15, 'active mode: range stddev (m) the estimate needs before the innermost read '
        'range is crossed while an outer one is in reach.', 0.0, 10.0)
    # eps, standoff and min_distance are from the footprint's edge; the plans are made about
    # the base's centre (about_centre).
    footprint_radius: float = footprint_setting()
    # The antenna's mount (rfid_core.geometry.AntennaMount): the reads bound the tag's
    # distance from the antenna, which the guard and the arrival rules take from there.
    antenna_x: float = antenna_x_setting()
    antenna_y: float = antenna_y_setting()
    antenna_yaw: float = antenna_yaw_setting()

    def __post_init__(self) -> None:
        # Lists are accepted for the sequences but stored as tuples: the config stays hashable.
        freeze_sequences(self)
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first setting that is out of range."""
        validate(self)
        edges = self.probe_edges
        if any(b <= a for a, b in zip(edges, edges[1:], strict=False)):
            raise ValueError(f'probe_edges must be ascending, got {edges}')
        angles = self.scan_angles
        if any(b <= a for a, b in zip(angles, angles[1:], strict=False)):
            raise ValueError(f'scan_angles must be ascending, got {angles}')
        if self.eps + self.footprint_radius > MAX_STOP_RADIUS:
            raise ValueError(f'eps + footprint_radius must be <= {MAX_STOP_RADIUS:g} m, got '
                             f'{self.eps} + {self.footprint_radius}')
        if not self.standoff < self.eps:
            raise ValueError(f'standoff must be in [0, eps={self.eps}), got {self.standoff}')
        if self.mode != 'paper' and self.min_distance > self.standoff:
            # Those modes plan to stop at the stand-off, which must then be allowed.
            raise ValueError(f"min_distance must not exceed standoff={self.standoff} in mode "
                             f"'{self.mode}', got {self.min_distance}")
        for name in ('w_theta', 'w_r'):
            weights = getattr(self, name)
            if len(weights) != self.horizon:
                raise ValueError(f'{name} needs {self.horizon} entries (one per window), got '
                                 f'{len(weights)}; see MpcConfig.with_horizon')

    @property
    def max_distance(self) -> float:
        """Longest drive of one window in 'free' and 'robust' modes (m)."""
        return self.max_speed * self.window

    def with_horizon(self, horizon: int) -> MpcConfig:
        """The same settings for another horizon, weights extended by :func:`extend_weights`."""
        return replace(self, horizon=horizon, w_theta=extend_weights(self.w_theta, horizon),
                       w_r=extend_weights(self.w_r, horizon))
