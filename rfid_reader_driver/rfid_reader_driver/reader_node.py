"""reader_node: scans the tag over every (antenna angle, intensity) pair and publishes each
read on ``rfid/reads``. The backend (simulated, serial M100 or LLRP) answers the reads; what
the reader reports beyond found and RSSI (antenna port, transmit power, phase, channel and
frequency, Doppler, its timestamp) fills the read's other fields, flagged in ``reported``.

A managed (lifecycle) node: configure validates the parameters and opens the reader (a port
that cannot be opened fails the transition, with the reason on the console and on
/diagnostics) and creates the topics; activate starts the scans; deactivate stops them (the
scan in progress ends, its remaining reads published as failed) and homes the antenna (a pan
unit to angle 0, a base-pointed robot back to its scan's heading); cleanup closes the reader;
shutdown does what applies from any state. With ``autostart`` (the default) the node
configures and activates itself at start, retrying configure every ``AUTOSTART_RETRY`` s
while the reader cannot be opened. ``target_epc`` may change at runtime: the scan in
progress ends and the next one looks for the new tag.

With ``pointing: pan`` the node points the antenna before the reads of each angle: it
publishes the angle on ``rfid/antenna/command`` and holds the reads until
``rfid/antenna/state`` reports it (within ``pan_tolerance``), or fails the rest of the scan
after ``pan_timeout``. With ``pointing: none`` the antenna is fixed and the angles are only
labels of the reads.

With ``pointing: ports`` (an LLRP reader with an antenna per scan angle, ``llrp.ports`` mounted
at ``llrp.port_angles``) each read is made on the port mounted at its angle: nothing turns,
no read waits.

With ``pointing: base`` the antenna is fixed on the robot and the robot itself turns: before
the reads of each angle the node publishes a heading-only MOVE on ``cmd_motion`` (distance 0,
duration ``base_turn_duration``) and holds the reads until the turn is over and odometry
shows the robot standing still within ``pan_tolerance`` of the scan's original heading plus
the angle (or fails the rest of the scan after ``pan_timeout``). The turn is over when the
motion executor reports its window on ``motion_result`` (done, aborted or refused) or the
window has ended: until then the executor may still correct the heading on its own
tolerance, and a read made meanwhile would be aborted as soon as it does. A turn the
executor ended off the angle is commanded again (twice at most). Without a publisher of
``motion_result`` (a base that executes ``cmd_motion`` itself) odometry alone confirms.
Once at an angle the robot must stay within ``pan_tolerance`` of where it stood, still.
After the last read it turns the robot back to the original heading and only then publishes
that read, so a complete scan always ends with the robot where the scan's frame is: the
reads' angles are in that original base frame, the localizer takes the pose at the scan's
end (told by its ``base_pointing`` that the robot turned in between), and the planner's next
command starts from it.

How base pointing shares the base with the planner: both command ``cmd_motion``, and a base
runs the newest command. The reader therefore turns the robot only while the planner is
waiting for a scan: a scan starts only while the robot stands still and after the end of the
last MOVE window another node commanded (the planner ignores scans that started before its
window ended anyway), and not within ``base_scan_pause`` of the end of the previous scan, the
time the planner has to answer that scan with its next window; nobody else commands during a
scan, since the planner plans only from a complete scan. A MOVE or STOP from anyone else
during a base-pointed scan aborts it (its remaining reads fail) without turning back: the
other node owns the base then. Base pointing needs ``scan_when_still``. Once the planner
has stopped (arrived, or the tag was not found), the reader keeps scanning and so keeps
turning the robot in place, never translating it; stop the reader where that is unwanted.

The reader tells its own turns from other nodes' commands by a nonce in ``reason`` (see
:mod:`rfid_reader_driver.arbitration`), not by the stamp; another node's MOVE stamped more
than a second ahead of the reader's clock, or longer than any base accepts, is refused and
counted (``future_commands``, ``bad_commands``) and does not hold the scans.

All decisions are made by :class:`~rfid_reader_driver.reader_core.ReaderCore`; this node
declares the parameters, converts the messages and carries out the core's actions. With a
backend whose reads block (serial), the core's reads run on a worker thread
(:class:`~rfid_reader_driver.core_worker.CoreWorker`): odometry, commands, /diagnostics and
the lifecycle services go on while a read waits, and what arrives meanwhile reaches the core
after the read, in order."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
import functools
import math
import sys
import time
import traceback
from typing import Any

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from rfid_core.names import resolve_frame
from rfid_core.sensor_model import SensorModel
from rfid_interfaces.msg import MotionCommand, MotionResult, RfidRead
from rfid_reader_driver.arbitration import Command, MOVE, STOP
from rfid_reader_driver.backend import ReaderBackend, ReadResult, ReadStatus
from rfid_reader_driver.core_worker import CoreWorker
from rfid_reader_driver.llrp_backend import LlrpBackend, LlrpHealth, LlrpSettings
from rfid_reader_driver.pointing import TURN_ABORTED, TURN_DONE, TURN_REFUSED, TurnReport
from rfid_reader_driver.reader_core import (
    Action,
    Alarm,
    Count,
    finite_number,
    PointAntenna,
    POINTINGS,
    Problem,
    PublishRead,
    ReaderCore,
    Settings,
    TurnBase,
)
from rfid_reader_driver.reader_core import ERROR as CORE_ERROR
from rfid_reader_driver.reader_core import WARN as CORE_WARN
from rfid_reader_driver.scanner import Scanner
from rfid_reader_driver.serial_backend import (
    normalise_epc,
    power_plan_problem,
    SerialBackend,
    SerialBackendHealth,
)
from rfid_reader_driver.sim_backend import NOMINAL, sim_truth, SIM_TRUTHS, SimBackend, SimTruth
from rfid_ros import convert
from rfid_ros.health import ERROR, Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, ParameterError, Parameters
from rfid_ros.qos import liveliness_qos, odom_qos
from rfid_ros.sensor_params import sensor_model_from, SENSOR_PARAMS
from rfid_ros.settings_params import build, params_of

BACKENDS = ('sim', 'serial', 'llrp')
LLRP_PREFIX = 'llrp.'

# The console line of a reader that cannot work (not connected) repeats at most this often (s).
ALARM_THROTTLE = 5.0
# With autostart, a configure that failed (no reader on the port) is tried again this often
# (s of wall clock).
AUTOSTART_RETRY = 2.0
_LEVELS = {CORE_ERROR: ERROR, CORE_WARN: WARN}
# Reads are kept (transient local, the last READS_KEPT): a recorder whose subscription matches
# the reader late still gets every read from the first (volatile readers get new ones only).
READS_KEPT = 2000
READS_QOS = QoSProfile(depth=READS_KEPT, durability=DurabilityPolicy.TRANSIENT_LOCAL)

PARAMS = (
    Param('backend', 'sim', 'Reader backend: sim (sensor model), serial (M100/QM100 reader) '
          'or llrp (an LLRP reader: Impinj Speedway / R700, Zebra FX; llrp.*).',
          choices=BACKENDS, read_only=True),
    Param('frame_id', 'base_link', 'Frame of the reads (the robot base); relative to the '
          "node's namespace unless it starts with /."),
    Param('read_period', 0.1, 'Time per read (s).', 0.001, 10.0),
    *params_of(Settings),
    Param('tag_epc', 'E28011606000020663A1B2C3', 'sim: EPC of the simulated tag (hex).'),
    Param('tag_x', 1.2, 'sim: x of the tag in the world frame (m).', -1e4, 1e4),
    Param('tag_y', -1.5, 'sim: y of the tag in the world frame (m).', -1e4, 1e4),
    Param('seed', 0, 'sim: seed of the read outcomes.', 0, 2**31 - 1),
    Param('sim.truth', NOMINAL,
          'sim: the simulated reader: nominal (the sensor.* model itself), realistic (a '
          "real deployment's reader over it: rfid_sim.truth_readers.Realistic, drawn once "
          'from sim.truth_seed) or physical-careful / physical-typical / physical-cluttered '
          '(a reader written from the link budget, not the model: '
          'rfid_sim.physical_reader, drawn once from sim.truth_seed, sending '
          'serial.power_offset_dbm + intensity dBm).', choices=SIM_TRUTHS, read_only=True),
    Param('sim.range_scale', 1.0,
          'sim: every read range of the simulated reader times this (a reader shorter or '
          'longer than the sensor.* model says).', 0.1, 10.0, read_only=True),
    Param('sim.truth_seed', 0, "sim: seed of the realistic or physical reader's draw.", 0,
          2**31 - 1, read_only=True),
    Param('sim.rssi_noise_db', 2.0,
          'sim: noise of the reported RSSI (dB), before it is rounded to whole dBm (0: '
          'none).', 0.0, 20.0, read_only=True),
    Param('target_epc', '',
          'EPC (hex) of the tag to find; empty = any tag. Reads of other tags are not found. '
          'May change at runtime (an approach goal naming its tag sets it): the scan in '
          'progress then ends and the next one looks for the new tag.'),
    Param('serial.port', '/dev/ttyUSB0', 'serial: device path or pyserial URL of the reader.',
          read_only=True),
    Param('serial.baudrate', 115200, 'serial: line speed (baud).', 1200, 4000000,
          read_only=True),
    Param('serial.attempts', 3,
          'serial: clean inventory rounds without the target before a read is "not found".',
          1, 100, read_only=True),
    Param('serial.power_offset_dbm', 12.0,
          'serial: transmit power (dBm) at relative intensity 0 dB (dBm = offset + intensity).',
          -100.0, 100.0, read_only=True),
    Param('serial.max_power_dbm', 26.0,
          'serial: transmit power ceiling (dBm): the 26 dBm M100 that sends the default plan '
          '(8 levels, 2.96 .. 24 dBm); 0 = learn it from the hardware version of the module '
          '(20 dBm when unknown).', 0.0, 655.35, read_only=True),
    Param('serial.timeout', 0.3, 'serial: time to wait for an answer of the reader (s).',
          0.001, 60.0, read_only=True),
    Param('pointing', 'none',
          'Antenna pointing: none (fixed antenna), pan (command rfid/antenna/command and '
          'wait for rfid/antenna/state before the reads of each angle), base (turn the '
          'robot in place to each angle through cmd_motion, confirmed by odom, and back) or '
          'ports (llrp: an antenna per angle, each on the reader port llrp.ports / '
          'llrp.port_angles mount there; nothing moves).',
          choices=POINTINGS, read_only=True),
    Param('liveliness_lease', 0.5,
          'base: liveliness lease offered on cmd_motion (AUTOMATIC, s of wall clock); '
          'shorter than the lease the base requests. 0: none offered.', 0.0, 3600.0,
          read_only=True),
    Param('autostart', True,
          'Configure and activate at start (and retry configure every 2 s while the reader '
          'cannot be opened); false: wait for a lifecycle manager (rfid_reader/change_state).',
          read_only=True),
) + SENSOR_PARAMS + tuple(params_of(LlrpSettings, LLRP_PREFIX))


def llrp_settings_from(values: Mapping[str, Any]) -> LlrpSettings:
    """The ``llrp.*`` parameters as :class:`LlrpSettings`; ValueError with the reason."""
    return build(LlrpSettings, values, LLRP_PREFIX)


def llrp_problem(values: Mapping[str, Any], angles: Sequence[float]) -> str | None:
    """Why the ``llrp.*`` parameters cannot read the scan plan's ``angles``, or None."""
    try:
        llrp = llrp_settings_from(values)
    except ValueError as err:
        return f'llrp: {err}'
    if values['backend'] == 'llrp' and not llrp.host.strip():
        return 'llrp.host must not be empty with backend llrp'
    if values['pointing'] == 'ports':
        missing = llrp.missing_angles(tuple(angles))
        if missing:
            return (f'pointing ports: no antenna port mounted at scan angle(s) '
                    f'{", ".join(f"{a:.4f}" for a in missing)} rad (llrp.port_angles '
                    f'{list(llrp.port_angles)})')
    elif values['backend'] == 'llrp' and len(llrp.ports) != 1:
        return (f'llrp.ports lists {len(llrp.ports)} ports: give one with pointing '
                f'{values["pointing"]}, or use pointing ports')
    return None


