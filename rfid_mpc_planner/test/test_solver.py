"""Tests of the solver's layout: the typed problem, the modes as peers, no import circles,
and the split solver against the dense reference in every mode that has one."""

from __future__ import annotations

import ast
from dataclasses import replace
import math
import pathlib

import numpy as np
import pytest

import rfid_mpc_planner
from rfid_mpc_planner.config import MODES, MpcConfig
from rfid_mpc_planner.mpc import CONTROLS, cost, plan, reference_solve
from rfid_mpc_planner.robust import robust_controls
from rfid_mpc_planner.solver import check_state, Problem, problem_for, rollout, solve


def _tol(reference: float) -> float:
    return max(1e-9, 1e-6 * abs(reference))


def test_every_mode_has_its_controls():
    assert set(CONTROLS) == set(MODES)


def test_the_problem_gates_paper_at_eps_and_the_others_at_the_standoff():
    paper = problem_for(MpcConfig(mode='paper'))
    assert isinstance(paper, Problem)
    assert paper.gate == MpcConfig().eps
    assert paper.max_distance is None and paper.min_distance is None
    for mode in ('free', 'robust', 'active'):
        prob = problem_for(MpcConfig(mode=mode))
        assert prob.gate == MpcConfig().standoff
        assert prob.max_distance == pytest.approx(MpcConfig().max_distance)
        assert prob.min_distance == MpcConfig().min_distance
    longer = problem_for(MpcConfig().with_horizon(4))
    assert longer.windows == 4 and longer.tail(1).windows == 3
    assert longer.tail(1).w_r == longer.w_r[1:]


def test_solve_on_a_typed_problem_is_what_plan_applies():
    config = MpcConfig(mode='free', max_turn=1.0)
    prob = problem_for(config)
    r, b = check_state(2.4, 1.7)   # plan() wraps the bearing, which may move it by an ulp
    h, d = solve(prob, r, b, None)
    result = plan(2.4, 1.7, config)
    assert result.headings == tuple(h) and result.distances == tuple(d)
    f, _ = rollout(prob, r, b, h[None, :], d[None, :])
    assert f[0] == pytest.approx(result.cost, abs=0.0)


def test_robust_mode_works_on_the_public_problem():
    config = MpcConfig(mode='robust', scenario_sigma=2.0)
    prob = problem_for(config)
    h, d = robust_controls(prob, config, 1.0, 0.5, 0.7, 0.0)
    assert d[0] == 0.0   # the tag may be right here: turn only
    assert abs(h[0]) > 0.0 and math.isfinite(d[1])
    h0, d0 = robust_controls(prob, config, 2.0, 0.2, 0.0, 0.0)
    assert (tuple(h0), tuple(d0)) == tuple(tuple(x) for x in solve(prob, 2.0, 0.2, None))


