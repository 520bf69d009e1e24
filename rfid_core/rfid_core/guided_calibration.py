"""A calibration a user can do: one tag at a measured spot, the robot and its odometry.

The procedure (:class:`Procedure`): the tag stands ``tag_distance`` m straight ahead of the
antenna (measured with a tape); the robot drives toward it in steps, and at every station it
turns in place through ``headings`` (rad, relative to the line) and scans at each heading
(every level at every scan angle). Odometry, not a ground-truth pose, says where the tag was
at each read: the tag is at ``(tag_distance, 0)`` in the antenna's frame at the start, the
odometry frame is reset there, and the stations are a few metres of driving in a straight line
(a wheel odometry's drift over that is a few cm and a degree or two; the tests add that much).

Each read is a :class:`ReadSample`-like row (level, range, angle off the antenna's boresight,
found, RSSI). :func:`fit` fits, by maximum likelihood, what the localizer's model and the
planner's probe edges need, with the physics of a passive tag's links as the model's shape:

* per level, the read range on boresight ``R_i`` (m): where the link margin is 0;
* the antenna's -3 dB beam width ``hpbw`` (rad) of a ``cos^q`` pattern floored at the
  front-to-back ratio (what a patch's datasheet gives);
* the fade spread ``fade_db`` (the read edge's softness in dB of link margin: P(found) =
  Phi(margin / fade_db)), the path-loss exponent beyond 1 m (free space closer in), and the
  miss and false-read rates;

    margin_i(r, phi) = PL(R_i) - PL(r) + G(phi),  PL(r) = 20 log10 r (r <= 1 m),
                       10 n log10 r (beyond),     G(phi) = max(10 q log10 cos phi, -fb)

  (Rappaport's log-distance model with a 1 m reference; the pattern as
  :mod:`rfid_sim.physical_reader` writes it), and the RSSI's offset and slope by a robust
  fit on the reads found (censored at the receiver's ceiling, where it saturates):

    rssi = offset_db + I_i + 2 G(phi) - 40 log10(r) (r <= 1 m), - slope log10(r) beyond

  (``I_i`` the level's relative intensity: the backscatter follows the transmit power dB for
  dB; twice the pattern: both ways through the antenna).

Uncertainties are the inverse Hessian of the negative log-likelihood at the optimum (ranges as
their stddev in m), the RSSI's from the least-squares Jacobian.

The file (:func:`write_calibration`, :func:`load_calibration`) is one YAML mapping
``rfid_calibration:`` (see ``docs/calibration.md``); :func:`node_parameters` expands it into
the parameters of the reader, the localizer and the planner (``sensor.*`` as a range table
of the fitted ranges, ``fusion.rssi_offset_db`` against the localizer's own reverse link).
The fit needs scipy (imported by :func:`fit` only); loading and expanding a file do not.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np

from rfid_core.kinematics import Pose2D

FILE_KEY = 'rfid_calibration'
VERSION = 1
MAX_FILE_BYTES = 1 << 16  # a calibration is about a kilobyte
NEAR_FIELD_M = 0.1  # the far-field laws are held at their value closer in (physical_reader)
BREAK_M = 1.0       # free space to 1 m, the room's exponent beyond (Rappaport's reference)
# What the file may hold (a file outside these is refused: not a reader any robot carries)
RANGE_LIMITS_M = (0.02, 20.0)
HPBW_LIMITS = (math.radians(10.0), math.radians(170.0))
FADE_LIMITS_DB = (0.1, 20.0)
EXPONENT_LIMITS = (1.0, 6.0)
FRONT_TO_BACK_LIMITS_DB = (0.0, 40.0)
RSSI_OFFSET_LIMITS_DB = (-150.0, 50.0)
SLOPE_LIMITS_DB = (0.0, 100.0)
RATE_LIMIT = 0.45
# The fewest reads a fit takes, and the fewest found with an RSSI for the RSSI's fit.
MIN_READS = 200
MIN_RSSI_READS = 20
# The RSSI is fitted on reads this many fade widths inside their level's edge, and falls
# 40 dB per decade of range to 1 m (free space both ways), its fitted slope beyond.
RSSI_MARGIN = 1.5
FREE_SPACE_RSSI_SLOPE = 40.0
RSSI_SLOPE_PRIOR_DB = 5.0  # the slope's prior stddev (dB per decade) about 20 n
# A ceiling is the top RSSI reported by at least this many reads, this many times as many as
# in the dB below it (the physical readers' procedures: 60 to 280 at the top, 6 to 18 below).
CEILING_MIN_READS = 10
CEILING_PILE_UP = 3.0
# The localizer's beam half-width is the -3 dB half-width; its soft edge the fade's width in
# metres at the lowest level (one edge width for every level: RangeTableModel)
# (a logistic of scale w is close to Phi(z / s) for w = s / 1.7)
_LOGISTIC_PER_GAUSS = 1.0 / 1.7


def _check(name: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f'{name} must be a number, got {value!r}')
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f'{name} must be in [{lo:g}, {hi:g}], got {value!r}')
    return v


# --- the procedure ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Step:
    """One step of the procedure: ``move`` (turn in place by ``heading`` rad, CCW, then drive
    ``distance`` m straight ahead: a MotionCommand) or ``scan`` (one complete scan where the
    robot stands)."""

    kind: str
    heading: float = 0.0
    distance: float = 0.0
    station: float = math.nan  # a drive's: the tag's distance from the antenna it ends at
    # a move's: the heading it ends at (rad, CCW from facing the tag), so that a robot that
    # turned more or less than it was told can be turned to it (turn_to_face)
    facing: float = 0.0


def default_stations(tag_distance: float, closest: float, n: int) -> tuple[float, ...]:
    """``n`` tag distances from ``tag_distance`` down to ``closest`` (m), evenly spaced in
    log distance (the read ranges are, per level)."""
    return tuple(float(v) for v in np.geomspace(tag_distance, closest, n))


@dataclass(frozen=True)
class Procedure:
    """Where the robot scans: the tag ``tag_distance`` m straight ahead of the antenna at the
    start; ``stations``: the tag's distances from the antenna at which it scans (descending,
    the first ``tag_distance``: the robot only drives forward, toward the tag); at each it
    scans facing each of ``headings`` (rad, CCW from the line to the tag)."""

    tag_distance: float = 4.0
    stations: tuple[float, ...] = ()
    headings: tuple[float, ...] = (0.0, -0.5, 0.5, -1.2, 1.2)
    closest: float = 0.12
    n_stations: int = 16

    def __post_init__(self) -> None:
        d = _check('tag_distance', self.tag_distance, 0.2, 20.0)
        c = _check('closest', self.closest, 0.05, d)
        if not self.stations:
            if isinstance(self.n_stations, bool) or not 2 <= int(self.n_stations) <= 100:
                raise ValueError(f'n_stations must be in [2, 100], got {self.n_stations!r}')
            object.__setattr__(self, 'stations', default_stations(d, c, int(self.n_stations)))
        stations = tuple(_check(f'stations[{i}]', v, 0.05, 20.0)
                         for i, v in enumerate(self.stations))
        if abs(stations[0] - d) > 1e-9:
            raise ValueError(f'the first station must be the tag distance {d} m (where the '
                             f'robot starts), got {stations[0]}')
        if any(b >= a for a, b in zip(stations, stations[1:], strict=False)):
            raise ValueError(f'stations must be strictly descending (the robot drives toward '
                             f'the tag), got {list(stations)}')
        headings = tuple(_check(f'headings[{i}]', v, -math.pi, math.pi)
                         for i, v in enumerate(self.headings))
        if not headings:
            raise ValueError('headings must not be empty')
        object.__setattr__(self, 'stations', stations)
        object.__setattr__(self, 'headings', headings)

    def steps(self) -> list[Step]:
        """The moves and scans in order; the robot ends facing the tag at the last station."""
        out: list[Step] = []
        facing = 0.0
        for k, station in enumerate(self.stations):
            for h in self.headings:
                if abs(h - facing) > 1e-9:
                    out.append(Step('move', math.remainder(h - facing, math.tau), facing=h))
                    facing = h
                out.append(Step('scan'))
            if k + 1 < len(self.stations):
                out.append(Step('move', math.remainder(-facing, math.tau),
                                station - self.stations[k + 1], self.stations[k + 1]))
                facing = 0.0
        if abs(facing) > 1e-9:
            out.append(Step('move', math.remainder(-facing, math.tau)))
        return out

    def n_scans(self) -> int:
        return len(self.stations) * len(self.headings)


# --- the reads -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Reads:
    """Reads of the procedure: per read its level's index, the tag's range (m) from the
    antenna and angle off its boresight (rad, [0, pi]), found, RSSI (dBm, NaN: none)."""

    intensities_db: tuple[float, ...]
    level: np.ndarray
    r: np.ndarray
    phi: np.ndarray
    found: np.ndarray
    rssi: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.level)
        for name in ('r', 'phi', 'found', 'rssi'):
            if len(getattr(self, name)) != n:
                raise ValueError('level, r, phi, found and rssi must be of one length')
        if n and (np.any(np.asarray(self.level) < 0)
                  or np.any(np.asarray(self.level) >= len(self.intensities_db))):
            raise ValueError('level indices must index intensities_db')
        if not (np.all(np.isfinite(self.r)) and np.all(np.isfinite(self.phi))):
            raise ValueError('r and phi must be finite')


def antenna_geometry(pose: tuple[float, float, float], tag_xy: tuple[float, float],
                     mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
                     antenna_angle: float = 0.0) -> tuple[float, float]:
    """(range, angle off boresight) of a tag at ``tag_xy`` (odometry frame) for a robot at
    ``pose`` (x, y, yaw), the antenna at ``mount`` (x, y, yaw on the base) turned by
    ``antenna_angle`` more (a pan unit's angle; 0 for a fixed or a base-pointed antenna, whose
    robot itself has turned)."""
    x, y, yaw = pose
    mx, my, myaw = mount
    ax, ay = Pose2D(x, y, yaw).to_world(mx, my)
    dx, dy = tag_xy[0] - ax, tag_xy[1] - ay
    bearing = math.atan2(dy, dx) - (yaw + myaw + antenna_angle)
    return math.hypot(dx, dy), abs(math.remainder(bearing, math.tau))


def turn_to_face(pose: tuple[float, float, float], tag_xy: tuple[float, float],
                 facing: float, mount: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> float:
    """The turn in place (rad, CCW, within +-pi) after which the antenna's boresight is
    ``facing`` rad CCW of the line from the antenna to the tag at ``tag_xy``, for a robot at
    ``pose`` with the antenna at ``mount``. An antenna off the centre moves as the robot
    turns: a few fixed-point steps (exact in one for an antenna at the centre)."""
    x, y, yaw = pose
    mx, my, myaw = mount
    turn = 0.0
    for _ in range(8):
        heading = yaw + turn
        ax, ay = Pose2D(x, y, heading).to_world(mx, my)
        to_tag = math.atan2(tag_xy[1] - ay, tag_xy[0] - ax)
        step = math.remainder(to_tag + facing - (heading + myaw), math.tau)
        turn = math.remainder(turn + step, math.tau)
        if abs(step) < 1e-9:
            break
    return turn


def start_tag_xy(tag_distance: float, mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
                 ) -> tuple[float, float]:
    """The tag in the odometry frame reset at the start: ``tag_distance`` m along the
    antenna's boresight from the antenna."""
    mx, my, myaw = mount
    return (mx + tag_distance * math.cos(myaw), my + tag_distance * math.sin(myaw))


