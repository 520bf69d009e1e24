"""The planner's settings (ROS-free): one frozen dataclass, validated on construction."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
import math
import numbers

MODES = ('paper', 'free', 'robust', 'active')


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{name} must be a real number, got {value!r}')
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return out


def _weights(name: str, value: object) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(f'{name} must be a sequence of numbers, got {value!r}')
    out = tuple(_real(f'{name}[{i}]', v) for i, v in enumerate(value))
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


@dataclass(frozen=True)
class MpcConfig:
    """Planner settings; validated on construction (ValueError with the reason).

    ``w_theta`` and ``w_r`` hold one weight per window (see :meth:`with_horizon`);
    ``gate_heading`` switches the heading term off inside the gate radius; ``scenario_sigma``
    is how many standard deviations the robust scenarios reach.
    """

    mode: str = 'paper'
    alpha: float = 0.5
    eps: float = 0.30
    standoff: float = 0.15
    horizon: int = 2
    w_theta: tuple[float, ...] = (1.0, 1.0)
    w_r: tuple[float, ...] = (0.0, 1.0)
    window: float = 10.0
    max_speed: float = 0.2
    max_turn: float = math.pi
    min_distance: float = 0.10
    gate_heading: bool = True
    # One sigma: with two, a fused estimate's stddev near the tag (about 0.1 m) keeps the robot
    # 2 sigma + min_distance away, outside eps, and the approach never ends.
    scenario_sigma: float = 1.0
    # 'active' mode: the reader's read ranges (m, ascending; the default reader's at 3, 6, 9
    # and 12 dB) and the range stddev (m) below which the estimate counts as sharp.
    probe_edges: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
    probe_sharp: float = 0.06
    # Inside the innermost edge nothing tells ranges apart any more, so that edge is crossed
    # only once the range stddev is below this (m) while an outer edge can still be used.
    probe_inner_sharp: float = 0.15

    def __post_init__(self) -> None:
        # Lists are accepted for the weights but stored as tuples so the config stays hashable.
        for name in ('w_theta', 'w_r', 'probe_edges'):
            value = getattr(self, name)
            if isinstance(value, list):
                object.__setattr__(self, name, tuple(value))
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first setting that is out of range."""
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {self.mode!r}')
        values = {f.name: _real(f.name, getattr(self, f.name)) for f in fields(self)
                  if f.name not in ('mode', 'horizon', 'w_theta', 'w_r', 'gate_heading',
                                    'probe_edges')}
        edges = _weights('probe_edges', self.probe_edges)
        if any(e <= 0.0 for e in edges) or any(
                b <= a for a, b in zip(edges, edges[1:], strict=False)):
            raise ValueError(f'probe_edges must be > 0 m and ascending, got {edges}')
        for name in ('probe_sharp', 'probe_inner_sharp'):
            if values[name] < 0.0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        if not 0.0 <= values['alpha'] <= 1.0:
            raise ValueError(f'alpha must be in [0, 1], got {self.alpha}')
        if values['eps'] <= 0.0:
            raise ValueError(f'eps must be > 0, got {self.eps}')
        if not 0.0 <= values['standoff'] < values['eps']:
            raise ValueError(f'standoff must be in [0, eps={self.eps}), got {self.standoff}')
        if values['min_distance'] < 0.0:
            raise ValueError(f'min_distance must be >= 0, got {self.min_distance}')
        if self.mode != 'paper' and values['min_distance'] > values['standoff']:
            # Those modes plan to stop at the stand-off, which must then be allowed.
            raise ValueError(f"min_distance must not exceed standoff={self.standoff} in mode "
                             f"'{self.mode}', got {self.min_distance}")
        for name in ('window', 'max_speed', 'max_turn'):
            if values[name] <= 0.0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        if values['max_turn'] > math.pi:
            raise ValueError(f'max_turn must be <= pi, got {self.max_turn}')
        if values['scenario_sigma'] < 0.0:
            raise ValueError(f'scenario_sigma must be >= 0, got {self.scenario_sigma}')
        if (isinstance(self.horizon, bool) or not isinstance(self.horizon, numbers.Integral)
                or self.horizon < 2):
            raise ValueError(f'horizon must be an integer >= 2, got {self.horizon!r}')
        if not isinstance(self.gate_heading, bool):
            raise ValueError(f'gate_heading must be a bool, got {self.gate_heading!r}')
        for name in ('w_theta', 'w_r'):
            weights = _weights(name, getattr(self, name))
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
