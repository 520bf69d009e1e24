"""Truth readers: simulated readers that differ from the localizer's belief as real ones do.

A :class:`TruthReader` is a :class:`~rfid_core.equivalent_models.ScaledModel` (the base reader
seen at an effective geometry: read ranges and beams scaled, its own misses and false reads)
with what a simulated reader needs beyond the belief's view of it:

* multipath fading: a random margin X ~ N(0, fading_sigma_db) dB drawn in :meth:`sample`
  only (per read, per antenna angle or per scan; clipped at 4 sigma), which moves the read
  range of a forward-link-limited passive tag by ``10^(X/20)``. :meth:`p_found` stays the
  fade-free behaviour the localizer would be told; :meth:`p_found_faded` is the average over
  the fade;
* RSSI: :meth:`TruthReader.sample_with_rssi` reports it consistently with the fade that
  decided the read (the same effective geometry in the reverse-link budget of
  :class:`rfid_core.rssi.RssiModel`); :func:`sample_with_rssi` does so for any model.

Per-run variation is a factory, ``TruthFactory = Callable[[np.random.Generator],
SensorModel]``: :class:`Fixed`, :class:`PerTagScale` (tag orientation or type) and
:class:`Realistic` (a real deployment, magnitudes and their sources in its docstring). They
are frozen dataclasses, so they pickle into a process pool and compare by value.

Readers written from the link budget itself, apart from the belief's models, are
:mod:`rfid_sim.physical_reader`'s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np

from rfid_core.equivalent_models import (
    link_budget_like,
    nominal_read_ranges,
    rssi_model_for,
    ScaledModel,
    with_edges,
)
from rfid_core.rssi import log_bin_probability, RssiModel
from rfid_core.sensor_model import LinkBudgetModel, model_from_params, SensorModel

TruthFactory = Callable[[np.random.Generator], SensorModel]

FADING_PER = ('read', 'angle', 'scan')
FADE_CLIP_SIGMAS = 4.0
# The clipped standard normal on a midpoint grid (p_found_faded): bins of 0.05, and the
# clipped tails' mass on the end points
_FADE_EDGES = np.linspace(-FADE_CLIP_SIGMAS, FADE_CLIP_SIGMAS, 161)
_FADE_Z = np.concatenate([[-FADE_CLIP_SIGMAS], 0.5 * (_FADE_EDGES[1:] + _FADE_EDGES[:-1]),
                          [FADE_CLIP_SIGMAS]])
_FADE_W = np.exp(log_bin_probability(np.concatenate([[-np.inf], _FADE_EDGES]),
                                     np.concatenate([_FADE_EDGES, [np.inf]])))


class TruthReader(ScaledModel):
    """A base reader seen at an effective geometry, with fading and RSSI (see the module
    docstring).

    The scales, beam and misses are :class:`ScaledModel`'s. ``rssi``: the model its simulated
    RSSI comes from (default :func:`rssi_model_for` of the base). With every setting at its
    default the reader *is* its base: p_found and sample are bit-identical.
    """

    def __init__(self, base: SensorModel, range_scale: Any = 1.0,
                 level_scale: Sequence[float] | None = None,
                 angle_scale: Sequence[float] | None = None, beam_scale: float = 1.0,
                 p_miss: float | None = None, p_false: float | None = None,
                 fading_sigma_db: float = 0.0, fading_per: str = 'read',
                 rssi: RssiModel | None = None) -> None:
        sigma = float(fading_sigma_db)
        if not math.isfinite(sigma) or not 0.0 <= sigma <= 20.0:
            raise ValueError(f'fading_sigma_db must be in [0, 20] dB, got {fading_sigma_db!r}')
        if fading_per not in FADING_PER:
            raise ValueError(f'fading_per must be one of {FADING_PER}, got {fading_per!r}')
        if isinstance(base, TruthReader):
            # merge instead of nesting, so the inner reader's sample-only fade is not lost
            if base.fading_sigma_db > 0.0:
                fading_per = fading_per if sigma > 0.0 else base.fading_per
                sigma = math.hypot(sigma, base.fading_sigma_db)
            rssi = rssi if rssi is not None else base.rssi
        super().__init__(base, range_scale, level_scale, angle_scale, beam_scale, p_miss,
                         p_false)
        self.fading_sigma_db = sigma
        self.fading_per = fading_per
        if rssi is not None and not isinstance(rssi, RssiModel):
            raise ValueError('rssi must be an RssiModel')
        self._rssi = rssi

    # -- what the reader is ------------------------------------------------------------------

    @property
    def rssi(self) -> RssiModel:
        """The RSSI model of :meth:`sample_with_rssi` (built from the base on first use)."""
        if self._rssi is None:
            self._rssi = rssi_model_for(self.base)
        return self._rssi

    @property
    def max_range(self) -> float:
        fade = 10.0 ** (FADE_CLIP_SIGMAS * self.fading_sigma_db / 20.0)
        return super().max_range * fade

    def _settings(self) -> dict[str, Any]:
        return {**super()._settings(), 'fading_sigma_db': self.fading_sigma_db,
                'fading_per': self.fading_per, 'rssi': self._rssi}

    def to_params(self) -> dict[str, object]:
        """Nested (not flat): rebuild with :func:`truth_from_params`, not model_from_params."""
        params = super().to_params()
        params.update(model='truth', fading_sigma_db=self.fading_sigma_db,
                      fading_per=self.fading_per)
        return params

    # -- probabilities -----------------------------------------------------------------------

    def _p_inside_each(self, r: np.ndarray, bearing: np.ndarray,
                       factor: np.ndarray) -> np.ndarray:
        """Noise-free P(found) with a per-read extra range factor (shape S + plan.shape)."""
        eff = np.broadcast_to(self.scales * factor, r.shape + self.plan.shape)
        out = np.empty(r.shape + self.plan.shape)
        for j in range(self.plan.n_angles):
            b = self._bearing_for(j, bearing)
            for i in range(self.plan.n_intensities):
                out[..., i, j] = self.base._p_inside(r / eff[..., i, j], b)[..., i, j]
        return out

    def _draw_fade_db(self, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
        """Fade margins (dB), broadcastable to ``shape + plan.shape``."""
        n_i, n_a = self.plan.shape
        per = {'read': (n_i, n_a), 'angle': (1, n_a), 'scan': (1, 1)}[self.fading_per]
        z = np.clip(rng.standard_normal(shape + per), -FADE_CLIP_SIGMAS, FADE_CLIP_SIGMAS)
        return self.fading_sigma_db * z

    def _geometry(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        xa, ya = self._xy(x, y)
        return np.hypot(xa, ya), np.arctan2(ya, xa)

    def sample(self, x: Any, y: Any, rng: np.random.Generator) -> np.ndarray:
        """Random codes; with fading each read (angle, scan) draws its own margin."""
        return self.sample_with_rssi(x, y, rng, with_rssi=False)[0]

    def sample_with_rssi(self, x: Any, y: Any, rng: np.random.Generator,
                         with_rssi: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(codes, rssi) for tags at ``x, y``: bool and float arrays of shape S + plan.shape.

        The RSSI comes from :attr:`rssi` at the same effective geometry that decided the
        read (range over scale and fade, off-boresight angle over beam_scale), so a read
        found through a lucky fade also reports a strong one (2 X dB, both ways). NaN where
        not found. With ``with_rssi`` False the rssi array is all NaN and no noise is drawn
        (then the random stream is that of :meth:`SensorModel.sample` without fading).
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError('rng must be a numpy.random.Generator')
        r, bearing = self._geometry(x, y)
        if self.fading_sigma_db > 0.0:
            fade = 10.0 ** (self._draw_fade_db(r.shape, rng) / 20.0)
            inside = self._p_inside_each(r, bearing, fade)
        else:
            fade = np.ones((1, 1))
            inside = self._p_inside(r, bearing)
        p = self.p_false + (1.0 - self.p_miss - self.p_false) * inside
        code = rng.random(p.shape) < p
        if not with_rssi:
            return code, np.full(code.shape, np.nan)
        r_eff = r[..., None, None] / (self.scales * fade)
        off = self._off_boresight(bearing)
        off_eff = np.minimum(off / self.beam_scale, math.pi)
        return code, self.rssi.observe(self.rssi.predicted_rb(r_eff, off_eff), code, rng)

    def p_found_faded(self, x: Any, y: Any) -> np.ndarray:
        """P(found) averaged over the (clipped) fade: what sample's frequencies converge to.

        A midpoint rule over 0.05 sigma bins (error below 0.01 even at a hard edge); 161
        evaluations of the base, so for tests and plots rather than a localizer's grid.
        """
        if self.fading_sigma_db == 0.0:
            return self.p_found(x, y)
        r, bearing = self._geometry(x, y)
        acc = np.zeros(r.shape + self.plan.shape)
        for zk, wk in zip(_FADE_Z, _FADE_W, strict=True):
            f = np.full(r.shape + self.plan.shape, 10.0 ** (self.fading_sigma_db * zk / 20.0))
            acc += wk * self._p_inside_each(r, bearing, f)
        inside = acc
        return self.p_false + (1.0 - self.p_miss - self.p_false) * inside


def truth_from_params(params: dict[str, Any]) -> SensorModel:
    """Rebuild a model from ``to_params()``: a TruthReader's nested dict or a flat one."""
    if not isinstance(params, dict):
        raise ValueError(f'params must be a dict, got {type(params).__name__}')
    kind = params.get('model')
    if kind not in ('truth', 'scaled'):
        return model_from_params(params)
    allowed = {'model', 'base', 'range_scale', 'beam_scale', 'p_miss', 'p_false'}
    if kind == 'truth':
        allowed |= {'fading_sigma_db', 'fading_per'}
    unknown = sorted(str(k) for k in params if k not in allowed)
    if unknown:
        raise ValueError(f'unknown truth parameter(s): {unknown}; allowed: {sorted(allowed)}')
    kw = {k: v for k, v in params.items() if k not in ('model', 'base')}
    cls = TruthReader if kind == 'truth' else ScaledModel
    return cls(truth_from_params(params.get('base', {})), **kw)