class ReadLog:
    """Collects reads one at a time (the node, the simulation) into :class:`Reads`."""

    def __init__(self, intensities_db: Sequence[float]) -> None:
        self.intensities_db = tuple(float(v) for v in intensities_db)
        self._rows: list[tuple[int, float, float, bool, float]] = []

    def add(self, intensity_db: float, r: float, phi: float, found: bool,
            rssi: float = math.nan) -> bool:
        """One read; False (not kept) for a level outside the plan or a non-finite value."""
        level = next((i for i, v in enumerate(self.intensities_db)
                      if abs(v - intensity_db) < 1e-3), None)
        if level is None or not (math.isfinite(r) and math.isfinite(phi)):
            return False
        value = float(rssi) if (found and math.isfinite(rssi)) else math.nan
        self._rows.append((level, float(r), abs(float(phi)), bool(found), value))
        return True

    def __len__(self) -> int:
        return len(self._rows)

    def reads(self) -> Reads:
        rows = np.array(self._rows, dtype=float).reshape(-1, 5)
        return Reads(self.intensities_db, rows[:, 0].astype(int), rows[:, 1], rows[:, 2],
                     rows[:, 3].astype(bool), rows[:, 4])


# --- the model -------------------------------------------------------------------------------

def pattern_db(phi: Any, hpbw: float, front_to_back_db: float) -> np.ndarray:
    """The antenna's gain relative to boresight (dB, <= 0): ``cos^q`` with -3 dB at
    +-hpbw/2, floored at -front_to_back_db (and that floor behind the antenna)."""
    p = np.abs(np.asarray(phi, dtype=float))
    q = math.log(0.5) / math.log(math.cos(0.5 * hpbw))
    c = np.cos(np.minimum(p, 0.5 * math.pi))
    with np.errstate(divide='ignore'):
        g = np.where(p < 0.5 * math.pi, 10.0 * q * np.log10(np.maximum(c, 1e-300)), -np.inf)
    return np.maximum(g, -front_to_back_db)


