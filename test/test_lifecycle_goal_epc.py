"""The tag an ApproachTag goal names is the tag the reader looks for: the planner sets the
reader's ``target_epc`` before the approach starts; a refused EPC aborts the goal; an empty
one keeps the reader's target."""

from __future__ import annotations

from collections.abc import Callable, Iterator
import itertools
import os

from action_msgs.msg import GoalStatus
import pytest
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_interfaces.action import ApproachTag
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import spin_until

TIMEOUT = 15.0
TAG = 'E28011700000020ABCDEF001'
_ids = itertools.count()


class Rig:
    """A planner (no autostart), optionally a simulated reader, and an action client."""

    def __init__(self, context, reader: bool = True, target: str = '') -> None:
        ns = f'/goal_epc_{os.getpid()}_{next(_ids)}'
        self.planner = PlannerNode(namespace=ns, context=context,
                                   parameter_overrides=[Parameter('autostart', value=False)])
        self.client_node = Node('goal_client', namespace=ns, context=context)
        self.client = ActionClient(self.client_node, ApproachTag, 'approach_tag')
        self.executor = SingleThreadedExecutor(context=context)
        self.nodes = [self.planner, self.client_node]
        self.reader = None
        if reader:
            self.reader = ReaderNode(namespace=ns, context=context, parameter_overrides=[
                Parameter('target_epc', value=target)])
            self.nodes.append(self.reader)
        for node in self.nodes:
            self.executor.add_node(node)
        # The planner must see the reader's parameter service before a goal comes.
        if reader:
            service = f'{ns}/rfid_reader/set_parameters'
            assert self.spin_until(lambda: any(
                name == service for name, _ in self.planner.get_service_names_and_types()))

    def spin_until(self, condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
        return spin_until(self.executor, condition, timeout)

    def send(self, epc: str):
        assert self.client.wait_for_server(timeout_sec=TIMEOUT)
        future = self.client.send_goal_async(ApproachTag.Goal(epc=epc))
        assert self.spin_until(future.done)
        handle = future.result()
        assert handle.accepted
        return handle

    def result(self, handle):
        future = handle.get_result_async()
        assert self.spin_until(future.done), 'no result'
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.client.destroy()
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture
def make_rig(context) -> Iterator[Callable[..., Rig]]:
    rigs: list[Rig] = []

    def make(**kwargs) -> Rig:
        rigs.append(Rig(context, **kwargs))
        return rigs[-1]
    yield make
    for rig in rigs:
        rig.close()


def test_the_goals_epc_becomes_the_readers_target(make_rig):
    rig = make_rig()
    handle = rig.send(TAG.lower())
    assert rig.spin_until(lambda: rig.planner.active), 'approach not started'
    assert rig.reader.params['target_epc'] == TAG.lower()
    assert rig.reader.core.target == TAG
    cancel = handle.cancel_goal_async()
    assert rig.spin_until(cancel.done)
    assert rig.result(handle).status == GoalStatus.STATUS_CANCELED


def test_an_empty_epc_keeps_the_readers_target(make_rig):
    rig = make_rig(target=TAG)
    rig.send('')
    assert rig.spin_until(lambda: rig.planner.active)
    assert rig.reader.core.target == TAG


def test_an_epc_the_reader_refuses_aborts_the_goal(make_rig):
    rig = make_rig(target=TAG)
    result = rig.result(rig.send('not hex'))
    assert result.status == GoalStatus.STATUS_ABORTED
    assert result.result.outcome == ApproachTag.Result.OUTCOME_FAILED
    assert "goal epc refused: EPC must be hex, whole bytes, got 'not hex'" in \
        result.result.reason
    assert not rig.planner.active and rig.reader.core.target == TAG
    # The planner takes the next goal.
    rig.send(TAG)
    assert rig.spin_until(lambda: rig.planner.active)


@pytest.mark.parametrize('reader', [True, False])
@pytest.mark.parametrize('epc, says', [
    ('-:-', 'separators only'), (' : ', 'separators only'),
    ('A' * 1_000_000, 'at most 124 hex characters'), ('AB' * 63, 'at most 124 hex')])
def test_a_goal_epc_that_names_no_tag_is_refused_with_the_reason(make_rig, reader, epc, says):
    # Separators only would normalise to '' ("any tag"); a million characters is no EPC.
    rig = make_rig(target=TAG, reader=reader)
    result = rig.result(rig.send(epc))
    assert result.status == GoalStatus.STATUS_ABORTED
    assert says in result.result.reason and len(result.result.reason) < 300
    assert not rig.planner.active
    if reader:
        assert rig.reader.core.target == TAG


def test_without_a_reader_the_goal_goes_on_and_says_so(make_rig):
    rig = make_rig(reader=False)
    rig.send(TAG)
    assert rig.spin_until(lambda: rig.planner.active)
    assert rig.planner.health.counters['goal_epc_unset'] == 1
