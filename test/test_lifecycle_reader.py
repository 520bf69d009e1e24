"""reader_node as a managed node, driven as a lifecycle manager drives it: through its
``change_state`` and ``get_state`` services, and its parameters through ``set_parameters``.

Every transition from the serial emulator (configure opens the port, activate scans,
deactivate stops and homes the pan unit, cleanup closes the port, shutdown from each state),
a configure that fails on a port that cannot be opened, the simulated reader, and a runtime
change of ``target_epc``. Nodes run on one SingleThreadedExecutor in a private Context; every
wait is a bounded spin until a condition holds.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterator
import itertools
import os

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from rfid_core.names import status_name
from rfid_interfaces.msg import RfidRead
from rfid_reader_driver.emulator import M100Emulator, static_tags, StaticTag
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import spin_until

TARGET = 'E28011700000020ABCDEF001'
SIM_TAG = 'E28011606000020663A1B2C3'
OTHER = 'AABBCCDD'
TIMEOUT = 15.0
_ids = itertools.count()


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Manager(Node):
    """A lifecycle manager of one reader, a listener of its topics, a pan unit that reaches
    every commanded angle, and (for the simulated reader) the robot's true pose."""

    def __init__(self, context, namespace: str, truth: bool = False) -> None:
        super().__init__('manager', namespace=namespace, context=context)
        self.reads: list[RfidRead] = []
        self.scans: dict[int, dict[int, RfidRead]] = defaultdict(dict)
        self.pans: list[float] = []
        self.statuses: list[DiagnosticStatus] = []
        self._change = self.create_client(ChangeState, 'rfid_reader/change_state')
        self._get = self.create_client(GetState, 'rfid_reader/get_state')
        self._set = self.create_client(SetParameters, 'rfid_reader/set_parameters')
        self.create_subscription(RfidRead, 'rfid/reads', self._on_read, 100)
        self._pan_state = self.create_publisher(Float64, 'rfid/antenna/state', 10)
        self.create_subscription(Float64, 'rfid/antenna/command', self._on_pan, 10)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        if truth:
            self._truth = self.create_publisher(PoseStamped, 'ground_truth/pose', 10)
            self.create_timer(0.05, self._publish_truth)

    def _on_read(self, msg: RfidRead) -> None:
        self.reads.append(msg)
        self.scans[msg.scan_id][msg.index] = msg

    def _on_pan(self, msg: Float64) -> None:
        self.pans.append(msg.data)
        self._pan_state.publish(msg)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        mine = status_name(f'{self.get_namespace()}/rfid_reader', 'reader')
        self.statuses += [s for s in msg.status if s.name == mine]

    def _publish_truth(self) -> None:
        msg = PoseStamped()
        msg.pose.orientation.w = 1.0
        self._truth.publish(msg)

    def complete_scans(self) -> list[list[RfidRead]]:
        out = []
        for scan_id in sorted(self.scans):
            reads = self.scans[scan_id]
            count = next(iter(reads.values())).count
            if len(reads) == count:
                out.append([reads[i] for i in range(count)])
        return out

    def partial_scans(self) -> list[int]:
        return [i for i, reads in self.scans.items()
                if len(reads) != next(iter(reads.values())).count]


class Rig:
    """A reader (autostart false unless given), its manager, one executor."""

    def __init__(self, context, truth: bool = False, **values) -> None:
        self.namespace = f'/lifecycle_{os.getpid()}_{next(_ids)}'
        values.setdefault('autostart', False)
        self.reader = ReaderNode(namespace=self.namespace, context=context,
                                 parameter_overrides=[Parameter(k, value=v)
                                                      for k, v in values.items()])
        self.manager = Manager(context, self.namespace, truth)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.reader)
        self.executor.add_node(self.manager)

    def spin_until(self, condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
        return spin_until(self.executor, condition, timeout)

    def _call(self, client, request):
        assert client.wait_for_service(timeout_sec=TIMEOUT)
        future = client.call_async(request)
        assert self.spin_until(future.done), 'no answer'
        return future.result()

    def change(self, transition: int) -> bool:
        """Request a transition as a lifecycle manager does; whether it succeeded."""
        request = ChangeState.Request(transition=Transition(id=transition))
        return self._call(self.manager._change, request).success

    def state(self) -> int:
        return self._call(self.manager._get, GetState.Request()).current_state.id

    def set_param(self, name: str, value: str):
        msg = ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                           string_value=value))
        return self._call(self.manager._set, SetParameters.Request(parameters=[msg])).results[0]

    def publishers(self, topic: str) -> int:
        return self.manager.count_publishers(f'{self.namespace}/{topic}')

    def next_status(self) -> DiagnosticStatus:
        """The reader's next /diagnostics status (published once a second)."""
        n = len(self.manager.statuses)
        assert self.spin_until(lambda: len(self.manager.statuses) > n), 'no diagnostics'
        return self.manager.statuses[-1]

    def close(self) -> None:
        self.executor.shutdown()
        self.reader.destroy_node()
        self.manager.destroy_node()