def path_loss_db(r: Any, exponent: float) -> np.ndarray:
    """Relative one-way path loss (dB, 0 at 1 m): free space to 1 m, ``exponent`` beyond;
    held inside the near field."""
    rr = np.maximum(np.asarray(r, dtype=float), NEAR_FIELD_M) / BREAK_M
    return np.where(rr <= 1.0, 20.0 * np.log10(rr), 10.0 * exponent * np.log10(rr))


def _phi_cdf(z: np.ndarray) -> np.ndarray:
    from scipy.special import ndtr
    return ndtr(z)


@dataclass(frozen=True)
class GuidedFit:
    """What the procedure fitted, each with its stddev (NaN: not estimated)."""

    intensities_db: tuple[float, ...]
    ranges_m: tuple[float, ...]
    ranges_stddev_m: tuple[float, ...]
    hpbw: float
    hpbw_stddev: float
    fade_db: float
    fade_stddev_db: float
    exponent: float
    exponent_stddev: float
    front_to_back_db: float
    p_miss: float
    p_false: float
    rssi_offset_db: float = math.nan
    rssi_offset_stddev_db: float = math.nan
    rssi_slope_db_per_decade: float = math.nan
    rssi_slope_stddev_db: float = math.nan
    rssi_residual_db: float = math.nan
    # The module's RSSI ceiling (dBm): the top value it reported, where reads piled up
    # (a saturated receiver); NaN: none seen.
    rssi_ceiling_dbm: float = math.nan
    n_reads: int = 0
    n_rssi_reads: int = 0
    angles: tuple[float, ...] = ()
    procedure: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.intensities_db)
        if n < 1 or len(self.ranges_m) != n or len(self.ranges_stddev_m) != n:
            raise ValueError('one range and one range stddev per intensity')
        for i, v in enumerate(self.intensities_db):
            _check(f'intensities_db[{i}]', v, -60.0, 60.0)
        if any(b <= a for a, b in zip(self.intensities_db, self.intensities_db[1:],
                                      strict=False)):
            raise ValueError('intensities_db must be strictly ascending')
        ranges = [_check(f'ranges_m[{i}]', v, *RANGE_LIMITS_M)
                  for i, v in enumerate(self.ranges_m)]
        if any(b <= a for a, b in zip(ranges, ranges[1:], strict=False)):
            raise ValueError(f"ranges_m must grow with intensity (the planner's probe edges "
                             f'are one per level), got {ranges}')
        for i, v in enumerate(self.ranges_stddev_m):
            _check(f'ranges_stddev_m[{i}]', v, 0.0, 20.0)
        _check('hpbw', self.hpbw, *HPBW_LIMITS)
        _check('fade_db', self.fade_db, *FADE_LIMITS_DB)
        _check('exponent', self.exponent, *EXPONENT_LIMITS)
        _check('front_to_back_db', self.front_to_back_db, *FRONT_TO_BACK_LIMITS_DB)
        _check('p_miss', self.p_miss, 0.0, RATE_LIMIT)
        _check('p_false', self.p_false, 0.0, RATE_LIMIT)
        for name, lo, hi in (('hpbw_stddev', 0.0, math.pi), ('fade_stddev_db', 0.0, 20.0),
                             ('exponent_stddev', 0.0, 10.0)):
            v = getattr(self, name)
            if not (isinstance(v, float) and math.isnan(v)):
                _check(name, v, lo, hi)
        if not math.isnan(self.rssi_offset_db):
            _check('rssi_offset_db', self.rssi_offset_db, *RSSI_OFFSET_LIMITS_DB)
            _check('rssi_slope_db_per_decade', self.rssi_slope_db_per_decade,
                   *SLOPE_LIMITS_DB)
        if not math.isnan(self.rssi_ceiling_dbm):
            _check('rssi_ceiling_dbm', self.rssi_ceiling_dbm, -128.0, 127.0)
        for i, a in enumerate(self.angles):
            _check(f'angles[{i}]', a, -math.pi, math.pi)

    def p_found(self, level: np.ndarray, r: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """P(found) of reads under the fit."""
        ranges = np.asarray(self.ranges_m)[np.asarray(level, dtype=int)]
        margin = (path_loss_db(ranges, self.exponent) - path_loss_db(r, self.exponent)
                  + pattern_db(phi, self.hpbw, self.front_to_back_db))
        return self.p_false + (1.0 - self.p_miss - self.p_false) * _phi_cdf(
            margin / self.fade_db)

    def rssi_dbm(self, level: Any, r: Any, phi: Any) -> np.ndarray:
        """The fitted RSSI (dBm, before fading) of reads at ``level``, ``r``, ``phi``."""
        i = np.asarray(self.intensities_db)[np.asarray(level, dtype=int)]
        lr = np.log10(np.maximum(np.asarray(r, dtype=float), NEAR_FIELD_M))
        return (self.rssi_offset_db + i + 2.0 * pattern_db(phi, self.hpbw,
                                                            self.front_to_back_db)
                - FREE_SPACE_RSSI_SLOPE * np.minimum(lr, 0.0)
                - self.rssi_slope_db_per_decade * np.maximum(lr, 0.0))


# --- the fit ---------------------------------------------------------------------------------

def _initial_ranges(reads: Reads) -> np.ndarray:
    n = len(reads.intensities_db)
    out = np.empty(n)
    ahead = reads.phi < 0.35
    for i in range(n):
        sel = ahead & (reads.level == i)
        hit = reads.r[sel & reads.found]
        out[i] = float(np.quantile(hit, 0.9)) if hit.size >= 3 else np.nan
    if np.all(np.isnan(out)):
        out[:] = 1.0
    # a level never heard ahead: half its neighbour's, and never shrinking with power
    for i in range(n):
        if np.isnan(out[i]):
            out[i] = 0.5 * np.nanmin(out) if i == 0 else out[i - 1]
    return np.clip(np.maximum.accumulate(out), *RANGE_LIMITS_M)


def rssi_ceiling(rssi: np.ndarray) -> float:
    """The RSSI ceiling of a module (dBm), NaN when its reports show none: the top value
    reported, where at least ``CEILING_MIN_READS`` piled up, ``CEILING_PILE_UP`` times as
    many as in the dB below it. A receiver that saturates reports its ceiling for every
    read nearer than where it saturates (10 to 35 % of a procedure's reads on the physical
    readers); the tail of an unsaturated one thins out toward its top."""
    v = np.asarray(rssi, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < CEILING_MIN_READS:
        return math.nan
    top = float(np.max(v))
    at_top = int(np.sum(v >= top - 0.5))
    below = int(np.sum((v < top - 0.5) & (v >= top - 1.5)))
    if at_top >= CEILING_MIN_READS and at_top >= CEILING_PILE_UP * below:
        return top
    return math.nan


def _unpack(v: np.ndarray, n: int) -> dict[str, Any]:
    return {'ranges': np.exp(v[:n]), 'hpbw': math.exp(v[n]), 'fade': math.exp(v[n + 1]),
            'exponent': float(v[n + 2]), 'fb': float(v[n + 3]),
            'p_miss': 1.0 / (1.0 + math.exp(-v[n + 4])),
            'p_false': 1.0 / (1.0 + math.exp(-v[n + 5]))}


def _nll(v: np.ndarray, reads: Reads) -> float:
    from scipy.special import log_ndtr
    n = len(reads.intensities_db)
    p = _unpack(v, n)
    ranges = p['ranges'][reads.level]
    margin = (path_loss_db(ranges, p['exponent']) - path_loss_db(reads.r, p['exponent'])
              + pattern_db(reads.phi, p['hpbw'], p['fb']))
    z = margin / p['fade']
    log_in, log_out = log_ndtr(z), log_ndtr(-z)
    pm, pf = p['p_miss'], p['p_false']
    # P = pf + (1 - pm - pf) Phi(z), 1 - P = pm + (1 - pm - pf) Phi(-z): in logs, for tails
    keep = 1.0 - pm - pf
    lp = np.logaddexp(math.log(pf), math.log(keep) + log_in)
    lq = np.logaddexp(math.log(pm), math.log(keep) + log_out)
    return -float(np.sum(np.where(reads.found, lp, lq)))


_BOUNDS_FIXED = [(math.log(HPBW_LIMITS[0]), math.log(HPBW_LIMITS[1])),
                 (math.log(0.3), math.log(FADE_LIMITS_DB[1])),
                 (1.6, 4.0), (3.0, 30.0), (-9.0, -0.2), (-9.0, -0.2)]


def _hessian(f, x: np.ndarray, step: np.ndarray) -> np.ndarray:
    n = len(x)
    h = np.zeros((n, n))
    f0 = f(x)
    for a in range(n):
        for b in range(a, n):
            ea = np.zeros(n)
            eb = np.zeros(n)
            ea[a] = step[a]
            eb[b] = step[b]
            if a == b:
                val = (f(x + ea) - 2.0 * f0 + f(x - ea)) / step[a] ** 2
            else:
                val = (f(x + ea + eb) - f(x + ea - eb) - f(x - ea + eb)
                       + f(x - ea - eb)) / (4.0 * step[a] * step[b])
            h[a, b] = h[b, a] = val
    return h


def _covariance(h: np.ndarray) -> np.ndarray:
    try:
        w, u = np.linalg.eigh(h)
    except np.linalg.LinAlgError:
        return np.full(h.shape, np.nan)
    # a flat direction (a bound, a level never heard) gets a large, finite variance
    w = np.maximum(w, 1e-6)
    return (u / w) @ u.T


def fit(reads: Reads, angles: Sequence[float] = (), procedure: Mapping[str, Any] | None = None
        ) -> GuidedFit:
    """Fit the read model and the RSSI to the procedure's reads; ValueError with the reason
    when the reads cannot pin it (see :func:`identification_problem`)."""
    from scipy.optimize import minimize
    problem = identification_problem(reads)
    if problem:
        raise ValueError(problem)
    n = len(reads.intensities_db)
    r0 = _initial_ranges(reads)
    x0 = np.concatenate([np.log(r0), [math.log(math.radians(75.0)), math.log(3.0), 2.3,
                                      15.0, math.log(0.02 / 0.98), math.log(0.005 / 0.995)]])
    bounds = [(math.log(RANGE_LIMITS_M[0]), math.log(RANGE_LIMITS_M[1]))] * n + _BOUNDS_FIXED
    x0 = np.clip(x0, [b[0] for b in bounds], [b[1] for b in bounds])
    res = minimize(_nll, x0, args=(reads,), method='L-BFGS-B', bounds=bounds,
                   options={'maxiter': 2000})
    x = res.x
    cov = _covariance(_hessian(lambda v: _nll(v, reads), x, np.full(len(x), 1e-3)))
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    p = _unpack(x, n)
    # the ranges must grow with power (a fit through a noisy level may invert two; the
    # planner takes one probe edge per level): at least 1 % from one level to the next
    ranges = p['ranges'].copy()
    for i in range(1, n):
        ranges[i] = max(ranges[i], 1.01 * ranges[i - 1])
    out: dict[str, Any] = dict(
        intensities_db=tuple(reads.intensities_db),
        ranges_m=tuple(float(v) for v in ranges),
        ranges_stddev_m=tuple(float(min(ranges[i] * sd[i], 20.0)) for i in range(n)),
        hpbw=float(p['hpbw']), hpbw_stddev=float(min(p['hpbw'] * sd[n], math.pi)),
        fade_db=float(p['fade']), fade_stddev_db=float(min(p['fade'] * sd[n + 1], 20.0)),
        exponent=float(p['exponent']), exponent_stddev=float(min(sd[n + 2], 10.0)),
        front_to_back_db=float(p['fb']), p_miss=float(p['p_miss']),
        p_false=float(p['p_false']), n_reads=int(len(reads.r)),
        angles=tuple(float(a) for a in angles), procedure=dict(procedure or {}))
    # RSSI: the reads found well inside their level's range (near the edge only the reads
    # that faded up are heard, which would bias it), not saturated (a value the module
    # reports often at its top is its ceiling, not the link), robust to reflections
    rssi = reads.rssi
    ok = reads.found & np.isfinite(rssi)
    margin = (path_loss_db(ranges[reads.level], p['exponent'])
              - path_loss_db(reads.r, p['exponent'])
              + pattern_db(reads.phi, p['hpbw'], p['fb']))
    ok &= margin > RSSI_MARGIN * p['fade']
    ceiling = rssi_ceiling(rssi[reads.found & np.isfinite(rssi)])
    censored = np.zeros_like(ok)
    if math.isfinite(ceiling):
        out['rssi_ceiling_dbm'] = ceiling
        # a report at the ceiling says the link was at least there (whole dBm), not where
        censored = ok & (rssi >= ceiling - 0.5)
        ok &= ~censored
    if int(ok.sum()) >= MIN_RSSI_READS:
        out.update(_rssi_fit(reads, ok, censored, ceiling - 0.5, p))
    result = GuidedFit(**out)
    problem = coverage_problem(result, reads)
    if problem:
        raise ValueError(problem)
    return result


def _rssi_fit(reads: Reads, ok: np.ndarray, censored: np.ndarray, floor_dbm: float,
              p: Mapping[str, Any]) -> dict[str, Any]:
    """The RSSI's offset and slope (dB at 1 m at the 0 dB level; dB per decade beyond 1 m)
    from the reads ``ok`` (reported) and ``censored`` (at the receiver's ceiling: their link
    at least ``floor_dbm``), with their stddevs and the residual scale.

    A robust least-squares fit of the reported reads first; where reads sit at the ceiling,
    then a censored (Tobit) maximum likelihood from there: a fit of the reported reads alone
    leaves out the reads that faded up near the antenna and keeps the ones that faded down,
    and lands several dB low (7 dB on a cluttered room's reader).
    """
    from scipy.optimize import least_squares, minimize
    from scipy.special import log_ndtr

    rssi = reads.rssi
    gain = np.asarray(reads.intensities_db)[reads.level] + 2.0 * pattern_db(
        reads.phi, p['hpbw'], p['fb'])
    near_all = np.minimum(np.log10(np.maximum(reads.r, NEAR_FIELD_M)), 0.0)
    far_all = np.maximum(np.log10(np.maximum(reads.r, 1e-9)), 0.0)
    y, near, far = rssi[ok] - gain[ok], near_all[ok], far_all[ok]
    # beyond 1 m the slope is pinned by few reads: a prior of both links at the fitted
    # forward exponent (20 n dB per decade) keeps it where the reads do not say otherwise
    prior = 20.0 * p['exponent']

    def model(c: np.ndarray, near: np.ndarray, far: np.ndarray) -> np.ndarray:
        return c[0] - FREE_SPACE_RSSI_SLOPE * near - c[1] * far

    def resid(c: np.ndarray) -> np.ndarray:
        return model(c, near, far) - y

    def resid_prior(c: np.ndarray) -> np.ndarray:
        return np.append(resid(c), (c[1] - prior) / RSSI_SLOPE_PRIOR_DB * 3.0)

    bounds = ([RSSI_OFFSET_LIMITS_DB[0], SLOPE_LIMITS_DB[0]],
              [RSSI_OFFSET_LIMITS_DB[1], SLOPE_LIMITS_DB[1]])
    ls = least_squares(resid_prior, [float(np.median(y)), prior], loss='soft_l1',
                       f_scale=3.0, bounds=bounds)
    e = resid(ls.x)
    scale = float(1.4826 * np.median(np.abs(e - np.median(e))))
    c_cov = _covariance(ls.jac.T @ ls.jac) * max(scale, 0.5) ** 2
    c, n_censored = ls.x, int(censored.sum())
    if n_censored:
        yc = floor_dbm - gain[censored]
        near_c, far_c = near_all[censored], far_all[censored]
        k = 3.0  # the soft-l1 knee, in residual stddevs (reflections are the tail)

        def nll(v: np.ndarray) -> float:
            sigma = math.exp(v[2])
            z = resid(v) / sigma
            zc = (model(v, near_c, far_c) - yc) / sigma
            reported = np.sum(k * k * (np.sqrt(1.0 + (z / k) ** 2) - 1.0)) + len(z) * v[2]
            return float(reported - np.sum(log_ndtr(zc))
                         + 0.5 * ((v[1] - prior) / RSSI_SLOPE_PRIOR_DB) ** 2)

        x0 = np.array([c[0], c[1], math.log(max(scale, 0.5))])
        res = minimize(nll, x0, method='L-BFGS-B',
                       bounds=list(zip(bounds[0], bounds[1], strict=True))
                       + [(math.log(0.3), math.log(30.0))])
        if res.success or res.fun <= nll(x0):
            c, scale = res.x[:2], math.exp(res.x[2])
            c_cov = _covariance(_hessian(nll, res.x, np.array([1e-2, 1e-2, 1e-3])))[:2, :2]
    return dict(rssi_offset_db=float(c[0]),
                rssi_offset_stddev_db=float(math.sqrt(max(c_cov[0, 0], 0.0))),
                rssi_slope_db_per_decade=float(c[1]),
                rssi_slope_stddev_db=float(math.sqrt(max(c_cov[1, 1], 0.0))),
                rssi_residual_db=float(scale), n_rssi_reads=int(ok.sum()) + n_censored)


def identification_problem(reads: Reads) -> str | None:
    """Why the reads cannot pin the model, or None."""
    if len(reads.r) < MIN_READS:
        return f'{len(reads.r)} reads: a calibration needs at least {MIN_READS}'
    if not reads.found.any():
        return 'the tag was never read: is it in front of the antenna, and the EPC right?'
    if reads.found.all():
        return 'the tag was read at every read: the stations never left its read range'
    if not (reads.phi > 0.6).any() or not (~reads.found & (reads.phi > 0.6)).any():
        return ('no read far enough off the boresight (beyond 35 deg) to fit the beam: turn '
                'through wider headings')
    return None


def coverage_problem(result: GuidedFit, reads: Reads) -> str | None:
    """Why a fitted range is not pinned by the stations (beyond the furthest, below the
    closest), or None."""
    far, near = float(np.max(reads.r)), float(np.min(reads.r))
    for i, r in enumerate(result.ranges_m):
        level = result.intensities_db[i]
        if r > far:
            return (f'level {level:g} dB reads to {r:.2f} m, beyond the furthest station '
                    f'({far:.2f} m): put the tag further away')
        if r < near and i == 0:
            return (f'level {level:g} dB reads to {r:.2f} m, inside the closest station '
                    f'({near:.2f} m): end the stations closer to the tag')
    return None


# --- the file --------------------------------------------------------------------------------

def to_document(result: GuidedFit) -> dict[str, Any]:
    """The file's YAML document."""
    def rnd(v: float, k: int = 4) -> float | None:
        return None if math.isnan(v) else round(float(v), k)

    doc: dict[str, Any] = {
        'version': VERSION,
        'intensities_db': [float(v) for v in result.intensities_db],
        'angles': [float(v) for v in result.angles],
        'ranges_m': [rnd(v) for v in result.ranges_m],
        'ranges_stddev_m': [rnd(v) for v in result.ranges_stddev_m],
        'beam': {'hpbw_rad': rnd(result.hpbw), 'hpbw_stddev_rad': rnd(result.hpbw_stddev),
                 'front_to_back_db': rnd(result.front_to_back_db, 2)},
        'edge': {'fade_db': rnd(result.fade_db, 3),
                 'fade_stddev_db': rnd(result.fade_stddev_db, 3),
                 'exponent': rnd(result.exponent),
                 'exponent_stddev': rnd(result.exponent_stddev),
                 'p_miss': rnd(result.p_miss, 5), 'p_false': rnd(result.p_false, 5)},
        'rssi': None if math.isnan(result.rssi_offset_db) else {
            'offset_db': rnd(result.rssi_offset_db, 3),
            'offset_stddev_db': rnd(result.rssi_offset_stddev_db, 3),
            'slope_db_per_decade': rnd(result.rssi_slope_db_per_decade, 3),
            'slope_stddev_db': rnd(result.rssi_slope_stddev_db, 3),
            'residual_db': rnd(result.rssi_residual_db, 3), 'n_reads': result.n_rssi_reads},
        # Beside the RSSI fit, not in it: a ceiling can be found where too few reads were
        # left below it to fit the offset and slope.
        'rssi_ceiling_dbm': rnd(result.rssi_ceiling_dbm, 1),
        'n_reads': result.n_reads,
        'procedure': dict(result.procedure),
    }
    return {FILE_KEY: doc}


def write_calibration(path: str | Path, result: GuidedFit) -> None:
    """Write the calibration file (refused with ValueError if it would not load back)."""
    import yaml
    text = yaml.safe_dump(to_document(result), sort_keys=False)
    from_document(yaml.safe_load(text), str(path))
    Path(path).write_text(text)


def _get(doc: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in doc:
        raise ValueError(f'{where}: missing {key}')
    return doc[key]


def _numbers(value: Any, name: str, n: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or (n is not None and len(value) != n):
        want = f'a list of {n} numbers' if n is not None else 'a list of numbers'
        raise ValueError(f'{name} must be {want}, got {value!r}'[:200])
    return tuple(_check(f'{name}[{i}]', v, -1e9, 1e9) for i, v in enumerate(value))


def from_document(doc: Any, where: str = 'calibration') -> GuidedFit:
    """A :class:`GuidedFit` from the file's document; ValueError naming what is wrong."""
    if not isinstance(doc, dict) or set(doc) != {FILE_KEY} or not isinstance(doc[FILE_KEY],
                                                                            dict):
        raise ValueError(f'{where}: expected one mapping {FILE_KEY}: (a guided calibration)')
    d = doc[FILE_KEY]
    version = _get(d, 'version', where)
    if version != VERSION:
        raise ValueError(f'{where}: version must be {VERSION}, got {version!r}')
    try:
        intensities = _numbers(_get(d, 'intensities_db', where), 'intensities_db')
        n = len(intensities)
        angles = _numbers(d.get('angles', []) or [], 'angles')
        ranges = _numbers(_get(d, 'ranges_m', where), 'ranges_m', n)
        ranges_sd = _numbers(_get(d, 'ranges_stddev_m', where), 'ranges_stddev_m', n)
        beam, edge = _get(d, 'beam', where), _get(d, 'edge', where)
        if not isinstance(beam, dict) or not isinstance(edge, dict):
            raise ValueError('beam and edge must be mappings')

        def num(m: Mapping[str, Any], k: str, default: float | None = None) -> float:
            if k not in m or m[k] is None:
                if default is None:
                    raise ValueError(f'missing {k}')
                return default
            return _check(k, m[k], -1e9, 1e9)

        kw: dict[str, Any] = dict(
            hpbw=num(beam, 'hpbw_rad'), hpbw_stddev=num(beam, 'hpbw_stddev_rad', math.nan),
            front_to_back_db=num(beam, 'front_to_back_db', 20.0),
            fade_db=num(edge, 'fade_db'), fade_stddev_db=num(edge, 'fade_stddev_db', math.nan),
            exponent=num(edge, 'exponent', 2.0),
            exponent_stddev=num(edge, 'exponent_stddev', math.nan),
            p_miss=num(edge, 'p_miss', 0.0), p_false=num(edge, 'p_false', 0.0))
        rssi = d.get('rssi')
        if rssi is not None:
            if not isinstance(rssi, dict):
                raise ValueError('rssi must be a mapping (or absent)')
            kw.update(rssi_offset_db=num(rssi, 'offset_db'),
                      rssi_offset_stddev_db=num(rssi, 'offset_stddev_db', math.nan),
                      rssi_slope_db_per_decade=num(rssi, 'slope_db_per_decade'),
                      rssi_slope_stddev_db=num(rssi, 'slope_stddev_db', math.nan),
                      rssi_residual_db=num(rssi, 'residual_db', math.nan),
                      n_rssi_reads=int(num(rssi, 'n_reads', 0.0)))
            # files of the same version written before the ceiling moved beside the block
            kw['rssi_ceiling_dbm'] = num(rssi, 'ceiling_dbm', math.nan)
        if d.get('rssi_ceiling_dbm') is not None:
            kw['rssi_ceiling_dbm'] = num(d, 'rssi_ceiling_dbm')
        procedure = d.get('procedure') or {}
        if not isinstance(procedure, dict):
            raise ValueError('procedure must be a mapping')
        return GuidedFit(intensities, ranges, ranges_sd, angles=angles,
                         n_reads=int(num(d, 'n_reads', 0.0)), procedure=procedure, **kw)
    except (TypeError, ValueError) as err:
        raise ValueError(f'{where}: {err}') from None


def load_calibration(path: str | Path) -> GuidedFit:
    """Read a calibration file; ValueError (one line, the reason) for a file that is not one:
    unreadable, too large, not YAML, with aliases, malformed or out of range."""
    import yaml
    p = Path(path)
    try:
        if p.stat().st_size > MAX_FILE_BYTES:
            raise ValueError(f'{path}: larger than {MAX_FILE_BYTES} bytes: not a calibration')
        text = p.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f'{path}: cannot read: {err}') from None
    if '\0' in text:
        raise ValueError(f'{path}: a NUL byte: not a text file')
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise ValueError(f'{path}: YAML aliases are not allowed in a calibration')
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f'{path}: not valid YAML: {str(err).splitlines()[0]}') from None
    return from_document(doc, str(path))


# --- what each node takes ----------------------------------------------------------------------

# The parameters the calibration sets, per node of the robot file (a node section that sets
# one of them too is refused by the bringup: one source for each value).
READER, LOCALIZER, PLANNER = 'rfid_reader', 'rfid_localizer', 'rfid_planner'


def range_table_params(result: GuidedFit) -> dict[str, object]:
    """The ``sensor.*`` of a range table with the fitted ranges: the -3 dB half-width as the
    beam, the fade's width in metres at the lowest level as the soft edge (the range table
    has one edge width for every level; the approach's last windows rest on the lowest
    levels, and a width taken higher up would be wider than their ranges)."""
    ranges = np.asarray(result.ranges_m)
    # dr/dmargin at range r: r ln10 / (10 n) (free space, 20, inside 1 m)
    n_local = np.where(ranges <= BREAK_M, 2.0, result.exponent)
    widths = ranges * math.log(10.0) / (10.0 * n_local) * result.fade_db * _LOGISTIC_PER_GAUSS
    params: dict[str, object] = {
        'sensor.reader': '',
        'sensor.model': 'range_table',
        'sensor.levels': 0,
        'sensor.intensities_db': [float(v) for v in result.intensities_db],
        'sensor.ranges': [round(float(v), 4) for v in ranges],
        'sensor.beam_half_width': round(min(0.5 * result.hpbw, math.pi), 4),
        'sensor.edge_width': round(float(np.min(widths)), 4),
    }
    if result.angles:
        params['sensor.angles'] = [float(a) for a in result.angles]
    return params


def belief_rssi_offset(result: GuidedFit, params: Mapping[str, object]) -> float:
    """The module's RSSI offset against the localizer's reverse link for the range table
    ``params`` (``fusion.rssi_offset_db``): the median, over boresight points inside each
    level's fitted range, of the fitted RSSI less the belief's prediction; NaN without an
    RSSI fit."""
    if math.isnan(result.rssi_offset_db):
        return math.nan
    from rfid_core.equivalent_models import rssi_model_for
    from rfid_core.sensor_model import model_from_params
    model = model_from_params({k.removeprefix('sensor.'): v for k, v in params.items()
                               if k not in ('sensor.reader', 'sensor.levels')})
    belief = rssi_model_for(model)
    plan = model.plan
    j = int(np.argmin(np.abs(np.asarray(plan.angles))))
    diffs = []
    for i, top in enumerate(result.ranges_m):
        r = np.geomspace(max(0.15, 0.3 * top), top, 8)
        x, y = r * math.cos(plan.angles[j]), r * math.sin(plan.angles[j])
        predicted = belief.predicted_dbm(x, y)[:, i, j]
        diffs.extend(result.rssi_dbm(np.full(r.shape, i), r, np.zeros(r.shape)) - predicted)
    return float(np.median(diffs))


def node_parameters(result: GuidedFit) -> dict[str, dict[str, object]]:
    """The calibration as each node's parameters: the reader and the planner the range table
    (the planner's probe edges are its ranges straight ahead), the localizer the same belief
    and the module's RSSI offset against it, with its stddev as the learnt offset's prior, and
    its RSSI ceiling: reports there say "saturated", not how far, and are left out."""
    sensor = range_table_params(result)
    localizer = dict(sensor)
    offset = belief_rssi_offset(result, sensor)
    if not math.isnan(offset):
        localizer['fusion.rssi_offset_db'] = round(float(np.clip(offset, -50.0, 50.0)), 3)
        sd = result.rssi_offset_stddev_db
        localizer['fusion.rssi_offset_sigma_db'] = round(
            float(np.clip(max(sd if math.isfinite(sd) else 0.0, 1.0), 0.0, 50.0)), 3)
    if math.isfinite(result.rssi_ceiling_dbm):
        # the ceiling is a whole dBm: every report at it is at or above half a dB below
        localizer['fusion.rssi_ceiling_dbm'] = round(result.rssi_ceiling_dbm - 0.5, 1)
    return {READER: dict(sensor), LOCALIZER: localizer, PLANNER: dict(sensor)}


# --- the procedure in simulation ------------------------------------------------------------

@dataclass(frozen=True)
class Odometry:
    """A wheel odometry's errors over the procedure: position drift ``drift`` per metre
    driven (a share, Gaussian, along and across), heading drift ``yaw_per_m`` rad per metre
    and ``yaw_per_turn`` rad per turn in place (Gaussian stddevs)."""

    drift: float = 0.01
    yaw_per_m: float = math.radians(0.5)
    yaw_per_turn: float = math.radians(0.5)


def simulate(procedure: Procedure, reader: Any, rng: np.random.Generator,
             odometry: Odometry | None = None) -> Reads:
    """The procedure's reads from a physical reader (:class:`rfid_sim.physical_reader.
    PhysicalReader`, one complete scan per station and heading, its plan's angles by base
    pointing), with the geometry as ``odometry`` reports it (None: exact)."""
    odo = odometry if odometry is not None else Odometry(0.0, 0.0, 0.0)
    plan = reader.plan
    log = ReadLog(plan.intensities_db)
    along = across = yaw_err = 0.0
    driven = 0.0
    prev = procedure.tag_distance
    for d in procedure.stations:
        step = prev - d
        prev = d
        if step > 0:
            driven += step
            along += odo.drift * step * rng.standard_normal()
            across += odo.drift * step * rng.standard_normal()
            yaw_err += odo.yaw_per_m * step * rng.standard_normal()
        for h in procedure.headings:
            yaw_err += odo.yaw_per_turn * rng.standard_normal()
            # the truth: the tag d ahead of the antenna along the line, the antenna facing h
            x, y = d * math.cos(-h), d * math.sin(-h)
            found, rssi = reader.sample_with_rssi(np.array([x]), np.array([y]), rng)
            # what odometry says: the robot off the line by its drift, its heading by its own
            r_o = math.hypot(d + along, across)
            b_o = math.atan2(-across, d + along) - h - yaw_err
            for i in range(plan.n_intensities):
                for j, a in enumerate(plan.angles):
                    log.add(plan.intensities_db[i], r_o,
                            abs(math.remainder(b_o - a, math.tau)), bool(found[0, i, j]),
                            float(rssi[0, i, j]))
    return log.reads()