def _imports(path: pathlib.Path, package: str) -> set[str]:
    """Modules of ``package`` that the file imports, anywhere in it (also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith(package + '.'):
                out.add(node.module.split('.')[1])
            elif node.module == package:
                out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            out.update(alias.name.split('.')[1] for alias in node.names
                       if alias.name.startswith(package + '.'))
    return out


def test_no_module_of_the_package_imports_one_that_imports_it_back():
    root = pathlib.Path(rfid_mpc_planner.__file__).parent
    graph = {p.stem: _imports(p, 'rfid_mpc_planner') for p in root.glob('*.py')}
    assert {'solver', 'modes', 'robust', 'reference', 'mpc'} <= set(graph)
    assert 'mpc' not in graph['robust'] and 'mpc' not in graph['solver']
    done: set[str] = set()

    def visit(name: str, path: tuple[str, ...]) -> None:
        assert name not in path, f'import circle: {" -> ".join(path + (name,))}'
        if name in done or name not in graph:
            return
        for dep in sorted(graph[name]):
            visit(dep, path + (name,))
        done.add(name)

    for name in sorted(graph):
        visit(name, ())


def _random_config(rng: np.random.Generator, mode: str, horizon: int = 2) -> MpcConfig:
    standoff = float(rng.uniform(0.0, 0.25))
    return MpcConfig(
        mode=mode, alpha=float(rng.uniform(0.05, 0.95)), horizon=horizon,
        standoff=standoff, min_distance=float(rng.uniform(0.0, standoff)),
        w_theta=tuple(float(w) for w in rng.uniform(0.0, 2.0, horizon)),
        w_r=tuple(float(w) for w in rng.uniform(0.0, 2.0, horizon)),
        max_turn=float(rng.uniform(0.2, math.pi)), gate_heading=bool(rng.integers(2)),
        max_speed=float(rng.uniform(0.05, 0.3)))


def _score_off_the_gate(config: MpcConfig, r: float, bearing: float, p) -> float:
    # Active plans end on the stand-off, which is also the gate radius: whether the last
    # range term counts is decided by the last ulp of the predicted range. Scored with the
    # gate a nanometre out, both plans are judged on their headings, not on that rounding.
    prob = problem_for(config)
    prob = replace(prob, gate=prob.gate + 1e-9)
    r, b = check_state(r, bearing)
    f, _ = rollout(prob, r, b, np.array([p.headings]), np.array([p.distances]))
    return float(f[0])


def test_active_mode_headings_match_the_dense_reference_on_its_distances():
    rng = np.random.default_rng(404)
    worse = []
    for _ in range(60):
        config = _random_config(rng, 'active', horizon=int(rng.choice([2, 2, 3])))
        r, bearing = float(rng.uniform(0.3, 5.0)), float(rng.uniform(-math.pi, math.pi))
        ours = plan(r, bearing, config, float(rng.uniform(0.0, 0.5)), 0.1)
        resolution = math.radians(2.0 if config.horizon == 2 else 6.0)
        ref = reference_solve(r, bearing, config, resolution=resolution,
                              distances=ours.distances)
        assert ref.distances == ours.distances
        f_ours = _score_off_the_gate(config, r, bearing, ours)
        f_ref = _score_off_the_gate(config, r, bearing, ref)
        if f_ours > f_ref + _tol(f_ref):
            worse.append((r, bearing, config, f_ours, f_ref))
    assert not worse


def test_robust_tail_is_optimal_for_the_re_planned_windows():
    # Whatever the cap did to the first window, the later ones are the best from where it ends.
    rng = np.random.default_rng(9)
    config = MpcConfig(mode='robust', scenario_sigma=2.0)
    for _ in range(15):
        r, bearing = float(rng.uniform(0.5, 3.0)), float(rng.uniform(-1.5, 1.5))
        result = plan(r, bearing, config, float(rng.uniform(0.0, 0.5)), 0.2)
        r1, b1 = result.predicted[0]
        # The tail problem has one window: a dense sweep of it is the reference.
        heads = np.linspace(-math.pi, math.pi, 721)
        dists = np.linspace(0.0, config.max_distance, 201)
        hh, dd = np.meshgrid(heads, dists, indexing='ij')
        prob = problem_for(config).tail(1)
        f, _ = rollout(prob, r1, b1, hh.reshape(-1, 1), dd.reshape(-1, 1))
        ours, _ = rollout(prob, r1, b1, np.array([[result.headings[1]]]),
                          np.array([[result.distances[1]]]))
        assert ours[0] <= float(np.min(f)) + 1e-6


def test_reference_refuses_bad_fixed_distances():
    with pytest.raises(ValueError, match='distances'):
        reference_solve(1.0, 0.0, MpcConfig(), distances=(0.5,))
    with pytest.raises(ValueError, match='distances'):
        reference_solve(1.0, 0.0, MpcConfig(), distances=(0.5, -0.1))
    with pytest.raises(ValueError, match='paper and free'):
        reference_solve(1.0, 0.0, MpcConfig(mode='robust'))


def test_cost_of_the_facade_is_the_solvers_rollout():
    config = MpcConfig(mode='free')
    h = np.array([[0.3, -0.1], [1.0, 0.0]])
    d = np.array([[0.5, 0.4], [2.5, 0.0]])
    r, b = check_state(1.5, 0.2)
    f, _ = rollout(problem_for(config), r, b, h, d)
    assert np.array_equal(cost(1.5, 0.2, h, d, config), f)
    assert math.isinf(f[1])   # beyond max_speed * window
