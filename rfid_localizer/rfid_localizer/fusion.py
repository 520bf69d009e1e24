"""Recursive Bayes over the static tag's position in the odom frame (a histogram filter).

The belief lives on a square grid of the odom frame that follows the robot in whole cells
(shifting the array is exact, no resampling), sized to hold a disc of ``radius`` about it.
Each scan:

1. *predict*: the tag does not move, but odometry drifts, so the belief is blurred with a
   Gaussian whose stddev grows with the distance driven and the angle turned since the last
   scan, and a small share ``floor`` of a fresh prior is mixed in so that no hypothesis is
   ever wiped out for good;
2. *check*: if the scan is far less likely under the predicted belief than under a fresh
   prior (``reset_log_ratio`` nats), the belief is wrong (odometry jump, tag moved, a
   wrong early scan) and is replaced by the fresh prior;
3. *update*: multiply by the scan's likelihood under the sensor model, misses and false
   reads included (the model's probabilities are clipped away from 0 and 1).

The fresh prior is uniform over the disc of ``radius`` about the robot: where a tag that
can be read at all must be. No belief is started by an all-false scan: it only says the tag
is not near, which is no target to approach.

:class:`ScaleBelief` carries the reader's range scale jointly with the position (the real
reader's read ranges are the model's times an unknown s); RSSI, where reads carry it, is an
extra likelihood term (:class:`RssiTerm`) in either belief when ``use_rssi`` is set.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np
from scipy.ndimage import (
    gaussian_filter,
    maximum_filter,
    minimum_filter,
    uniform_filter,
)

from rfid_core.equivalent_models import rssi_model_for
from rfid_core.kinematics import Pose2D
from rfid_core.rssi import RssiModel
from rfid_core.sensor_model import PROB_CLIP, SensorModel
from rfid_core.settings import setting, validate
from rfid_core.units import wrap_angle


@dataclass(frozen=True)
class FusionConfig:
    """Tuning of :class:`TagBelief`; lengths in m, angles in rad. The localizer node's
    ``fusion.*`` parameters are these fields (``rfid_ros.settings_params``), but for
    ``cell_size`` and ``radius``, which the node takes as 0 for "auto"."""

    cell_size: float | None = None  # default: radius / 90, at least 0.05 m
    radius: float | None = None  # default: the model's max_range * 1.1
    drift_per_m: float = setting(
        0.05, 'fused: odometry position drift stddev per metre driven.', 0.0, 10.0)
    drift_per_rad: float = setting(
        0.05, 'fused: bearing drift stddev (rad) per rad turned, times the range.', 0.0, 10.0)
    floor: float = setting(
        1e-4, 'fused: smallest probability of a belief cell relative to uniform.', 1e-9, 0.49)
    reset_log_ratio: float = setting(
        6.9, 'fused: a scan this much (nats) better explained by a fresh prior than by the '
        'prediction resets the belief (e^6.9 ~ 1000).', 1e-3, 1e12)
    # The reader's range scale, learnt jointly with the position (ScaleBelief) when asked.
    learn_scale: bool = setting(
        False, "fused: learn the reader's range scale jointly with the position (as "
        'adaptive).')
    scale_min: float = setting(
        0.6, 'fused/adaptive: smallest range scale of the belief (read ranges times it).',
        0.05, 1.0)
    scale_max: float = setting(1.6, 'fused/adaptive: largest range scale of the belief.',
                               1.0, 20.0)
    n_scales: int = setting(
        17, 'fused/adaptive: range scales of the belief, log-spaced from scale_min to '
        'scale_max (the update costs about this many times a position-only one).', 1, 64)
    scale_sigma: float = setting(
        0.2, 'fused/adaptive: prior stddev of ln(range scale) about 0 (log-normal about 1).',
        0.01, 5.0)
    # RSSI as an extra likelihood term where reads carry it (NaN: not known).
    use_rssi: bool = setting(
        True, "fused/adaptive: use the reads' RSSI as an extra likelihood term (NaN "
        'ignored).')
    rssi_noise_db: float = setting(
        2.0, "fused/adaptive: the reader's RSSI noise stddev (dB).", 0.1, 50.0)
    rssi_fading_db: float = setting(
        2.0, 'fused/adaptive: fading margin stddev (dB); it enters the RSSI twice, so the '
        'likelihood uses hypot(noise, 2 fading).', 0.0, 50.0)
    # The module's RSSI against the model: reported = model + rssi_offset_db (calibrate fits
    # it), give or take an offset unknown to the model of this stddev (dB), common to the
    # reads of a scan and marginalised per scan, so an uncalibrated module is not believed
    # to the last dB.
    rssi_offset_db: float = setting(
        0.0, "fused/adaptive: the module's RSSI minus the model's (dB); calibrate fits it, "
        'and a calibration_file with one replaces this value.', -50.0, 50.0)
    rssi_offset_sigma_db: float = setting(
        0.0, 'fused/adaptive: stddev (dB) of an RSSI offset the model does not know, common '
        "to a scan's reads and integrated out per scan (0: rssi_offset_db is exact); with "
        'learn_rssi_offset, its stddev before the first scan.', 0.0, 50.0)
    # With learn_rssi_offset that unknown offset is the module's, one for every scan: its
    # prior is rssi_offset_db +- rssi_offset_sigma_db, and each scan's RSSI updates it
    # (RssiTerm.learn) instead of being discounted afresh.
    learn_rssi_offset: bool = setting(
        False, "fused/adaptive: the unknown RSSI offset is the module's, one for every scan, "
        'learnt from the scans (needs rssi_offset_sigma_db > 0; reported in diagnostics).')
    # A receiver compresses near the antenna, and a saturated report says the tag is
    # further than it is.
    rssi_ceiling_dbm: float = setting(
        127.0, 'fused/adaptive: RSSI reports at or above this (dBm) are left out of the RSSI '
        'term (a saturated receiver; 127: none; docs/belief.md uses -32).', -128.0, 127.0)
    # The model's Gaussian mixed with reports spread evenly over RSSI_OUTLIER_SPAN_DB, so one
    # bad scan (a reflection, a deep fade both ways, a slope the model lacks) costs a cell a
    # bounded amount.
    rssi_outlier_share: float = setting(
        0.0, "fused/adaptive: prior probability that a scan's RSSI is an outlier "
        '(reflection, deep fade): the term is then bounded (0: Gaussian only).', 0.0, 0.49)
    # The fades of scans a few centimetres apart are one fade, not independent ones, so the
    # grid's product of scans is surer than the reads allow.
    range_sd_share: float = setting(
        0.0, "fused/adaptive: a share of the range added in quadrature to the estimate's "
        "range stddev, for the model's own errors (0: the belief's stddev).", 0.0, 1.0)

    def __post_init__(self) -> None:
        validate(self)
        for name in ('radius', 'cell_size'):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                                  or not math.isfinite(v) or v <= 0.0):
                raise ValueError(f'{name} must be a finite number > 0 m, got {v!r}')
        if self.n_scales > 1 and self.scale_max <= self.scale_min:
            raise ValueError('scale_max must exceed scale_min when n_scales > 1')
        if self.learn_rssi_offset and self.rssi_offset_sigma_db <= 0.0:
            raise ValueError('learn_rssi_offset needs rssi_offset_sigma_db > 0 (the stddev '
                             'of the offset before any scan); with 0 the offset is known')

    def scales(self) -> np.ndarray:
        """The range scales of the belief, log-spaced, ascending."""
        if self.n_scales == 1:
            return np.array([1.0])
        return np.exp(np.linspace(math.log(self.scale_min), math.log(self.scale_max),
                                  self.n_scales))

    @property
    def rssi_sigma_db(self) -> float:
        """The RSSI likelihood's stddev: noise and the fade of both links, plus the 1 dB
        quantisation's variance (1/12 dB^2)."""
        return math.sqrt(self.rssi_noise_db ** 2 + (2.0 * self.rssi_fading_db) ** 2 + 1 / 12)


