"""The dense reference solver, for tests and benchmarks (ROS-free): slow, simple, and
independent of the solver's candidates and search; it shares only the cost
(:func:`rfid_mpc_planner.solver.rollout`).
"""

from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np

from rfid_core.settings import real
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.modes import split_distances
from rfid_mpc_planner.solver import check_state, make_plan, Plan, problem_for, rollout

# Best cells kept per value of the first axis (the grid is scored in slices of it to bound
# memory), and of those the best kept for local re-gridding: several, so that a second
# basin of near-equal cost is refined too.
_KEEP_PER_SLICE = 4
_KEEP_TOTAL = 8
# Local re-gridding: a cube of _LOCAL_POINTS per axis over +-1 cell, shrunk by _SHRINK each
# round for _ROUNDS rounds (a third of a cell per round: 40 rounds reach far below any
# tolerance of the tests). Above _LOCAL_MAX points the cube gives way to _AXIS_POINTS steps
# along each axis alone.
_LOCAL_POINTS = 7
_LOCAL_MAX = 5000
_AXIS_POINTS = 41
_SHRINK = 3.0
_ROUNDS = 40


def reference_solve(r: float, bearing: float, config: MpcConfig,
                    resolution: float = math.radians(1.0),
                    distance_points: int = 21,
                    distances: Sequence[float] | None = None) -> Plan:
    """Dense brute force over the problem of ``config``.

    Headings on a grid of ``resolution`` (rad) over the turn limits; the distances are
    ``distances`` when given (e.g. those an 'active' plan chose), else the split in 'paper'
    mode, else ('free', 'active') searched on ``distance_points`` levels; then repeated local
    re-gridding around the best cells. 'robust' is not covered (its plan is not a single
    minimisation).
    """
    if not isinstance(config, MpcConfig):
        raise ValueError(f'config must be an MpcConfig, got {type(config).__name__}')
    if config.mode == 'robust':
        raise ValueError('reference_solve covers the paper and free modes')
    resolution = real('resolution', resolution)
    if not 0.0 < resolution <= math.pi / 4.0:
        raise ValueError(f'resolution must be in (0, pi/4], got {resolution}')
    r, b = check_state(r, bearing)
    prob = problem_for(config)
    n = config.horizon
    if r < config.eps:
        return make_plan(prob, r, b, np.zeros(n), np.zeros(n), True)
    if distances is not None:
        fixed = np.asarray(distances, dtype=float)
        if fixed.shape != (n,) or not np.all(np.isfinite(fixed)) or np.any(fixed < 0.0):
            raise ValueError(f'distances must be {n} finite values >= 0, got {distances!r}')
    elif config.mode == 'paper':
        fixed = np.array(split_distances(r, config))
    else:
        fixed = None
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
        return rollout(prob, r, b, hs, ds)[0]

    best_x, best_f = [], []
    rest = np.stack([m.ravel() for m in np.meshgrid(*axes[1:], indexing='ij')], axis=1)
    for v in axes[0]:
        x = np.concatenate([np.full((len(rest), 1), v), rest], axis=1)
        f = score(x)
        k = np.argsort(f, kind='stable')[:_KEEP_PER_SLICE]
        best_x.append(x[k])
        best_f.append(f[k])
    x = np.concatenate(best_x)
    f = np.concatenate(best_f)
    top = np.argsort(f, kind='stable')[:_KEEP_TOTAL]
    x, f = x[top], f[top]
    cube = np.meshgrid(*[np.linspace(-1.0, 1.0, _LOCAL_POINTS)] * len(axes), indexing='ij')
    local = np.stack([m.ravel() for m in cube], axis=1)
    if len(local) > _LOCAL_MAX:
        local = np.concatenate([np.eye(len(axes)) * s
                                for s in np.linspace(-1, 1, _AXIS_POINTS)])
    width = spacing.copy()
    for _ in range(_ROUNDS):
        trial = np.clip(x[:, None, :] + local[None, :, :] * width, lo, hi).reshape(-1, len(axes))
        ft = score(trial).reshape(len(x), -1)
        k = np.argmin(ft, axis=1)
        x = trial.reshape(len(x), -1, len(axes))[np.arange(len(x)), k]
        f = ft[np.arange(len(x)), k]
        width = width / _SHRINK
    i = int(np.argmin(f))
    h = x[i, :n]
    d = fixed.copy() if fixed is not None else x[i, n:]
    return make_plan(prob, r, b, h, d, False)