def check_params(values: Mapping[str, Any]) -> str | None:
    """Cross-field check: why the parameter set is refused, or None."""
    try:
        normalise_epc(values['target_epc'])
    except ValueError as err:
        return f'target_epc: {err}'
    try:
        tag = normalise_epc(values['tag_epc'])
    except ValueError as err:
        return f'tag_epc: {err}'
    if not tag:
        return 'tag_epc must not be empty: a found read names its tag'
    if values['backend'] == 'serial' and not values['serial.port'].strip():
        return 'serial.port must not be empty with backend serial'
    try:
        settings_from(values)
    except ValueError as err:
        return str(err)
    if values['pointing'] == 'base' and not values['scan_when_still']:
        return 'pointing base needs scan_when_still (the robot turns only while still)'
    if values['pointing'] == 'ports' and values['backend'] == 'serial':
        return 'pointing ports needs a reader with several antenna ports (backend llrp or sim)'
    try:
        model = sensor_model_from(values)  # once: every check below reads it
    except ValueError as err:
        return f'sensor: {err}'
    problem = llrp_problem(values, model.plan.angles)
    if problem:
        return problem
    if values['backend'] == 'serial':
        return serial_plan_problem(model.plan.intensities_db, values)
    if values['backend'] != 'sim':
        return None
    try:
        sim_truth_from(model, values)
    except ValueError as err:
        return f'sim: {err}'
    return None