@dataclass(frozen=True)
class BeliefSummary:
    """The belief seen from the robot at scan time (base frame)."""

    x: float
    y: float
    range: float
    bearing: float
    range_stddev: float
    bearing_stddev: float
    cov: tuple[tuple[float, float], tuple[float, float]]
    range_lower: float = math.nan  # P(range < range_lower) <= the lower quantile asked for


@dataclass(frozen=True)
class UpdateResult:
    """What one update did."""

    initialized: bool  # a belief exists after the update
    reset: bool  # the predicted belief was discarded for a fresh prior
    log_ratio: float  # log evidence under the prediction minus under a fresh prior


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """a . b without BLAS: a threaded BLAS on a loaded machine costs more than the sum."""
    return float(np.einsum('i,i->', a, b))


def _dot64(a: np.ndarray, b: np.ndarray) -> float:
    """a . b of float32 arrays with float64 products and sum: a float32 product of two small
    values is often subnormal (a hundred times slower), and a float64 sum is exact enough."""
    return float(np.einsum('i,i->', a, b, dtype=np.float64))


def _matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """m @ v without BLAS (see _dot)."""
    return np.einsum('ij,j->i', m, v)


# Probabilities below this are set to 0 (see TagBelief.update), and their float32 twin.
TINY = 1e-200
TINY32 = 1e-30

# Sub-samples per cell side: the likelihood of a cell is averaged over SUBSAMPLES^2 points.
SUBSAMPLES = 3
# The most values (points times reads) a likelihood table may hold: 96 MB of float64, about
# three times the table of the default model and grid. A finer belief would take gigabytes.
MAX_TABLE_VALUES = 12_000_000


@dataclass(frozen=True)
class _Tables:
    """A model's per-read log-probability tables on a robot-frame grid, and their atoms.

    ``log_q`` (N,) is the all-missed log-likelihood, ``log_ratio`` (N, R) each read's
    log p - log(1 - p). With hard edges the plane falls into few *atoms*, regions where
    every read's probability is one value: ``atom`` (N,) names each point's, ``u_log_q`` /
    ``u_log_ratio`` hold the atoms' rows, so a code's log-likelihood is one small
    matrix-vector product (atoms x reads) and a lookup, whatever the number of reads.
    ``inner5`` / ``inner3`` (N,) give the atom of points whose 5 x 5 / 3 x 3 neighbourhood
    lies in one atom, else -1: a cell there needs no area average (every sub-sample sees the
    same value). ``atoms`` is False for smooth models (nearly every point its own atom),
    whose codes are then tabulated in full.
    """

    log_q: np.ndarray
    log_ratio: np.ndarray
    atoms: bool
    atom: np.ndarray | None = None
    u_log_q: np.ndarray | None = None
    u_log_ratio: np.ndarray | None = None
    inner5: np.ndarray | None = None
    inner3: np.ndarray | None = None
    edge3: np.ndarray | None = None  # the points where inner3 is -1
    edge3_atoms: np.ndarray | None = None  # (len(edge3), 9): their 3 x 3 neighbours' atoms


# Atoms pay while they are much fewer than the table's points.
MAX_ATOM_SHARE = 0.125


def _atoms(log_q: np.ndarray, log_ratio: np.ndarray, n: int) -> _Tables:
    rows = np.ascontiguousarray(np.column_stack([log_q, log_ratio]))
    keys = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()
    _, first, atom = np.unique(keys, return_index=True, return_inverse=True)
    if first.size > MAX_ATOM_SHARE * log_q.size:
        return _Tables(log_q, log_ratio, False)
    atom = atom.reshape(-1).astype(np.int32)
    grid = atom.reshape(n, n)

    def inner(size: int) -> np.ndarray:
        lo = minimum_filter(grid, size, mode='nearest')
        hi = maximum_filter(grid, size, mode='nearest')
        return np.where(lo == hi, grid, -1).astype(np.int32).ravel()

    inner3 = inner(3)
    edge3 = np.flatnonzero(inner3 < 0)
    padded = np.pad(grid, 1, mode='edge')  # as uniform_filter's mode 'nearest'
    ex, ey = np.divmod(edge3, n)
    nb = np.stack([padded[ex + 1 + a, ey + 1 + b] for a in (-1, 0, 1) for b in (-1, 0, 1)],
                  axis=1).astype(np.int32)
    return _Tables(log_q, log_ratio, True, atom, np.ascontiguousarray(log_q[first]),
                   np.ascontiguousarray(log_ratio[first]), inner(5), inner3, edge3, nb)


def _likelihood_table(model: SensorModel, step: float, tn: int) -> _Tables:
    """Per-read log-probability tables on a square grid of ``step``, ``2 tn + 1`` points wide.

    The scan likelihood is a fixed function of the robot-frame position, so an update is a
    lookup instead of a model evaluation per point. Tables are shared between beliefs over
    the same model and grid (an evaluator builds thousands of beliefs).
    """
    key = (repr(sorted(model.to_params().items())), type(model).__name__, float(step), int(tn))
    hit = _TABLES.get(key)
    if hit is not None:
        return hit
    k = np.arange(-tn, tn + 1) * step
    tx, ty = np.meshgrid(k, k, indexing='ij')
    p = np.clip(model.p_found(tx, ty), PROB_CLIP, 1.0 - PROB_CLIP).reshape(tx.size, -1)
    table = _atoms(np.log1p(-p).sum(axis=1), np.log(p) - np.log1p(-p), 2 * tn + 1)
    if len(_TABLES) >= 4:
        _TABLES.pop(next(iter(_TABLES)))
    _TABLES[key] = table
    return table


_TABLES: dict[tuple, _Tables] = {}
# Per-code tables a belief keeps: full ones (a table point each), and per-atom ones (small).
CODE_TABLES = 16
ATOM_CODE_TABLES = 256