@pytest.fixture
def make_rig(context) -> Iterator[Callable[..., Rig]]:
    rigs: list[Rig] = []

    def make(**values) -> Rig:
        rigs.append(Rig(context, **values))
        return rigs[-1]
    yield make
    for rig in rigs:
        rig.close()


@pytest.fixture
def emulator() -> Iterator[M100Emulator]:
    tags = static_tags([StaticTag(TARGET, -52.0, 14.0)])
    with M100Emulator(tags, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emu:
        yield emu


def _serial(emulator: M100Emulator, **values) -> dict:
    return {'backend': 'serial', 'serial.port': emulator.path, 'scan_when_still': False,
            'read_period': 0.02, 'serial.timeout': 0.5, 'target_epc': TARGET,
            'sensor.levels': 0, 'serial.power_offset_dbm': 8.0, **values}


def test_every_transition_with_the_serial_reader(make_rig, emulator):
    rig = make_rig(**_serial(emulator, pointing='pan'))
    m = rig.manager
    # Unconfigured: no port open, no topics, nothing read.
    assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert rig.reader.core is None and rig.publishers('rfid/reads') == 0
    status = rig.next_status()
    assert status.level == DiagnosticStatus.WARN and 'unconfigured' in status.message

    # configure: the port is open, the topics exist, but nothing is read yet.
    assert rig.change(Transition.TRANSITION_CONFIGURE)
    assert rig.state() == State.PRIMARY_STATE_INACTIVE
    backend = rig.reader.backend
    assert backend.health().connected and backend.health().hardware == 'M100 26dBm V1.0'
    assert rig.publishers('rfid/reads') == 1
    assert 'inactive' in rig.next_status().message
    assert not m.reads and not m.pans

    # activate: scans.
    assert rig.change(Transition.TRANSITION_ACTIVATE)
    assert rig.state() == State.PRIMARY_STATE_ACTIVE
    assert rig.spin_until(lambda: len(m.complete_scans()) >= 1), 'no complete scan'
    scan = m.complete_scans()[0]
    assert [r.found for r in scan] == [8.0 + r.intensity_db >= 14.0 for r in scan]
    assert any(r.found for r in scan)

    # deactivate mid-scan: the scan ends (its rest failed), the pan unit goes home, no read
    # is made after.
    assert rig.spin_until(lambda: bool(m.partial_scans())), 'no scan in progress'
    assert rig.change(Transition.TRANSITION_DEACTIVATE)
    stopped_at = rig.reader.get_clock().now().nanoseconds
    assert rig.state() == State.PRIMARY_STATE_INACTIVE
    assert rig.spin_until(lambda: not m.partial_scans()), 'the scan in progress was not ended'
    assert rig.spin_until(lambda: bool(m.pans) and m.pans[-1] == 0.0), 'antenna not homed'
    ended = m.scans[max(m.scans)]
    assert any(r.error == 'the reader stopped scanning' for r in ended.values())
    rig.next_status()
    rig.next_status()
    assert all(stamp_ns(r) <= stopped_at for r in m.reads)
    # A deactivation is not a problem of the reader.
    assert rig.reader.health.counters['failed_reads'] == 0

    # cleanup: the port is closed, the topics are gone.
    assert rig.change(Transition.TRANSITION_CLEANUP)
    assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert not backend.health().connected and rig.reader.core is None
    assert rig.spin_until(lambda: rig.publishers('rfid/reads') == 0)

    # configured and active again: the port opens anew and scans resume.
    before = len(m.complete_scans())
    assert rig.change(Transition.TRANSITION_CONFIGURE)
    assert rig.change(Transition.TRANSITION_ACTIVATE)
    assert rig.spin_until(lambda: len(m.complete_scans()) > before), 'no scan after restart'
    reopened = rig.reader.backend
    assert reopened is not backend and reopened.health().connected

    # shutdown from active: finalized, port closed.
    assert rig.change(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert rig.state() == State.PRIMARY_STATE_FINALIZED
    assert not reopened.health().connected and rig.reader.core is None


@pytest.mark.parametrize('steps, shutdown', [
    ((), Transition.TRANSITION_UNCONFIGURED_SHUTDOWN),
    ((Transition.TRANSITION_CONFIGURE,), Transition.TRANSITION_INACTIVE_SHUTDOWN),
])
def test_shutdown_from_unconfigured_and_inactive(make_rig, emulator, steps, shutdown):
    rig = make_rig(**_serial(emulator))
    for step in steps:
        assert rig.change(step)
    backend = rig.reader.core.backend if rig.reader.core is not None else None
    assert rig.change(shutdown)
    assert rig.state() == State.PRIMARY_STATE_FINALIZED
    assert rig.reader.core is None
    if backend is not None:
        assert not backend.health().connected
    # Nothing leads out of finalized.
    assert not rig.change(Transition.TRANSITION_CONFIGURE)


def test_configure_fails_on_a_port_that_cannot_be_opened(make_rig, tmp_path):
    port = str(tmp_path / 'no_such_tty')
    rig = make_rig(backend='serial', **{'serial.port': port})
    assert not rig.change(Transition.TRANSITION_CONFIGURE)
    assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert rig.reader.core is None and rig.publishers('rfid/reads') == 0
    status = rig.next_status()
    assert status.level == DiagnosticStatus.ERROR
    assert 'not configured: reader not connected' in status.message and port in status.message
    assert status.hardware_id == port
    # Activating an unconfigured node is no transition at all.
    assert not rig.change(Transition.TRANSITION_ACTIVATE)
    assert rig.change(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)


def test_autostart_configures_and_activates(make_rig, emulator):
    rig = make_rig(**_serial(emulator, autostart=True))
    assert rig.state() == State.PRIMARY_STATE_ACTIVE
    assert rig.spin_until(lambda: len(rig.manager.complete_scans()) >= 1)


def test_autostart_on_a_bad_port_keeps_trying_until_the_reader_is_plugged_in(make_rig,
                                                                            emulator,
                                                                            tmp_path):
    port = tmp_path / 'ttyRFID'
    rig = make_rig(**_serial(emulator, autostart=True, **{'serial.port': str(port)}))
    assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED
    status = rig.next_status()
    assert status.level == DiagnosticStatus.ERROR and 'not configured' in status.message
    # The reader appears on the port (as udev's symlink does): the next retry configures and
    # activates.
    port.symlink_to(emulator.path)
    assert rig.spin_until(lambda: rig.reader.lifecycle_state == 'active'), 'not started'
    assert rig.spin_until(lambda: len(rig.manager.complete_scans()) >= 1)


def test_the_simulated_reader_through_its_transitions(make_rig):
    rig = make_rig(truth=True, scan_when_still=False, read_period=0.02, tag_x=0.5, tag_y=0.0)
    m = rig.manager
    assert rig.change(Transition.TRANSITION_CONFIGURE)
    assert rig.change(Transition.TRANSITION_ACTIVATE)
    assert rig.spin_until(lambda: len(m.complete_scans()) >= 1)
    assert any(r.found and r.epc == SIM_TAG for r in m.complete_scans()[0])
    assert rig.change(Transition.TRANSITION_DEACTIVATE)
    assert rig.change(Transition.TRANSITION_CLEANUP)
    assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED


def test_target_epc_changes_at_runtime_and_is_validated(make_rig):
    rig = make_rig(truth=True, autostart=True, scan_when_still=False, read_period=0.02,
                   tag_x=0.5, tag_y=0.0)
    m = rig.manager
    assert rig.spin_until(lambda: any(r.found for s in m.complete_scans() for r in s))
    # Refused with the reason; the target stays.
    bad = rig.set_param('target_epc', 'not hex')
    assert not bad.successful and 'target_epc' in bad.reason
    # Separators only would be "any tag", a million characters no tag at all.
    for epc, says in (('-:-', 'separators only'), ('A' * 1_000_000, 'at most 124')):
        bad = rig.set_param('target_epc', epc)
        assert not bad.successful and says in bad.reason and len(bad.reason) < 300
    assert rig.reader.core.target == ''
    # Another tag: the simulated tag is no longer found, from the next scan on.
    assert rig.set_param('target_epc', OTHER.lower()).successful
    assert rig.reader.core.target == OTHER
    assert rig.reader.health.counters['target_changes'] == 1
    last = max(m.scans)
    assert rig.spin_until(lambda: len([s for s in m.complete_scans()
                                       if s[0].scan_id > last]) >= 2)
    after = [r for s in m.complete_scans() if s[0].scan_id > last for r in s]
    assert all(r.status == RfidRead.STATUS_OK for r in after)
    assert not any(r.found for r in after)
    values = {kv.key: kv.value for kv in rig.next_status().values}
    assert values['target_epc'] == OTHER
    # Back to the simulated tag: found again.
    assert rig.set_param('target_epc', SIM_TAG).successful
    last = max(m.scans)
    assert rig.spin_until(lambda: any(r.found for s in m.complete_scans()
                                      if s[0].scan_id > last for r in s))


def test_what_only_a_configure_reads_is_refused_while_configured(make_rig):
    # Answered with success and applied at no point, these made /diagnostics name a tag at
    # (500, 500) while the reads came from the one configured.
    rig = make_rig()

    def set_(name, value):
        return rig.reader.set_parameters([Parameter(name, value=value)])[0]

    assert set_('tag_x', 3.0).successful  # unconfigured: the configure reads it
    assert rig.change(Transition.TRANSITION_CONFIGURE)
    for state, transition in (('inactive', None), ('active', Transition.TRANSITION_ACTIVATE)):
        if transition is not None:
            assert rig.change(transition)
        for name, value in (('read_period', 0.5), ('tag_x', 500.0), ('tag_y', 500.0),
                            ('seed', 7), ('tag_epc', 'ABCD'), ('sensor.p_false', 0.2)):
            result = set_(name, value)
            assert not result.successful, name
            assert f'{name}: take effect at configure only, not while {state}' in result.reason
            assert 'deactivate, cleanup, set, configure' in result.reason
        # What the reader applies at once is still taken.
        assert set_('pan_timeout', 3.0).successful and set_('still_speed', 0.01).successful
    assert rig.reader.params['tag_x'] == 3.0 and '3.00, -1.50 m' in rig.reader.health.hardware_id
    assert rig.change(Transition.TRANSITION_DEACTIVATE)
    assert rig.change(Transition.TRANSITION_CLEANUP)
    assert set_('tag_x', 0.5).successful and set_('read_period', 0.05).successful
    assert rig.change(Transition.TRANSITION_CONFIGURE)
    assert rig.reader.core.backend.tag_x == 0.5  # the simulated tag where it was set
    assert '0.50, -1.50 m' in rig.reader.health.hardware_id


def test_a_serial_reader_looks_for_the_new_target(make_rig, emulator):
    rig = make_rig(**_serial(emulator, autostart=True))
    m = rig.manager
    assert rig.spin_until(lambda: len(m.complete_scans()) >= 1)
    assert rig.set_param('target_epc', OTHER).successful
    # The serial backend is driven from the reader's worker thread: the new target is handed
    # to it behind the read in progress, not at once. That read may be the first of a scan
    # not heard yet: the scans judged begin one after the next.
    assert rig.spin_until(lambda: rig.reader.backend.target == OTHER)
    last = max(m.scans) + 1
    assert rig.spin_until(lambda: len([s for s in m.complete_scans()
                                       if s[0].scan_id > last]) >= 1)
    after = [r for s in m.complete_scans() if s[0].scan_id > last for r in s]
    assert all(r.status == RfidRead.STATUS_OK and not r.found for r in after)


class BrokenReader:
    """A device backend whose health check raises: a bug, not a bad port."""

    def reconnect(self) -> bool:
        return False

    def health(self):
        raise RuntimeError('driver bug')

    def read(self, intensity_db: float, angle: float):
        raise AssertionError('no read before configure succeeded')

    def close(self) -> None:
        self.closed = True


def test_an_exception_in_configure_is_an_error_that_leaves_it_unconfigured(context):
    broken = BrokenReader()
    reader = ReaderNode(broken, namespace=f'/lifecycle_{os.getpid()}_broken', context=context,
                        parameter_overrides=[Parameter('autostart', value=False)])
    try:
        assert reader.trigger_configure() == TransitionCallbackReturn.ERROR
        # on_error took it back to unconfigured, and it may be configured again.
        assert reader.lifecycle_state == 'unconfigured' and reader.core is None
        assert reader.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert reader.lifecycle_state == 'inactive'
    finally:
        reader.destroy_node()