# -- RSSI ------------------------------------------------------------------------------------


def sample_with_rssi(model: SensorModel, x: Any, y: Any, rng: np.random.Generator,
                     rssi: RssiModel | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(codes, rssi) of any model: a TruthReader's own (a scaled model's as a TruthReader's,
    at its effective geometry), else ``model.sample`` and then the RSSI of ``rssi`` (default
    :func:`rssi_model_for`) for the reads found."""
    if isinstance(model, ScaledModel) and rssi is None:
        reader = model if isinstance(model, TruthReader) else TruthReader(model)
        return reader.sample_with_rssi(x, y, rng)
    code = model.sample(x, y, rng)
    rm = rssi if rssi is not None else rssi_model_for(model)
    return code, rm.sample(x, y, code, rng)


# -- factories -------------------------------------------------------------------------------


def half_wave_dipole_scale(tilt: Any) -> np.ndarray:
    """Read-range factor of a half-wave dipole tag tilted ``tilt`` rad from broadside.

    The field pattern is ``cos(pi/2 cos theta) / sin theta`` (theta from the dipole's axis;
    Balanis, "Antenna Theory"); a forward-link-limited read range goes with the square root
    of the tag's gain (the read-range equation of Rao, Nikitin & Lam 2005 and Nikitin & Rao
    2006), i.e. with the field pattern itself. 1 at broadside, 0 along the axis.
    """
    t = np.abs(np.asarray(tilt, dtype=float))
    theta = np.clip(0.5 * math.pi - t, 1e-12, None)
    return np.cos(0.5 * math.pi * np.cos(theta)) / np.sin(theta)


@dataclass(frozen=True)
class Fixed:
    """The same truth every run."""

    model: SensorModel

    def __call__(self, rng: np.random.Generator) -> SensorModel:
        return self.model


PER_TAG_DISTRIBUTIONS = ('lognormal', 'uniform', 'dipole')


@dataclass(frozen=True)
class PerTagScale:
    """Per run, ``truth`` with every read range times a random scale (one tag's orientation
    or type).

    ``lognormal``: ``10^(N(0, sigma_db)/20)`` (a margin of sigma_db dB; median 1);
    ``uniform``: U[low, high]; ``dipole``: :func:`half_wave_dipole_scale` of a tilt
    U[-max_tilt, max_tilt] from broadside, divided by its median (the dipole factor at
    max_tilt / 2) when ``normalise``, so half the tags reach further than the belief.
    """

    truth: SensorModel
    distribution: str = 'lognormal'
    sigma_db: float = 2.0
    low: float = 0.8
    high: float = 1.2
    max_tilt: float = math.radians(45.0)
    normalise: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.truth, SensorModel):
            raise ValueError('truth must be a SensorModel')
        if self.distribution not in PER_TAG_DISTRIBUTIONS:
            raise ValueError(f'distribution must be one of {PER_TAG_DISTRIBUTIONS}, '
                             f'got {self.distribution!r}')
        if not (math.isfinite(self.sigma_db) and self.sigma_db >= 0.0):
            raise ValueError(f'sigma_db must be >= 0, got {self.sigma_db}')
        if not (0.0 < self.low <= self.high and math.isfinite(self.high)):
            raise ValueError(f'need 0 < low <= high, got {self.low}, {self.high}')
        if not 0.0 <= self.max_tilt < 0.5 * math.pi:
            raise ValueError(f'max_tilt must be in [0, pi/2) rad, got {self.max_tilt}')

    def draw_scale(self, rng: np.random.Generator) -> float:
        """One tag's range scale (consumes one draw of ``rng``)."""
        if self.distribution == 'lognormal':
            return float(10.0 ** (self.sigma_db * rng.standard_normal() / 20.0))
        u = float(rng.random())
        if self.distribution == 'uniform':
            return self.low + (self.high - self.low) * u
        s = float(half_wave_dipole_scale((2.0 * u - 1.0) * self.max_tilt))
        if self.normalise:
            s /= float(half_wave_dipole_scale(0.5 * self.max_tilt))
        return s

    def __call__(self, rng: np.random.Generator) -> SensorModel:
        return TruthReader(self.truth, range_scale=self.draw_scale(rng))