def _code_table(cache: OrderedDict[bytes, np.ndarray], tables: _Tables,
                code: np.ndarray) -> np.ndarray:
    """log P(code | tag in each atom), or at each table point for a smooth model; least
    recently used codes evicted first."""
    key = code.tobytes()
    hit = cache.get(key)
    if hit is not None:
        cache.move_to_end(key)
        return hit
    w = code.reshape(-1).astype(float)
    if tables.atoms:
        assert tables.u_log_q is not None and tables.u_log_ratio is not None
        table = tables.u_log_q + _matvec(tables.u_log_ratio, w)
    else:
        table = tables.log_q + _matvec(tables.log_ratio, w)
    if len(cache) >= (ATOM_CODE_TABLES if tables.atoms else CODE_TABLES):
        cache.popitem(last=False)
    cache[key] = table
    return table


class RssiTerm:
    """RSSI as a likelihood term: Gaussian about the model's prediction, per read found.

    The reported value is a whole dBm; with a sigma of 2 dB or more the bin's mass is the
    density at its centre to within Sheppard's correction, which the sigma includes (see
    :attr:`FusionConfig.rssi_sigma_db`). Under a range scale s the prediction is the
    model's at range r / s (every read range times s, as a truth reader's), i.e. the
    scale-1 prediction plus ``40 log10 s`` dB: the term is a quadratic in that shift.

    ``offset_db`` is the module's known offset (reported minus model). An unknown one of
    stddev ``offset_sigma_db`` (tau), shared by the m reads of a scan, is integrated out:
    with residuals e_i the term is ``-(sum e^2 - w (sum e)^2) / (2 sigma^2)``, ``w = tau^2 /
    (sigma^2 + m tau^2)`` (the Gaussian marginal; its normaliser does not depend on the
    cell). The scan's common level then counts for ``sigma^2 / m + tau^2``, its differences
    across angles and levels in full.

    With ``learn_offset`` the offset is one for every scan (of every tag: it is the
    module's), and :meth:`learn` updates its Gaussian (``offset_db``, ``offset_sigma_db``)
    from the last scan under the posterior the scan gave: given a cell and a scale the
    update is conjugate, and the mixture over the posterior is matched by its mean and
    variance (an assumed-density filter). Its stddev stays above
    :data:`OFFSET_STDDEV_FLOOR_DB`, so it keeps following a module that drifts.
    """

    def __init__(self, model: SensorModel, sigma_db: float,
                 rssi: RssiModel | None = None, offset_db: float = 0.0,
                 offset_sigma_db: float = 0.0, learn_offset: bool = False,
                 ceiling_dbm: float = 127.0, outlier_share: float = 0.0) -> None:
        self.model = model
        self.ceiling_dbm = float(ceiling_dbm)
        self.outlier_share = float(outlier_share)
        self.rssi = rssi if rssi is not None else rssi_model_for(model)
        if self.rssi.plan != model.plan:
            raise ValueError('the RSSI model and the sensor model have different scan plans')
        self.sigma_db = float(sigma_db)
        self.learn_offset = bool(learn_offset)
        self._angles32 = np.asarray(model.plan.angles, dtype=np.float32)
        # the last scan's residual sums per cell, its read count and its scales' shifts t
        # (learn)
        self._last: tuple[np.ndarray, int, np.ndarray] | None = None
        self.set_offset(offset_db, offset_sigma_db)

    def set_offset(self, offset_db: float, offset_sigma_db: float) -> None:
        """The offset's mean and stddev (dB) the next scans are taken with."""
        self.offset_db = float(offset_db)
        self.offset_sigma_db = float(offset_sigma_db)
        # the prediction's level part with the offset: the same for every scan
        self._level_db = self.rssi.level_db() + self.offset_db

    def forget_scan(self) -> None:
        """Learn nothing from the last scan (the belief it was for is gone)."""
        self._last = None

    def log_likelihood(self, code: np.ndarray, rssi: np.ndarray, lx: np.ndarray,
                       ly: np.ndarray, scales: np.ndarray) -> np.ndarray | None:
        """Shape ``(len(scales),) + lx.shape`` (float32), or None when no read found has an
        RSSI."""
        with np.errstate(invalid='ignore'):
            valid = np.isfinite(rssi) & code & (rssi < self.ceiling_dbm)
        m = int(valid.sum())
        if not m:
            return None
        # The prediction is a level's part plus an angle's plus the range's (RssiModel): with
        # b the reports less the levels' parts, the residuals' sum and sum of squares per
        # cell need only the cell's angle part at each angle and its range part, not all
        # n_reads predictions.
        b = np.where(valid, np.where(valid, rssi, 0.0) - self._level_db[:, None], 0.0)
        cols = valid.any(axis=0)
        n_j = valid.sum(axis=0)[cols].astype(float)
        big_b = b.sum(axis=0)[cols]
        sb, sbb = float(b.sum()), float((b * b).sum())
        # single precision for the per-cell geometry (a tenth of a dB is far below the noise)
        x32, y32 = lx.astype(np.float32), ly.astype(np.float32)
        r = np.maximum(np.hypot(x32, y32), np.float32(1e-3))
        d = np.abs(np.arctan2(y32, x32)[..., None] - self._angles32[cols])
        # |wrapped angle| without the modulo of SensorModel._off_boresight: both in [-pi, pi]
        off = np.minimum(d, np.float32(2.0 * math.pi) - d)
        g = self.rssi.angle_db(off)  # float64: the link's formulas compute in it
        el = self.rssi.range_db(r)
        ng = g @ n_j
        s1 = sb - ng - m * el
        s2 = sbb + (g * g) @ n_j + m * el * el - 2.0 * (g @ big_b) - 2.0 * el * sb \
            + 2.0 * el * ng
        var = self.sigma_db ** 2
        tau2 = self.offset_sigma_db ** 2
        w = tau2 / (var + m * tau2)
        # Under scale s the residuals are e - t, t = 40 log10 s: their sum of squares less
        # w times their squared sum is a - 2 t b + c t^2 with a = s2 - w s1^2,
        # b = s1 (1 - w m), c = m (1 - w m); the term is minus that over 2 var, built over
        # the joint in single precision (what it is added to is single precision).
        t = (40.0 * np.log10(np.asarray(scales, dtype=float)))
        alpha = (-(s2 - w * s1 * s1) / (2.0 * var)).astype(np.float32)
        beta = (s1 * (1.0 - w * m) / var).astype(np.float32)
        gamma = (-m * (1.0 - w * m) / (2.0 * var) * t * t).astype(np.float32)
        out = np.multiply.outer(t.astype(np.float32), beta)
        out += alpha
        out += gamma.reshape((-1,) + (1,) * lx.ndim)
        if self.learn_offset:
            self._last = (np.asarray(s1, dtype=float), m, t)
        if self.outlier_share > 0.0:
            out = robust_scan_term(out, m, var, tau2, self.outlier_share)
        return out

    def learn(self, posterior: np.ndarray) -> bool:
        """Update the offset from the last scan's RSSI (once), ``posterior`` the normalised
        belief after it, over ``(len(scales),) + cells`` of the scales that scan was taken
        with.

        Given a cell and a scale s the scan's mean residual z = (sum e) / m - t (residuals e
        at the current mean, t = 40 log10 s) observes the offset with variance v =
        sigma^2 / m: its Gaussian (variance P) moves by K z, K = P / (P + v), and its
        variance becomes (1 - K) P; the new Gaussian has the mixture's mean and variance over
        the posterior. False when there was nothing to learn from.
        """
        if not self.learn_offset or self._last is None:
            return False
        s1, m, t = self._last
        self._last = None
        flat = np.asarray(posterior, dtype=float).reshape(t.size, -1)
        e = s1.reshape(-1)
        per_scale = flat @ e                      # sum over cells of q(s, c) e(c)
        pxy = flat.sum(axis=0)
        ps = flat.sum(axis=1)
        mean = float(pxy @ e) - m * float(ps @ t)
        second = float(pxy @ (e * e)) - 2.0 * m * float(t @ per_scale) \
            + m * m * float(ps @ (t * t))
        spread = max(0.0, second - mean * mean)
        big_p = self.offset_sigma_db ** 2
        gain = big_p / (big_p + self.sigma_db ** 2 / m)
        new_mean = self.offset_db + gain * mean / m
        new_var = (1.0 - gain) * big_p + gain * gain * spread / (m * m)
        if not (math.isfinite(new_mean) and math.isfinite(new_var)):
            return False  # a belief that underflowed teaches nothing; keep what was learnt
        self.set_offset(new_mean, math.sqrt(max(new_var, OFFSET_STDDEV_FLOOR_DB ** 2)))
        return True


