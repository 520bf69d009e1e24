#!/usr/bin/env python3
"""Benchmark the MPC planner against the solvers a user would reach for; prints markdown.

Table 1, solve quality and time on the same random instances, per class:

* ``paper default``: the default configuration, alpha in {0.3, 0.5, 0.7};
* ``paper random``: random weights, stand-off, turn limit and heading gate (the cases where
  the tag is out of turning reach are the hard ones);
* ``free``: the same randomisation with distances optimised too (fewer instances: its dense
  reference is slow).

"Global" means within 1e-6 relative (1e-9 absolute near 0) of the dense reference
(:func:`rfid_mpc_planner.reference.reference_solve`, or better). Every peer's answer is scored
with the project's own cost, so a peer is never judged by its smoothed model. Peers start
from zero controls, the guess a user has without the problem's structure. CasADi + IPOPT
uses sqrt(x^2 + 1e-6) for |x| and 0.5 + 0.5 tanh((r - rho) / 1e-3) for the gate; do-mpc wraps
the same model (paper default class only: its weights are fixed when the model is built).

Table 2, closed loop: random tags, an estimate off by up to ``l`` (the paper's N_l(r)) in a
random direction at every window; windows to arrive and how often the first window of a plan
passes the true tag or comes closer than 5 cm to it.

Usage: PYTHONPATH=rfid_core:rfid_mpc_planner python scripts/bench_planner.py [--instances N]
       [--runs N] [--error M] [--closed-loop-only]
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np

from rfid_core.cli import nonnegative_float, nonnegative_int, positive_int
from rfid_core.kinematics import polar_to_xy, relative_after
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.mpc import cost, plan, reference_solve, split_distances


def tolerance(ref: float) -> float:
    return max(1e-9, 1e-6 * abs(ref))


def random_config(rng: np.random.Generator, mode: str) -> MpcConfig:
    standoff = float(rng.uniform(0.0, 0.25))
    return MpcConfig(
        mode=mode, alpha=float(rng.uniform(0.05, 0.95)), standoff=standoff,
        min_distance=float(rng.uniform(0.0, standoff)),
        w_theta=tuple(float(w) for w in rng.uniform(0.0, 2.0, 2)),
        w_r=tuple(float(w) for w in rng.uniform(0.0, 2.0, 2)),
        max_turn=float(rng.uniform(0.2, math.pi)), gate_heading=bool(rng.integers(2)))


def make_instances(n: int, seed: int) -> dict[str, list]:
    rng = np.random.default_rng(seed)

    def state():
        return float(rng.uniform(0.3, 4.0)), float(rng.uniform(-math.pi, math.pi))

    return {
        'paper default': [(*state(), MpcConfig(alpha=float(rng.choice([0.3, 0.5, 0.7]))))
                          for _ in range(n)],
        'paper random': [(*state(), random_config(rng, 'paper')) for _ in range(n)],
        'free': [(*state(), random_config(rng, 'free')) for _ in range(max(10, n // 10))],
    }


def decision(config: MpcConfig, r: float):
    """Bounds and a map from the decision vector to (headings, distances)."""
    n = config.horizon
    t = config.max_turn
    if config.mode == 'paper':
        fixed = np.array(split_distances(r, config))
        return [(-t, t)] * n, lambda x: (np.asarray(x[:n]), fixed)
    return ([(-t, t)] * n + [(0.0, config.max_distance)] * n,
            lambda x: (np.asarray(x[:n]), np.asarray(x[n:])))


# --- peers: each returns (headings, distances) ----------------------------------------------

def scipy_peer(method: str):
    from scipy.optimize import minimize

    def solve(r, b, config):
        bounds, unpack = decision(config, r)

        def f(x):
            v = cost(r, b, *unpack(np.clip(x, [lo for lo, _ in bounds],
                                             [hi for _, hi in bounds])), config)
            return v if math.isfinite(v) else 1e3   # SLSQP cannot take inf

        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            res = minimize(f, np.zeros(len(bounds)), method=method, bounds=bounds)
        return unpack(np.clip(res.x, [lo for lo, _ in bounds], [hi for _, hi in bounds]))
    return solve


def _quiet_casadi():
    import casadi as ca
    try:
        ca.GlobalOptions.setNumpyMode(-1)
    except AttributeError:
        pass
    return ca


def casadi_peer():
    ca = _quiet_casadi()

    n = 2
    h = ca.SX.sym('h', n)
    p = ca.SX.sym('p', 2 + 3 * n + 2)   # r, b, w_theta, w_r, d, rho, gate_heading
    r, b = p[0], p[1]
    w_t, w_r, d = p[2:2 + n], p[2 + n:2 + 2 * n], p[2 + 2 * n:2 + 3 * n]
    rho, gate_heading = p[2 + 3 * n], p[3 + 3 * n]
    total = 0
    for j in range(n):
        rel = b - h[j]
        x = r * ca.cos(rel) - d[j]
        y = r * ca.sin(rel)
        r = ca.sqrt(x * x + y * y + 1e-12)
        b = ca.atan2(y, x)
        gate = 0.5 + 0.5 * ca.tanh((r - rho) / 1e-3)
        heading_gate = gate_heading * gate + (1 - gate_heading)
        total += w_t[j] * ca.sqrt(b * b + 1e-6) * heading_gate + w_r[j] * r * gate
    solver = ca.nlpsol('planner', 'ipopt', {'x': h, 'p': p, 'f': total},
                       {'ipopt.print_level': 0, 'print_time': 0, 'ipopt.sb': 'yes'})

    def solve(r, b, config):
        d = split_distances(r, config)
        params = [r, b, *config.w_theta, *config.w_r, *d, config.eps,
                  1.0 if config.gate_heading else 0.0]
        t = config.max_turn
        sol = solver(x0=[0.0] * n, p=params, lbx=[-t] * n, ubx=[t] * n)
        return np.array(sol['x']).ravel(), np.array(d)
    return solve


def do_mpc_peer():
    ca = _quiet_casadi()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        import do_mpc

    base = MpcConfig()
    model = do_mpc.model.Model('discrete')
    r = model.set_variable('_x', 'r')
    b = model.set_variable('_x', 'b')
    h = model.set_variable('_u', 'h')
    d = model.set_variable('_tvp', 'd')
    rel = b - h
    x = r * ca.cos(rel) - d
    y = r * ca.sin(rel)
    model.set_rhs('r', ca.sqrt(x * x + y * y + 1e-12))
    model.set_rhs('b', ca.atan2(y, x))
    model.setup()

    def term(j):
        gate = 0.5 + 0.5 * ca.tanh((r - base.eps) / 1e-3)
        return base.w_theta[j] * ca.sqrt(b * b + 1e-6) * gate + base.w_r[j] * r * gate

    controller = do_mpc.controller.MPC(model)
    controller.set_param(n_horizon=2, t_step=base.window, store_full_solution=False,
                         nlpsol_opts={'ipopt.print_level': 0, 'print_time': 0,
                                      'ipopt.sb': 'yes'})
    # lterm at k = 1 is window 1's term (k = 0 adds a constant); mterm is the last window's.
    controller.set_objective(lterm=term(0), mterm=term(1))
    controller.set_rterm(h=0.0)
    controller.bounds['lower', '_u', 'h'] = -base.max_turn
    controller.bounds['upper', '_u', 'h'] = base.max_turn
    current = {'d': (0.0, 0.0)}
    template = controller.get_tvp_template()

    def tvp(_t):
        for k in range(3):
            template['_tvp', k, 'd'] = current['d'][min(k, 1)]
        return template
    controller.set_tvp_fun(tvp)
    controller.setup()

    def solve(r0, b0, config):
        current['d'] = split_distances(r0, config)
        controller.reset_history()
        controller.x0 = np.array([r0, b0])
        controller.u0 = np.zeros(1)
        controller.set_initial_guess()
        controller.make_step(np.array([[r0], [b0]]))
        heads = np.array([float(controller.opt_x_num['_u', k, 0]) for k in range(2)])
        return heads, np.array(current['d'])
    return solve, base


def ours(r, b, config):
    p = plan(r, b, config)
    return np.array(p.headings), np.array(p.distances)


# --- table 1 ----------------------------------------------------------------------------

def run_solvers(instances: dict[str, list]) -> None:
    peers = {'ours': (ours, None)}
    for name, factory in (('scipy Nelder-Mead', lambda: scipy_peer('Nelder-Mead')),
                          ('scipy SLSQP', lambda: scipy_peer('SLSQP'))):
        peers[name] = (factory(), None)
    notes = []
    try:
        peers['CasADi + IPOPT'] = (casadi_peer(), 'paper')
    except ImportError as exc:
        notes.append(f'CasADi + IPOPT skipped: {exc}')
    try:
        solve, base = do_mpc_peer()
        peers['do-mpc (IPOPT)'] = (solve, 'paper default')
    except ImportError as exc:
        notes.append(f'do-mpc skipped: {exc}')

    print('## Solve quality and time\n')
    print('| class | solver | n | median ms | p99 ms | global optimum | worse than ours |')
    print('|---|---|---:|---:|---:|---:|---:|')
    ours_worse = {}
    for cls, items in instances.items():
        refs = [min(reference_solve(r, b, c, **({} if c.mode == 'paper' else
                                                {'resolution': math.radians(6.0),
                                                 'distance_points': 11})).cost,
                    math.inf) for r, b, c in items]
        results = {}
        for name, (solve, scope) in peers.items():
            if scope == 'paper' and not cls.startswith('paper'):
                continue
            if scope == 'paper default' and cls != 'paper default':
                continue
            times, costs = [], []
            for r, b, c in items:
                t0 = time.perf_counter()
                heads, dists = solve(r, b, c)
                times.append(time.perf_counter() - t0)
                costs.append(cost(r, b, heads, dists, c))
            results[name] = (np.array(times), np.array(costs))
        # The reference is a bound to beat: the best of the reference and every solver.
        best = np.minimum(np.array(refs), np.min([c for _, c in results.values()], axis=0))
        ours_cost = results['ours'][1]
        for name, (times, costs) in results.items():
            hit = np.mean([c <= bst + tolerance(bst) for c, bst in zip(costs, best, strict=True)])
            worse = np.sum([c > o + tolerance(o) for c, o in zip(costs, ours_cost, strict=True)])
            if name != 'ours':
                # Instances where ours is worse than this peer.
                ours_worse[(cls, name)] = int(np.sum(
                    [o > c + tolerance(c) for c, o in zip(costs, ours_cost, strict=True)]))
            print(f'| {cls} | {name} | {len(times)} | {1e3 * np.median(times):.3f} | '
                  f'{1e3 * np.percentile(times, 99):.3f} | {100 * hit:.1f} % | '
                  f'{"-" if name == "ours" else worse} |')
        # Scheduling noise inflates single solves on a shared machine: also the best of 5.
        best_of = []
        for r, b, c in items:
            runs = []
            for _ in range(5):
                t0 = time.perf_counter()
                plan(r, b, c)
                runs.append(time.perf_counter() - t0)
            best_of.append(min(runs))
        print(f'| {cls} | ours, best of 5 runs | {len(best_of)} | '
              f'{1e3 * np.median(best_of):.3f} | {1e3 * np.percentile(best_of, 99):.3f} | | |')
    print()
    total = sum(ours_worse.values())
    print(f'Ours worse than a peer: {total} instance(s)'
          + ('' if not total else ': ' + ', '.join(f'{k[0]} / {k[1]}: {v}'
                                                 for k, v in ours_worse.items() if v)))
    for note in notes:
        print(f'Note: {note}')
    print()


# --- table 2 ----------------------------------------------------------------------------

def violates(true_r, true_b, heading, distance, clearance=0.05) -> bool:
    s = np.linspace(0.0, distance, 401)
    x, y = polar_to_xy(true_r, true_b - heading)
    r1, b1 = relative_after(true_r, true_b, heading, distance)
    return float(np.min(np.hypot(x - s, y))) < clearance or abs(float(b1)) > math.pi / 2.0


def closed_loop(runs: int, error: float, seed: int) -> None:
    policies = {
        'paper alpha 0.3': (MpcConfig(alpha=0.3), False),
        'paper alpha 0.5': (MpcConfig(alpha=0.5), False),
        'paper alpha 0.7': (MpcConfig(alpha=0.7), False),
        'free': (MpcConfig(mode='free'), False),
        'robust': (MpcConfig(mode='robust'), True),
    }
    print(f'## Closed loop: estimate off by up to {error} m, {runs} tags\n')
    print('| policy | arrived | mean windows | p90 windows | runs with a violation |')
    print('|---|---:|---:|---:|---:|')
    for name, (config, uncertain) in policies.items():
        rng = np.random.default_rng(seed)
        windows, arrived, bad = [], 0, 0
        for _ in range(runs):
            r0, b0 = rng.uniform(0.8, 4.0), rng.uniform(-math.pi / 2.0, math.pi / 2.0)
            tag = polar_to_xy(r0, b0)
            x = y = yaw = 0.0
            violated = False
            for k in range(30):
                dx, dy = tag[0] - x, tag[1] - y
                true_r = math.hypot(dx, dy)
                true_b = math.atan2(dy, dx) - yaw
                if true_r < config.eps:
                    arrived += 1
                    windows.append(k)
                    break
                ex, ey = polar_to_xy(true_r, true_b)
                off, angle = error * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
                ex, ey = ex + off * math.cos(angle), ey + off * math.sin(angle)
                est_r, est_b = math.hypot(ex, ey), math.atan2(ey, ex)
                sr = error / 2.0 if uncertain else 0.0
                sb = math.asin(min(1.0, error / max(est_r, 1e-9))) / 2.0 if uncertain else 0.0
                step = plan(est_r, est_b, config, sr, sb)
                h, d = step.headings[0], step.distances[0]
                violated |= violates(true_r, true_b, h, d)
                yaw += h
                x, y = x + d * math.cos(yaw), y + d * math.sin(yaw)
            bad += violated
        w = np.array(windows) if windows else np.array([np.nan])
        print(f'| {name} | {arrived}/{runs} | {np.mean(w):.2f} | {np.percentile(w, 90):.0f} | '
              f'{bad}/{runs} |')
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('--instances', type=positive_int, default=1500,
                        help='random instances per paper class (free gets a tenth)')
    parser.add_argument('--runs', type=positive_int, default=300, help='closed-loop tags')
    parser.add_argument('--error', type=nonnegative_float, default=0.25,
                        help='estimate error radius (m)')
    parser.add_argument('--seed', type=nonnegative_int, default=2012)
    parser.add_argument('--closed-loop-only', action='store_true',
                        help='skip table 1 (the solver comparison)')
    args = parser.parse_args()
    if args.instances < 1 or args.runs < 1 or not args.error >= 0.0:
        parser.error('--instances and --runs must be >= 1, --error >= 0')
    t0 = time.perf_counter()
    if not args.closed_loop_only:
        run_solvers(make_instances(args.instances, args.seed))
    closed_loop(args.runs, args.error, args.seed)
    print(f'Total benchmark time {time.perf_counter() - t0:.0f} s.')


if __name__ == '__main__':
    main()
