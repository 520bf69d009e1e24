"""The closed loop reaches the tag from the paper's two starting points.

In one process (the five nodes and a monitor on a MultiThreadedExecutor with a private
Context) and as separate processes started the way `ros2 run` starts them. The chain is a
real robot's: planner -> cmd_motion -> motion_executor -> cmd_vel -> the simulated base.
"""

from __future__ import annotations

import os

import pytest
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from system_rig import start_after_base

from rfid_bringup.approach_monitor import ApproachMonitor
from rfid_bringup.bringup import System
from rfid_bringup.system import sim_system
from rfid_core.units import paper_xy_to_base
from rfid_localizer.localizer_node import LocalizerNode
from rfid_motion.executor_core import on_simulated_clock
from rfid_motion.motion_executor import MotionExecutor
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import spin_until, stop_spinning, wait_while_spinning
from wmr_sim.wmr_sim_node import WmrSimNode

CASES = [paper_xy_to_base(150.0, 120.0), paper_xy_to_base(150.0, 50.0)]
# A slow clock: under load, a wall-clock delay of a node is RTF times as long on the
# simulated clock the windows run on (and the executor slows down for the lag it sees).
RTF = 5.0
WALL_TIMEOUT = 120.0
# How far the processes' windows may be from the modules' at the same poses (rad, m): the
# poses are the ground truth's, published as float64, the scans' odometry is the same.
AGREEMENT = 1e-6


def _params(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def _check(monitor: ApproachMonitor) -> None:
    record = monitor.record
    assert monitor.done, 'the approach did not finish'
    assert record.outcome == 'arrived', record.summary()
    assert record.final_true_range < record.eps, record.summary()
    # Never onto the tag: the closest approach is the end of the approach, short of it.
    assert record.closest_approach > 0.02, record.summary()
    assert 1 <= len(record.windows) <= 20


# Each start is run once in one process and once as processes in the full set; a default
# run samples one of each (the other start as processes runs in the agreement tests below).
@pytest.mark.parametrize('target', [
    pytest.param(CASES[0], id='150_120cm'),
    pytest.param(CASES[1], id='150_50cm', marks=pytest.mark.full)])
def test_five_nodes_in_one_process_reach_the_tag(context, fast_thread_switching, target):
    tx, ty = target
    sim = WmrSimNode(context=context, parameter_overrides=_params(real_time_factor=RTF))
    nodes = [
        sim,
        ReaderNode(context=context, parameter_overrides=_params(
            use_sim_time=True, tag_x=tx, tag_y=ty)),
        LocalizerNode(context=context, parameter_overrides=_params(use_sim_time=True)),
        PlannerNode(context=context, parameter_overrides=_params(use_sim_time=True, alpha=0.5)),
        MotionExecutor(context=context, parameter_overrides=_params(
            use_sim_time=True, **on_simulated_clock(RTF))),
    ]
    monitor = ApproachMonitor(context=context, parameter_overrides=_params(
        use_sim_time=True, target_x=tx, target_y=ty, quiet=True))
    executor = MultiThreadedExecutor(num_threads=5, context=context)
    for n in nodes + [monitor]:
        executor.add_node(n)
    try:
        wait_while_spinning(executor, lambda: monitor.done, WALL_TIMEOUT)
        _check(monitor)
        assert nodes[3].outcome == 'arrived'
        assert not sim.robot.moving and not nodes[4].core.busy
    finally:
        stop_spinning(executor)
        for n in nodes + [monitor]:
            n.destroy_node()


def _run_processes(context, target, log_dir, overrides=None
                   ) -> tuple[ApproachMonitor, dict[str, int]]:
    """The five executables as separate processes, watched by a monitor in this process
    (``overrides``: sim_system's); returns the monitor and the nodes' exit codes after
    SIGTERM."""
    tx, ty = target
    monitor = ApproachMonitor(context=context, parameter_overrides=_params(
        use_sim_time=True, target_x=tx, target_y=ty, quiet=True))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(monitor)
    specs = sim_system(tx, ty, alpha=0.5, real_time_factor=RTF, overrides=overrides)
    try:
        with System(specs, log_dir=log_dir, env=dict(os.environ)) as system:
            # The base first, then the rest once the monitor sees it: no window unrecorded.
            system.start('wmr_sim')
            assert spin_until(executor, lambda: monitor.connected, 60.0)
            start_after_base(system, executor, monitor)
            spin_until(executor, lambda: monitor.done or not all(system.alive().values()),
                       WALL_TIMEOUT)
            assert all(system.alive().values()), 'a node died: ' + ', '.join(
                (log_dir / f'{n}.log').read_text()[-500:] for n, up in system.alive().items()
                if not up)
            codes = system.stop()
    finally:
        stop_spinning(executor)
        monitor.destroy_node()
    return monitor, codes


@pytest.mark.parametrize('target', [
    pytest.param(CASES[0], id='150_120cm', marks=pytest.mark.full),
    pytest.param(CASES[1], id='150_50cm')])
def test_five_executables_as_processes_reach_the_tag(context, target, tmp_path):
    monitor, codes = _run_processes(context, target, tmp_path)
    _check(monitor)
    # SIGTERM (System.stop) is a clean shutdown for every node.
    bad = {n: (tmp_path / f'{n}.log').read_text()[-1500:] for n, c in codes.items() if c}
    assert not bad, f'exit codes {codes}: {bad}'


@pytest.mark.parametrize('rssi', [False, True], ids=['without_rssi', 'with_rssi'])
def test_the_processes_command_what_the_headless_modules_do(context, tmp_path, rssi):
    """Same scenario, same modules: the processes command what the evaluator's do.

    Where the processes' robot stood at each scan, the evaluator's localizer and planner
    (:meth:`Evaluator.replay`) command the same windows and end the approach the same way:
    the nodes add transport and nothing else. The reads are exact on both sides (no noise;
    with RSSI, none on it either), so each scan is a function of the pose. Run headless
    from the start (its ideal base), the evaluator plans the same first window from the
    same first scan and arrives too; its later windows start from where its own base put
    the robot, which differs from the processes' by the executor's tolerances and can move
    a read across its edge, so they are not compared.
    """
    from rfid_eval.evaluate import Evaluator, Scenario
    overrides = ({'rfid_reader': {'sim.rssi_noise_db': 0.0}} if rssi
                 else {'rfid_localizer': {'fusion.use_rssi': False}})
    monitor, _ = _run_processes(context, CASES[0], tmp_path, overrides)
    record = monitor.record
    assert record.outcome == 'arrived', record.summary()
    evaluator = Evaluator(Scenario(alpha=0.5, rssi=rssi, rssi_noise_db=0.0))
    nodes = [(w.heading, w.distance) for w in record.windows]
    replayed = evaluator.replay(CASES[0], record.scan_poses())
    print('processes', nodes, 'replayed', [(c.heading, c.distance) for c in replayed])
    assert len(replayed) == len(nodes) + 1
    for k, (ours, theirs) in enumerate(zip(nodes, replayed, strict=False)):
        assert ours == pytest.approx((theirs.heading, theirs.distance), abs=AGREEMENT), \
            f'window {k + 1}'
    assert not replayed[-1].move and replayed[-1].outcome == 'arrived'
    headless = evaluator.run(CASES[0])
    assert nodes[0] == pytest.approx((headless.log[0].heading, headless.log[0].distance),
                                     abs=AGREEMENT)
    assert headless.outcome == 'arrived'
