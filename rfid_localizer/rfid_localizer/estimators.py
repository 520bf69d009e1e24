"""Target estimators: one scan's code (and the robot's odometry) in, a range/bearing out.

* ``grid``: the paper's method. The code names a cell of the self-generated polar grid; the
  estimate is the cell's nominal point and its stddevs are the cell's spread.
* ``ml``: single-scan maximum likelihood under the sensor model over a fine polar grid.
  Where the likelihood is flat (hard-edged models) the point is the middle of its plateau;
  the stddevs are the spread of the normalised likelihood about that point.
* ``fused``: recursive Bayes over the static tag's odom-frame position
  (:mod:`rfid_localizer.fusion`); the mean and spread of the belief at scan time. With
  ``learn_scale`` it is ``adaptive``.
* ``adaptive``: ``fused`` with the reader's range scale learnt jointly with the position
  (:class:`~rfid_localizer.fusion.ScaleBelief`); estimates report the scale's mean and
  stddev, and their position spread includes what the scale leaves open.

Every ``update`` takes an optional ``rssi`` (dBm, the code's shape, NaN unknown); the fused
methods use it when their ``use_rssi`` is set, the single-scan ones ignore it.

Every estimate is in the frame of the pose ``update`` was given at scan time: the antenna's,
which :func:`in_base` moves to the base (the node and the evaluator both do). When the code
says nothing was found (and, for ``fused``, no belief exists), ``found`` is False and the
numbers are NaN.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np

from rfid_core.geometry import AntennaMount, PolarEstimate, to_base
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import PROB_CLIP, SensorModel
from rfid_localizer.codebook import Codebook
from rfid_localizer.fusion import (
    check_rssi,
    FusionConfig,
    ScaleBelief,
    TagBelief,
    UpdateResult,
    weighted_quantile,
)

METHODS = ('grid', 'ml', 'fused', 'adaptive')
# The localizer's default (localizer_node's method, the evaluator's, the bringups').
DEFAULT_METHOD = 'adaptive'
# The methods with a belief over time (FusionConfig tuning, odometry, RSSI).
FUSED_METHODS = ('fused', 'adaptive')


@dataclass(frozen=True)
class Estimate:
    """Where the target is, seen from the robot at scan time (base frame, m, rad)."""

    found: bool
    range: float
    bearing: float
    range_stddev: float
    bearing_stddev: float
    x: float
    y: float
    code: tuple[bool, ...]
    cell: int = -1
    exact: bool = True
    # The tag is farther than this with probability >= 1 - the estimator's lower_quantile.
    range_lower: float = math.nan
    # The reader's range scale (its read ranges / the model's) and its stddev; NaN when the
    # method does not estimate it.
    range_scale: float = math.nan
    range_scale_stddev: float = math.nan

    @classmethod
    def not_found(cls, code: tuple[bool, ...], exact: bool = True) -> Estimate:
        nan = math.nan
        return cls(False, nan, nan, nan, nan, nan, nan, code, -1, exact, nan, nan, nan)


class Estimator(abc.ABC):
    """Turns scans into estimates; may keep state between scans."""

    def __init__(self, model: SensorModel, codebook: Codebook,
                 lower_quantile: float = 0.02) -> None:
        self.model = model
        self.codebook = codebook
        if (isinstance(lower_quantile, bool) or not isinstance(lower_quantile, (int, float))
                or not 0.0 <= lower_quantile < 0.5):
            raise ValueError(f'lower_quantile must be in [0, 0.5), got {lower_quantile!r}')
        self.lower_quantile = float(lower_quantile)

    @abc.abstractmethod
    def update(self, code: np.ndarray, odom_pose: Pose2D | None = None,
               rssi: np.ndarray | None = None) -> Estimate:
        """Estimate from one scan; ``odom_pose`` is the robot's odom-frame pose at scan time,
        ``rssi`` the reads' RSSI (dBm, the code's shape, NaN unknown) or None."""

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget any state between scans."""

    def _check(self, code: Any, odom_pose: Pose2D | None,
               rssi: Any = None) -> tuple[np.ndarray, tuple[bool, ...]]:
        c = self.model.plan.validate_code(code)
        check_rssi(self.model.plan, rssi)
        if odom_pose is not None:
            if not isinstance(odom_pose, Pose2D):
                raise ValueError(f'odom_pose must be a Pose2D or None, got {odom_pose!r}')
            if not all(math.isfinite(v) for v in (odom_pose.x, odom_pose.y, odom_pose.yaw)):
                raise ValueError(f'odom_pose must be finite, got {odom_pose!r}')
        return c, tuple(bool(b) for b in c.reshape(-1))


