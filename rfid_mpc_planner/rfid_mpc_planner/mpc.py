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

Layout (no module imports one that imports it back):

* :mod:`rfid_mpc_planner.geometry`: the drive geometry (circles round the target);
* :mod:`rfid_mpc_planner.solver`: the typed :class:`Problem`, the cost, the rollout, the
  candidates and the global search (:func:`~rfid_mpc_planner.solver.solve`);
* :mod:`rfid_mpc_planner.modes` ('paper', 'free', 'active') and
  :mod:`rfid_mpc_planner.robust` ('robust'): peers that each fix part of the problem and
  call the solver;
* :mod:`rfid_mpc_planner.reference`: the dense brute force for tests and benchmarks;
* this module: the public interface, :func:`plan` and :func:`cost`, which the approach core,
  the node, the evaluator and the benchmark import (with :class:`Plan`,
  :func:`split_distances`, :func:`probe_distance` and :func:`reference_solve`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rfid_core.settings import real
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.modes import (
    active_controls,
    Controls,
    free_controls,
    paper_controls,
    probe_distance,
    split_distances,
)
from rfid_mpc_planner.reference import reference_solve
from rfid_mpc_planner.robust import robust_controls
from rfid_mpc_planner.solver import check_state, make_plan, Plan, Problem, problem_for, rollout

__all__ = ['CONTROLS', 'cost', 'Plan', 'plan', 'probe_distance', 'reference_solve',
           'split_distances']

# The mode functions, all of one signature: (problem, config, r, b, range_stddev,
# bearing_stddev) -> (headings, distances).
CONTROLS: dict[str, Callable[[Problem, MpcConfig, float, float, float, float], Controls]] = {
    'paper': paper_controls,
    'free': free_controls,
    'robust': robust_controls,
    'active': active_controls,
}


def _check_config(config: object) -> MpcConfig:
    if not isinstance(config, MpcConfig):
        raise ValueError(f'config must be an MpcConfig, got {type(config).__name__}')
    return config


def plan(r: float, bearing: float, config: MpcConfig, range_stddev: float = 0.0,
         bearing_stddev: float = 0.0) -> Plan:
    """Plan the horizon for a target estimated at ``(r, bearing)``.

    The standard deviations are used by the 'robust' and 'active' modes. Inside the stop
    circle (``r < eps``) the plan is all zeros with ``arrived`` set: command STOP.
    """
    config = _check_config(config)
    r, b = check_state(r, bearing)
    sr = real('range_stddev', range_stddev)
    sb = real('bearing_stddev', bearing_stddev)
    if sr < 0.0 or sb < 0.0:
        raise ValueError(f'standard deviations must be >= 0, got {sr}, {sb}')
    prob = problem_for(config)
    n = config.horizon
    if r < config.eps:
        return make_plan(prob, r, b, np.zeros(n), np.zeros(n), True)
    h, d = CONTROLS[config.mode](prob, config, r, b, sr, sb)
    return make_plan(prob, r, b, h, d, False)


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
    config = _check_config(config)
    r, b = check_state(r, bearing)
    n = config.horizon
    hs = _controls('headings', headings, n)
    ds = _controls('distances', distances, n)
    shape = np.broadcast_shapes(hs.shape, ds.shape)
    hs = np.broadcast_to(hs, shape).reshape(-1, n)
    ds = np.broadcast_to(ds, shape).reshape(-1, n)
    f, _ = rollout(problem_for(config), r, b, hs, ds)
    f = f.reshape(shape[:-1])
    return float(f) if f.ndim == 0 else f