# What only a configure reads (the scan plan, the read timer, the simulated reader): refused
# while configured rather than answered with a success that changes nothing.
CONFIGURE_ONLY = ('read_period', 'tag_epc', 'tag_x', 'tag_y', 'seed',
                  *(p.name for p in SENSOR_PARAMS))


def configure_only_problem(current: Mapping[str, Any], candidate: Mapping[str, Any],
                           state: str) -> str | None:
    """Why a change of ``current`` to ``candidate`` cannot be taken in lifecycle ``state``
    (a configured reader keeps what its configure read), or None."""
    changed = [n for n in CONFIGURE_ONLY if candidate.get(n) != current.get(n)]
    if not changed or state not in ('inactive', 'active'):
        return None
    return (f'{", ".join(changed)}: take effect at configure only, not while {state} '
            '(deactivate, cleanup, set, configure)')


def serial_plan_problem(intensities_db: Sequence[float],
                        values: Mapping[str, Any]) -> str | None:
    """Why the M100 cannot send the scan plan's levels with the ``serial.*`` powers, or None.

    A level outside the module's powers would be clamped to another read range than the
    localizer believes, so such a plan is refused rather than read.
    """
    max_power = values['serial.max_power_dbm']
    problem = power_plan_problem(intensities_db, values['serial.power_offset_dbm'],
                                 max_power or None)
    return None if problem is None else f'serial: scan plan: {problem}'