# The span (dB) an outlier scan's reports are spread over: the module's useful RSSI window
# (about -95 to -25 dBm; judgement).
RSSI_OUTLIER_SPAN_DB = 70.0


def gaussian_log_norm(m: int, var: float, tau2: float) -> float:
    """log of the normaliser of m Gaussian residuals of variance ``var`` sharing an offset
    of variance ``tau2``: -(m log(2 pi var) + log(1 + m tau2 / var)) / 2 (the determinant of
    var I + tau2 1 1^T)."""
    return -0.5 * (m * math.log(2.0 * math.pi * var) + math.log1p(m * tau2 / var))


def robust_scan_term(quadratic: np.ndarray, m: int, var: float, tau2: float,
                     share: float, span_db: float = RSSI_OUTLIER_SPAN_DB) -> np.ndarray:
    """A scan's RSSI log-likelihood as a two-part mixture: with probability ``1 - share``
    the model's Gaussian (``quadratic``: its exponent per cell, ``m`` reads), else reports
    spread evenly over ``span_db`` dB each (independent of the cell). Relative to the latter,
    so an outlier scan costs a cell at most ``log(1 / (1 - share))`` nats, a fitting one
    gains what the Gaussian gives. float32, as the quadratic."""
    gauss = quadratic.astype(np.float64) + (gaussian_log_norm(m, var, tau2)
                                            + math.log1p(-share))
    flat = math.log(share) - m * math.log(span_db)
    return (np.logaddexp(gauss, flat) - flat).astype(np.float32)


# The learnt RSSI offset's stddev stays above this (dB), so later scans keep their say: a
# module's offset drifts (temperature, a cable changed), and the update's independence
# assumptions would otherwise freeze it after a few dozen scans.
OFFSET_STDDEV_FLOOR_DB = 0.5


def check_rssi(plan: Any, rssi: Any) -> np.ndarray | None:
    """A float RSSI array of the plan's shape (from it or flattened) or None; non-finite
    values mean unknown. ValueError for anything else."""
    if rssi is None:
        return None
    try:
        arr = np.asarray(rssi, dtype=float)
    except (TypeError, ValueError):
        raise ValueError('rssi must be an array of numbers (NaN: unknown)') from None
    if arr.shape not in (plan.shape, (plan.n_reads,)):
        raise ValueError(f'rssi must have shape {plan.shape} or ({plan.n_reads},), '
                         f'got {arr.shape}')
    arr = arr.reshape(plan.shape)
    return np.where(np.isfinite(arr), arr, np.nan)


