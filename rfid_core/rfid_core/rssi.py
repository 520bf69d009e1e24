"""RSSI the way an M100 / QM100 reports it, and its likelihood.

The received backscatter power of a monostatic reader is the reverse-link budget

    P_rx = P_tx + 2 G_reader(phi) + 2 G_tag - 2 FSPL(r) - L_backscatter + offset    (dBm)

(the wave goes to the tag and back through the same antenna and the same path, hence the
factors of two: 40 dB per decade of range). ``L_backscatter`` is the modulation loss of the
tag's two reflection states: the modulated power is ``|Gamma_A - Gamma_B|^2 / 4`` of the
available backscatter (Griffin & Durgin 2009, "Complete link budgets for backscatter-radio
and RFID systems", IEEE Antennas Propag. Mag. 51(2), call this the modulation factor M);
a chip switching between a matched (Gamma = 0) and a shorted (Gamma = -1) state gives
M = 1/4, the default 6 dB. ``offset`` is the reader's calibration constant (its RSSI is not
a calibrated power meter; 0 dB is a judgement).

The module reports RSSI as one signed byte in dBm in its tag notification (see
``rfid_reader_driver.protocols.m100``): the simulated value is the budget plus Gaussian noise
(``noise_db``, default 2 dB: a judgement for "a few dB"), rounded to a whole dBm and clipped
to -128..127. Not found: NaN.

:func:`log_bin_probability` is the likelihood of such a quantised value: the Gaussian's mass
over the observation's 1 dB bin (the end bins reach to infinity, as clipping does). It is
pure numpy (an erfc with fractional error below 1.2e-7 in log space, so tails stay finite).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from rfid_core.sensor_model import LinkBudgetModel, ScanPlan

RSSI_MIN_DBM = -128
RSSI_MAX_DBM = 127
_SQRT2 = math.sqrt(2.0)


def _log_erfc_pos(z: np.ndarray) -> np.ndarray:
    """log erfc(z) for z >= 0 (Numerical Recipes' erfcc, fractional error < 1.2e-7)."""
    t = 1.0 / (1.0 + 0.5 * z)
    poly = -1.26551223 + t * (1.00002368 + t * (0.37409196 + t * (
        0.09678418 + t * (-0.18628806 + t * (0.27886807 + t * (-1.13520398 + t * (
            1.48851587 + t * (-0.82215223 + t * 0.17087277))))))))
    return np.log(t) - z * z + poly


def _log_q(z: np.ndarray) -> np.ndarray:
    """log of the upper Gaussian tail Q(z) = P(N(0,1) > z) for z >= 0 (z = inf gives -inf)."""
    with np.errstate(invalid='ignore', over='ignore'):
        out = math.log(0.5) + _log_erfc_pos(np.where(np.isinf(z), 0.0, z) / _SQRT2)
    return np.where(np.isposinf(z), -np.inf, out)


def log_bin_probability(lower: Any, upper: Any) -> np.ndarray:
    """log P(lower < N(0, 1) < upper), elementwise; ``lower < upper``, either may be infinite.

    Computed from the tail on the bin's side of zero, so a bin 40 sigma out is still finite.
    """
    a = np.asarray(lower, dtype=float)
    b = np.asarray(upper, dtype=float)
    a, b = np.broadcast_arrays(a, b)
    # mirror bins that lie left of zero: P(a < Z < b) = P(-b < Z < -a)
    left = b <= 0.0
    lo = np.where(left, -b, a)
    hi = np.where(left, -a, b)
    out = np.empty(a.shape)
    right = lo >= 0.0  # the bin lies on one side: Q(lo) - Q(hi) = Q(lo) (1 - Q(hi) / Q(lo))
    if np.any(right):
        qa = _log_q(lo[right])
        qb = _log_q(hi[right])
        with np.errstate(divide='ignore'):
            out[right] = qa + np.log1p(-np.exp(qb - qa))
    mid = ~right  # the bin straddles zero: 1 - Q(-lo) - Q(hi), both at most one half
    if np.any(mid):
        out[mid] = np.log1p(-np.exp(_log_q(-lo[mid])) - np.exp(_log_q(hi[mid])))
    return out


@dataclass(frozen=True)
class RssiModel:
    """Received backscatter power of the reads of a scan (see the module docstring).

    ``link`` gives the transmit power (``offset_dbm + intensity_db``), the reader antenna's
    pattern, the tag's gain and the path loss; ``level_offsets_db`` (one per intensity, or
    None) adds to each level's transmit power (a reader whose real power steps differ from
    the nominal ones, e.g. a link budget fitted to a range table).
    """

    link: LinkBudgetModel
    level_offsets_db: tuple[float, ...] | None = None
    backscatter_loss_db: float = 6.0
    noise_db: float = 2.0
    offset_db: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.link, LinkBudgetModel):
            raise ValueError('link must be a LinkBudgetModel')
        n = self.link.plan.n_intensities
        if self.level_offsets_db is not None:
            offs = tuple(float(v) for v in self.level_offsets_db)
            if len(offs) != n or not all(math.isfinite(v) for v in offs):
                raise ValueError(f'level_offsets_db needs {n} finite values, got {offs}')
            object.__setattr__(self, 'level_offsets_db', offs)
        for name in ('backscatter_loss_db', 'noise_db', 'offset_db'):
            v = float(getattr(self, name))
            if not math.isfinite(v) or abs(v) > 100.0:
                raise ValueError(f'{name} must be finite and within +-100 dB, got {v}')
            object.__setattr__(self, name, v)
        if self.noise_db < 0.0:
            raise ValueError(f'noise_db must be >= 0 dB, got {self.noise_db}')

    @property
    def plan(self) -> ScanPlan:
        return self.link.plan

    def tx_dbm(self) -> np.ndarray:
        """Transmit power (dBm) per intensity, shape (n_intensities,)."""
        tx = self.link.offset_dbm + np.asarray(self.plan.intensities_db)
        if self.level_offsets_db is not None:
            tx = tx + np.asarray(self.level_offsets_db)
        return tx

    # The mean RSSI is a sum of three parts: the level's, the antenna's gain at the tag's
    # angle off boresight and the path loss at its range (both of them both ways).
    def level_db(self) -> np.ndarray:
        """The part of the mean RSSI (dBm) that depends only on the level, per intensity."""
        return (self.tx_dbm() + 2.0 * self.link.tag_gain_dbi - self.backscatter_loss_db
                + self.offset_db)

    def angle_db(self, off_boresight: Any) -> np.ndarray:
        """The part that depends on the angle off the antenna's boresight (rad)."""
        return 2.0 * self.link.gain_dbi(off_boresight)

    def range_db(self, r: Any) -> np.ndarray:
        """The part that depends on the range (m)."""
        return -2.0 * self.link.fspl_db(r)

    def predicted_rb(self, r: Any, off_boresight: Any) -> np.ndarray:
        """Mean RSSI (dBm, unquantised) for ranges and off-boresight angles.

        ``r`` and ``off_boresight`` broadcast against each other and against ``plan.shape``
        in their last two axes (e.g. ``r[..., None, None]`` and ``off`` of shape
        ``S + (1, n_angles)``), elementwise: a truth reader passes per-read effective ranges.
        """
        return self.level_db()[:, None] + self.angle_db(off_boresight) + self.range_db(r)

    def predicted_dbm(self, x: Any, y: Any) -> np.ndarray:
        """Mean RSSI (dBm) for a tag at ``x, y`` (m, shape S): shape ``S + plan.shape``."""
        xa, ya = self.link._xy(x, y)
        r = np.hypot(xa, ya)[..., None, None]
        off = self.link._off_boresight(np.arctan2(ya, xa))
        return self.predicted_rb(r, off)

    def observe(self, predicted: Any, found: Any, rng: np.random.Generator) -> np.ndarray:
        """What the module reports: predicted + noise, whole dBm, clipped; NaN if not found."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError('rng must be a numpy.random.Generator')
        mu = np.asarray(predicted, dtype=float)
        f = np.broadcast_to(np.asarray(found, dtype=bool), mu.shape)
        noisy = mu + self.noise_db * rng.standard_normal(mu.shape)
        q = np.clip(np.rint(noisy), RSSI_MIN_DBM, RSSI_MAX_DBM)
        return np.where(f, q, np.nan)

    def sample(self, x: Any, y: Any, found: Any, rng: np.random.Generator) -> np.ndarray:
        """Reported RSSI for tags at ``x, y`` with the given found flags (S + plan.shape)."""
        return self.observe(self.predicted_dbm(x, y), found, rng)

    def log_likelihood_of(self, rssi: Any, predicted: Any,
                          sigma_db: float | None = None) -> np.ndarray:
        """log P(reported rssi | predicted mean), summed over the last two axes.

        Each finite observation is rounded to its whole-dBm bin ``[o - 0.5, o + 0.5]`` (the
        end bins -128 and 127 open to infinity) and scored by the Gaussian's mass there;
        NaN or infinite observations (not found, garbage) contribute nothing.
        """
        sigma = self.noise_db if sigma_db is None else float(sigma_db)
        if not math.isfinite(sigma) or sigma <= 0.0:
            raise ValueError(f'sigma_db must be > 0, got {sigma_db}')
        obs = np.asarray(rssi, dtype=float)
        mu = np.asarray(predicted, dtype=float)
        obs = np.broadcast_to(obs, np.broadcast_shapes(obs.shape, mu.shape))
        valid = np.isfinite(obs)
        o = np.clip(np.rint(np.where(valid, obs, 0.0)), RSSI_MIN_DBM, RSSI_MAX_DBM)
        lo = np.where(o <= RSSI_MIN_DBM, -np.inf, o - 0.5)
        hi = np.where(o >= RSSI_MAX_DBM, np.inf, o + 0.5)
        ll = log_bin_probability((lo - mu) / sigma, (hi - mu) / sigma)
        return np.where(valid, ll, 0.0).sum(axis=(-2, -1))

    def log_likelihood(self, rssi: Any, x: Any, y: Any,
                       sigma_db: float | None = None) -> np.ndarray:
        """log P(reported rssi | tag at x, y), shape S; ``rssi`` of shape ``plan.shape``
        (or flattened, C order), NaN where the tag was not found."""
        obs = np.asarray(rssi, dtype=float)
        if obs.shape == (self.plan.n_reads,):
            obs = obs.reshape(self.plan.shape)
        if obs.shape[-2:] != self.plan.shape:
            raise ValueError(f'rssi must have shape {self.plan.shape} or '
                             f'({self.plan.n_reads},), got {obs.shape}')
        return self.log_likelihood_of(obs, self.predicted_dbm(x, y), sigma_db)