def sim_truth_from(model: SensorModel, values: Mapping[str, Any]) -> SimTruth:
    """The simulated reader over the sensor model (``sim.*``); ValueError with the reason."""
    return sim_truth(model, values['sim.truth'], values['sim.range_scale'],
                     values['sim.truth_seed'], values['serial.power_offset_dbm'])


def settings_from(values: Mapping[str, Any]) -> Settings:
    """The core's settings from the parameter values (ValueError with the reason)."""
    return build(Settings, values)


def command_from(msg: MotionCommand) -> Command:
    """A cmd_motion message as the core's :class:`Command`."""
    mode = MOVE if msg.mode == MotionCommand.MOVE \
        else STOP if msg.mode == MotionCommand.STOP else int(msg.mode)
    return Command(mode, convert.seconds(msg.header.stamp), float(msg.heading),
                   float(msg.distance), float(msg.duration), int(msg.scan_id), str(msg.reason))


_TURN_STATUS = {MotionResult.STATUS_DONE: TURN_DONE, MotionResult.STATUS_ABORTED: TURN_ABORTED,
                MotionResult.STATUS_REFUSED: TURN_REFUSED}


def turn_report_from(msg: MotionResult) -> TurnReport:
    """A motion_result message as the core's :class:`TurnReport` (an unknown status keeps
    its number)."""
    return TurnReport(_TURN_STATUS.get(msg.status, int(msg.status)),
                      convert.seconds(msg.command_stamp), int(msg.scan_id), float(msg.heading),
                      float(msg.distance), float(msg.duration))


