"""Readers as physics makes them: a simulated reader written from the link budget.

A :class:`PhysicalReader` decides every read of a scan from the two links of a passive UHF
tag, not from the localizer's model (this module imports nothing of
:mod:`rfid_core.sensor_model` but the :class:`~rfid_core.sensor_model.ScanPlan`, the list of
levels and angles a scan reads, and nothing of :mod:`rfid_sim.truth_readers` or
:mod:`rfid_core.rssi`). A :class:`PhysicalFamily` is a distribution of such readers (one draw
per tag, per Monte Carlo run); :data:`FAMILIES` holds the presets ``careful``, ``typical`` and
``cluttered``.

The forward link (power at the tag's chip, dBm; the tag answers when it reaches the chip's
sensitivity; Friis, and the read-range equation of Rao, Nikitin & Lam, "Antenna design for
UHF RFID tags: a review and a practical application", IEEE TAP 53(12), 2005; Nikitin & Rao,
"Theory and measurement of backscattering from RFID tags", IEEE AP Magazine 48(6), 2006):

    P_tag = P_tx,i - L_cable + G_r(phi) - L_pol + G_tag + dG_tag - L_object - PL_f(r) + F

and the reverse link, the backscatter the module reports as RSSI (both ways through the same
antenna, tag and channel, hence twice the gains and the fade; Griffin & Durgin, "Complete
link budgets for backscatter-radio and RFID systems", IEEE AP Magazine 51(2), 2009):

    P_rx = P_tx,i - 2 L_cable + 2 (G_r(phi) - L_pol + G_tag + dG_tag - L_object) + L_match
           - PL_f(r) - PL_r(r) - L_mod + 2 F + offset

Every magnitude, and where it comes from (a "judgement" is ours, not a source's):

* Frequency 915 MHz (the US 902-928 MHz band the M100 hops in): lambda = 0.328 m.
* Transmit power per level: ``P_tx,i = power_offset_dbm + intensity_i`` (the reader node's
  ``serial.power_offset_dbm``, 12 dBm in the robot file: 2.96 to 24 dBm for the default eight
  levels), plus a module error common to all levels and a per-level step error. The ThingMagic
  Nano design guide (RF output power) states an output accuracy of +-1 dB for a module that
  takes its power in 0.01 dB steps; the presets draw the common error within that and per-level
  errors of 0.1 to 0.5 dB (2 to 12 % in power; judgement).
* Reader antenna: a circularly polarised patch, peak gain ``antenna_gain_dbic`` 8 dBic, half
  power beam width 60 to 90 deg, front-to-back 10 to 20 dB (reader patch datasheets such as
  Laird's S9028PCL give 60-90 deg and 6-9 dBic; judgement within that). The main lobe is
  ``cos^q(phi)`` in power with q set so the pattern is exactly -3 dB at +-HPBW/2, floored at
  the front-to-back ratio (and that floor behind the antenna). A mount error turns the
  boresight by N(0, sigma) (1 to 5 deg, judgement).
* ``L_pol`` 3 dB: a circularly polarised reader antenna and a linear dipole tag (the usual
  pairing; Nikitin & Rao, "Helical antenna for handheld UHF RFID reader", IEEE RFID 2010, on
  why readers are circular: most tags are linear dipoles); 3 dB is the textbook CP-to-linear
  mismatch. ``L_cable`` 1 dB (judgement).
* Tag: a half-wave dipole, ``G_tag`` 2.15 dBi (Balanis, "Antenna Theory"); chip sensitivity
  ``tag_sensitivity_dbm`` -18 dBm (Impinj Monza 4: -19.5 dBm single port; Monza R6: up to
  -22.1 dBm, both with a dipole, per their datasheets; -18 leaves a little for inlays that
  are not the best). ``dG_tag``: per tag, N(0, sigma) dB for orientation, the material it is
  on and detuning (1 to 3.5 dB; judgement). ``L_object``: the one constant fitted rather than
  taken from a source: it puts the fade-free, boresight read range of the median tag at the
  level ``ref_intensity_db`` (the paper's 3 dB) at ``ref_range_m`` (the paper's 1 m), 7.5 dB
  with the figures above. Without it the same module would read 2.4 times further (a tag in
  free space; :func:`analysis`). A share ``L_match`` of it (``match_share``, half: judgement)
  is the chip's impedance mismatch, the power transfer coefficient tau of Rao, Nikitin & Lam's
  read-range equation, which costs the forward link only; the rest is gain the tag loses on
  its object, both ways. How it splits sets the RSSI's absolute level for given read ranges
  (+-3.7 dB between "all mismatch" and "all gain"), one reason a module's RSSI needs an
  offset calibrated or learnt.
* Path loss: free space up to ``break_m`` (1 m), then the log-distance law with the room's
  exponent n (Rappaport, "Wireless Communications", the log-distance model and its table of
  exponents: 2 in free space, 1.6 to 1.8 in a building with line of sight, 2 to 3 obstructed
  in a factory; the presets take 1.9 to 2.1, 2.2 to 2.5 and 2.8 to 3.0, judgement):
  ``PL(r) = FSPL(d0) + 10 n log10(r / d0)`` beyond ``d0``. The reverse link has its own
  exponent (``reverse_exponent``: the same path, judged slightly worse in clutter).
  Read range therefore grows ``10^(dB / (10 n))`` per dB of power beyond 1 m (x sqrt(2) per
  3 dB in free space).
* Multipath fading: the channel's complex gain is Rician, ``h = sqrt(K/(K+1)) +
  sqrt(1/(K+1)) w`` with ``w ~ CN(0, 1)``, and ``F = 10 log10 |h|^2`` (mean power 1).
  The stddev of F is 1.4 to 2.0 dB for K from 20 to 10 (the careful preset), 3.3 to 4.4 dB
  for K 4 to 2 (typical), 5.1 to 5.6 dB for K 1 to 0 (cluttered; Rayleigh at 0, whose 1 % of
  reads fade 20 dB); Griffin & Durgin 2009 on why a backscatter link needs a fade margin of
  its own and why the monostatic link fades twice. ``w`` is the sum of three independent
  parts with weights summing to 1: a part fixed by the tag's position relative to the
  antenna (a sum of plane waves from random directions, drawn once per reader: any point's
  value is exactly CN(0, 1) and two points d apart correlate as J0(2 pi d / lambda), Clarke's
  model), a part per antenna angle of a scan (turning the patch reweights the paths) and a
  part per read (the reader hops channels between reads, which decorrelates the fades; FCC
  902-928 MHz hopping). The complex correlation of two reads is the sum of the weights they
  share (same angle: position + angle; other angle: position).
* Reverse link: ``L_mod`` 6 dB (Griffin & Durgin's modulation factor, 1/4 for a chip
  switching between a matched and a shorted state); the module's RSSI offset is unknown,
  uniform within +-``rssi_offset_db`` (0 to 6 dB; judgement); receiver noise of 0.5 dB
  (judgement); quantised to whole dBm and clipped to -128..127 (the M100's signed byte);
  saturated at ``rssi_saturation_dbm`` (-25 to -30 dBm, judgement: a receiver compresses
  well before its own transmit level); a read whose backscatter is below the module's
  sensitivity ``reader_sensitivity_dbm`` is not heard (ThingMagic Nano design guide: -45 to
  -57 dBm at +27 dBm depending on the link's Miller factor, tags answering sporadically 5 dB
  below; -65 to -75 dBm here, judgement: the M100 does not state its own).
* Near field: inside ``near_field_m`` (0.1 m, about the reactive near-field boundary
  0.62 sqrt(D^3 / lambda) of a 20 cm patch, Balanis) the far-field law no longer holds; the
  path loss is held at its value there and the pattern's roll-off fades out towards the
  antenna (judgement: a tag against the antenna couples at any angle).
* False reads: a reflector inside the beam (a wall, a shelf, the floor) can carry a read the
  direct path does not (the tag outside the beam or behind the antenna): with probability
  ``p_false`` (0 to 2 %, judgement) a read the direct links do not close is heard if the links
  close by the reflector, i.e. at the antenna's peak gain less ``reflection_loss_db`` (6 dB
  each way, judgement: the reflector's loss and the longer path) at the tag's range, with
  the RSSI of that path. A reflection therefore never makes a low level hear a tag beyond
  that level's reach; misses ``p_miss`` (lost inventory rounds, 0 to 5 %; judgement).

What the localizer needs of a truth is the narrow interface of :meth:`PhysicalReader.sample`
and :meth:`PhysicalReader.sample_with_rssi`: found / not found and RSSI (NaN where not found)
per (level, angle) of a scan, for tags at positions relative to the antenna (base frame,
REP 103). Everything here is a frozen dataclass of numbers: it pickles into a process pool.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any

import numpy as np

from rfid_core.sensor_model import ScanPlan

SPEED_OF_LIGHT = 299_792_458.0
FREQUENCY_HZ = 915e6
WAVELENGTH = SPEED_OF_LIGHT / FREQUENCY_HZ
RSSI_MIN_DBM = -128
RSSI_MAX_DBM = 127
# Plane waves of the position-fixed fading field (Clarke's model)
FIELD_WAVES = 32
# The floor of |h|^2 (a fade deeper than 60 dB is as good as none heard)
_MIN_POWER_GAIN = 1e-6
# The robot file's transmit power at intensity 0 dB (rfid_bringup/config/robot.yaml)
ROBOT_POWER_OFFSET_DBM = 12.0


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _check(name: str, value: Any, lo: float, hi: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if isinstance(value, bool) or not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f'{name} must be in [{lo:g}, {hi:g}], got {value!r}')
    return v


def fspl_db(r: Any) -> np.ndarray:
    """Free-space path loss (dB) at ``r`` m, 915 MHz: 20 log10(4 pi r / lambda)."""
    return 20.0 * np.log10(4.0 * math.pi * np.asarray(r, dtype=float) / WAVELENGTH)


def cos_exponent(hpbw: float) -> float:
    """The q of a ``cos^q`` power pattern that is -3 dB at +-hpbw/2 (rad)."""
    return math.log(0.5) / math.log(math.cos(0.5 * hpbw))


def rician_db_samples(k_factor: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` independent fades (dB) of a Rician channel of K factor ``k_factor``."""
    w = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / math.sqrt(2.0)
    h = math.sqrt(k_factor / (k_factor + 1.0)) + w / math.sqrt(k_factor + 1.0)
    return 10.0 * np.log10(np.maximum(np.abs(h) ** 2, _MIN_POWER_GAIN))