class GridEstimator(Estimator):
    """The paper's estimate: the nominal point of the code's cell (its inner edge as the
    lower range)."""

    def reset(self) -> None:
        return None  # stateless

    def update(self, code: np.ndarray, odom_pose: Pose2D | None = None,
               rssi: np.ndarray | None = None) -> Estimate:
        c, flat = self._check(code, odom_pose, rssi)
        d = self.codebook.decode(c)
        if not d.found or d.cell is None:
            return Estimate.not_found(flat, d.exact)
        cell = d.cell
        return Estimate(True, cell.range, cell.bearing, cell.range_stddev,
                        cell.bearing_stddev, cell.x, cell.y, flat, cell.index, d.exact,
                        float(cell.range_extent[0]))


class MLEstimator(Estimator):
    """Single-scan maximum likelihood over a polar grid of candidate positions."""

    def __init__(self, model: SensorModel, codebook: Codebook, r_max: float | None = None,
                 dr: float = 0.02, dbearing: float = math.radians(1.0),
                 tie_tolerance: float = 1e-6, lower_quantile: float = 0.02) -> None:
        super().__init__(model, codebook, lower_quantile)
        r_max = model.max_range * 1.1 if r_max is None else r_max
        for name, v in (('r_max', r_max), ('dr', dr), ('dbearing', dbearing),
                        ('tie_tolerance', tie_tolerance)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
        n_r, n_b = int(math.ceil(r_max / dr)), max(int(round(2 * math.pi / dbearing)), 4)
        if n_r * n_b > 2_000_000:
            raise ValueError(f'{n_r} x {n_b} candidates is too fine')
        db = 2 * math.pi / n_b
        r = (np.arange(n_r) + 0.5) * dr
        b = -math.pi + (np.arange(n_b) + 0.5) * db
        R, B = np.meshgrid(r, b, indexing='ij')
        self._r, self._b = R.ravel(), B.ravel()
        self._x, self._y = self._r * np.cos(self._b), self._r * np.sin(self._b)
        self._log_area = np.log(self._r * dr * db)
        p = np.clip(model.p_found(self._x, self._y), PROB_CLIP, 1.0 - PROB_CLIP)
        p = p.reshape(self._r.size, -1)
        self._log_q = np.log1p(-p).sum(axis=1)
        self._log_ratio = np.log(p) - np.log1p(-p)
        self.tie_tolerance = float(tie_tolerance)
        self._dr = float(dr)

    def reset(self) -> None:
        return None  # stateless

    def log_likelihood(self, code: np.ndarray) -> np.ndarray:
        """log P(code | tag at each candidate); candidates in ``self.candidates``."""
        c = self.model.plan.validate_code(code).reshape(-1)
        return self._log_q + self._log_ratio @ c.astype(float)

    @property
    def candidates(self) -> tuple[np.ndarray, np.ndarray]:
        return self._x, self._y

    def update(self, code: np.ndarray, odom_pose: Pose2D | None = None,
               rssi: np.ndarray | None = None) -> Estimate:
        c, flat = self._check(code, odom_pose, rssi)
        d = self.codebook.decode(c)
        if not c.any():
            return Estimate.not_found(flat, True)
        ll = self.log_likelihood(c)
        top = ll.max()
        tie = ll >= top - self.tie_tolerance
        area = np.exp(self._log_area[tie])
        cx = float((area * self._x[tie]).sum() / area.sum())
        cy = float((area * self._y[tie]).sum() / area.sum())
        idx = np.flatnonzero(tie)
        best = idx[np.argmin((self._x[idx] - cx) ** 2 + (self._y[idx] - cy) ** 2)]
        r0, b0 = float(self._r[best]), float(self._b[best])
        post = np.exp(ll - top + self._log_area - self._log_area.max())
        post /= post.sum()
        r_sd = math.sqrt(float((post * (self._r - r0) ** 2).sum()))
        db = (self._b - b0 + np.pi) % (2 * np.pi) - np.pi
        b_sd = math.sqrt(float((post * db * db).sum()))
        cell = d.cell.index if d.cell is not None else -1
        lower = max(0.0, weighted_quantile(self._r, post, self.lower_quantile) - 0.5 * self._dr)
        return Estimate(True, r0, b0, r_sd, b_sd, float(self._x[best]), float(self._y[best]),
                        flat, cell, d.exact, lower)


class FusedEstimator(Estimator):
    """Recursive Bayes over the tag position in the odom frame.

    Without an odometry pose the scans cannot be related, so each one is then estimated on
    its own (the belief is restarted). With ``config.learn_scale`` the belief carries the
    reader's range scale too (:class:`~rfid_localizer.fusion.ScaleBelief`).
    """

    def __init__(self, model: SensorModel, codebook: Codebook,
                 config: FusionConfig | None = None, lower_quantile: float = 0.02) -> None:
        super().__init__(model, codebook, lower_quantile)
        cfg = config if config is not None else FusionConfig()
        if not isinstance(cfg, FusionConfig):
            raise ValueError('config must be a FusionConfig')
        self.belief = ScaleBelief(model, cfg) if cfg.learn_scale else TagBelief(model, cfg)
        self.last_update: UpdateResult | None = None

    def reset(self) -> None:
        self.belief.reset()

    def update(self, code: np.ndarray, odom_pose: Pose2D | None = None,
               rssi: np.ndarray | None = None) -> Estimate:
        c, flat = self._check(code, odom_pose, rssi)
        if odom_pose is None:
            self.belief.reset()
            odom_pose = Pose2D()
        d = self.codebook.decode(c)
        self.last_update = self.belief.update(c, odom_pose, rssi)
        if not self.last_update.initialized:
            return Estimate.not_found(flat, d.exact)
        s = self.belief.summary(odom_pose, self.lower_quantile)
        cell = d.cell.index if d.cell is not None else -1
        scale, scale_sd = math.nan, math.nan
        if isinstance(self.belief, ScaleBelief):
            ss = self.belief.scale_summary()
            if ss is not None:
                scale, scale_sd = ss.mean, ss.stddev
        r_sd = math.hypot(s.range_stddev, self.belief.config.range_sd_share * s.range)
        return Estimate(True, s.range, s.bearing, r_sd, s.bearing_stddev, s.x, s.y,
                        flat, cell, d.exact, s.range_lower, scale, scale_sd)


_FUSION = ('cell_size', 'radius', 'drift_per_m', 'drift_per_rad', 'floor', 'reset_log_ratio',
           'scale_min', 'scale_max', 'n_scales', 'scale_sigma', 'use_rssi', 'rssi_noise_db',
           'rssi_fading_db', 'rssi_offset_db', 'rssi_offset_sigma_db', 'learn_rssi_offset',
           'rssi_ceiling_dbm', 'rssi_outlier_share', 'range_sd_share')
_PARAMS = {
    'grid': (),
    'ml': ('r_max', 'dr', 'dbearing', 'tie_tolerance'),
    'fused': (*_FUSION, 'learn_scale'),
    'adaptive': _FUSION,
}


def make_estimator(method: str, model: SensorModel, codebook: Codebook | None = None,
                   lower_quantile: float = 0.02, **params: Any) -> Estimator:
    """Build an estimator by name (one of :data:`METHODS`).

    The codebook is generated from the model when not given (every method reports the
    code's cell). ``lower_quantile`` sets every estimate's ``range_lower``. ``params`` are
    the method's tuning: ml: ``r_max``, ``dr``, ``dbearing``,
    ``tie_tolerance``; fused: the fields of :class:`FusionConfig`; adaptive: those but
    ``learn_scale`` (always on).
    """
    if method not in _PARAMS:
        raise ValueError(f'method must be one of {METHODS}, got {method!r}')
    if not isinstance(model, SensorModel):
        raise ValueError('model must be a SensorModel')
    unknown = sorted(set(params) - set(_PARAMS[method]))
    if unknown:
        raise ValueError(f'unknown {method} parameter(s) {unknown}; allowed: '
                         f'{list(_PARAMS[method])}')
    if codebook is None:
        codebook = Codebook.generate(model)
    elif not isinstance(codebook, Codebook):
        raise ValueError('codebook must be a Codebook or None')
    if codebook.plan != model.plan:
        raise ValueError('codebook and model have different scan plans')
    if method == 'grid':
        return GridEstimator(model, codebook, lower_quantile)
    if method == 'ml':
        return MLEstimator(model, codebook, lower_quantile=lower_quantile, **params)
    if method == 'adaptive':
        params['learn_scale'] = True
    return FusedEstimator(model, codebook, FusionConfig(**params), lower_quantile)


def polar(e: Estimate) -> PolarEstimate:
    """The numbers of an estimate :mod:`rfid_core.geometry` transforms."""
    return PolarEstimate(e.range, e.bearing, e.range_stddev, e.bearing_stddev, e.range_lower,
                         e.x, e.y)


def in_base(mount: AntennaMount, e: Estimate) -> Estimate:
    """An estimate made in the antenna frame, in the base frame (as it is at the origin, not
    found or not finite: the publisher refuses a non-finite one)."""
    if mount.at_origin or not e.found:
        return e
    p = polar(e)
    if not all(math.isfinite(v) for v in (p.range, p.bearing, p.range_stddev,
                                          p.bearing_stddev, p.x, p.y)):
        return e
    b = to_base(mount, p)
    return replace(e, range=b.range, bearing=b.bearing, range_stddev=b.range_stddev,
                   bearing_stddev=b.bearing_stddev, range_lower=b.range_lower, x=b.x, y=b.y)