def _port(value: object) -> int:
    """A port or channel number as the message holds it (uint16; 0: unknown)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 < value < 2**16:
        return 0
    return value


def fill_reader_fields(msg: RfidRead, result: ReadResult, ros_now: float,
                       wall_now: float) -> None:
    """Copy what the reader reported beyond found/rssi into ``msg``, setting the bits of
    ``msg.reported`` it carries; the rest NaN / 0. The reader's timestamp (``time.time()``
    seconds) becomes ROS time by its age: ``ros_now - (wall_now - reader_time)``. Tag fields
    (phase, channel, Doppler, timestamp) only on a found read."""
    bits = 0
    msg.antenna_port = _port(result.antenna_port)
    bits |= RfidRead.REPORTED_ANTENNA_PORT if msg.antenna_port else 0
    floats = [('tx_power_dbm', result.tx_power_dbm, RfidRead.REPORTED_TX_POWER, True)]
    found = msg.found
    phase = finite_number(result.phase)
    floats += [('phase', math.nan if phase is None else phase % math.tau,
                RfidRead.REPORTED_PHASE, found),
               ('frequency_hz', result.frequency_hz, RfidRead.REPORTED_FREQUENCY, found),
               ('doppler_hz', result.doppler_hz, RfidRead.REPORTED_DOPPLER, found)]
    for name, value, bit, allowed in floats:
        value = finite_number(value) if allowed else None
        setattr(msg, name, math.nan if value is None else value)
        bits |= bit if value is not None else 0
    msg.channel = _port(result.channel) if found else 0
    bits |= RfidRead.REPORTED_CHANNEL if msg.channel else 0
    seen = finite_number(result.reader_time) if found else None
    if seen is not None:
        stamp = ros_now - max(0.0, wall_now - seen)
        if stamp > 0.0:
            msg.reader_stamp = convert.stamp(stamp)
            bits |= RfidRead.REPORTED_READER_STAMP
    msg.reported = bits


def _transition(method):
    """A transition callback that logs an exception with its trace and returns ERROR (rclpy
    would return ERROR without a word); on_error then releases the node."""
    @functools.wraps(method)
    def run(self, state):
        try:
            return method(self, state)
        except Exception:
            self.get_logger().error(f'{method.__name__} failed: {traceback.format_exc()}')
            return TransitionCallbackReturn.ERROR
    return run


class ReaderNode(LifecycleNode):
    """A managed node that sequences scans and publishes one RfidRead per read (the
    decisions: :attr:`core`, present from configure to cleanup).

    ``backend``, when given, is the reader of the first configure (tests); later configures
    build one from the parameters again.
    """

    def __init__(self, backend: ReaderBackend | None = None, **kwargs) -> None:
        super().__init__('rfid_reader', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=self._check_change,
                                 on_change=self._on_params)
        self._given_backend = backend
        self.core: ReaderCore | CoreWorker | None = None
        self.reads_pub = None
        self.antenna_pub = None
        self.cmd_pub = None
        self._result_sub = None
        self._subscriptions_made: list = []
        self._timer = None
        self._retry = None
        # A backend whose reads block (serial) reads on a worker thread (CoreWorker): the
        # read's results come back to this executor through the guard condition.
        self._io_done = self.create_guard_condition(self._on_io_done)
        self._configure_error = ''
        self._last_alarm = -math.inf
        # rclpy's change_state service raises on a transition the current state does not
        # have (e.g. activate while unconfigured), which ends the executor's spin: answer
        # such a request with success false instead, as rclcpp does.
        change_state = self._service_change_state.callback

        def safe_change_state(request, response):
            try:
                return change_state(request, response)
            except RCLError:
                self.get_logger().warn(
                    f'refused lifecycle transition {request.transition.id} '
                    f'{request.transition.label!r}: not available in state '
                    f'{self.lifecycle_state}')
                response.success = False
                return response
        self._service_change_state.callback = safe_change_state
        # /diagnostics in every state: an unconfigured reader says why.
        self.health = Health(self, 'reader', self._hardware_id, status=self._status,
                             extra=self._extra)
        if self.params['autostart']:
            self._autostart()

    @property
    def backend(self) -> ReaderBackend:
        """The reader the core reads through (configured nodes only)."""
        return self._configured().backend

    @property
    def scanner(self) -> Scanner:
        """The scan sequencing (its plan, the scan in progress; configured nodes only)."""
        return self._configured().scanner

    @property
    def lifecycle_state(self) -> str:
        """The label of the current lifecycle state ('unconfigured', 'active', ...)."""
        return self._state_machine.current_state[1]

    def _configured(self) -> ReaderCore | CoreWorker:
        if self.core is None:
            raise RuntimeError(f'the reader is {self.lifecycle_state}, not configured')
        return self.core

    # --- lifecycle transitions ---

    def _autostart(self) -> None:
        """Configure and activate now; while configure fails, try again every
        AUTOSTART_RETRY s (the reader may be plugged in later), saying why on the console."""
        if self.lifecycle_state != 'unconfigured':
            self._stop_retry()
            return
        if self.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            self._stop_retry()
            self.trigger_activate()
        elif self._retry is None:
            self._retry = self.create_timer(AUTOSTART_RETRY, self._autostart,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _stop_retry(self) -> None:
        if self._retry is not None:
            self.destroy_timer(self._retry)
            self._retry = None

    def _transition_failed(self, what: str, reason: str, throttle: bool) -> None:
        """One console line for a transition that failed; repeated attempts of the same one
        (autostart retries) at most every ALARM_THROTTLE s."""
        now = time.monotonic()
        if throttle and now - self._last_alarm < ALARM_THROTTLE:
            return
        self._last_alarm = now
        self.get_logger().error(f'{what} failed: {reason}')

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Validate the parameters and open the reader; FAILURE (unconfigured) with the
        reason on the console when either is wrong."""
        try:
            self.core = self._make_core()
        except (ParameterError, ValueError, OSError) as err:
            self._configure_error = str(err)
            self.health.count('configure_failures')
            self._transition_failed('configure', self._configure_error, self._retry is not None)
            return TransitionCallbackReturn.FAILURE
        except Exception as err:  # a bug: ERROR, with the trace
            self._configure_error = repr(err)
            self.get_logger().error(f'configure failed: {traceback.format_exc()}')
            return TransitionCallbackReturn.ERROR
        self._configure_error = ''
        self._make_interfaces()
        self.get_logger().info(f'configured: {self.health.hardware_id}, pointing '
                               f'{self.params["pointing"]}, target '
                               f'{self.core.target or "any tag"}')
        return super().on_configure(state)

    @_transition
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Start scanning: the publishers are enabled and the read timer starts."""
        result = super().on_activate(state)
        if result == TransitionCallbackReturn.SUCCESS:
            self._timer = self.create_timer(self.params['read_period'], self.tick)
            self.get_logger().info('active: scanning')
        return result

    @_transition
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop scanning and bring the antenna home, then disable the publishers."""
        self._stop_scanning()
        self.get_logger().info('inactive: not scanning')
        return super().on_deactivate(state)

    @_transition
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the reader and drop the topics."""
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState | None = None) -> TransitionCallbackReturn:
        """From any state: stop scanning, close the reader.

        Called without a state (the entry point's hook at exit), it takes the node through
        the shutdown transition itself.
        """
        if state is None:
            self.shutdown()
            return TransitionCallbackReturn.SUCCESS
        self._stop_retry()
        self._stop_scanning()
        self._release()
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition raised: release everything and go back to unconfigured."""
        self.get_logger().error(f'lifecycle error while leaving {state.label}: '
                                'closing the reader, back to unconfigured')
        self._stop_scanning()
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def shutdown(self) -> None:
        """Take the shutdown transition unless the node is finalized already."""
        if self.lifecycle_state in ('unconfigured', 'inactive', 'active'):
            self.trigger_shutdown()

    def _make_core(self) -> ReaderCore | CoreWorker:
        p = self.params
        reason = check_params(p.values)
        if reason:
            raise ParameterError(reason)
        model = sensor_model_from(p.values)
        backend, self._given_backend = self._given_backend, None
        backend = backend or self._make_backend(model)
        # A backend with a device (it can reconnect) must have opened it; the simulated
        # reader connects once it knows the robot's pose, which needs the topics.
        if getattr(backend, 'reconnect', None) is not None:
            health = backend.health()
            if not health.connected:
                backend.close()
                raise OSError(f'reader not connected: {health.last_error or "no answer"}')
        try:
            core = ReaderCore(model.plan, backend, p['pointing'], settings_from(p.values),
                              p['target_epc'])
        except Exception:
            backend.close()  # a configure that fails leaves no port open
            raise
        if getattr(backend, 'blocking_io', False):
            return CoreWorker(core, self._io_done.trigger)
        return core

    def _make_interfaces(self) -> None:
        p = self.params
        subs = self._subscriptions_made
        self.reads_pub = self.create_lifecycle_publisher(RfidRead, 'rfid/reads', READS_QOS)
        subs.append(self.create_subscription(Odometry, 'odom', self.on_odom, odom_qos()))
        if p['backend'] == 'sim':
            subs.append(self.create_subscription(PoseStamped, 'ground_truth/pose',
                                                 self.on_truth, 10))
        if p['pointing'] == 'pan':
            self.antenna_pub = self.create_lifecycle_publisher(Float64, 'rfid/antenna/command',
                                                               10)
            subs.append(self.create_subscription(Float64, 'rfid/antenna/state',
                                                 self.on_antenna, 10))
        elif p['pointing'] == 'base':
            reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self.cmd_pub = self.create_lifecycle_publisher(
                MotionCommand, 'cmd_motion', liveliness_qos(p['liveliness_lease']))
            subs.append(self.create_subscription(MotionCommand, 'cmd_motion', self.on_command,
                                                 reliable))
            self._result_sub = self.create_subscription(MotionResult, 'motion_result',
                                                        self.on_motion_result, reliable)
            subs.append(self._result_sub)

    def _stop_scanning(self) -> None:
        """End the read timer; the core ends the scan and homes the antenna (published while
        the publishers are still enabled)."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
            if self.core is not None:
                self._apply(self.core.stop(self._now()))

    def _release(self) -> None:
        """Drop the topics and close the reader (cleanup, shutdown, error)."""
        for sub in self._subscriptions_made:
            self.destroy_subscription(sub)
        self._subscriptions_made.clear()
        self._result_sub = None
        for name in ('reads_pub', 'antenna_pub', 'cmd_pub'):
            pub = getattr(self, name)
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
                setattr(self, name, None)
        if isinstance(self.core, CoreWorker):
            self.core.close()  # after the read in progress: the port closes under no read
        if self.core is not None:
            try:
                self.core.backend.close()
            except Exception as err:  # closing must not keep the node from its next state
                self.get_logger().warn(f'closing the reader failed: {err!r}')
            self.core = None

    def _make_backend(self, model) -> ReaderBackend:
        p = self.params
        if p['backend'] == 'sim':
            return SimBackend(model, p['tag_x'], p['tag_y'], p['tag_epc'],
                              self._antenna_pose, seed=p['seed'],
                              truth=sim_truth_from(model, p.values),
                              rssi_noise_db=p['sim.rssi_noise_db'])
        if p['backend'] == 'llrp':
            llrp = llrp_settings_from(p.values)
            ports = llrp.port_by_angle() if p['pointing'] == 'ports' else llrp.ports[0]
            return LlrpBackend(
                llrp.host, llrp.port, normalise_epc(p['target_epc']), llrp.power_offset_dbm,
                ports=ports, dwell=llrp.dwell, timeout=llrp.timeout,
                keepalive_interval=llrp.keepalive_interval, link_timeout=llrp.link_timeout,
                power_tolerance_db=llrp.power_tolerance_db,
                impinj_extensions=llrp.impinj_extensions)
        max_power = p['serial.max_power_dbm']
        try:
            return SerialBackend(
                p['serial.port'], baudrate=p['serial.baudrate'],
                target_epc=normalise_epc(p['target_epc']), attempts=p['serial.attempts'],
                intensity_to_dbm=p['serial.power_offset_dbm'], timeout=p['serial.timeout'],
                max_power_dbm=max_power if max_power > 0 else None,
                intensities_db=model.plan.intensities_db)
        except ValueError as err:
            raise ParameterError(f'serial: {err}') from None

    def _antenna_pose(self):
        return None if self.core is None else self.core.antenna_pose()

    def _hardware_id(self) -> str:
        """The simulated reader and its tag, or the serial port and the module's version
        string once it answered (asked at each report: a reconnect may change it)."""
        p = self.params
        if p['backend'] == 'sim':
            return (f'simulated reader (truth {p["sim.truth"]}, tag {p["tag_epc"]} at '
                    f'{p["tag_x"]:.2f}, {p["tag_y"]:.2f} m)')
        port = self.params['serial.port']
        if p['backend'] == 'llrp':
            port = f'{p["llrp.host"]}:{p["llrp.port"]}'
        if self.core is None:
            return port
        hardware = self.core.backend.health().hardware
        return f'{port} ({hardware})' if hardware else port

    def _check_change(self, values: Mapping[str, Any]) -> str | None:
        """The parameters' cross-check: the values' own problem, or one the node cannot
        apply in its state."""
        problem = check_params(values)
        if problem or getattr(self, 'core', None) is None:
            return problem  # at declaration, or unconfigured: configure reads them
        return configure_only_problem(self.params.values, values, self.lifecycle_state)

    def _on_params(self, values: Mapping[str, Any]) -> None:
        if self.core is None:
            return  # configure reads them
        self.core.configure(settings_from(values))
        if normalise_epc(values['target_epc']) != self.core.target:
            self._apply(self.core.set_target(values['target_epc'], self._now()))
            self.get_logger().info(f'target tag: {self.core.target or "any tag"}')

    def _now(self) -> float:
        return convert.clock_seconds(self.get_clock())

    def _status(self) -> tuple[bytes, str]:
        state = self.lifecycle_state
        if self.core is None:
            if self._configure_error:
                return ERROR, f'not configured: {self._configure_error}'
            return WARN, f'{state}: not scanning'
        level, message = self.core.status(self._now())
        if state != 'active':
            # The reader's own health still counts (a lost reader stays ERROR).
            return (ERROR if level == CORE_ERROR else WARN), f'{state}: not scanning; {message}'
        return _LEVELS.get(level, OK), message

    def _extra(self) -> dict[str, object]:
        out: dict[str, object] = {'lifecycle_state': self.lifecycle_state}
        if self.core is None:
            return out
        h = self.core.backend.health()
        out.update(connected=h.connected, hardware=h.hardware, target_epc=self.core.target)
        if isinstance(h, (SerialBackendHealth, LlrpHealth)):
            out.update(min_power_dbm=h.min_power_dbm, max_power_dbm=h.max_power_dbm,
                       power_dbm=h.power_dbm)
        if isinstance(h, LlrpHealth):
            out['antennas'] = h.antennas
        out.update(self.core.extra(self._now()))
        out.update({f'backend.{k}': v for k, v in h.counters.items()})
        if h.last_error:
            out['backend.last_error'] = h.last_error
        return out

    # --- subscription callbacks and the timer ---

    def on_truth(self, msg: PoseStamped) -> None:
        """The simulated robot's true pose."""
        self._apply(self._configured().on_truth(convert.pose2d(msg.pose)))

    def on_odom(self, msg: Odometry) -> None:
        """Odometry: still or not, and the yaw base pointing turns by."""
        t = msg.twist.twist
        self._apply(self._configured().on_odom(convert.yaw(msg.pose.pose.orientation),
                                               (t.linear.x, t.linear.y, t.angular.z)))

    def on_antenna(self, msg: Float64) -> None:
        """The pan unit's state."""
        self._apply(self._configured().on_antenna(msg.data))

    def on_command(self, msg: MotionCommand) -> None:
        """A command on cmd_motion (the reader's own ones included)."""
        self._apply(self._configured().on_command(command_from(msg), self._now()))

    def on_motion_result(self, msg: MotionResult) -> None:
        """The motion executor's report of a window (base pointing: the end of a turn)."""
        self._apply(self._configured().on_motion_result(turn_report_from(msg), self._now()))

    def tick(self) -> None:
        """One read period (active nodes only: inactive ones make no reads)."""
        core = self.core
        if core is not None and self._timer is not None:
            sub = self._result_sub
            if sub is not None:
                # Whether to wait for an executor's reports: the graph says whether one is.
                # An event: a worker's call returns the actions it had ready before it (a
                # read's publication whose notice is still on its way), so they are applied.
                self._apply(core.executor_reports(self.count_publishers(sub.topic_name) > 0))
            self._apply(core.tick(self._now()))

    def _on_io_done(self) -> None:
        """The worker's read (and the events queued behind it) ended: carry out the actions."""
        core = self.core
        if isinstance(core, CoreWorker):
            self._apply(core.take())

    # --- actions ---

    def _apply(self, actions: Iterable[Action]) -> None:
        for action in actions:
            if isinstance(action, PublishRead):
                self._publish(action)
            elif isinstance(action, PointAntenna):
                self._send(self.antenna_pub, Float64(data=action.angle))
            elif isinstance(action, TurnBase):
                self._turn(action)
            elif isinstance(action, Problem):
                self.health.problem(action.counter, action.message)
            elif isinstance(action, Count):
                self.health.count(action.counter, action.n)
            elif isinstance(action, Alarm):
                self.get_logger().error(action.message, throttle_duration_sec=ALARM_THROTTLE)

    def _turn(self, turn: TurnBase) -> None:
        cmd = MotionCommand()
        cmd.header.stamp = convert.stamp(turn.stamp)
        cmd.header.frame_id = resolve_frame(self.params['frame_id'], self.get_namespace())
        cmd.mode = MotionCommand.MOVE
        cmd.heading = turn.heading
        cmd.distance = 0.0
        cmd.duration = turn.duration
        cmd.scan_id = turn.scan_id
        cmd.reason = turn.reason
        self._send(self.cmd_pub, cmd)

    def _publish(self, action: PublishRead) -> None:
        slot, result = action.slot, action.result
        msg = RfidRead()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = resolve_frame(self.params['frame_id'], self.get_namespace())
        msg.scan_id = slot.scan_id
        msg.index = slot.index
        msg.count = slot.count
        msg.intensity_db = float(slot.intensity_db)
        msg.angle = float(slot.angle)
        ok = result.status == ReadStatus.OK
        msg.status = RfidRead.STATUS_OK if ok else RfidRead.STATUS_FAILED
        msg.found = bool(result.found) and ok
        msg.epc = result.epc if msg.found else ''
        msg.rssi = float(result.rssi) if msg.found else math.nan
        msg.error = result.error
        fill_reader_fields(msg, result, self._now(), time.time())
        self._send(self.reads_pub, msg)

    @staticmethod
    def _send(publisher, msg) -> None:
        # A callback of another executor thread may still run while the node is being
        # cleaned up (its publishers gone): its message is dropped, as an inactive one is.
        if publisher is not None:
            publisher.publish(msg)

    def destroy_node(self) -> None:
        # A node destroyed without the shutdown transition still releases its reader.
        try:
            self.shutdown()
        except Exception as err:  # never keep the node from being destroyed
            self.get_logger().warn(f'shutdown transition failed: {err!r}')
        self._stop_retry()
        self._release()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_reader_driver reader_node`."""
    return run_node(ReaderNode, 'reader_node', args)


if __name__ == '__main__':
    sys.exit(main())
