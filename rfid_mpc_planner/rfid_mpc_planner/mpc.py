"""The receding-horizon planner of the paper's section 3, made well-posed and solved globally.

State: the target relative to the robot, range ``r`` (m) and bearing ``b`` (rad, 0 ahead,
CCW positive). Window ``j`` turns the robot in place by ``h_j`` then drives ``d_j >= 0``
straight; :func:`rfid_core.kinematics.relative_after` gives the target ``(r_j, b_j)`` after it.
The cost is the paper's (3.2)::

    J = sum_j w_theta[j] |b_j| gate(r_j) + sum_j w_r[j] r_j gate(r_j),  gate(r) = [r > rho]

Why it differs from the paper, and how:

* With the paper's split ``d_1 + d_2 = r`` the optimum drives onto the tag, where the final
  bearing is undefined: the cost is a knife edge and no solver (nor a 1 deg grid) can hold it.
  Here the split (4.1) applies to ``r - standoff``, so the plan aims to stop short of the tag,
  strictly inside the stop circle ``eps``; and the heading term of a window is gated off once
  the target is inside the circle (having arrived, the bearing does not matter). Setting
  ``standoff=0`` and ``gate_heading=False`` gives back the paper's problem as printed.
* In 'free' and 'robust' modes the distances are decision variables too. Gating at ``eps``
  would put the cheapest plans exactly on the stop circle (again a knife edge, and a robot
  that ends at ``r == eps`` is neither stopped nor moving), so those modes gate at the
  stand-off radius ``rho = standoff`` instead; 'paper' mode gates at ``rho = eps``.
* Many controls can share the optimal cost (e.g. every heading that ends inside the circle).
  The tie-break is deterministic: the smallest total turn, then the shortest total distance,
  then the most progress in the first window.

Modes: 'paper' fixes the distances by the split and optimises the headings; 'free' optimises
both within the limits (``max_turn`` per window in every mode; ``max_speed * window`` per
window and a clearance of ``min_distance`` along every drive in 'free' and 'robust'); 'robust'
caps the first window of the free plan so that it is safe for every plausible tag position
(see :mod:`rfid_mpc_planner.robust`); 'active' fixes the distances and optimises the
headings like 'paper', but while the estimate is vague its first window is a probe
(:func:`probe_distance`): it ends where one of the reader's read ranges passes through the
estimate, so the next scan splits the belief at its centre instead of confirming what is
known; once the estimate is sharp the first window drives as far toward the stand-off as
``max_speed * window`` allows.

The solver is global: structure-aware candidates (aiming points, the stand-off and stop-circle
geometry, ``b`` itself, 0, the turn limits, +-pi) checked against a lower bound that certifies
most solves at once; otherwise a vectorised grid and a multi-start pattern search, in which
the last window of every point is completed by its best structural option.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import functools
import math

import numpy as np

from rfid_core.kinematics import relative_after
from rfid_core.units import wrap_angle
from rfid_mpc_planner.config import _real, MpcConfig

# A probe shorter than this (m) is not worth a window: the plan drives on instead.
_MIN_PROBE = 0.02

# Cost ties within this (relative or absolute) are settled by the tie-break.
_TIE_TOL = 1e-9
# Geometric targets sit this far inside a gate radius so rounding cannot put them outside.
_INSIDE = 1.0 - 1e-9
_OUTSIDE = 1.0 + 1e-9
# Slack on the turn and distance limits for values computed by arithmetic.
_LIMIT_SLACK = 1e-12
# Grid size and multi-start count by number of decision variables: small problems must be
# fast, larger ones (free mode, long horizons) need more coverage to stay global.
_GRID_POINTS = {1: 96, 2: 900, 3: 4000}
_GRID_POINTS_LARGE = 4000
_STARTS = {1: 3, 2: 3, 3: 4, 4: 4}
_STARTS_LARGE = 6
_MIN_STEP = {1: 1e-8, 2: 1e-7, 3: 1e-8, 4: 1e-8}
_MIN_STEP_LARGE = 1e-9
_MAX_ITERATIONS = 80
_BEAM = 400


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


@dataclass(frozen=True)
class _Problem:
    """Numeric form of a configuration for a given number of windows."""

    w_theta: tuple[float, ...]
    w_r: tuple[float, ...]
    gate: float
    gate_heading: bool
    max_turn: float
    max_distance: float | None   # None: no cap (paper mode, distances come from the split)
    min_distance: float | None   # None: no clearance constraint
    eps: float
    standoff: float

    @property
    def windows(self) -> int:
        return len(self.w_theta)

    def tail(self, start: int) -> _Problem:
        return replace(self, w_theta=self.w_theta[start:], w_r=self.w_r[start:])


@functools.lru_cache(maxsize=64)
def _problem(config: MpcConfig) -> _Problem:
    paper = config.mode == 'paper'
    return _Problem(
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


def split_distances(r: float, config: MpcConfig) -> tuple[float, ...]:
    """The paper's split (4.1) applied to ``r - standoff``.

    The first window travels ``alpha`` of it; the remaining windows share the rest equally.
    """
    r = _real('r', r)
    total = max(0.0, r - config.standoff)
    first = config.alpha * total
    rest = (total - first) / (config.horizon - 1)
    return (first,) + (rest,) * (config.horizon - 1)


def _window(prob: _Problem, j: int, rr: np.ndarray, bb: np.ndarray, h: np.ndarray,
            d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One window (broadcasting): new range and bearing, its cost term, and limits kept."""
    r_next, b_next = relative_after(rr, bb, h, d)
    ok = (np.abs(h) <= prob.max_turn + _LIMIT_SLACK) & (d >= 0.0)
    if prob.max_distance is not None:
        ok &= d <= prob.max_distance * (1.0 + _LIMIT_SLACK)
    if prob.min_distance is not None:
        # Closest approach along the straight drive, not just at its end.
        rel = bb - h
        along = rr * np.cos(rel)
        closest = np.where(along <= 0.0, rr,
                           np.where(along >= d, r_next, rr * np.abs(np.sin(rel))))
        ok &= closest >= prob.min_distance * (1.0 - _LIMIT_SLACK)
    outside = r_next > prob.gate
    term = prob.w_theta[j] * np.abs(b_next)
    if prob.gate_heading:
        term = term * outside
    return r_next, b_next, term + prob.w_r[j] * r_next * outside, ok