@dataclass(frozen=True)
class Realistic:
    """A real deployment against the localizer's ``belief`` (a factory: one draw per run).

    The truth is a *link-budget* reader (soft edges of ``softness_db``, 1 dB, the project's
    :class:`LinkBudgetModel` default) with the belief's boresight read ranges
    (:func:`link_budget_like`; a link-budget belief is kept with its softness overridden),
    and then, per run:

    * tag orientation: a half-wave dipole tag tilted U[-max_tilt, max_tilt] from broadside
      (:func:`half_wave_dipole_scale`: pattern from Balanis, read range proportional to the
      field pattern from the read-range equation in Rao, Nikitin & Lam 2005 / Nikitin & Rao
      2006, "Performance limitations of passive UHF RFID systems", IEEE AP-S, who name tag
      orientation among the main limits of the read range). max_tilt 45 deg is a judgement
      (a tag stuck on an object by hand, roughly facing the aisle) and gives factors 0.63 to
      1; divided by the median (0.89) because the belief is calibrated on typical tags: 0.70
      to 1.12 (the circularly polarised reader antenna of such modules makes rotation about
      the line of sight cost a constant 3 dB, so only the tilt matters);
    * tag-to-tag spread (chip sensitivity, the material the tag sits on): a log-normal
      margin of ``tag_sigma_db`` = 1 dB (judgement);
    * the reader's real power steps: ``level_sigma_db`` = 0.5 dB per intensity (judgement;
      the M100 takes its power in 0.01 dBm steps up to its rated 26 dBm, so the command is
      exact, the error is the amplifier's, which its datasheet does not state);
    * each antenna angle's surroundings (floor, walls, the robot itself): a log-normal
      margin of ``angle_sigma_db`` = 1 dB per angle (judgement);
    * the beam: width times a log-normal factor of ``beam_sigma`` = 5 % (judgement);
    * multipath fading: N(0, ``fading_sigma_db`` = 2 dB) per read. Griffin & Durgin 2009
      ("Complete link budgets for backscatter-radio and RFID systems") show that small-scale
      fading enters both links of a backscatter budget and needs its own margin; 2 dB is a
      judgement for a line-of-sight room, and per read because the reader hops channels
      between reads (FCC 902-928 MHz hopping), which decorrelates the fades;
    * ``p_miss`` 5 % (as the benchmark preset; lost inventory rounds) and ``p_false`` 1 %
      (a reflection answering outside the beam), both judgements.
    """

    belief: SensorModel
    softness_db: float = 1.0
    max_tilt: float = math.radians(45.0)
    tag_sigma_db: float = 1.0
    level_sigma_db: float = 0.5
    angle_sigma_db: float = 1.0
    beam_sigma: float = 0.05
    fading_sigma_db: float = 2.0
    p_miss: float = 0.05
    p_false: float = 0.01
    _base: SensorModel = field(init=False, repr=False, compare=False)
    _ranges: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.belief, SensorModel):
            raise ValueError('belief must be a SensorModel')
        for name in ('tag_sigma_db', 'level_sigma_db', 'angle_sigma_db', 'beam_sigma'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 20.0):
                raise ValueError(f'{name} must be in [0, 20], got {v}')
        if isinstance(self.belief, LinkBudgetModel):
            base = with_edges(self.belief, softness_db=self.softness_db)
        else:
            base = link_budget_like(self.belief, softness_db=self.softness_db)
        base = TruthReader(base, p_miss=self.p_miss, p_false=self.p_false,
                           fading_sigma_db=self.fading_sigma_db, fading_per='read')
        object.__setattr__(self, '_base', base)
        object.__setattr__(self, '_ranges', nominal_read_ranges(base).mean(axis=1))
        PerTagScale(base, 'dipole', max_tilt=self.max_tilt)  # validates max_tilt

    @property
    def base(self) -> SensorModel:
        """The per-run-constant part: the link-budget reader with misses, false reads, fade."""
        return self._base

    def __call__(self, rng: np.random.Generator) -> SensorModel:
        n_i, n_a = self.belief.plan.shape
        tag = PerTagScale(self._base, 'dipole', max_tilt=self.max_tilt).draw_scale(rng)
        tag *= 10.0 ** (self.tag_sigma_db * rng.standard_normal() / 20.0)
        level = 10.0 ** (self.level_sigma_db * rng.standard_normal(n_i) / 20.0)
        angle = 10.0 ** (self.angle_sigma_db * rng.standard_normal(n_a) / 20.0)
        beam = float(np.exp(self.beam_sigma * rng.standard_normal()))
        # keep the read ranges growing with power whatever the level draws
        ranges = self._ranges
        grown = np.maximum.accumulate(ranges * tag * level)
        return TruthReader(self._base, level_scale=grown / ranges, angle_scale=angle,
                           beam_scale=beam)


def realistic(belief: SensorModel, **kwargs: Any) -> Realistic:
    """The ``realistic`` preset's factory for a belief (keyword arguments: Realistic's)."""
    return Realistic(belief, **kwargs)
