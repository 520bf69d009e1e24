"""A recorded run as plain data: poses, estimates, commands and plans read from a bag."""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path

from rfid_core.bag import bag_metadata, read_messages
from rfid_core.kinematics import yaw_from_quaternion

TRUTH_TOPIC = 'ground_truth/pose'
ODOM_TOPIC = 'odom'
ESTIMATE_TOPIC = 'rfid/estimate'
COMMAND_TOPIC = 'cmd_motion'
PLAN_TOPIC = 'rfid/plan'

# MotionCommand.mode and .outcome (rfid_interfaces), as the bag stores them; a test checks
# them against the message.
STOP = 0
MOVE = 1
OUTCOME_NONE = 0
OUTCOME_ARRIVED = 1
OUTCOME_NOT_FOUND = 2
OUTCOME_FAILED = 3
OUTCOME_HOLD = 4
OUTCOME_CANCELED = 5
OUTCOME_SHUTDOWN = 6
# Outcomes of a STOP after which the approach does not go on.
FINAL_OUTCOMES = (OUTCOME_ARRIVED, OUTCOME_NOT_FOUND, OUTCOME_FAILED, OUTCOME_CANCELED,
                  OUTCOME_SHUTDOWN)


def final_outcome(mode: int, outcome: int) -> str | None:
    """How a command ends a recorded approach: 'arrived', 'stopped' (not found, failed,
    cancelled, shut down), or None when the approach goes on (a MOVE, a HOLD)."""
    if mode != STOP or outcome not in FINAL_OUTCOMES:
        return None
    return 'arrived' if outcome == OUTCOME_ARRIVED else 'stopped'

@dataclass(frozen=True)
class PoseSample:
    """A pose at a time (s): (x, y, yaw) in the world (truth) or odom frame."""

    t: float
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class EstimateSample:
    """A TargetEstimate: range and bearing in the base frame at the scan, with stddevs."""

    t: float
    scan_id: int
    found: bool
    range: float
    bearing: float
    range_stddev: float
    bearing_stddev: float
    method: str
    scan_start: float = math.nan  # s: when its scan started


@dataclass(frozen=True)
class CommandSample:
    """A MotionCommand: MOVE (turn ``heading``, drive ``distance``) or STOP (``outcome``,
    and the ``reason`` in words)."""

    t: float
    mode: int
    outcome: int
    heading: float
    distance: float
    duration: float
    next_heading: float
    next_distance: float
    scan_id: int
    reason: str


@dataclass(frozen=True)
class PlanSample:
    """A planned path (rfid/plan): the poses (x, y, yaw) in the base frame at planning."""

    t: float
    poses: tuple[tuple[float, float, float], ...]


@dataclass
class RunData:
    """What a bag holds of an approach, in time order."""

    truth: list[PoseSample] = field(default_factory=list)
    odom: list[PoseSample] = field(default_factory=list)
    estimates: list[EstimateSample] = field(default_factory=list)
    commands: list[CommandSample] = field(default_factory=list)
    plans: list[PlanSample] = field(default_factory=list)
    target: tuple[float, float] | None = None
    eps: float = 0.30
    dropped: int = 0   # messages of the run's topics that were malformed or non-finite

    @property
    def moves(self) -> list[CommandSample]:
        """The MOVE commands: one per window."""
        return [c for c in self.commands if c.mode == MOVE]

    def truth_at(self, t: float) -> PoseSample | None:
        """The last true pose at or before ``t`` (the first one if none is earlier)."""
        best = None
        for p in self.truth:
            if p.t <= t + 1e-9 or best is None:
                best = p
            if p.t > t:
                break
        return best


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _pose(p, q) -> tuple[float, float, float] | None:
    if not _finite(p.x, p.y, q.x, q.y, q.z, q.w) or (q.x, q.y, q.z, q.w) == (0, 0, 0, 0):
        return None
    return (float(p.x), float(p.y), yaw_from_quaternion(q.x, q.y, q.z, q.w))


def _float(text: str | None) -> float | None:
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _stamp_or(msg, received: float) -> float:
    """The message's header stamp (s), as approach_monitor times a run, else the time it was
    received: a receive time lags the stamp by the delivery (about 0.1 s of sim time at a
    real-time factor of 20), so the two would not agree."""
    try:
        t = _seconds(msg.header.stamp)
    except AttributeError:
        return received
    return t if math.isfinite(t) and t > 0.0 else received


def read_run(path: str | Path, namespace: str = '') -> RunData:
    """The run recorded in the bag at ``path``: true and odom paths, estimates, commands,
    plans, and the tag position and stop radius when the bag's metadata has them
    (``target_x``, ``target_y``, ``eps``). Times are the messages' header stamps (s; receive
    times for a message without one); the robot's topics
    are looked up under ``namespace``. Malformed messages are counted in ``dropped``."""
    ns = '/' + namespace.strip('/') + '/' if namespace.strip('/') else '/'
    topics = {ns + t: t for t in (TRUTH_TOPIC, ODOM_TOPIC, ESTIMATE_TOPIC, COMMAND_TOPIC,
                                  PLAN_TOPIC)}
    data = RunData()
    meta = bag_metadata(path)
    tx, ty = _float(meta.get('target_x')), _float(meta.get('target_y'))
    if tx is not None and ty is not None:
        data.target = (tx, ty)
    eps = _float(meta.get('eps'))
    if eps is not None and eps > 0.0:
        data.eps = eps
    for m in read_messages(path, topics):
        kind, msg = topics[m.topic], m.msg
        t = _stamp_or(msg, m.stamp_ns * 1e-9)
        try:
            if kind == TRUTH_TOPIC and (pose := _pose(msg.pose.position,
                                                      msg.pose.orientation)):
                data.truth.append(PoseSample(t, *pose))
            elif kind == ODOM_TOPIC and (pose := _pose(msg.pose.pose.position,
                                                       msg.pose.pose.orientation)):
                data.odom.append(PoseSample(t, *pose))
            elif kind == ESTIMATE_TOPIC:
                data.estimates.append(EstimateSample(
                    t, int(msg.scan_id), bool(msg.found), float(msg.range), float(msg.bearing),
                    float(msg.range_stddev), float(msg.bearing_stddev), str(msg.method),
                    _seconds(msg.scan_start)))
            elif kind == COMMAND_TOPIC and msg.mode in (MOVE, STOP):
                data.commands.append(CommandSample(
                    t, int(msg.mode), int(getattr(msg, 'outcome', OUTCOME_NONE)),
                    float(msg.heading), float(msg.distance),
                    float(msg.duration), float(msg.next_heading), float(msg.next_distance),
                    int(msg.scan_id), str(msg.reason)))
            elif kind == PLAN_TOPIC:
                poses = tuple(_pose(p.pose.position, p.pose.orientation) for p in msg.poses)
                if poses and all(poses):
                    data.plans.append(PlanSample(t, poses))
                else:
                    data.dropped += 1
            else:
                data.dropped += 1
        except (AttributeError, TypeError, ValueError):
            data.dropped += 1
    return data

