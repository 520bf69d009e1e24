"""The global solver of the planner's horizon problem (ROS-free).

A :class:`Problem` is the numeric form of a configuration: per-window weights, the gate
radius, the limits. The state is the target relative to the robot, range ``r`` and bearing
``b``; window ``j`` turns by ``h_j`` then drives ``d_j`` (see
:func:`rfid_core.kinematics.relative_after`) and costs

    w_theta[j] |b_j| [gate_heading -> r_j > gate] + w_r[j] r_j [r_j > gate]

(:func:`stage_cost`, the one place it is written). :func:`solve` minimises the sum over
the horizon, either over the headings alone (``fixed`` distances) or over headings and
distances within the limits:

1. structure-aware candidates (:func:`options`: aim at the target, the stand-off and
   stop-circle geometry, 0, the turn limits, +-pi), expanded window by window;
2. a lower bound (no plan gets nearer than the distance it may drive) certifies most solves
   at once;
3. otherwise a vectorised grid and a multi-start pattern search (:class:`_Search`), in
   which the last window of every point is completed by its best structural option.

Many controls can share the optimal cost (e.g. every heading that ends inside the circle);
the tie-break is deterministic: the smallest total turn, then the shortest total distance,
then the most progress in the first window. The modes (:mod:`rfid_mpc_planner.modes`,
:mod:`rfid_mpc_planner.robust`) choose what to fix and call :func:`solve`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import functools
import math

import numpy as np

from rfid_core.kinematics import relative_after
from rfid_core.settings import real
from rfid_core.units import wrap_angle
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.geometry import band_edges, closest_approach, entry_distance, tangents, track

# --- tolerances -----------------------------------------------------------------------------
# Costs are sums of a few terms of order 1 whose rollout rounds at about 1e-15: plans within
# this (relative or absolute) of each other are equally good and the tie-break decides,
# while any difference a robot could act on (a nanoradian, a nanometre) is far larger.
_TIE_TOL = 1e-9
# Geometric targets (aim at the stand-off, the stop circle, the gate) sit this far inside a
# radius, so the rounding of the rollout cannot put the end point on the wrong side of it;
# the clearance target sits as far outside. 1e-9 relative is ~1e-10 m on a 0.1 m circle.
_INSIDE = 1.0 - 1e-9
_OUTSIDE = 1.0 + 1e-9
# Relative slack on the turn, distance and clearance limits: a control exactly on a limit
# after arithmetic (clipping, wrapping) is within a few hundred ulps of it, and must pass.
_LIMIT_SLACK = 1e-12
# Weight of |turn| + distance (per rad, per m) when picking among last-window options of
# equal cost: far below _TIE_TOL, so it only orders ties, the way the final tie-break does.
_PREFER_SMALL = 1e-12
# A pattern-search move is taken only when it lowers the cost by more than rounding, so a
# start does not wander along a flat valley on noise.
_IMPROVE_TOL = 1e-15
# Decimals (nanoradians, nanometres) to which the total turn and distance are rounded before
# the lexicographic tie-break compares them: rounding noise must not decide a tie.
_TIE_DECIMALS = 9
# Decimals to which grid points are rounded to find duplicates among the starts (completed
# points often land on the same optimum).
_DEDUP_DECIMALS = 12

# --- grid and pattern search, by number of decision variables -------------------------------
# The last window is completed exactly, so the grid spans the earlier windows only: 96 points
# over one heading (under 4 deg apart: the completion and the search do the fine work), 900
# over two (30 x 30), 4000 over three (15 per axis). Beyond that the grid stays at 4000 and
# coverage comes from more starts: small problems must be fast, larger ones (free mode, long
# horizons) need more coverage to stay global.
_GRID_POINTS = {1: 96, 2: 900, 3: 4000}
_GRID_POINTS_LARGE = 4000
# Fewest points per grid axis: both limits and the middle.
_MIN_GRID_AXIS = 3
# Pattern-search starts: the best distinct grid points.
_STARTS = {1: 3, 2: 3, 3: 4, 4: 4}
_STARTS_LARGE = 6
# Starts are picked among the best _START_POOL * starts points, so that once duplicates are
# dropped enough distinct ones are left.
_START_POOL = 8
# A start stops when its step (in grid spacings) is below this: at a grid spacing of ~0.1
# rad that is 1e-8 rad or less, finer than any cost difference above _TIE_TOL. The values
# were tuned with the grid sizes; the dense-reference tests (test_mpc) are what shows that
# they are enough.
_MIN_STEP = {1: 1e-8, 2: 1e-7, 3: 1e-8, 4: 1e-8}
_MIN_STEP_LARGE = 1e-9
# Bound on polls per start: a failed poll divides the step by 4096 (below), so a start
# stops after 3 failures; the bound only stops a start that keeps improving on a long valley.
_MAX_ITERATIONS = 80
# Each poll tries every direction at _POLL_SCALES steps 1, 1/8, 1/64, 1/512 of the current
# one, and a poll that fails cuts the step by the whole range (8^4): few polls, each one a
# single vectorised evaluation, instead of many halving ones.
_POLL_RATIO = 0.125
_POLL_SCALES = 4
# Above this many variables the axes and axis pairs miss valleys that bend through more
# coordinates: _EXTRA_DIRECTIONS per variable random unit directions are added, from a fixed
# seed so that solves stay deterministic.
_PAIRS_ENOUGH = 4
_EXTRA_DIRECTIONS = 4
_EXTRA_SEED = 0
# Initial step unit when refine() runs without a grid: a sixteenth of each variable's range.
_FALLBACK_DIVISIONS = 16.0
# Candidate prefixes kept per window for long horizons (the options multiply: about 9 per
# window with fixed distances, about 100 with free ones).
_BEAM = 400


@dataclass(frozen=True)
class Problem:
    """Numeric form of a validated configuration for a given number of windows.

    ``gate`` is the radius inside which a window's range term (and, with ``gate_heading``,
    its heading term) is off; ``max_distance`` caps each drive and ``min_distance`` is the
    clearance along every drive (None: no such limit, as in 'paper' mode where the split
    fixes the distances). ``eps`` (the stop circle) and ``standoff`` shape the candidates.
    Build one with :func:`problem_for`.
    """

    w_theta: tuple[float, ...]
    w_r: tuple[float, ...]
    gate: float
    gate_heading: bool
    max_turn: float
    max_distance: float | None
    min_distance: float | None
    eps: float
    standoff: float

    @property
    def windows(self) -> int:
        return len(self.w_theta)

    def tail(self, start: int) -> Problem:
        """The same problem for the windows from ``start`` on (re-planning after a window)."""
        return replace(self, w_theta=self.w_theta[start:], w_r=self.w_r[start:])


@functools.lru_cache(maxsize=64)
def problem_for(config: MpcConfig) -> Problem:
    """The problem a configuration states.

    'paper' mode gates at the stop circle ``eps`` and takes its distances from the split;
    the other modes choose distances, and gating at ``eps`` would put their cheapest plans
    exactly on the stop circle (a knife edge: a robot ending at ``r == eps`` is neither
    stopped nor moving), so they gate at the stand-off and keep the drive limits.
    """
    paper = config.mode == 'paper'
    return Problem(
        w_theta=tuple(float(w) for w in config.w_theta),
        w_r=tuple(float(w) for w in config.w_r),
        gate=float(config.eps if paper else config.standoff),
        gate_heading=config.gate_heading,
        max_turn=float(config.max_turn),
        max_distance=None if paper else float(config.max_distance),
        min_distance=None if paper else float(config.min_distance),
        eps=float(config.eps),
        standoff=float(config.standoff),
    )


@dataclass(frozen=True)
class Plan:
    """Controls for the whole horizon; only the first window is meant to be applied.

    ``predicted`` holds the target ``(r_j, b_j)`` after each window. An arrived plan has zero
    controls and zero cost: nothing is planned.
    """

    headings: tuple[float, ...]
    distances: tuple[float, ...]
    cost: float
    predicted: tuple[tuple[float, float], ...]
    arrived: bool


def check_state(r: object, bearing: object) -> tuple[float, float]:
    """A validated state: ``r >= 0`` finite, the bearing finite and wrapped to [-pi, pi)."""
    r = real('r', r)
    bearing = real('bearing', bearing)
    if r < 0.0:
        raise ValueError(f'r must be >= 0, got {r}')
    return r, wrap_angle(bearing)


# --- cost -----------------------------------------------------------------------------------

def stage_terms(prob: Problem, j: int, r_next: np.ndarray,
                b_next: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The heading and range terms of window ``j`` that ends at ``(r_next, b_next)``.

    Kept apart so that a caller adding them to a running sum adds them in the same order
    everywhere (floating-point sums depend on it); :func:`stage_cost` is their sum.
    """
    outside = r_next > prob.gate
    heading = prob.w_theta[j] * np.abs(b_next)
    if prob.gate_heading:
        heading = heading * outside
    return heading, prob.w_r[j] * r_next * outside