class TagBelief:
    """A histogram filter over the tag's odom-frame position."""

    def __init__(self, model: SensorModel, config: FusionConfig | None = None) -> None:
        if not isinstance(model, SensorModel):
            raise ValueError('model must be a SensorModel')
        self.model = model
        self.config = config if config is not None else FusionConfig()
        if not isinstance(self.config, FusionConfig):
            raise ValueError('config must be a FusionConfig')
        self.radius = float(self.config.radius if self.config.radius is not None
                            else model.max_range * 1.1)
        self.cs = float(self.config.cell_size if self.config.cell_size is not None
                        else max(0.05, self.radius / 90.0))
        self.half = int(math.ceil(self.radius / self.cs)) + 1
        if (2 * self.half + 1) ** 2 > 1_000_000:
            raise ValueError('cell_size is too fine for this radius')
        k = np.arange(-self.half, self.half + 1) * self.cs
        self._k = k
        # offsets of the cell centres from the grid centre, indexed [ix, iy]
        self._dx, self._dy = np.meshgrid(k, k, indexing='ij')
        self._disc = (np.hypot(self._dx, self._dy) <= self.radius).astype(float)
        self._disc /= self._disc.sum()
        self._build_table()
        self._rssi_term = (RssiTerm(model, self.config.rssi_sigma_db,
                                    offset_db=self.config.rssi_offset_db,
                                    offset_sigma_db=self.config.rssi_offset_sigma_db,
                                    learn_offset=self.config.learn_rssi_offset,
                                    ceiling_dbm=self.config.rssi_ceiling_dbm,
                                    outlier_share=self.config.rssi_outlier_share)
                           if self.config.use_rssi else None)
        self._floor_cache: np.ndarray | None = None
        self.reset()

    def _pxy(self) -> np.ndarray:
        """The position marginal of the belief (it must exist)."""
        assert self._p is not None
        return self._p

    def _build_table(self) -> None:
        # Sub-sample points sit on the table's grid when the robot sits on the belief's.
        self._ts = self.cs / SUBSAMPLES
        reach = self.radius + 2.0 * self.cs * (1.0 + math.sqrt(2.0))
        self._tn = int(math.ceil(reach / self._ts))
        values = (2 * self._tn + 1) ** 2 * self.model.plan.n_reads
        if values > MAX_TABLE_VALUES:
            raise ValueError(f'cell_size {self.cs} m is too fine for radius {self.radius} m: '
                             f'its likelihood table would hold {values} values '
                             f'(max {MAX_TABLE_VALUES})')
        self._tables = _likelihood_table(self.model, self._ts, self._tn)
        self._log_q, self._log_ratio = self._tables.log_q, self._tables.log_ratio
        self._code_tables: OrderedDict[bytes, np.ndarray] = OrderedDict()
        k = ((np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES - 0.5) * self.cs
        ox, oy = np.meshgrid(k, k, indexing='ij')
        self._sub = np.stack([ox.ravel(), oy.ravel()], axis=1)

    def _scan_log_likelihood(self, code: np.ndarray, pose: Pose2D,
                             rssi: np.ndarray | None = None) -> np.ndarray:
        # A cell's likelihood is the mean over points of its area of the whole scan's
        # likelihood. Averaging each read's probability instead would treat the reads of a
        # cell that a beam or range edge cuts as independent, and a few scans would then wipe
        # out a tag that sits close to the robot, where cells span many degrees of bearing.
        lx, ly = self._local(pose)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        n = 2 * self._tn + 1
        tables = self._tables
        table = _code_table(self._code_tables, tables, code)
        if not tables.atoms:
            # a smooth model: the code's log-likelihood at every table point, each
            # sub-sample one scalar lookup per cell
            ll = self._sub_sampled(table, lx.ravel(), ly.ravel(), c, s, None).reshape(lx.shape)
        else:
            # A cell whose sub-samples all fall in one atom needs no average: its value is
            # the atom's (the sub-samples of a cell lie within 2 table steps of the point
            # nearest its centre). The others, along read edges, average as below.
            assert tables.inner5 is not None
            ix = np.clip(np.rint(lx / self._ts).astype(np.int64) + self._tn, 0, n - 1)
            iy = np.clip(np.rint(ly / self._ts).astype(np.int64) + self._tn, 0, n - 1)
            inner = tables.inner5.take(ix * n + iy)
            edge = inner < 0
            ll = table.take(np.where(edge, 0, inner))
            if edge.any():
                ll[edge] = self._sub_sampled(table, lx[edge], ly[edge], c, s, tables.atom)
        if rssi is not None and self._rssi_term is not None:
            extra = self._rssi_term.log_likelihood(code, rssi, lx, ly, np.ones(1))
            if extra is not None:
                ll = ll + extra[0]
        return ll

    def _sub_sampled(self, table: np.ndarray, lx: np.ndarray, ly: np.ndarray, c: float,
                     s: float, atom: np.ndarray | None) -> np.ndarray:
        """The log of the mean likelihood over each cell's SUBSAMPLES^2 points."""
        n = 2 * self._tn + 1
        ox, oy = self._sub[:, 0], self._sub[:, 1]
        # cells x sub-samples at once, in the order of operations of a loop over sub-samples
        sx = (lx[:, None] + c * ox) + s * oy
        sy = (ly[:, None] - s * ox) + c * oy
        ix = np.rint(sx / self._ts).astype(np.int64)
        ix += self._tn
        np.clip(ix, 0, n - 1, out=ix)
        iy = np.rint(sy / self._ts).astype(np.int64)
        iy += self._tn
        np.clip(iy, 0, n - 1, out=iy)
        ix *= n
        ix += iy
        vals = table.take(ix if atom is None else atom.take(ix))
        top = vals.max(axis=1)
        return top + np.log(np.exp(vals - top[:, None]).mean(axis=1))

    @property
    def initialized(self) -> bool:
        return self._p is not None

    def reset(self) -> None:
        """Forget everything."""
        self._p: np.ndarray | None = None
        self._centre = (0, 0)
        self._pose: Pose2D | None = None
        self._mean_range = math.nan
        self._moments_cache: tuple[tuple, tuple[float, ...]] | None = None
        # The RSSI offset learnt is the module's, not the tag's: it outlives the belief.
        if self._rssi_term is not None:
            self._rssi_term.forget_scan()

    def rssi_offset(self) -> tuple[float, float] | None:
        """The RSSI offset (mean, stddev; dB) the next scan is taken with, None without
        RSSI. A learnt one is kept by :meth:`reset` (it is the module's)."""
        t = self._rssi_term
        return None if t is None else (t.offset_db, t.offset_sigma_db)

    def probabilities(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(x, y, p) of the grid in the odom frame, or None before the first belief."""
        if self._p is None:
            return None
        cx, cy = self._centre_xy()
        return cx + self._dx, cy + self._dy, self._pxy().copy()

    def _centre_xy(self) -> tuple[float, float]:
        return self._centre[0] * self.cs, self._centre[1] * self.cs

    def _offsets(self, pose: Pose2D) -> tuple[np.ndarray, np.ndarray]:
        """The odom-frame offsets from the robot of the grid's rows (x) and columns (y)."""
        cx, cy = self._centre_xy()
        return (cx + self._k) - pose.x, (cy + self._k) - pose.y

    def _local(self, pose: Pose2D) -> tuple[np.ndarray, np.ndarray]:
        # the robot-frame position of every cell, as outer sums of the rows' and columns'
        dx, dy = self._offsets(pose)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        return np.add.outer(c * dx, s * dy), np.add.outer(-s * dx, c * dy)

    def _fresh_prior(self, pose: Pose2D) -> np.ndarray:
        # the disc about the robot, the grid being centred on the robot's cell
        return self._disc

    def _recentre(self, pose: Pose2D) -> None:
        new = (int(round(pose.x / self.cs)), int(round(pose.y / self.cs)))
        if self._p is not None and new != self._centre:
            sx, sy = new[0] - self._centre[0], new[1] - self._centre[1]
            n = self._p.shape[-1]
            shifted = np.zeros_like(self._p)
            if abs(sx) < n and abs(sy) < n:
                src_x = slice(max(sx, 0), n + min(sx, 0))
                dst_x = slice(max(-sx, 0), n + min(-sx, 0))
                src_y = slice(max(sy, 0), n + min(sy, 0))
                dst_y = slice(max(-sy, 0), n + min(-sy, 0))
                shifted[..., dst_x, dst_y] = self._p[..., src_x, src_y]
            self._p = shifted
        self._centre = new

    def _predict(self, pose: Pose2D) -> None:
        assert self._p is not None and self._pose is not None
        last = self._pose
        moved = math.hypot(pose.x - last.x, pose.y - last.y)
        turned = abs(wrap_angle(pose.yaw - last.yaw))
        mean_range = self._mean_range if math.isfinite(self._mean_range) else 0.0
        sigma = self.config.drift_per_m * moved + self.config.drift_per_rad * turned * mean_range
        if sigma > 0.1 * self.cs:
            # only the position blurs: the leading axes (if any) are static hypotheses
            sig = (0.0,) * (self._p.ndim - 2) + (sigma / self.cs,) * 2
            self._p = gaussian_filter(self._p, sig, mode='constant', truncate=3.0)
        self._recentre(pose)
        total = self._p.sum()
        if total > 0.0:
            self._p /= total
        self._p *= 1.0 - self.config.floor
        self._p += self._floor_mass()

    def _floor_mass(self) -> np.ndarray:
        """``floor`` times the fresh prior (what each prediction mixes in)."""
        if self._floor_cache is None:
            self._floor_cache = self.config.floor * self._fresh_prior(Pose2D())
        return self._floor_cache

    def update(self, code: np.ndarray, pose: Pose2D,
               rssi: np.ndarray | None = None) -> UpdateResult:
        """Fuse one scan taken at ``pose`` (robot in the odom frame); ``rssi`` (dBm, the
        code's shape, NaN unknown) is used when the config says so.

        The steps are every belief's; how a likelihood is made, weighed and kept are the
        hooks a subclass replaces (:meth:`_likelihood`, :meth:`_weigh`, :meth:`_evidence`,
        :meth:`_absorb`)."""
        c = self.model.plan.validate_code(code)
        rssi = check_rssi(self.model.plan, rssi)
        if not isinstance(pose, Pose2D) or not all(
                math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise ValueError(f'pose must be a finite Pose2D, got {pose!r}')
        self._forget_summaries()
        reset, log_ratio = False, 0.0
        if self._p is None:
            if not c.any():
                return UpdateResult(False, False, 0.0)
            self._recentre(pose)
            lik = self._likelihood(c, pose, rssi)
            q, total = self._weigh(self._fresh_prior(pose), lik)
        else:
            self._predict(pose)
            lik = self._likelihood(c, pose, rssi)
            # the prediction's evidence is the sum of its product with the likelihood
            q, total = self._weigh(self._p, lik)
            ev_fresh = self._evidence(self._fresh_prior(pose), lik)
            log_ratio = math.log(max(total, 1e-300)) - math.log(max(ev_fresh, 1e-300))
            reset = log_ratio < -self.config.reset_log_ratio
            if reset:
                if not c.any():
                    self.reset()
                    return UpdateResult(False, True, log_ratio)
                q, total = self._weigh(self._fresh_prior(pose), lik)
        self._pose = pose
        if not total > 0.0:  # every cell underflowed: start afresh from this scan alone
            q, total = self._weigh(self._fresh_prior(pose), lik)
        self._absorb(q, total, pose)
        return UpdateResult(True, reset, log_ratio)

    def _forget_summaries(self) -> None:
        self._moments_cache = None

    def _likelihood(self, code: np.ndarray, pose: Pose2D,
                    rssi: np.ndarray | None) -> np.ndarray:
        """The scan's likelihood over the belief's cells, scaled to a maximum of 1."""
        ll = self._scan_log_likelihood(code, pose, rssi)
        return np.exp(ll - ll.max())

    @staticmethod
    def _weigh(prior: np.ndarray, lik: np.ndarray) -> tuple[np.ndarray, float]:
        """The unnormalised posterior of ``prior`` and its sum."""
        q = prior * lik
        return q, float(q.sum())

    @staticmethod
    def _evidence(prior: np.ndarray, lik: np.ndarray) -> float:
        """The sum of ``prior`` times ``lik``."""
        return _dot(prior.reshape(-1), lik.reshape(-1))

    def _absorb(self, q: np.ndarray, total: float, pose: Pose2D) -> None:
        """Keep the posterior ``q`` (its sum ``total``) and what is read from it."""
        self._p = q / total
        if self._rssi_term is not None:
            self._rssi_term.learn(self._p[None])  # one scale: 1
        # Values ~1e-200 below the floor's mean no scan can bring back (a scan's likelihood
        # ratio is within PROB_CLIP^reads); subnormal numbers would slow every later pass.
        np.putmask(self._p, self._p < TINY, 0.0)
        self._mean_range = math.hypot(*self._moments(pose)[:2])

    def _moments(self, pose: Pose2D) -> tuple[float, float, float, float, float]:
        """Mean (x, y) and covariance (xx, xy, yy) of the position in the robot's frame at
        ``pose``, from the grid's row and column sums (the grid is axis-aligned)."""
        key = (pose.x, pose.y, pose.yaw, self._centre)
        if self._moments_cache is not None and self._moments_cache[0] == key:
            return self._moments_cache[1]
        p = self._pxy()
        dx, dy = self._offsets(pose)
        px, py = p.sum(axis=1), p.sum(axis=0)
        total = float(px.sum())
        ex, ey = _dot(px, dx) / total, _dot(py, dy) / total
        cx, cy = dx - ex, dy - ey
        vxx, vyy = _dot(px, cx * cx) / total, _dot(py, cy * cy) / total
        vxy = _dot(cx, _matvec(p, cy)) / total
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        out = (c * ex + s * ey, -s * ex + c * ey,
               c * c * vxx + 2.0 * c * s * vxy + s * s * vyy,
               -c * s * vxx + (c * c - s * s) * vxy + c * s * vyy,
               s * s * vxx - 2.0 * c * s * vxy + c * c * vyy)
        self._moments_cache = (key, out)
        return out

    def _mean_range_from(self, pose: Pose2D) -> float:
        # Only the drift blur of the next prediction needs it: no spread, no quantile sort.
        return math.hypot(*self._moments(pose)[:2])

    def summary(self, pose: Pose2D, lower_quantile: float = 0.02) -> BeliefSummary:
        """Mean position of the belief in the robot's frame at ``pose``, with its spread.

        ``range_lower`` is the ``lower_quantile`` of the tag's range, less half a cell (the
        tag can be anywhere in its cell): a straight drive of ``range_lower - c`` stays ``c``
        clear of the tag with at least that probability, whatever the belief's shape.
        """
        nan = math.nan
        if self._p is None:
            return BeliefSummary(nan, nan, nan, nan, nan, nan, ((nan, nan), (nan, nan)), nan)
        mx, my, sxx, sxy, syy = self._moments(pose)
        p = self._pxy()
        rng, brg = math.hypot(mx, my), math.atan2(my, mx)
        # ranges and bearings from the odom-frame offsets (a rotation keeps the range, and
        # turns the bearing): outer sums, no per-cell rotation, no wrap of angles
        dx, dy = self._offsets(pose)
        ranges = np.add.outer(dx * dx, dy * dy)
        np.sqrt(ranges, out=ranges)
        flat_p, flat_r = p.reshape(-1), ranges.reshape(-1)
        total = float(flat_p.sum())
        # E[(r - rng)^2] = Var(r) + (E[r] - rng)^2, Var(r) = E[|x|^2] - E[r]^2
        er = _dot(flat_p, flat_r) / total
        var_r = max(0.0, sxx + syy + mx * mx + my * my - er * er)
        r_sd = math.sqrt(var_r + (er - rng) ** 2)
        lower = max(0.0, _histogram_quantile(flat_r, flat_p, lower_quantile, 0.25 * self.cs)
                    - 0.5 * self.cs)
        # A belief spread around the robot (a ring: the bearing lost) has its mean point
        # nearer than nearly all of its mass; the bound still holds at the mean's range, and an
        # estimate's range_lower never exceeds its range (the planner refuses one that does).
        lower = min(lower, rng)
        # the bearing about brg: the angle of each cell in the frame turned by yaw + brg
        c, s = math.cos(pose.yaw + brg), math.sin(pose.yaw + brg)
        db = np.arctan2(np.add.outer(-s * dx, c * dy), np.add.outer(c * dx, s * dy))
        # a cell under the robot has no bearing: atan2 of its (signed) zeros in the robot's
        # frame, as the robot-frame formula gives
        cy_, sy_ = math.cos(pose.yaw), math.sin(pose.yaw)
        for i in np.flatnonzero(dx == 0.0):
            for j in np.flatnonzero(dy == 0.0):
                a = math.atan2(-sy_ * dx[i] + cy_ * dy[j], cy_ * dx[i] + sy_ * dy[j])
                db[i, j] = (a - (brg - np.pi)) % (2.0 * np.pi) - np.pi
        db *= db
        b_sd = math.sqrt(_dot(flat_p, db.reshape(-1)) / total)
        return BeliefSummary(mx, my, rng, brg, r_sd, b_sd, ((sxx, sxy), (sxy, syy)), lower)


# The joint belief's default cell: radius / this (at least 0.05 m). Coarser than the
# position-only belief's (radius / 90): it holds n_scales layers, and the last metre is
# pinned by the scale as much as by the cell.
JOINT_CELLS_PER_RADIUS = 45


@dataclass(frozen=True)
class ScaleSummary:
    """The belief over the reader's range scale (every read range times the scale)."""

    mean: float
    stddev: float
    scales: tuple[float, ...]
    probabilities: tuple[float, ...]


class ScaleBelief(TagBelief):
    """A histogram filter over the tag's odom-frame position jointly with the reader's range
    scale s, on ``config.scales()`` (log-spaced) with a log-normal prior about 1.

    The scale is static, so odometry moves and blurs each scale's layer alike; a scan's
    likelihood under s at a cell is the model's at the cell's robot-frame position / s (a
    reader whose every read range is s times the model's). Crossing read ranges while
    moving is what separates the scales: a near cell under a long reader and a far cell
    under a short one explain one scan alike, not a sequence of scans along an approach.
    The position summary is the marginal over s, so the scale's uncertainty widens it.

    Cost: the scan's log-likelihood is tabulated once per code on a fine robot-frame grid
    (its step a third of a cell, averaged over a cell's area at scale 1 in the likelihood
    domain), and each scale is one scalar lookup per cell.
    """

    def __init__(self, model: SensorModel, config: FusionConfig | None = None) -> None:
        cfg = config if config is not None else FusionConfig(learn_scale=True)
        if not isinstance(cfg, FusionConfig):
            raise ValueError('config must be a FusionConfig')
        if cfg.cell_size is None:
            radius = cfg.radius if cfg.radius is not None else model.max_range * 1.1
            cfg = _replace(cfg, cell_size=max(0.05, radius / JOINT_CELLS_PER_RADIUS))
        self.scales = cfg.scales()
        log_prior = -0.5 * (np.log(self.scales) / cfg.scale_sigma) ** 2
        prior = np.exp(log_prior - log_prior.max())
        self.scale_prior = prior / prior.sum()
        super().__init__(model, cfg)
        values = self.scales.size * self._disc.size
        if values > MAX_JOINT_VALUES:
            raise ValueError(f'{self.scales.size} scales x {self._disc.size} cells exceed '
                             f'{MAX_JOINT_VALUES} joint values: coarser cells or fewer scales')
        self._fresh = (self.scale_prior[:, None, None] * self._disc[None]).astype(np.float32)
        self._floor32 = cfg.floor * self._fresh  # what each prediction mixes in (float32)
        self._lin_tables: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._pxy_cache: np.ndarray | None = None
        self._local_cache: tuple[tuple, tuple[np.ndarray, np.ndarray]] | None = None

    def _pxy(self) -> np.ndarray:
        # the update's drift range and the summary both ask: one sum over the scales each
        # update (update and reset clear it)
        assert self._p is not None
        if self._pxy_cache is None:
            self._pxy_cache = self._p.sum(axis=0, dtype=float)
        return self._pxy_cache

    def reset(self) -> None:
        super().reset()
        self._pxy_cache = None
        self._ps_cache: np.ndarray | None = None

    def _local(self, pose: Pose2D) -> tuple[np.ndarray, np.ndarray]:
        # an update asks three times for the same pose (likelihood, drift range, summary)
        key = (pose.x, pose.y, pose.yaw, self._centre)
        if self._local_cache is None or self._local_cache[0] != key:
            self._local_cache = (key, super()._local(pose))
        return self._local_cache[1]

    def _fresh_prior(self, pose: Pose2D) -> np.ndarray:
        return self._fresh

    def _smoothed_code_table(self, code: np.ndarray) -> np.ndarray:
        key = code.tobytes()
        hit = self._code_tables.get(key)
        if hit is not None:
            self._code_tables.move_to_end(key)
            return hit
        n = 2 * self._tn + 1
        tables = self._tables
        w = code.reshape(-1).astype(float)
        if tables.atoms:
            assert tables.u_log_q is not None and tables.u_log_ratio is not None
            assert tables.inner3 is not None and tables.edge3_atoms is not None
            per_atom = tables.u_log_q + _matvec(tables.u_log_ratio, w)
            top = float(per_atom.max())
            # inside an atom the 3 x 3 average is the atom's value; along edges, average
            table = per_atom.astype(np.float32).take(np.maximum(tables.inner3, 0))
            lik = np.exp(per_atom - top).take(tables.edge3_atoms).mean(axis=1)
            table[tables.edge3] = top + np.log(np.maximum(lik, 1e-300))
        else:
            ll = (tables.log_q + _matvec(tables.log_ratio, w)).reshape(n, n)
            # a cell's area (SUBSAMPLES table steps wide at scale 1), averaged as likelihood
            top = float(ll.max())
            lik = uniform_filter(np.exp(ll - top), SUBSAMPLES, mode='nearest')
            table = (top + np.log(np.maximum(lik, 1e-300))).astype(np.float32).ravel()
        if len(self._code_tables) >= CODE_TABLES:
            self._code_tables.popitem(last=False)
        self._code_tables[key] = table
        return table

    def _table_index(self, pose: Pose2D) -> np.ndarray:
        """The code table's point of each joint value (scale, cell) seen from ``pose``."""
        lx, ly = self._local(pose)
        n = 2 * self._tn + 1
        f = (1.0 / (self.scales * self._ts)).astype(np.float32)[:, None, None]
        # round half up (exact ties do not matter here); out of the table: its edge, beyond
        # the model's reach like everything farther
        half = np.float32(self._tn + 0.5)
        ix = np.clip(lx.astype(np.float32) * f + half, 0.0, n - 0.01).astype(np.int32)
        iy = np.clip(ly.astype(np.float32) * f + half, 0.0, n - 0.01).astype(np.int32)
        ix *= n
        ix += iy
        return ix

    def _linear_code_table(self, code: np.ndarray) -> np.ndarray:
        """The code table as likelihoods relative to its best point (float32; below e^-87,
        where a float32 is subnormal, 0), cached as the log table is."""
        key = code.tobytes()
        hit = self._lin_tables.get(key)
        if hit is not None:
            self._lin_tables.move_to_end(key)
            return hit
        table = self._smoothed_code_table(code)
        ll = table - table.max()
        np.putmask(ll, ll < -87.0, -np.inf)
        lin = np.exp(ll, dtype=np.float32)
        if len(self._lin_tables) >= CODE_TABLES:
            self._lin_tables.popitem(last=False)
        self._lin_tables[key] = lin
        return lin

    def _scan_log_likelihood(self, code: np.ndarray, pose: Pose2D,
                             rssi: np.ndarray | None = None) -> np.ndarray:
        lx, ly = self._local(pose)
        out = self._smoothed_code_table(code).take(self._table_index(pose))
        if rssi is not None and self._rssi_term is not None:
            extra = self._rssi_term.log_likelihood(code, rssi, lx, ly, self.scales)
            if extra is not None:
                out += extra
        return out

    def _predict(self, pose: Pose2D) -> None:
        assert self._p is not None and self._pose is not None
        last = self._pose
        moved = math.hypot(pose.x - last.x, pose.y - last.y)
        turned = abs(wrap_angle(pose.yaw - last.yaw))
        mean_range = self._mean_range if math.isfinite(self._mean_range) else 0.0
        sigma = self.config.drift_per_m * moved + self.config.drift_per_rad * turned * mean_range
        self._p = _drift_blur(self._p, sigma / self.cs)
        self._recentre(pose)
        f = self.config.floor
        total = float(self._p.sum())
        self._p *= (1.0 - f) / total if total > 0.0 else 0.0
        self._p += self._floor32

    def _forget_summaries(self) -> None:
        self._moments_cache = None
        self._pxy_cache = self._ps_cache = None

    @staticmethod
    def _weigh(prior: np.ndarray, lik: np.ndarray) -> tuple[np.ndarray, float]:
        # products and sums in float64: a float32 product of two small values is often
        # subnormal (a hundred times slower)
        q = np.multiply(prior, lik, dtype=np.float64)
        return q, float(q.sum())

    @staticmethod
    def _evidence(prior: np.ndarray, lik: np.ndarray) -> float:
        return _dot64(prior.reshape(-1), lik.reshape(-1))

    def _absorb(self, q: np.ndarray, total: float, pose: Pose2D) -> None:
        # the joint in place, single precision
        np.putmask(q, q < TINY32 * total, 0.0)  # no subnormals (see TagBelief._absorb)
        q *= 1.0 / total
        if self._rssi_term is not None:
            self._rssi_term.learn(q)
        self._p = q.astype(np.float32)
        # the marginals the drift range and the summaries read, from the float64 posterior
        self._pxy_cache = q.sum(axis=0)
        self._ps_cache = q.sum(axis=(1, 2))
        self._mean_range = self._mean_range_from(pose)

    def _likelihood(self, code: np.ndarray, pose: Pose2D,
                    rssi: np.ndarray | None) -> np.ndarray:
        """The scan's likelihood over the joint, scaled to a maximum of 1 (single precision:
        what falls below 1e-38 of the best is the floor's business)."""
        if rssi is None or self._rssi_term is None or not (
                np.isfinite(rssi) & code).any():
            # No RSSI term: look the likelihood up in the code's linear table (no log, no
            # exp per joint value); the scale is relative to the table's best point, not to
            # the best value looked up, which is no matter (the posterior is normalised and
            # the check is a ratio) while the two are close: else the log path below.
            lik = self._linear_code_table(code).take(self._table_index(pose))
            if float(lik.max()) > LINEAR_LOOKUP_MIN:
                return lik
        ll = self._scan_log_likelihood(code, pose, rssi)
        ll -= ll.max()
        # below e^-87 a float32 is subnormal (slow in every later product): zero instead
        np.putmask(ll, ll < -87.0, -np.inf)
        return np.exp(ll, dtype=np.float32)

    def scale_summary(self) -> ScaleSummary | None:
        """The marginal over the scale, None before the first belief."""
        if self._p is None:
            return None
        ps = self._ps_cache if self._ps_cache is not None else self._p.sum(axis=(1, 2),
                                                                           dtype=float)
        ps = ps / ps.sum()
        mean = float((ps * self.scales).sum())
        sd = math.sqrt(max(0.0, float((ps * (self.scales - mean) ** 2).sum())))
        return ScaleSummary(mean, sd, tuple(float(v) for v in self.scales),
                            tuple(float(v) for v in ps))


MAX_JOINT_VALUES = 4_000_000
# The linear code table is used while the best value looked up is within e^-20 of the table's
# best: what it sets to 0 (below e^-87 of the table's best) is then below e^-67 of the best
# value, as negligible as what the log path sets to 0.
LINEAR_LOOKUP_MIN = math.exp(-20.0)


def _drift_blur(p: np.ndarray, sigma: float) -> np.ndarray:
    """Blur the last two axes of ``p`` by a drift of ``sigma`` cells, keeping its variance.

    A drift of a fraction of a cell per scan must still add up over scans: a sampled
    Gaussian drops it (scipy's kernel is a single tap below 1/6 cell and holds far less than
    sigma^2 up to half a cell), so a coarse belief would ignore odometry drift, shrink to a
    cell, and a scan near the tag that a few centimetres of drift explain would contradict
    it. Below one cell the kernel is [s^2/2, 1 - s^2, s^2/2] (variance s^2 exactly).
    """
    if not sigma > 0.0:
        return p
    if sigma >= 1.0:
        sig = (0.0,) * (p.ndim - 2) + (sigma, sigma)
        return gaussian_filter(p, sig, mode='constant', truncate=3.0)
    # three taps by shifted slices, in p's precision (scipy's line buffers along the
    # non-contiguous axis cost several times the arithmetic)
    a = p.dtype.type(0.5 * sigma * sigma)
    b = p.dtype.type(1.0) - a - a
    out = p * b
    out[..., 1:] += a * p[..., :-1]
    out[..., :-1] += a * p[..., 1:]
    res = out * b
    res[..., 1:, :] += a * out[..., :-1, :]
    res[..., :-1, :] += a * out[..., 1:, :]
    return res


def _replace(cfg: FusionConfig, **changes: Any) -> FusionConfig:
    return replace(cfg, **changes)


def _histogram_quantile(values: np.ndarray, weights: np.ndarray, q: float,
                        width: float) -> float:
    """:func:`weighted_quantile` of non-negative ``values`` without a full sort: the
    cumulative weight of bins ``width`` wide finds the bin, a sort of that bin the value."""
    bins = (values * (1.0 / width)).astype(np.int64)
    cum = np.cumsum(np.bincount(bins, weights=weights))
    if not cum[-1] > 0.0:
        return math.nan
    target = q * cum[-1]
    k = min(int(np.searchsorted(cum, target, side='left')), cum.size - 1)
    while True:  # a bin of zero weights cannot hold the quantile: the next one does
        sel = (bins == k) & (weights > 0.0)
        if sel.any() or k >= cum.size - 1:
            break
        k += 1
    v, w = values[sel], weights[sel]
    order = np.argsort(v, kind='stable')
    below = float(cum[k - 1]) if k > 0 else 0.0
    c = below + np.cumsum(w[order])
    i = int(np.searchsorted(c, target, side='left'))
    return float(v[order][min(i, v.size - 1)])


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """The smallest value whose cumulative weight reaches ``q`` of the total (0 <= q <= 1)."""
    v = np.asarray(values, dtype=float).ravel()
    w = np.asarray(weights, dtype=float).ravel()
    keep = w > 0.0
    if not keep.any():
        return math.nan
    v, w = v[keep], w[keep]
    order = np.argsort(v, kind='stable')
    cum = np.cumsum(w[order])
    i = int(np.searchsorted(cum, q * cum[-1], side='left'))
    return float(v[order][min(i, v.size - 1)])