@dataclass(frozen=True)
class PhysicalReader:
    """One reader, antenna, room and tag (a draw of a :class:`PhysicalFamily`).

    ``tx_dbm``: the power each level really sends (dBm, one per intensity of ``plan``).
    ``waves``: the position-fixed fading field, a (FIELD_WAVES, 4) array of plane waves
    (direction x, y; complex amplitude re, im). ``rssi_stream``: where the RSSI's receiver
    noise comes from (None: the reads' generator, after every draw that decides a read, so the
    codes are the same with or without RSSI).
    """

    plan: ScanPlan
    tx_dbm: tuple[float, ...]
    antenna_gain_dbic: float = 8.0
    hpbw: float = math.radians(70.0)
    front_to_back_db: float = 20.0
    boresight_error: float = 0.0
    pol_loss_db: float = 3.0
    cable_loss_db: float = 1.0
    tag_gain_dbi: float = 2.15
    tag_offset_db: float = 0.0
    object_loss_db: float = 7.5
    match_share: float = 0.5
    tag_sensitivity_dbm: float = -18.0
    exponent: float = 2.0
    reverse_exponent: float = 2.0
    break_m: float = 1.0
    k_factor: float = 10.0
    w_position: float = 0.5
    w_angle: float = 0.2
    waves: tuple[tuple[float, float, float, float], ...] = ()
    modulation_loss_db: float = 6.0
    rssi_offset_db: float = 0.0
    rssi_noise_db: float = 0.5
    rssi_saturation_dbm: float = -25.0
    reader_sensitivity_dbm: float = -75.0
    near_field_m: float = 0.1
    p_false: float = 0.0
    p_miss: float = 0.0
    reflection_loss_db: float = 6.0
    rssi_stream: np.random.Generator | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.plan, ScanPlan):
            raise ValueError('plan must be a ScanPlan')
        tx = tuple(_check(f'tx_dbm[{i}]', v, -30.0, 40.0) for i, v in enumerate(self.tx_dbm))
        if len(tx) != self.plan.n_intensities:
            raise ValueError(f'tx_dbm needs one power per intensity '
                             f'({self.plan.n_intensities}), got {len(tx)}')
        object.__setattr__(self, 'tx_dbm', tx)
        _check('hpbw', self.hpbw, math.radians(10.0), math.radians(170.0))
        _check('front_to_back_db', self.front_to_back_db, 0.0, 60.0)
        _check('exponent', self.exponent, 1.0, 6.0)
        _check('reverse_exponent', self.reverse_exponent, 1.0, 6.0)
        _check('break_m', self.break_m, 0.01, 100.0)
        _check('near_field_m', self.near_field_m, 0.001, 1.0)
        _check('k_factor', self.k_factor, 0.0, 1e6)
        _check('w_position', self.w_position, 0.0, 1.0)
        _check('w_angle', self.w_angle, 0.0, 1.0)
        if self.w_position + self.w_angle > 1.0 + 1e-12:
            raise ValueError('w_position + w_angle must be <= 1 (the rest is per read)')
        _check('match_share', self.match_share, 0.0, 1.0)
        _check('p_false', self.p_false, 0.0, 0.5)
        _check('p_miss', self.p_miss, 0.0, 0.5)
        _check('rssi_noise_db', self.rssi_noise_db, 0.0, 50.0)
        for name in ('antenna_gain_dbic', 'pol_loss_db', 'cable_loss_db', 'tag_gain_dbi',
                     'tag_offset_db', 'object_loss_db', 'tag_sensitivity_dbm',
                     'modulation_loss_db', 'rssi_offset_db', 'rssi_saturation_dbm',
                     'reader_sensitivity_dbm', 'reflection_loss_db', 'boresight_error'):
            _check(name, getattr(self, name), -200.0, 200.0)
        waves = np.asarray(self.waves, dtype=float).reshape(-1, 4) if len(self.waves) else \
            np.zeros((0, 4))
        object.__setattr__(self, '_waves', waves)

    # -- the links ---------------------------------------------------------------------------

    def gain_db(self, off_boresight: Any, r: Any = math.inf) -> np.ndarray:
        """The antenna's gain (dBic) ``off_boresight`` rad off its boresight, at range ``r``
        (inside the near field the roll-off fades out towards the antenna)."""
        phi = np.abs(np.asarray(off_boresight, dtype=float))
        q = cos_exponent(self.hpbw)
        floor = 10.0 ** (-self.front_to_back_db / 10.0)
        c = np.cos(np.minimum(phi, 0.5 * math.pi))
        rel = np.where(phi < 0.5 * math.pi, np.maximum(c, 0.0) ** q, 0.0)
        loss = -10.0 * np.log10(np.maximum(rel, floor))
        near = np.clip(np.asarray(r, dtype=float) / self.near_field_m, 0.0, 1.0)
        return self.antenna_gain_dbic - loss * near

    def path_loss_db(self, r: Any, reverse: bool = False) -> np.ndarray:
        """One-way path loss (dB): free space to ``break_m``, the room's exponent beyond;
        held at its value at ``near_field_m`` closer in."""
        n = self.reverse_exponent if reverse else self.exponent
        rr = np.maximum(np.asarray(r, dtype=float), self.near_field_m)
        d0 = self.break_m
        return np.where(rr <= d0, fspl_db(rr),
                        fspl_db(d0) + 10.0 * n * np.log10(np.maximum(rr, d0) / d0))

    @property
    def link_db(self) -> float:
        """The forward link's constant besides power, antenna gain and path loss (dB)."""
        return (-self.cable_loss_db - self.pol_loss_db + self.tag_gain_dbi
                + self.tag_offset_db - self.object_loss_db)

    def read_range(self, level: int, off_boresight: float = 0.0) -> float:
        """Where the fade-free forward link closes (m) at ``level``: P_tag = sensitivity."""
        budget = (self.tx_dbm[level] + float(self.gain_db(off_boresight)) + self.link_db
                  - self.tag_sensitivity_dbm)
        return self._range_for_loss(budget, self.exponent)

    def _range_for_loss(self, loss_db: float, n: float) -> float:
        d0 = self.break_m
        at_break = float(fspl_db(d0))
        if loss_db <= at_break:
            return max(WAVELENGTH / (4.0 * math.pi) * 10.0 ** (loss_db / 20.0), 0.0)
        return d0 * 10.0 ** ((loss_db - at_break) / (10.0 * n))

    @property
    def max_range(self) -> float:
        """Beyond this no read closes, whatever the fade (a 20 dB up-fade on boresight)."""
        budget = (max(self.tx_dbm) + self.antenna_gain_dbic + self.link_db + 20.0
                  - self.tag_sensitivity_dbm)
        return self._range_for_loss(budget, self.exponent)

    # -- fading ------------------------------------------------------------------------------

    def position_field(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The position-fixed part of the scatter at tags (x, y): complex, CN(0, 1) per point
        over the reader's draw (zeros without a field)."""
        w = self._waves  # type: ignore[attr-defined]
        if w.shape[0] == 0:
            return np.zeros(np.shape(x), dtype=complex)
        k = 2.0 * math.pi / WAVELENGTH
        phase = k * (x[..., None] * w[:, 0] + y[..., None] * w[:, 1])
        amp = w[:, 2] + 1j * w[:, 3]
        return np.sum(amp * np.exp(1j * phase), axis=-1) / math.sqrt(w.shape[0])

    def fade_db(self, x: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One scan's fades F (dB), shape ``x.shape + plan.shape``."""
        n_i, n_a = self.plan.shape
        shape = np.shape(x)

        def cn(s: tuple[int, ...]) -> np.ndarray:
            return (rng.standard_normal(s) + 1j * rng.standard_normal(s)) / math.sqrt(2.0)

        w_read = max(0.0, 1.0 - self.w_position - self.w_angle)
        scatter = (math.sqrt(self.w_position) * self.position_field(x, y)[..., None, None]
                   + math.sqrt(self.w_angle) * cn(shape + (1, n_a))
                   + math.sqrt(w_read) * cn(shape + (n_i, n_a)))
        k = self.k_factor
        h = math.sqrt(k / (k + 1.0)) + scatter / math.sqrt(k + 1.0)
        return 10.0 * np.log10(np.maximum(np.abs(h) ** 2, _MIN_POWER_GAIN))

    # -- reads -------------------------------------------------------------------------------

    def _off_boresight(self, bearing: np.ndarray) -> np.ndarray:
        a = np.asarray(self.plan.angles) + self.boresight_error
        return np.abs(_wrap(bearing[..., None] - a))

    def links(self, x: Any, y: Any, fade: np.ndarray | float = 0.0, reflected: bool = False
              ) -> tuple[np.ndarray, np.ndarray]:
        """(P_tag, P_rx) in dBm for tags at x, y with fades ``fade`` (dB), shape
        ``x.shape + plan.shape``; P_rx before the module's noise, clipping and rounding.
        ``reflected``: by a reflector inside the beam instead of the direct path (the peak
        gain less ``reflection_loss_db`` each way)."""
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        r = np.hypot(xa, ya)
        if reflected:
            g = np.full(r.shape + (1, self.plan.n_angles),
                        self.antenna_gain_dbic - self.reflection_loss_db)
        else:
            off = self._off_boresight(np.arctan2(ya, xa))[..., None, :]
            g = self.gain_db(off, r[..., None, None])
        tx = np.asarray(self.tx_dbm)[:, None]
        pl_f = self.path_loss_db(r)[..., None, None]
        pl_r = self.path_loss_db(r, reverse=True)[..., None, None]
        p_tag = tx + g + self.link_db - pl_f + fade
        # both ways through the cable, the antenna, the polarisation mismatch and the tag
        p_rx = (tx + 2.0 * (g + self.link_db) + self.match_share * self.object_loss_db
                - pl_f - pl_r - self.modulation_loss_db + 2.0 * fade + self.rssi_offset_db)
        return p_tag, p_rx

    def sample_with_rssi(self, x: Any, y: Any, rng: np.random.Generator,
                         with_rssi: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """One scan for tags at ``x, y`` (m, antenna frame): (found, rssi) of shape
        ``x.shape + plan.shape``, rssi in whole dBm, NaN where not found. The draws that
        decide the reads come first from ``rng``; the RSSI noise then from
        :attr:`rssi_stream` (or ``rng``), so the codes do not depend on ``with_rssi``."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError('rng must be a numpy.random.Generator')
        xa = np.atleast_1d(np.asarray(x, dtype=float))
        ya = np.atleast_1d(np.asarray(y, dtype=float))
        if xa.shape != ya.shape or not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
            raise ValueError('x and y must be finite and of one shape')
        fade = self.fade_db(xa, ya, rng)
        p_tag, p_rx = self.links(xa, ya, fade)
        closes = (p_tag >= self.tag_sensitivity_dbm) & (p_rx >= self.reader_sensitivity_dbm)
        q_tag, q_rx = self.links(xa, ya, fade, reflected=True)
        echo = (q_tag >= self.tag_sensitivity_dbm) & (q_rx >= self.reader_sensitivity_dbm)
        u_miss = rng.random(closes.shape)
        u_false = rng.random(closes.shape)
        heard = closes & (u_miss >= self.p_miss)
        false = ~closes & echo & (u_false < self.p_false)
        found = heard | false
        if not with_rssi:
            return found, np.full(found.shape, np.nan)
        stream = self.rssi_stream if self.rssi_stream is not None else rng
        noise = self.rssi_noise_db * stream.standard_normal(found.shape)
        level = np.minimum(np.where(false, q_rx, p_rx) + noise, self.rssi_saturation_dbm)
        rssi = np.clip(np.round(level), RSSI_MIN_DBM, RSSI_MAX_DBM)
        return found, np.where(found, rssi, np.nan)

    def sample(self, x: Any, y: Any, rng: np.random.Generator) -> np.ndarray:
        """One scan's found flags (the same draws as :meth:`sample_with_rssi`)."""
        return self.sample_with_rssi(x, y, rng, with_rssi=False)[0]

    def with_rssi(self, stream: np.random.Generator | None = None, offset_db: float = 0.0,
                  noise_db: float | None = None) -> PhysicalReader:
        """A copy whose RSSI noise comes from ``stream``, ``offset_db`` added to its offset,
        ``noise_db`` replacing its receiver noise (None keeps it)."""
        return replace(self, rssi_stream=stream,
                       rssi_offset_db=self.rssi_offset_db + float(offset_db),
                       rssi_noise_db=self.rssi_noise_db if noise_db is None else noise_db)

    def describe(self) -> dict[str, Any]:
        """The draw's numbers, JSON-able (the field's plane waves left out)."""
        return {'model': 'physical', 'intensities_db': list(self.plan.intensities_db),
                'tx_dbm': list(self.tx_dbm), 'hpbw_deg': math.degrees(self.hpbw),
                'front_to_back_db': self.front_to_back_db,
                'boresight_error_deg': math.degrees(self.boresight_error),
                'tag_offset_db': self.tag_offset_db, 'exponent': self.exponent,
                'reverse_exponent': self.reverse_exponent, 'k_factor': self.k_factor,
                'rssi_offset_db': self.rssi_offset_db, 'p_false': self.p_false,
                'p_miss': self.p_miss,
                'read_ranges_m': [self.read_range(i) for i in range(self.plan.n_intensities)]}


def _uniform(rng: np.random.Generator, span: tuple[float, float]) -> float:
    lo, hi = span
    return lo if hi == lo else float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class PhysicalFamily:
    """A distribution of physical readers: :meth:`__call__` draws one (a tag, its reader,
    its room) from a generator. Spans are uniform (lo, hi); sigmas Gaussian.

    ``power_offset_dbm``: dBm at intensity 0 (the reader node's ``serial.power_offset_dbm``);
    the plan's intensities are added. ``object_loss_db`` is derived: it puts the median tag's
    fade-free boresight read range at ``ref_intensity_db`` at ``ref_range_m``.
    """

    name: str
    plan: ScanPlan
    power_offset_dbm: float = ROBOT_POWER_OFFSET_DBM
    module_error_db: float = 0.0          # common transmit error, uniform +-
    step_sigma_db: float = 0.0            # per-level transmit error
    hpbw_deg: tuple[float, float] = (70.0, 70.0)
    front_to_back_db: tuple[float, float] = (20.0, 20.0)
    boresight_sigma_deg: float = 0.0
    antenna_gain_dbic: float = 8.0
    tag_sensitivity_dbm: float = -18.0
    tag_sigma_db: float = 0.0
    exponent: tuple[float, float] = (2.0, 2.0)
    reverse_extra: tuple[float, float] = (0.0, 0.0)   # reverse exponent - forward exponent
    k_factor: tuple[float, float] = (10.0, 10.0)
    w_position: float = 0.5
    w_angle: float = 0.2
    rssi_offset_db: float = 0.0           # uniform +-
    rssi_saturation_dbm: float = -25.0
    reader_sensitivity_dbm: float = -75.0
    p_false: float = 0.0
    p_miss: float = 0.0
    ref_intensity_db: float = 3.0
    ref_range_m: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.plan, ScanPlan):
            raise ValueError('plan must be a ScanPlan')
        for name in ('hpbw_deg', 'front_to_back_db', 'exponent', 'reverse_extra',
                     'k_factor'):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f'{name} must be a span (lo <= hi), got {(lo, hi)}')
        self.nominal()  # validates the rest through PhysicalReader

    @property
    def object_loss_db(self) -> float:
        """The tag-on-its-object loss that puts the reference read range where it is."""
        budget = (self.power_offset_dbm + self.ref_intensity_db + self.antenna_gain_dbic
                  - PhysicalReader.cable_loss_db - PhysicalReader.pol_loss_db
                  + PhysicalReader.tag_gain_dbi - self.tag_sensitivity_dbm)
        # ref_range_m inside the break distance: the loss there is free space's
        return float(budget - fspl_db(self.ref_range_m))

    def nominal(self) -> PhysicalReader:
        """The family's median reader: no errors, mid-span values, no field."""
        def mid(s: tuple[float, float]) -> float:
            return 0.5 * (s[0] + s[1])

        n = mid(self.exponent)
        return PhysicalReader(
            self.plan, tuple(self.power_offset_dbm + i for i in self.plan.intensities_db),
            antenna_gain_dbic=self.antenna_gain_dbic, hpbw=math.radians(mid(self.hpbw_deg)),
            front_to_back_db=mid(self.front_to_back_db),
            object_loss_db=self.object_loss_db, tag_sensitivity_dbm=self.tag_sensitivity_dbm,
            exponent=n, reverse_exponent=n + mid(self.reverse_extra),
            k_factor=mid(self.k_factor), w_position=self.w_position, w_angle=self.w_angle,
            rssi_saturation_dbm=self.rssi_saturation_dbm,
            reader_sensitivity_dbm=self.reader_sensitivity_dbm, p_false=self.p_false,
            p_miss=self.p_miss)

    def __call__(self, rng: np.random.Generator) -> PhysicalReader:
        n_i = self.plan.n_intensities
        common = _uniform(rng, (-self.module_error_db, self.module_error_db))
        steps = self.step_sigma_db * rng.standard_normal(n_i)
        tx = tuple(float(self.power_offset_dbm + i + common + e)
                   for i, e in zip(self.plan.intensities_db, steps, strict=True))
        n = _uniform(rng, self.exponent)
        u = rng.uniform(0.0, 2.0 * math.pi, FIELD_WAVES)
        amp = rng.standard_normal((FIELD_WAVES, 2)) / math.sqrt(2.0)
        waves = tuple((float(math.cos(a)), float(math.sin(a)), float(c[0]), float(c[1]))
                      for a, c in zip(u, amp, strict=True))
        return PhysicalReader(
            self.plan, tx, antenna_gain_dbic=self.antenna_gain_dbic,
            hpbw=math.radians(_uniform(rng, self.hpbw_deg)),
            front_to_back_db=_uniform(rng, self.front_to_back_db),
            boresight_error=math.radians(self.boresight_sigma_deg * rng.standard_normal()),
            tag_offset_db=float(self.tag_sigma_db * rng.standard_normal()),
            object_loss_db=self.object_loss_db, tag_sensitivity_dbm=self.tag_sensitivity_dbm,
            exponent=n, reverse_exponent=n + _uniform(rng, self.reverse_extra),
            k_factor=_uniform(rng, self.k_factor), w_position=self.w_position,
            w_angle=self.w_angle, waves=waves,
            rssi_offset_db=_uniform(rng, (-self.rssi_offset_db, self.rssi_offset_db)),
            rssi_saturation_dbm=self.rssi_saturation_dbm,
            reader_sensitivity_dbm=self.reader_sensitivity_dbm, p_false=self.p_false,
            p_miss=self.p_miss)


# The presets (magnitudes and sources: the module docstring). careful: a site laid out with
# care (free-space-like room, strong line of sight, an exact module); typical: a typical room;
# cluttered: a cluttered one (deep fades, reflections that answer).
_PRESETS: dict[str, dict[str, Any]] = {
    'careful': dict(module_error_db=0.0, step_sigma_db=0.1, hpbw_deg=(68.0, 72.0),
                    front_to_back_db=(18.0, 22.0), boresight_sigma_deg=1.0, tag_sigma_db=1.0,
                    exponent=(1.9, 2.1), reverse_extra=(0.0, 0.0), k_factor=(10.0, 20.0),
                    rssi_offset_db=0.0, rssi_saturation_dbm=-25.0,
                    reader_sensitivity_dbm=-75.0, p_false=0.0, p_miss=0.0),
    'typical': dict(module_error_db=1.0, step_sigma_db=0.3, hpbw_deg=(70.0, 90.0),
                    front_to_back_db=(15.0, 20.0), boresight_sigma_deg=3.0, tag_sigma_db=2.5,
                    exponent=(2.2, 2.5), reverse_extra=(0.0, 0.2), k_factor=(2.0, 4.0),
                    rssi_offset_db=4.0, rssi_saturation_dbm=-30.0,
                    reader_sensitivity_dbm=-70.0, p_false=0.005, p_miss=0.02),
    'cluttered': dict(module_error_db=1.0, step_sigma_db=0.5, hpbw_deg=(60.0, 90.0),
                      front_to_back_db=(10.0, 15.0), boresight_sigma_deg=5.0,
                      tag_sigma_db=3.5, exponent=(2.8, 3.0), reverse_extra=(0.0, 0.3),
                      k_factor=(0.0, 1.0), rssi_offset_db=6.0, rssi_saturation_dbm=-30.0,
                      reader_sensitivity_dbm=-65.0, p_false=0.02, p_miss=0.05),
}
FAMILIES: tuple[str, ...] = tuple(_PRESETS)


def family(name: str, plan: ScanPlan, **changes: Any) -> PhysicalFamily:
    """The preset ``name`` of :data:`FAMILIES` for ``plan`` (``changes``: fields replaced)."""
    if name not in _PRESETS:
        raise ValueError(f'unknown physical reader {name!r}; known: {", ".join(FAMILIES)}')
    return PhysicalFamily(name, plan, **{**_PRESETS[name], **changes})


def analysis(plan: ScanPlan, belief_ranges: Any = None,
             power_offset_dbm: float = ROBOT_POWER_OFFSET_DBM) -> list[dict[str, Any]]:
    """Per level: transmit power and the fade-free boresight read range of each preset's
    median reader (and of the same module and tag in free space without the object loss),
    beside ``belief_ranges`` if given. What "choose the default from the link budget" means."""
    rows = []
    nominal = {n: family(n, plan, power_offset_dbm=power_offset_dbm).nominal()
               for n in FAMILIES}
    bare = replace(nominal['careful'], object_loss_db=0.0, exponent=2.0)
    for i, level in enumerate(plan.intensities_db):
        row: dict[str, Any] = {'intensity_db': level, 'tx_dbm': power_offset_dbm + level,
                               'free_space_no_object_m': bare.read_range(i)}
        row.update({f'{n}_m': nominal[n].read_range(i) for n in FAMILIES})
        if belief_ranges is not None:
            row['belief_m'] = float(np.asarray(belief_ranges)[i])
        rows.append(row)
    return rows