def stage_cost(prob: Problem, j: int, r_next: np.ndarray, b_next: np.ndarray) -> np.ndarray:
    """The cost term of window ``j`` that ends at ``(r_next, b_next)`` (broadcasting)."""
    heading_term, range_term = stage_terms(prob, j, r_next, b_next)
    return heading_term + range_term


def step(prob: Problem, j: int, rr: np.ndarray, bb: np.ndarray, h: np.ndarray,
         d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One window (broadcasting): new range and bearing, its cost term, and limits kept."""
    r_next, b_next = relative_after(rr, bb, h, d)
    ok = (np.abs(h) <= prob.max_turn + _LIMIT_SLACK) & (d >= 0.0)
    if prob.max_distance is not None:
        ok &= d <= prob.max_distance * (1.0 + _LIMIT_SLACK)
    if prob.min_distance is not None:
        # Closest approach along the straight drive, not just at its end.
        ok &= (closest_approach(rr, bb - h, d, r_next)
               >= prob.min_distance * (1.0 - _LIMIT_SLACK))
    return r_next, b_next, stage_cost(prob, j, r_next, b_next), ok


def rollout(prob: Problem, r: float, b: float, hs: np.ndarray, ds: np.ndarray,
            keep_states: bool = False, windows: int | None = None,
            ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Cost of each row of ``hs``/``ds`` (shape (M, N)); inf where a limit is broken.

    Also returns the states: every one from the start with ``keep_states``, else only the
    last. ``windows`` limits the rollout to the first windows (the rest of a row is ignored).
    """
    m = hs.shape[0]
    n = hs.shape[1] if windows is None else windows
    total = np.zeros(m)
    ok = np.ones(m, dtype=bool)
    rr = np.full(m, r)
    bb = np.full(m, b)
    states = [(rr, bb)]
    for j in range(n):
        rr, bb, term, ok_j = step(prob, j, rr, bb, hs[:, j], ds[:, j])
        total += term
        ok &= ok_j
        if keep_states:
            states.append((rr, bb))
    if not keep_states:
        states = [(rr, bb)]
    return np.where(ok, total, np.inf), states


def make_plan(prob: Problem, r: float, b: float, h: np.ndarray, d: np.ndarray,
              arrived: bool) -> Plan:
    """The :class:`Plan` of controls ``h``, ``d`` from ``(r, b)``, with its predictions."""
    f, states = rollout(prob, r, b, h[None, :], d[None, :], keep_states=True)
    predicted = tuple((float(rs[0]), float(bs[0])) for rs, bs in states[1:])
    return Plan(headings=tuple(float(v) for v in h), distances=tuple(float(v) for v in d),
                cost=0.0 if arrived else float(f[0]), predicted=predicted, arrived=arrived)


def _lower_bound(prob: Problem, r: float, fixed: np.ndarray | None) -> float:
    """No plan can cost less: r_j >= r - (distance available up to window j)."""
    n = prob.windows
    if fixed is not None:
        reach = np.cumsum(fixed)
    else:
        reach = prob.max_distance * np.arange(1, n + 1)
    left = r - reach
    return float(np.sum(np.asarray(prob.w_r) * np.where(left > prob.gate, left, 0.0)))


def _clip_turn(prob: Problem, h: np.ndarray) -> np.ndarray:
    return np.clip(wrap_angle(h), -prob.max_turn, prob.max_turn)


# --- candidates -----------------------------------------------------------------------------

def options(prob: Problem, rr: np.ndarray, bb: np.ndarray,
            d_fixed: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Structure-aware (heading, distance) options of one window per state, shape (M, K).

    Headings: aim at the target, straight on, the turn limits, away, and (fixed distance)
    the turns that end on the gate or the stand-off, or (free distance) the turns whose
    longest drive ends on the gate and the tangents of every circle. Free distances: none,
    the longest, the closest point, and the entry into every circle.
    """
    t = prob.max_turn
    radii = [prob.gate * _INSIDE, prob.standoff * _INSIDE, prob.eps * _INSIDE]
    if prob.min_distance is not None:
        radii.append(prob.min_distance * _OUTSIDE)
    if d_fixed is not None:
        # One array op per quantity: this runs inside every search poll.
        h = np.empty((len(rr), 9))
        h[:, 0] = bb
        h[:, 1] = 0.0
        h[:, 2] = t
        h[:, 3] = -t
        h[:, 4] = bb + math.pi
        h[:, 5:7], h[:, 7:9] = band_edges(rr[:, None], bb[:, None], d_fixed,
                                          np.array(radii[:2]))
        h = _clip_turn(prob, h)
        return h, np.full(h.shape, d_fixed)
    zero = np.zeros_like(rr)
    heads = [bb, zero, zero + t, zero - t, bb + math.pi]
    dmax = prob.max_distance
    heads.extend(band_edges(rr, bb, zero + dmax, prob.gate * _INSIDE))
    for rho in radii:
        heads.extend(tangents(rr, bb, rho))
    h = _clip_turn(prob, np.stack(heads, axis=1))
    along, cross2 = track(rr[:, None], bb[:, None] - h)
    dists = [np.zeros_like(h), np.full_like(h, dmax), along]
    for rho in radii:
        dists.append(entry_distance(along, cross2, rho))
    d = np.clip(np.stack(dists, axis=2), 0.0, dmax)
    k = d.shape[2]
    h = np.repeat(h[:, :, None], k, axis=2)
    return h.reshape(len(rr), -1), d.reshape(len(rr), -1)


def candidates(prob: Problem, r: float, b: float,
               fixed: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The options expanded window by window (the best ``_BEAM`` prefixes kept)."""
    n = prob.windows
    hs = np.zeros((1, 0))
    ds = np.zeros((1, 0))
    rr = np.array([r])
    bb = np.array([b])
    acc = np.zeros(1)
    for j in range(n):
        oh, od = options(prob, rr, bb, None if fixed is None else float(fixed[j]))
        k = oh.shape[1]
        hs = np.concatenate([np.repeat(hs, k, axis=0), oh.reshape(-1, 1)], axis=1)
        ds = np.concatenate([np.repeat(ds, k, axis=0), od.reshape(-1, 1)], axis=1)
        rr, bb = relative_after(np.repeat(rr, k), np.repeat(bb, k), hs[:, -1], ds[:, -1])
        heading_term, range_term = stage_terms(prob, j, rr, bb)
        acc = np.repeat(acc, k) + heading_term + range_term
        if j < n - 1 and len(acc) > _BEAM:
            keep = np.argsort(acc, kind='stable')[:_BEAM]
            hs, ds, rr, bb, acc = hs[keep], ds[keep], rr[keep], bb[keep], acc[keep]
    return hs, ds


# --- search ---------------------------------------------------------------------------------

class _Search:
    """Vectorised global search over one problem instance.

    Every evaluated point is completed: the last window is replaced by the best of its
    structure-aware options when that is cheaper, so the search moves the earlier windows
    and the last one follows exactly (aim, stand-off, stop circle), instead of crawling along
    the curved valleys those conditions make in the full space.
    """

    def __init__(self, prob: Problem, r: float, b: float, fixed: np.ndarray | None):
        self.prob = prob
        self.r = r
        self.b = b
        self.fixed = fixed
        n = prob.windows
        self.n_vars = n if fixed is not None else 2 * n
        lo = [-prob.max_turn] * n
        hi = [prob.max_turn] * n
        if fixed is None:
            lo += [0.0] * n
            hi += [prob.max_distance] * n
        self.lo = np.array(lo)
        self.hi = np.array(hi)
        self.spacing = (self.hi - self.lo) / _FALLBACK_DIVISIONS
        self.xs: list[np.ndarray] = []
        self.fs: list[np.ndarray] = []

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.prob.windows
        if self.fixed is not None:
            return x, np.broadcast_to(self.fixed, x.shape)
        return x[:, :n], x[:, n:]

    def join(self, hs: np.ndarray, ds: np.ndarray) -> np.ndarray:
        return hs if self.fixed is not None else np.concatenate([hs, ds], axis=1)

    def evaluate(self, x: np.ndarray, complete: bool = True) -> tuple[np.ndarray, np.ndarray]:
        prob = self.prob
        if not complete:
            hs, ds = self.split(x)
            f, _ = rollout(prob, self.r, self.b, hs, ds)
            self.xs.append(x)
            self.fs.append(f)
            return x, f
        last = prob.windows - 1
        hs, ds = self.split(x)
        f0, states = rollout(prob, self.r, self.b, hs, ds, windows=last)
        rr, bb = states[-1]
        oh, od = options(prob, rr, bb, None if self.fixed is None else float(self.fixed[last]))
        oh = np.concatenate([hs[:, last:], oh], axis=1)
        od = np.concatenate([ds[:, last:], od], axis=1)
        _, _, term, ok = step(prob, last, rr[:, None], bb[:, None], oh, od)
        f_last = np.where(ok, term, np.inf)
        # Among equal costs prefer the smaller turn, then the shorter drive.
        pick = np.argmin(f_last + _PREFER_SMALL * (np.abs(oh) + od), axis=1)
        rows = np.arange(len(x))
        f = f0 + f_last[rows, pick]
        hs = hs.copy()
        hs[:, last] = oh[rows, pick]
        if self.fixed is None:
            ds = ds.copy()
            ds[:, last] = od[rows, pick]
        x = self.join(hs, ds)
        self.xs.append(x)
        self.fs.append(f)
        return x, f

    def grid(self) -> None:
        # The last window is completed by evaluate(), so the grid spans the earlier ones.
        n_prefix = self.n_vars - self.n_vars // self.prob.windows
        points = _GRID_POINTS.get(n_prefix, _GRID_POINTS_LARGE)
        g = max(_MIN_GRID_AXIS, int(points ** (1.0 / max(n_prefix, 1))))
        axes = [np.linspace(lo, hi, g) for lo, hi in zip(self.lo, self.hi, strict=True)]
        per_window = self.n_vars // self.prob.windows
        last_cols = [k * self.prob.windows + self.prob.windows - 1 for k in range(per_window)]
        for c in last_cols:
            axes[c] = np.array([0.0])
        mesh = np.meshgrid(*axes, indexing='ij')
        self.evaluate(np.stack([m.ravel() for m in mesh], axis=1))
        self.spacing = (self.hi - self.lo) / (g - 1)

    def _directions(self) -> np.ndarray:
        """Poll directions: every axis and every pair of axes, both signs (plus extras)."""
        nv = self.n_vars
        eye = np.eye(nv)
        dirs = [eye, -eye]
        for i in range(nv):
            for j in range(i + 1, nv):
                for si in (1.0, -1.0):
                    for sj in (1.0, -1.0):
                        v = np.zeros(nv)
                        v[i], v[j] = si, sj
                        dirs.append(v[None, :])
        if nv > _PAIRS_ENOUGH:
            extra = np.random.default_rng(_EXTRA_SEED).normal(size=(_EXTRA_DIRECTIONS * nv, nv))
            dirs.append(extra / np.linalg.norm(extra, axis=1, keepdims=True))
        return np.concatenate(dirs)

    def refine(self) -> None:
        x_all = np.concatenate(self.xs)
        f_all = np.concatenate(self.fs)
        n_starts = _STARTS.get(self.n_vars, _STARTS_LARGE)
        min_step = _MIN_STEP.get(self.n_vars, _MIN_STEP_LARGE)
        m = min(len(f_all), _START_POOL * n_starts)
        near = np.argpartition(f_all, m - 1)[:m] if m < len(f_all) else np.arange(m)
        near = near[np.isfinite(f_all[near])]
        if not len(near):
            return
        near = near[np.argsort(f_all[near], kind='stable')]
        _, first = np.unique(np.round(x_all[near], _DEDUP_DECIMALS), axis=0, return_index=True)
        starts = near[np.sort(first)[:n_starts]]
        x = x_all[starts].copy()
        f = f_all[starts].copy()
        s = len(starts)
        nv = self.n_vars
        dirs = self._directions()
        scales = _POLL_RATIO ** np.arange(_POLL_SCALES)
        cut = _POLL_RATIO ** _POLL_SCALES
        step_size = np.ones(s)
        base = self.spacing
        for _ in range(_MAX_ITERATIONS):
            active = step_size > min_step
            if not active.any():
                break
            moves = (step_size[:, None, None, None] * scales[None, :, None, None]
                     * dirs[None, None, :, :] * base[None, None, None, :])
            trial = np.clip(x[:, None, None, :] + moves, self.lo, self.hi).reshape(-1, nv)
            trial, ft = self.evaluate(trial)
            trial = trial.reshape(s, -1, nv)
            ft = ft.reshape(s, -1)
            best = np.argmin(ft, axis=1)
            fb = ft[np.arange(s), best]
            better = active & (fb < f - _IMPROVE_TOL)
            x[better] = trial[np.arange(s), best][better]
            f[better] = fb[better]
            step_size = np.where(better, step_size, step_size * cut)

    def best(self) -> tuple[np.ndarray, np.ndarray, float]:
        x_all = np.concatenate(self.xs)
        f_all = np.concatenate(self.fs)
        f_min = float(np.min(f_all))
        if not math.isfinite(f_min):
            raise RuntimeError('no feasible plan')
        tie = f_all <= f_min + max(_TIE_TOL, _TIE_TOL * abs(f_min))
        x_tie = x_all[tie]
        hs, ds = self.split(x_tie)
        turn = np.round(np.sum(np.abs(hs), axis=1), _TIE_DECIMALS)
        dist = np.round(np.sum(ds, axis=1), _TIE_DECIMALS)
        pick = np.lexsort((-ds[:, 0], dist, turn))[0]
        hs1, ds1 = self.split(x_tie[pick:pick + 1])
        return hs1[0].copy(), np.array(ds1[0], dtype=float), float(f_all[tie][pick])


def solve(prob: Problem, r: float, b: float,
          fixed: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Globally optimal headings and distances from ``(r, b)``.

    ``fixed`` holds one distance per window (only the headings are optimised) or is None
    (distances optimised too, within ``prob.max_distance``, which must then be set).
    """
    search = _Search(prob, r, b, fixed)
    hs, ds = candidates(prob, r, b, fixed)
    # The candidates already hold the last-window options: no completion needed.
    _, f = search.evaluate(search.join(hs, ds), complete=False)
    bound = _lower_bound(prob, r, fixed)
    if float(np.min(f)) > bound + max(_TIE_TOL, _TIE_TOL * abs(bound)):
        search.grid()
        search.refine()
    h, d, _ = search.best()
    return h, d