def _rollout(prob: _Problem, r: float, b: float, hs: np.ndarray, ds: np.ndarray,
             keep_states: bool = False, windows: int | None = None):
    """Cost of each row of ``hs``/``ds`` (shape (M, N)); inf where a limit is broken.

    ``windows`` limits the rollout to the first windows (the rest of the row is ignored).
    """
    m = hs.shape[0]
    n = hs.shape[1] if windows is None else windows
    total = np.zeros(m)
    ok = np.ones(m, dtype=bool)
    rr = np.full(m, r)
    bb = np.full(m, b)
    states = [(rr, bb)]
    for j in range(n):
        rr, bb, term, ok_j = _window(prob, j, rr, bb, hs[:, j], ds[:, j])
        total += term
        ok &= ok_j
        if keep_states:
            states.append((rr, bb))
    if not keep_states:
        states = [(rr, bb)]
    return np.where(ok, total, np.inf), states


def _lower_bound(prob: _Problem, r: float, fixed: np.ndarray | None) -> float:
    """No plan can cost less: r_j >= r - (distance available up to window j)."""
    n = prob.windows
    if fixed is not None:
        reach = np.cumsum(fixed)
    else:
        reach = prob.max_distance * np.arange(1, n + 1)
    left = r - reach
    return float(np.sum(np.asarray(prob.w_r) * np.where(left > prob.gate, left, 0.0)))


def _clip_turn(prob: _Problem, h: np.ndarray) -> np.ndarray:
    return np.clip(wrap_angle(h), -prob.max_turn, prob.max_turn)


def _band_edges(rr: np.ndarray, bb: np.ndarray, d: np.ndarray, rho: float) -> list[np.ndarray]:
    """Headings after which a drive of ``d`` ends exactly ``rho`` from the target."""
    with np.errstate(divide='ignore', invalid='ignore'):
        c = (rr * rr + d * d - rho * rho) / (2.0 * rr * d)
    valid = np.isfinite(c) & (np.abs(c) <= 1.0)
    rel = np.arccos(np.clip(np.where(valid, c, 1.0), -1.0, 1.0))
    return [np.where(valid, bb - rel, bb), np.where(valid, bb + rel, bb)]


