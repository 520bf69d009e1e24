"""The reader's sensor model: how likely the tag is found at each (intensity, angle) of a scan.

A scan reads the tag at every relative intensity (dB) of a :class:`ScanPlan` with the antenna
at every one of its angles (rad, REP 103 base frame). The outcome is a *code*: a bool array of
shape ``(n_intensities, n_angles)``, rows in ascending intensity, columns in ascending angle.
Flattened (messages, dict keys) it is in C order, ``index = i_intensity * n_angles + i_angle``.
The reader visits the pairs angle-major instead (:meth:`ScanPlan.read_order`), because turning
the antenna is the slow part.

Two models are provided:

* :class:`RangeTableModel`: a read range per intensity and a beam of fixed half-width around
  each antenna angle (one for all intensities, or one per intensity); the simple model the
  localizer uses by default.
* :class:`LinkBudgetModel`: the forward-link budget of a passive tag (transmit power, antenna
  pattern, free-space loss, tag sensitivity) with soft edges.
"""

from __future__ import annotations

import abc
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np

PROB_CLIP = 1e-9
SPEED_OF_LIGHT = 299_792_458.0


def _finite(name: str, value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if isinstance(value, bool) or not math.isfinite(out):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    return out


def _float_tuple(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise ValueError(f'{name} must be a sequence of numbers, got {values!r}')
    out = tuple(_finite(f'{name}[{i}]', v) for i, v in enumerate(values))
    if not out:
        raise ValueError(f'{name} must not be empty')
    return out


def _probability(name: str, value: Any, upper: float = 1.0) -> float:
    p = _finite(name, value)
    if not 0.0 <= p < upper:
        raise ValueError(f'{name} must be in [0, {upper}), got {p}')
    return p


def _strictly_ascending(name: str, values: tuple[float, ...]) -> None:
    if any(b <= a for a, b in zip(values, values[1:], strict=False)):
        raise ValueError(f'{name} must be strictly ascending, got {values}')


def _sigmoid(z: np.ndarray) -> np.ndarray:
    # tanh form: no overflow warnings for large |z|
    return 0.5 * (1.0 + np.tanh(0.5 * z))


@dataclass(frozen=True)
class ScanPlan:
    """The intensities (relative dB) and antenna angles (rad, base frame) of one scan."""

    intensities_db: tuple[float, ...] = (3.0, 6.0, 9.0, 12.0)
    angles: tuple[float, ...] = (-math.pi / 4.0, 0.0, math.pi / 4.0)

    def __post_init__(self) -> None:
        intensities = _float_tuple('intensities_db', self.intensities_db)
        angles = _float_tuple('angles', self.angles)
        _strictly_ascending('intensities_db', intensities)
        _strictly_ascending('angles', angles)
        if angles[0] < -math.pi or angles[-1] > math.pi:
            raise ValueError(f'angles must lie in [-pi, pi] rad, got {angles}')
        object.__setattr__(self, 'intensities_db', intensities)
        object.__setattr__(self, 'angles', angles)

    @property
    def n_intensities(self) -> int:
        return len(self.intensities_db)

    @property
    def n_angles(self) -> int:
        return len(self.angles)

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of a canonical code."""
        return (self.n_intensities, self.n_angles)

    @property
    def n_reads(self) -> int:
        return self.n_intensities * self.n_angles

    def read_order(self) -> list[tuple[int, int]]:
        """``(i_intensity, i_angle)`` in the order a scan reads them: angle-major."""
        return [(i, j) for j in range(self.n_angles) for i in range(self.n_intensities)]

    def code_from_reads(self, reads: Sequence[bool]) -> np.ndarray:
        """Canonical code from found flags listed in :meth:`read_order`."""
        flat = self._bits(reads, 'reads')
        code = np.zeros(self.shape, dtype=bool)
        for found, (i, j) in zip(flat, self.read_order(), strict=False):
            code[i, j] = found
        return code

    def validate_code(self, code: Any) -> np.ndarray:
        """A canonical bool code from a canonical or flattened code; ValueError otherwise."""
        arr = np.asarray(code)
        if arr.shape not in (self.shape, (self.n_reads,)):
            raise ValueError(
                f'code must have shape {self.shape} or ({self.n_reads},), got {arr.shape}')
        return self._bits(arr.reshape(-1), 'code').reshape(self.shape)

    def flatten(self, code: Any) -> tuple[bool, ...]:
        """Canonical code to a flat tuple in C order."""
        return tuple(bool(b) for b in self.validate_code(code).reshape(-1))

    def unflatten(self, bits: Sequence[bool]) -> np.ndarray:
        """A flat C-order code (length n_reads) to the canonical array."""
        return self._bits(bits, 'bits').reshape(self.shape)

    def _bits(self, bits: Any, name: str) -> np.ndarray:
        arr = np.asarray(bits)
        if arr.ndim != 1 or arr.size != self.n_reads:
            raise ValueError(f'{name} must hold {self.n_reads} flags, got shape {arr.shape}')
        if arr.dtype == bool:
            return arr.copy()
        if arr.dtype.kind not in 'iuf':
            raise ValueError(f'{name} must hold booleans or 0/1, got dtype {arr.dtype}')
        if not np.all((arr == 0) | (arr == 1)):
            raise ValueError(f'{name} must hold booleans or 0/1, got {arr.tolist()}')
        return arr.astype(bool)


# -- level sets: the scan plan's power levels and their read ranges from one rule -----------

# The paper's four levels (relative dB) and their read ranges straight ahead (m).
PAPER_INTENSITIES_DB = (3.0, 6.0, 9.0, 12.0)
PAPER_RANGES = (1.0, 2.0, 3.0, 4.0)
# The lowest level a level set adds: its read range (m) times the longest reader the
# benchmarks meet (20 % beyond the model) is still inside the default stop radius (0.30 m),
# so a tag read at that level is inside eps whatever the scale.
LOWEST_RANGE = 0.25
# The M100 takes its power in 0.01 dBm steps: levels are rounded to them.
LEVEL_STEP_DB = 0.01
MAX_LEVELS = 16
# The default scan plan's number of levels (the nodes' ``sensor.levels`` and the evaluator's
# default reader), chosen by the Monte Carlo: 8 levels gave the most successes in the fewest
# windows on the noise-free, benchmark, short20 and long20 presets (docs/results.md).
DEFAULT_LEVELS = 8
# The false reads the localizer's belief allows for (the localizer's ``sensor.p_false`` and
# the evaluator's belief): a real reader answers now and then through a reflection from
# outside its beam, and a belief that rules such reads out is wrecked by one. 1 % is the
# rate of the `realistic` truth; the Monte Carlo found it worth 20 points of success there.
BELIEF_P_FALSE = 0.01


def read_range_for(intensity_db: float) -> float:
    """The range-table read range (m) of a relative intensity (dB), by the levels' rule.

    At and above the paper's lowest level (3 dB) the paper's table, linear between its
    points (1, 2, 3, 4 m at 3, 6, 9, 12 dB) and beyond 12 dB with its last slope; below it
    the free-space law of the link budget (:class:`LinkBudgetModel`): the read range falls
    20 dB per decade of power, ``1 m * 10^((I - 3) / 20)``.
    """
    i = _finite('intensity_db', intensity_db)
    lo = PAPER_INTENSITIES_DB[0]
    if i < lo:
        return PAPER_RANGES[0] * 10.0 ** ((i - lo) / 20.0)
    return float(np.interp(i, PAPER_INTENSITIES_DB, PAPER_RANGES)) if i <= \
        PAPER_INTENSITIES_DB[-1] else PAPER_RANGES[-1] + (i - PAPER_INTENSITIES_DB[-1]) * (
            (PAPER_RANGES[-1] - PAPER_RANGES[-2])
            / (PAPER_INTENSITIES_DB[-1] - PAPER_INTENSITIES_DB[-2]))


def level_intensities(levels: int, lowest_range: float = LOWEST_RANGE) -> tuple[float, ...]:
    """The relative intensities (dB, ascending) of a plan of ``levels`` power levels.

    The paper's four levels, and for ``levels > 4`` another ``levels - 4`` below them, evenly
    spaced in dB from the level whose read range is ``lowest_range`` (by
    :func:`read_range_for`: -9.04 dB for 0.25 m) up to, not including, 3 dB, each rounded to
    the M100's 0.01 dB. 6 levels: -9.04, -3.02 dB (0.25, 0.50 m) below the paper's; 8 levels:
    -9.04, -6.03, -3.02, -0.01 dB (0.25, 0.35, 0.50, 0.71 m). Fewer than 4 levels are not a
    level set (the paper's outer ranges are what finds the tag at all).
    """
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)):
        raise ValueError(f'levels must be an integer, got {levels!r}')
    if not 4 <= levels <= MAX_LEVELS:
        raise ValueError(f'levels must be in [4, {MAX_LEVELS}], got {levels}')
    low = _finite('lowest_range', lowest_range)
    if not 0.01 <= low < PAPER_RANGES[0]:
        raise ValueError(f'lowest_range must be in [0.01, {PAPER_RANGES[0]}) m, got {low}')
    top = PAPER_INTENSITIES_DB[0]
    bottom = top + 20.0 * math.log10(low / PAPER_RANGES[0])
    extra = levels - len(PAPER_INTENSITIES_DB)
    below = [round(bottom + k * (top - bottom) / extra, 2) for k in range(extra)]
    return tuple(below) + PAPER_INTENSITIES_DB


def level_ranges(intensities_db: Sequence[float]) -> tuple[float, ...]:
    """The range-table read ranges (m) of the levels, by :func:`read_range_for`, rounded to
    0.1 mm."""
    return tuple(round(read_range_for(i), 4)
                 for i in _float_tuple('intensities_db', intensities_db))


def level_set(levels: int, lowest_range: float = LOWEST_RANGE
              ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(intensities_db, ranges)`` of a plan of ``levels`` power levels (see
    :func:`level_intensities`); ``level_set(4)`` is the paper's 3/6/9/12 dB at 1/2/3/4 m."""
    intensities = level_intensities(levels, lowest_range)
    return intensities, level_ranges(intensities)


def range_table_for_levels(levels: int, lowest_range: float = LOWEST_RANGE,
                           angles: Sequence[float] | None = None,
                           **kwargs: Any) -> RangeTableModel:
    """A :class:`RangeTableModel` of the level set (``kwargs``: its other arguments)."""
    intensities, ranges = level_set(levels, lowest_range)
    plan = ScanPlan(intensities) if angles is None else ScanPlan(intensities, tuple(angles))
    return RangeTableModel(plan, ranges=ranges, **kwargs)


# -- the default belief: the link budget's read ranges, a gain pattern, soft edges -----------

# The stddev (dB) of the forward link's per-read fade the default belief allows for: the
# read-probability edge is a logistic in link margin whose stddev (softness * pi / sqrt 3)
# is this. A Rician channel's fade in dB has a stddev of 1.4 to 2 dB for K 20 to 10 (a
# careful site), 3.3 to 4.4 dB for K 4 to 2 (a typical room) and 5.1 to 5.6 dB for K 1 to 0
# (clutter, Rayleigh); 3 dB stands for a room between the first two (judgement: a wider
# edge costs the precision near the tag that a careful site gives; docs/belief.md).
BELIEF_FADE_DB = 3.0
# The default belief's antenna: a reader patch's -3 dB beam width (60 to 90 deg in patch
# datasheets, e.g. Laird S9028PCL) and its front-to-back ratio (10 to 22 dB).
BELIEF_BEAMWIDTH = math.radians(70.0)
BELIEF_FRONT_TO_BACK_DB = 15.0
# The belief's grid radius (m, fusion.radius) with the link-budget belief: the range table's
# 4 m reach times 1.1, as before, so the grid and the update's cost stay what they were. The
# logistic edge alone (max_range) would ask for 10 m, for up-fades no channel gives.
BELIEF_RADIUS = 4.4


def link_budget_ranges(intensities_db: Sequence[float]) -> tuple[float, ...]:
    """Boresight read ranges (m) of a forward link that follows its power at every level:
    ``1 m * 10^((I - 3) / 20)`` (free space: x sqrt 2 per 3 dB; the paper's 1 m at 3 dB the
    anchor). At and below 3 dB this is :func:`read_range_for`; above it 1.41 / 2 / 2.83 m at
    6 / 9 / 12 dB where the paper's table has 2 / 3 / 4 m, which would need 3.5 / 3.5 / 3 dB
    more power than the module sends (a 26 dBm M100 at the robot file's 12 dBm + 12 dB is
    2 dB from its ceiling; docs/belief.md)."""
    lo = PAPER_INTENSITIES_DB[0]
    return tuple(round(PAPER_RANGES[0] * 10.0 ** ((_finite('intensity_db', i) - lo) / 20.0), 4)
                 for i in _float_tuple('intensities_db', intensities_db))


def softness_for_fade(fade_db: float) -> float:
    """The logistic softness (dB) whose stddev is ``fade_db``: s = sigma sqrt(3) / pi."""
    f = _finite('fade_db', fade_db)
    if f <= 0.0:
        raise ValueError(f'fade_db must be > 0 dB, got {fade_db}')
    return f * math.sqrt(3.0) / math.pi


def link_budget_for_levels(levels: int, fade_db: float = BELIEF_FADE_DB,
                           beamwidth: float = BELIEF_BEAMWIDTH,
                           front_to_back_db: float = BELIEF_FRONT_TO_BACK_DB,
                           angles: Sequence[float] | None = None,
                           **kwargs: Any) -> LinkBudgetModel:
    """The default belief of a level set: a :class:`LinkBudgetModel` over the levels of
    :func:`level_intensities`, its transmit offset fitted so that every level's boresight
    read range is :func:`link_budget_ranges`'s (1 m at 3 dB, 20 dB per decade), a
    parabolic-in-dB beam of ``beamwidth`` and ``front_to_back_db``, and an edge as soft as a
    fade of ``fade_db`` (:func:`softness_for_fade`). ``kwargs``: p_miss, p_false and the
    other link arguments."""
    intensities = level_intensities(levels)
    plan = ScanPlan(intensities) if angles is None else ScanPlan(intensities, tuple(angles))
    probe = LinkBudgetModel(plan, beamwidth=beamwidth, front_to_back_db=front_to_back_db,
                            softness_db=softness_for_fade(fade_db), **kwargs)
    # the offset that puts 3 dB at PAPER_RANGES[0] on boresight
    need = (20.0 * math.log10(PAPER_RANGES[0] * 4.0 * math.pi * probe.frequency_hz
                              / SPEED_OF_LIGHT)
            - PAPER_INTENSITIES_DB[0] - probe.antenna_gain_dbi - probe.tag_gain_dbi
            + probe.tag_sensitivity_dbm)
    return LinkBudgetModel(plan, offset_dbm=round(need, 4), beamwidth=beamwidth,
                           front_to_back_db=front_to_back_db,
                           softness_db=softness_for_fade(fade_db), **kwargs)


class SensorModel(abc.ABC):
    """P(tag found | tag at x, y in the base frame) for every read of a :class:`ScanPlan`."""

    plan: ScanPlan

    @property
    @abc.abstractmethod
    def max_range(self) -> float:
        """Beyond this range (m) the tag is found only by false reads."""

    # Subclasses validate and set these two in their constructors.
    _p_miss: float
    _p_false: float

    @property
    def p_miss(self) -> float:
        """Probability that a tag well inside a read's region is not found."""
        return self._p_miss

    @property
    def p_false(self) -> float:
        """Probability that a read reports a tag well outside its region."""
        return self._p_false

    @abc.abstractmethod
    def _p_inside(self, r: np.ndarray, bearing: np.ndarray) -> np.ndarray:
        """Noise-free P(found) in [0, 1], shape ``r.shape + plan.shape``."""

    @abc.abstractmethod
    def to_params(self) -> dict[str, object]:
        """The flat parameter dict :func:`model_from_params` rebuilds this model from."""

    def p_found(self, x: Any, y: Any) -> np.ndarray:
        """P(found) for a tag at ``x, y`` (m, arrays of one shape S): shape S + plan.shape."""
        xa, ya = self._xy(x, y)
        r = np.hypot(xa, ya)
        bearing = np.arctan2(ya, xa)
        inside = self._p_inside(r, bearing)
        return self.p_false + (1.0 - self.p_miss - self.p_false) * inside

    def sample(self, x: Any, y: Any, rng: np.random.Generator) -> np.ndarray:
        """Random codes for tags at ``x, y``: bool, shape S + plan.shape."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError('rng must be a numpy.random.Generator')
        p = self.p_found(x, y)
        return rng.random(p.shape) < p

    def log_likelihood(self, code: Any, x: Any, y: Any) -> np.ndarray:
        """log P(code | tag at x, y), shape S; always finite."""
        c = self.plan.validate_code(code)
        p = np.clip(self.p_found(x, y), PROB_CLIP, 1.0 - PROB_CLIP)
        return np.where(c, np.log(p), np.log1p(-p)).sum(axis=(-2, -1))

    def expected_code(self, x: Any, y: Any) -> np.ndarray:
        """The most likely code (P(found) > 0.5) for tags at ``x, y``."""
        return self.p_found(x, y) > 0.5

    @staticmethod
    def _xy(x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        try:
            xa = np.asarray(x, dtype=float)
            ya = np.asarray(y, dtype=float)
        except (TypeError, ValueError):
            raise ValueError('x and y must be numeric') from None
        if xa.shape != ya.shape:
            raise ValueError(f'x and y must have one shape, got {xa.shape} and {ya.shape}')
        if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
            raise ValueError('x and y must be finite')
        return xa, ya

    def _off_boresight(self, bearing: np.ndarray) -> np.ndarray:
        """|bearing - antenna angle| wrapped to [0, pi], shape bearing.shape + (1, n_angles)."""
        angles = np.asarray(self.plan.angles)
        d = bearing[..., None, None] - angles[None, :]
        return np.abs((d + math.pi) % (2.0 * math.pi) - math.pi)


class RangeTableModel(SensorModel):
    """A read range per intensity and a beam of fixed half-width around each antenna angle.

    With ``edge_width`` 0 the edges are hard (found iff ``r <= range`` and the off-boresight
    angle ``<= beam_half_width``); with ``edge_width > 0`` (m) both edges are logistic, the
    angular one over ``edge_width / ranges[-1]`` rad (the edge's arc length at the longest
    range), one width for all reads so that P(found) never grows along a ray nor falls with
    power.

    ``beam_half_width`` is one angle for every intensity, or a sequence of one per intensity
    (not shrinking with intensity: more power reads further off boresight too);
    :attr:`beam_half_widths` always holds one per intensity and :attr:`beam_half_width` the
    widest.
    """

    def __init__(self, plan: ScanPlan | None = None,
                 ranges: Sequence[float] = (1.0, 2.0, 3.0, 4.0),
                 beam_half_width: float | Sequence[float] = math.pi / 4.0, p_miss: float = 0.0,
                 p_false: float = 0.0, edge_width: float = 0.0) -> None:
        self.plan = plan if plan is not None else ScanPlan()
        if not isinstance(self.plan, ScanPlan):
            raise ValueError('plan must be a ScanPlan')
        self.ranges = _float_tuple('ranges', ranges)
        if len(self.ranges) != self.plan.n_intensities:
            raise ValueError(f'ranges needs one value per intensity '
                             f'({self.plan.n_intensities}), got {len(self.ranges)}')
        if any(r <= 0.0 for r in self.ranges):
            raise ValueError(f'ranges must be > 0 m, got {self.ranges}')
        if any(b < a for a, b in zip(self.ranges, self.ranges[1:], strict=False)):
            raise ValueError(f'ranges must not shrink with intensity, got {self.ranges}')
        self.beam_half_widths = _beam_half_widths(beam_half_width, self.plan.n_intensities)
        self.beam_half_width = max(self.beam_half_widths)
        self._p_miss = _probability('p_miss', p_miss, 0.5)
        self._p_false = _probability('p_false', p_false, 0.5)
        self.edge_width = _finite('edge_width', edge_width)
        if self.edge_width < 0.0:
            raise ValueError(f'edge_width must be >= 0 m, got {edge_width}')

    @property
    def max_range(self) -> float:
        # a logistic edge is below 1e-3 beyond ~7 widths
        return self.ranges[-1] + 6.9 * self.edge_width

    def _p_inside(self, r: np.ndarray, bearing: np.ndarray) -> np.ndarray:
        ranges = np.asarray(self.ranges)[:, None]
        off = self._off_boresight(bearing)
        rr = r[..., None, None]
        half = np.asarray(self.beam_half_widths)[:, None]
        if self.edge_width == 0.0:
            return ((rr <= ranges) & (off <= half)).astype(float)
        w = self.edge_width
        reach = self.ranges[-1]
        return _sigmoid((ranges - rr) / w) * _sigmoid(reach * (half - off) / w)

    def to_params(self) -> dict[str, object]:
        return {
            'model': 'range_table',
            'intensities_db': list(self.plan.intensities_db),
            'angles': list(self.plan.angles),
            'ranges': list(self.ranges),
            # one number when every intensity shares it (as before), else one per intensity
            'beam_half_width': (self.beam_half_width if len(set(self.beam_half_widths)) == 1
                                else list(self.beam_half_widths)),
            'p_miss': self.p_miss,
            'p_false': self.p_false,
            'edge_width': self.edge_width,
        }


def _beam_half_widths(value: Any, n: int) -> tuple[float, ...]:
    """One beam half-width (rad) per intensity from one number or a sequence of ``n``."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        widths = (_finite('beam_half_width', value),) * n
    else:
        widths = _float_tuple('beam_half_width', value)
        if len(widths) != n:
            raise ValueError(f'beam_half_width needs one value or one per intensity ({n}), '
                             f'got {len(widths)}')
    if any(not 0.0 < w <= math.pi for w in widths):
        raise ValueError(f'beam_half_width must be in (0, pi] rad, got {value!r}')
    if any(b < a for a, b in zip(widths, widths[1:], strict=False)):
        raise ValueError(f'beam_half_width must not shrink with intensity, got {widths}')
    return widths


class LinkBudgetModel(SensorModel):
    """Forward-link budget of a passive tag with a directional reader antenna.

    Margin ``m = P_tx + G(phi) + G_tag - FSPL(r) - sensitivity`` (dB), where
    ``P_tx = offset_dbm + intensity_db`` (the plan's levels are relative), ``phi`` the angle
    off the antenna's boresight, and ``G(phi) = G_peak - min(12 (phi / beamwidth)^2,
    front_to_back_db)`` (the parabolic-in-dB main lobe of 3GPP TR 36.814, -3 dB at
    ``phi = beamwidth / 2``, floored at the back lobe, so a close tag behind the antenna still
    answers at high power). ``FSPL = 20 log10(4 pi r f / c)``.
    ``P(found) = p_false + (1 - p_miss - p_false) * sigmoid(m / softness_db)``.

    With the defaults, boresight read ranges are 1.38, 1.96, 2.76 and 3.90 m at 3, 6, 9 and
    12 dB (0.56 times that 45 deg off boresight, 0.1 times behind), and a tag straight ahead
    between 0.78 and 1.10 m gives the paper's Table 1 code (found at 12, 9 and 6 dB on all
    three angles, at 3 dB only at 0 rad); 0.93 m is the middle of that band in dB.
    """

    def __init__(self, plan: ScanPlan | None = None, offset_dbm: float = 5.5,
                 antenna_gain_dbi: float = 6.0, beamwidth: float = math.radians(70.0),
                 front_to_back_db: float = 20.0, tag_gain_dbi: float = 2.0,
                 tag_sensitivity_dbm: float = -18.0, frequency_hz: float = 915e6,
                 softness_db: float = 1.0, p_miss: float = 0.0, p_false: float = 0.0) -> None:
        self.plan = plan if plan is not None else ScanPlan()
        if not isinstance(self.plan, ScanPlan):
            raise ValueError('plan must be a ScanPlan')
        self.offset_dbm = _finite('offset_dbm', offset_dbm)
        self.antenna_gain_dbi = _finite('antenna_gain_dbi', antenna_gain_dbi)
        self.beamwidth = _finite('beamwidth', beamwidth)
        if not 0.0 < self.beamwidth <= 2.0 * math.pi:
            raise ValueError(f'beamwidth must be in (0, 2 pi] rad, got {beamwidth}')
        self.front_to_back_db = _finite('front_to_back_db', front_to_back_db)
        if self.front_to_back_db < 0.0:
            raise ValueError(f'front_to_back_db must be >= 0, got {front_to_back_db}')
        self.tag_gain_dbi = _finite('tag_gain_dbi', tag_gain_dbi)
        self.tag_sensitivity_dbm = _finite('tag_sensitivity_dbm', tag_sensitivity_dbm)
        self.frequency_hz = _finite('frequency_hz', frequency_hz)
        if not 1e6 <= self.frequency_hz <= 1e11:
            raise ValueError(f'frequency_hz must be in [1 MHz, 100 GHz], got {frequency_hz}')
        self.softness_db = _finite('softness_db', softness_db)
        if self.softness_db <= 0.0:
            raise ValueError(f'softness_db must be > 0 dB, got {softness_db}')
        self._p_miss = _probability('p_miss', p_miss, 0.5)
        self._p_false = _probability('p_false', p_false, 0.5)
        for name in ('offset_dbm', 'antenna_gain_dbi', 'tag_gain_dbi', 'tag_sensitivity_dbm'):
            if abs(getattr(self, name)) > 100.0:
                raise ValueError(f'{name} must be within +-100 dB, got {getattr(self, name)}')

    def gain_dbi(self, off_boresight: Any) -> np.ndarray:
        """Reader antenna gain (dBi) at an angle off boresight (rad)."""
        phi = np.abs(np.asarray(off_boresight, dtype=float))
        return self.antenna_gain_dbi - np.minimum(12.0 * (phi / self.beamwidth) ** 2,
                                                  self.front_to_back_db)

    def fspl_db(self, r: Any) -> np.ndarray:
        """Free-space path loss (dB) at range ``r`` (m)."""
        r = np.maximum(np.asarray(r, dtype=float), 1e-3)
        return 20.0 * np.log10(4.0 * math.pi * r * self.frequency_hz / SPEED_OF_LIGHT)

    def read_range(self, intensity_db: float, off_boresight: float = 0.0) -> float:
        """Range (m) at which the margin is 0 dB: P(found) crosses one half."""
        budget = (self.offset_dbm + intensity_db + float(self.gain_dbi(off_boresight))
                  + self.tag_gain_dbi - self.tag_sensitivity_dbm)
        return SPEED_OF_LIGHT / (4.0 * math.pi * self.frequency_hz) * 10.0 ** (budget / 20.0)

    @property
    def max_range(self) -> float:
        # where the logistic drops below 1e-3 at full power on boresight
        budget_r = self.read_range(self.plan.intensities_db[-1])
        return budget_r * 10.0 ** (6.9 * self.softness_db / 20.0)

    def margin_db(self, r: np.ndarray, bearing: np.ndarray) -> np.ndarray:
        """Forward-link margin (dB), shape ``r.shape + plan.shape``."""
        ptx = self.offset_dbm + np.asarray(self.plan.intensities_db)[:, None]
        gain = self.gain_dbi(self._off_boresight(bearing))
        loss = self.fspl_db(r)[..., None, None]
        return ptx + gain + self.tag_gain_dbi - loss - self.tag_sensitivity_dbm

    def _p_inside(self, r: np.ndarray, bearing: np.ndarray) -> np.ndarray:
        return _sigmoid(self.margin_db(r, bearing) / self.softness_db)

    def to_params(self) -> dict[str, object]:
        return {
            'model': 'link_budget',
            'intensities_db': list(self.plan.intensities_db),
            'angles': list(self.plan.angles),
            'offset_dbm': self.offset_dbm,
            'antenna_gain_dbi': self.antenna_gain_dbi,
            'beamwidth': self.beamwidth,
            'front_to_back_db': self.front_to_back_db,
            'tag_gain_dbi': self.tag_gain_dbi,
            'tag_sensitivity_dbm': self.tag_sensitivity_dbm,
            'frequency_hz': self.frequency_hz,
            'softness_db': self.softness_db,
            'p_miss': self.p_miss,
            'p_false': self.p_false,
        }


_MODEL_KEYS = {
    'range_table': ('ranges', 'beam_half_width', 'p_miss', 'p_false', 'edge_width'),
    'link_budget': ('offset_dbm', 'antenna_gain_dbi', 'beamwidth', 'front_to_back_db',
                    'tag_gain_dbi', 'tag_sensitivity_dbm', 'frequency_hz', 'softness_db',
                    'p_miss', 'p_false'),
}


def model_from_params(params: Mapping[str, object]) -> SensorModel:
    """Build a sensor model from a flat dict (e.g. ROS parameters).

    Keys: ``model`` ('range_table' (default) or 'link_budget'), ``intensities_db``,
    ``angles`` (rad, base frame), and the keyword arguments of the chosen model's
    constructor. Unknown keys are refused so that a misspelt parameter is not ignored.
    """
    if not isinstance(params, Mapping):
        raise ValueError(f'params must be a mapping, got {type(params).__name__}')
    kind = params.get('model', 'range_table')
    if kind not in _MODEL_KEYS:
        raise ValueError(f'model must be one of {sorted(_MODEL_KEYS)}, got {kind!r}')
    allowed = {'model', 'intensities_db', 'angles', *_MODEL_KEYS[kind]}
    unknown = sorted(str(k) for k in params if k not in allowed)
    if unknown:
        raise ValueError(f'unknown {kind} parameter(s): {unknown}; allowed: {sorted(allowed)}')
    plan_kw = {k: params[k] for k in ('intensities_db', 'angles') if k in params}
    plan = ScanPlan(**plan_kw)  # type: ignore[arg-type]
    kwargs = {k: params[k] for k in _MODEL_KEYS[kind] if k in params}
    cls = RangeTableModel if kind == 'range_table' else LinkBudgetModel
    return cls(plan, **kwargs)  # type: ignore[arg-type]