def _tangents(rr: np.ndarray, bb: np.ndarray, rho: float) -> list[np.ndarray]:
    """Headings whose straight line passes ``rho`` from the target."""
    valid = rr > rho
    rel = np.arcsin(np.where(valid, rho / np.where(valid, rr, 1.0), 0.0))
    return [bb - rel, bb + rel]


def _options(prob: _Problem, rr: np.ndarray, bb: np.ndarray,
             d_fixed: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Structure-aware (heading, distance) options per state, shape (M, K)."""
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
        rho = np.array(radii[:2])
        with np.errstate(divide='ignore', invalid='ignore'):
            c = (rr[:, None] ** 2 + d_fixed * d_fixed - rho * rho) / (2.0 * rr[:, None] * d_fixed)
        valid = np.abs(c) <= 1.0
        rel = np.where(valid, np.arccos(np.where(valid, c, 1.0)), 0.0)
        h[:, 5:7] = bb[:, None] - rel
        h[:, 7:9] = bb[:, None] + rel
        h = _clip_turn(prob, h)
        return h, np.full(h.shape, d_fixed)
    zero = np.zeros_like(rr)
    heads = [bb, zero, zero + t, zero - t, bb + math.pi]
    dmax = prob.max_distance
    heads.extend(_band_edges(rr, bb, zero + dmax, prob.gate * _INSIDE))
    for rho in radii:
        heads.extend(_tangents(rr, bb, rho))
    h = _clip_turn(prob, np.stack(heads, axis=1))
    rel = bb[:, None] - h
    along = rr[:, None] * np.cos(rel)
    cross2 = (rr[:, None] * np.sin(rel)) ** 2
    dists = [np.zeros_like(h), np.full_like(h, dmax), along]
    for rho in radii:
        dists.append(along - np.sqrt(np.maximum(rho * rho - cross2, 0.0)))
    d = np.clip(np.stack(dists, axis=2), 0.0, dmax)
    k = d.shape[2]
    h = np.repeat(h[:, :, None], k, axis=2)
    return h.reshape(len(rr), -1), d.reshape(len(rr), -1)


def _candidates(prob: _Problem, r: float, b: float,
                fixed: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Expand the options window by window (beam-limited for long horizons)."""
    n = prob.windows
    hs = np.zeros((1, 0))
    ds = np.zeros((1, 0))
    rr = np.array([r])
    bb = np.array([b])
    acc = np.zeros(1)
    for j in range(n):
        oh, od = _options(prob, rr, bb, None if fixed is None else float(fixed[j]))
        k = oh.shape[1]
        hs = np.concatenate([np.repeat(hs, k, axis=0), oh.reshape(-1, 1)], axis=1)
        ds = np.concatenate([np.repeat(ds, k, axis=0), od.reshape(-1, 1)], axis=1)
        r_prev = np.repeat(rr, k)
        b_prev = np.repeat(bb, k)
        rr, bb = relative_after(r_prev, b_prev, hs[:, -1], ds[:, -1])
        outside = rr > prob.gate
        term = prob.w_theta[j] * np.abs(bb)
        if prob.gate_heading:
            term = term * outside
        acc = np.repeat(acc, k) + term + prob.w_r[j] * rr * outside
        if j < n - 1 and len(acc) > _BEAM:
            keep = np.argsort(acc, kind='stable')[:_BEAM]
            hs, ds, rr, bb, acc = hs[keep], ds[keep], rr[keep], bb[keep], acc[keep]
    return hs, ds


class _Search:
    """Vectorised global search over one problem instance.

    Every evaluated point is completed: the last window is replaced by the best of its
    structure-aware options when that is cheaper, so the search moves the earlier windows
    and the last one follows exactly (aim, stand-off, stop circle), instead of crawling along
    the curved valleys those conditions make in the full space.
    """

    def __init__(self, prob: _Problem, r: float, b: float, fixed: np.ndarray | None):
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
            f, _ = _rollout(prob, self.r, self.b, hs, ds)
            self.xs.append(x)
            self.fs.append(f)
            return x, f
        last = prob.windows - 1
        hs, ds = self.split(x)
        f0, states = _rollout(prob, self.r, self.b, hs, ds, windows=last)
        rr, bb = states[-1]
        oh, od = _options(prob, rr, bb, None if self.fixed is None else float(self.fixed[last]))
        oh = np.concatenate([hs[:, last:], oh], axis=1)
        od = np.concatenate([ds[:, last:], od], axis=1)
        _, _, term, ok = _window(prob, last, rr[:, None], bb[:, None], oh, od)
        f_last = np.where(ok, term, np.inf)
        # Among equal costs prefer the smaller turn, then the shorter drive.
        pick = np.argmin(f_last + 1e-12 * (np.abs(oh) + od), axis=1)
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
        g = max(3, int(points ** (1.0 / max(n_prefix, 1))))
        axes = [np.linspace(lo, hi, g) for lo, hi in zip(self.lo, self.hi, strict=True)]
        per_window = self.n_vars // self.prob.windows
        last_cols = [k * self.prob.windows + self.prob.windows - 1 for k in range(per_window)]
        for c in last_cols:
            axes[c] = np.array([0.0])
        mesh = np.meshgrid(*axes, indexing='ij')
        self.evaluate(np.stack([m.ravel() for m in mesh], axis=1))
        self.spacing = (self.hi - self.lo) / (g - 1)

    def refine(self) -> None:
        x_all = np.concatenate(self.xs)
        f_all = np.concatenate(self.fs)
        n_starts = _STARTS.get(self.n_vars, _STARTS_LARGE)
        min_step = _MIN_STEP.get(self.n_vars, _MIN_STEP_LARGE)
        m = min(len(f_all), 8 * n_starts)
        near = np.argpartition(f_all, m - 1)[:m] if m < len(f_all) else np.arange(m)
        near = near[np.isfinite(f_all[near])]
        if not len(near):
            return
        near = near[np.argsort(f_all[near], kind='stable')]
        _, first = np.unique(np.round(x_all[near], 12), axis=0, return_index=True)
        starts = near[np.sort(first)[:n_starts]]
        x = x_all[starts].copy()
        f = f_all[starts].copy()
        s = len(starts)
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
        if nv > 4:
            # Pairs of axes miss valleys that bend through more coordinates; a fixed set of
            # extra directions (seeded, so solves stay deterministic) catches them.
            extra = np.random.default_rng(0).normal(size=(4 * nv, nv))
            dirs.append(extra / np.linalg.norm(extra, axis=1, keepdims=True))
        dirs = np.concatenate(dirs)
        # Several scales per poll and a deep cut on failure: few polls, each one vectorised.
        scales = 0.125 ** np.arange(4)
        step = np.ones(s)
        base = getattr(self, 'spacing', (self.hi - self.lo) / 16.0)
        for _ in range(_MAX_ITERATIONS):
            active = step > min_step
            if not active.any():
                break
            moves = (step[:, None, None, None] * scales[None, :, None, None]
                     * dirs[None, None, :, :] * base[None, None, None, :])
            trial = np.clip(x[:, None, None, :] + moves, self.lo, self.hi).reshape(-1, nv)
            trial, ft = self.evaluate(trial)
            trial = trial.reshape(s, -1, nv)
            ft = ft.reshape(s, -1)
            best = np.argmin(ft, axis=1)
            fb = ft[np.arange(s), best]
            better = active & (fb < f - 1e-15)
            x[better] = trial[np.arange(s), best][better]
            f[better] = fb[better]
            step = np.where(better, step, step * 0.125 ** 4)

    def best(self) -> tuple[np.ndarray, np.ndarray, float]:
        x_all = np.concatenate(self.xs)
        f_all = np.concatenate(self.fs)
        f_min = float(np.min(f_all))
        if not math.isfinite(f_min):
            raise RuntimeError('no feasible plan')
        tie = f_all <= f_min + max(_TIE_TOL, _TIE_TOL * abs(f_min))
        x_tie = x_all[tie]
        hs, ds = self.split(x_tie)
        turn = np.round(np.sum(np.abs(hs), axis=1), 9)
        dist = np.round(np.sum(ds, axis=1), 9)
        pick = np.lexsort((-ds[:, 0], dist, turn))[0]
        hs1, ds1 = self.split(x_tie[pick:pick + 1])
        return hs1[0].copy(), np.array(ds1[0], dtype=float), float(f_all[tie][pick])


def _solve(prob: _Problem, r: float, b: float,
           fixed: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    search = _Search(prob, r, b, fixed)
    hs, ds = _candidates(prob, r, b, fixed)
    # The candidates already hold the last-window options: no completion needed.
    _, f = search.evaluate(search.join(hs, ds), complete=False)
    bound = _lower_bound(prob, r, fixed)
    if float(np.min(f)) > bound + max(_TIE_TOL, _TIE_TOL * abs(bound)):
        search.grid()
        search.refine()
    h, d, _ = search.best()
    return h, d


def _check_state(r: object, bearing: object) -> tuple[float, float]:
    r = _real('r', r)
    bearing = _real('bearing', bearing)
    if r < 0.0:
        raise ValueError(f'r must be >= 0, got {r}')
    return r, wrap_angle(bearing)


def _make_plan(prob: _Problem, r: float, b: float, h: np.ndarray, d: np.ndarray,
               arrived: bool) -> Plan:
    f, states = _rollout(prob, r, b, h[None, :], d[None, :], keep_states=True)
    predicted = tuple((float(rs[0]), float(bs[0])) for rs, bs in states[1:])
    return Plan(headings=tuple(float(v) for v in h), distances=tuple(float(v) for v in d),
                cost=0.0 if arrived else float(f[0]), predicted=predicted, arrived=arrived)


def plan(r: float, bearing: float, config: MpcConfig, range_stddev: float = 0.0,
         bearing_stddev: float = 0.0) -> Plan:
    """Plan the horizon for a target estimated at ``(r, bearing)``.

    The standard deviations are used by the 'robust' mode only. Inside the stop circle
    (``r < eps``) the plan is all zeros with ``arrived`` set: command STOP.
    """
    if not isinstance(config, MpcConfig):
        raise ValueError(f'config must be an MpcConfig, got {type(config).__name__}')
    r, b = _check_state(r, bearing)
    sr = _real('range_stddev', range_stddev)
    sb = _real('bearing_stddev', bearing_stddev)
    if sr < 0.0 or sb < 0.0:
        raise ValueError(f'standard deviations must be >= 0, got {sr}, {sb}')
    prob = _problem(config)
    n = config.horizon
    if r < config.eps:
        return _make_plan(prob, r, b, np.zeros(n), np.zeros(n), True)
    if config.mode == 'paper':
        fixed = np.array(split_distances(r, config))
        h, d = _solve(prob, r, b, fixed)
    elif config.mode == 'free':
        h, d = _solve(prob, r, b, None)
    elif config.mode == 'active':
        # Distances fixed (a probe, or as far toward the stand-off as one window goes) and
        # headings optimised: the robot keeps facing the estimate, so every scan also has
        # the beam edge ahead splitting the bearing.
        probe = probe_distance(r, sr, config)
        first = probe if probe is not None else min(config.max_distance,
                                                    max(0.0, r - config.standoff))
        rest = min(config.max_distance, max(0.0, r - config.standoff - first) / (n - 1))
        h, d = _solve(prob, r, b, np.array([first] + [rest] * (n - 1)))
    else:
        from rfid_mpc_planner.robust import robust_controls
        h, d = robust_controls(prob, r, b, sr, sb, config.scenario_sigma)
    return _make_plan(prob, r, b, h, d, False)


def probe_distance(r: float, range_stddev: float, config: MpcConfig) -> float | None:
    """First-window drive that puts one of ``config.probe_edges`` on the estimated tag.

    The reader's read ranges are where its answers change, so a scan from a pose that has an
    edge through the middle of the belief halves the range uncertainty whichever way the
    answer goes (and aiming at the estimate does the same for the bearing, with the beam edge
    straight ahead). Of the drives that do so the longest within ``max_distance`` and short of
    the stand-off is taken, except that the innermost edge waits for ``probe_inner_sharp``
    while another is in reach: crossing it fixes the range for the rest of the approach, so
    it should be crossed by a short step. None when the estimate is already sharp
    (``range_stddev <= probe_sharp``) or no edge is in reach: then the plan simply drives on.
    """
    if range_stddev <= config.probe_sharp:
        return None
    limit = min(config.max_distance, r - config.standoff)
    edges = [e for e in config.probe_edges if _MIN_PROBE < r - e <= limit]
    if not edges:
        return None
    if (edges[0] == config.probe_edges[0] and len(edges) > 1
            and range_stddev > config.probe_inner_sharp):
        edges = edges[1:]
    return r - edges[0]


def _controls(name: str, value: object, n: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be numeric, got {value!r}') from exc
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f'{name} needs a last dimension of {n} (the horizon), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite')
    return arr


def cost(r: float, bearing: float, headings, distances, config: MpcConfig):
    """The objective of controls ``(..., horizon)``; inf where a limit is broken.

    Vectorised over the leading dimensions; returns a float for a single plan. In 'paper'
    mode any non-negative distances are scored (the split is the planner's choice, not a
    limit); in the other modes the speed, turn and clearance limits apply.
    """
    if not isinstance(config, MpcConfig):
        raise ValueError(f'config must be an MpcConfig, got {type(config).__name__}')
    r, b = _check_state(r, bearing)
    n = config.horizon
    hs = _controls('headings', headings, n)
    ds = _controls('distances', distances, n)
    shape = np.broadcast_shapes(hs.shape, ds.shape)
    hs = np.broadcast_to(hs, shape).reshape(-1, n)
    ds = np.broadcast_to(ds, shape).reshape(-1, n)
    f, _ = _rollout(_problem(config), r, b, hs, ds)
    f = f.reshape(shape[:-1])
    return float(f) if f.ndim == 0 else f


def reference_solve(r: float, bearing: float, config: MpcConfig,
                    resolution: float = math.radians(1.0),
                    distance_points: int = 21) -> Plan:
    """Dense brute force, for tests and benchmarks: slow, simple, independent of the candidates.

    Headings on a grid of ``resolution`` (rad) over the turn limits, distances (free mode) on
    ``distance_points`` levels, then repeated local re-gridding around the best cells.
    """
    if not isinstance(config, MpcConfig):
        raise ValueError(f'config must be an MpcConfig, got {type(config).__name__}')
    if config.mode == 'robust':
        raise ValueError('reference_solve covers the paper and free modes')
    resolution = _real('resolution', resolution)
    if not 0.0 < resolution <= math.pi / 4.0:
        raise ValueError(f'resolution must be in (0, pi/4], got {resolution}')
    r, b = _check_state(r, bearing)
    prob = _problem(config)
    n = config.horizon
    if r < config.eps:
        return _make_plan(prob, r, b, np.zeros(n), np.zeros(n), True)
    fixed = np.array(split_distances(r, config)) if config.mode == 'paper' else None
    t = config.max_turn
    g_h = int(math.ceil(2.0 * t / resolution)) + 1
    axes = [np.linspace(-t, t, g_h)] * n
    if fixed is None:
        axes += [np.linspace(0.0, config.max_distance, distance_points)] * n
    spacing = np.array([(a[-1] - a[0]) / (len(a) - 1) for a in axes])
    lo = np.array([a[0] for a in axes])
    hi = np.array([a[-1] for a in axes])

    def score(x: np.ndarray) -> np.ndarray:
        hs = x[:, :n]
        ds = np.broadcast_to(fixed, hs.shape) if fixed is not None else x[:, n:]
        return _rollout(prob, r, b, hs, ds)[0]

    # Grid in chunks along the first axis to bound memory.
    best_x, best_f = [], []
    rest = np.stack([m.ravel() for m in np.meshgrid(*axes[1:], indexing='ij')], axis=1)
    for v in axes[0]:
        x = np.concatenate([np.full((len(rest), 1), v), rest], axis=1)
        f = score(x)
        k = np.argsort(f, kind='stable')[:4]
        best_x.append(x[k])
        best_f.append(f[k])
    x = np.concatenate(best_x)
    f = np.concatenate(best_f)
    top = np.argsort(f, kind='stable')[:8]
    x, f = x[top], f[top]
    local = np.stack([m.ravel() for m in np.meshgrid(*[np.linspace(-1.0, 1.0, 7)] * len(axes),
                                                        indexing='ij')], axis=1)
    if len(local) > 5000:
        local = np.concatenate([np.eye(len(axes)) * s for s in np.linspace(-1, 1, 41)])
    width = spacing.copy()
    for _ in range(40):
        trial = np.clip(x[:, None, :] + local[None, :, :] * width, lo, hi).reshape(-1, len(axes))
        ft = score(trial).reshape(len(x), -1)
        k = np.argmin(ft, axis=1)
        x = trial.reshape(len(x), -1, len(axes))[np.arange(len(x)), k]
        f = ft[np.arange(len(x)), k]
        width = width / 3.0
    i = int(np.argmin(f))
    h = x[i, :n]
    d = fixed.copy() if fixed is not None else x[i, n:]
    return _make_plan(prob, r, b, h, d, False)
