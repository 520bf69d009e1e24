"""The approach (ROS-free): one goal at a time, the window gate, the decision, the watchdog.

:class:`ApproachCore` is the planner: it takes events (an estimate, a clock tick, a watched
node's diagnostics level, the estimate writer's liveliness, a goal, a cancel, a shutdown)
and returns actions (:class:`Command` MOVE or STOP with a typed :class:`Outcome`,
:class:`Feedback`, :class:`Result`, :class:`Problem` and :class:`Count` for the node's
health, :class:`Log` lines). The motion executor's report of each window
(:class:`WindowReport`, :meth:`ApproachCore.motion_result`) is validated against the windows
the core commanded, counted, and handed back as a :class:`WindowOutcome`. planner_node
converts messages into events and actions into messages; the headless evaluator
(``rfid_eval.evaluate``) drives the same object, so the two decide alike by construction.

One window at a time: after a MOVE the core plans only from a scan that started once the
window was over (the robot stood still for the whole scan); a STOP ends the wait at once. A
window is over when the motion executor reports it (its motion is done or aborted: the
report's stamp) or its duration has passed, whichever is first; with ``window_end``
'duration' only the latter (the paper's fixed windows).
Per estimate, :meth:`Approach.decide` says what to do: arrive, step, plan, clamp, or search.
A found tag is approached with the MPC (:mod:`rfid_mpc_planner.mpc`); inside the stop
circle but not yet sure of it, a short straight step toward the stand-off is taken; every
window is clamped so that it never drives through the near edge of the estimate. A tag that
is not seen starts the search of :mod:`rfid_mpc_planner.search`; finding it again resets the
search, and a search that gives up ends the approach with the outcome NOT_FOUND. The
:mod:`rfid_mpc_planner.watchdog` holds the approach while its inputs are unsound.

Times are seconds on one clock (the node's); None means the clock is not set yet (simulated
time before the first /clock): nothing is timed or planned from such an event.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
import enum
import math
import numbers
from typing import Any

import numpy as np

from rfid_core.geometry import body_ahead_of_antenna
from rfid_core.settings import setting, validate
from rfid_mpc_planner.config import about_centre, MAX_STOP_RADIUS, MpcConfig
from rfid_mpc_planner.mpc import Plan, plan
from rfid_mpc_planner.search import SearchConfig, SearchPolicy
from rfid_mpc_planner.watchdog import (
    ABORT,
    Action,
    RESUME,
    STATUS,
    STOP,
    Watchdog,
    WatchdogConfig,
)


class Outcome(enum.StrEnum):
    """Why a STOP was sent, as MotionCommand's OUTCOME_* constants name it (same names).

    The value is the word for people. HOLD is a STOP the approach waits out; ARRIVED,
    NOT_FOUND, FAILED, CANCELED and SHUTDOWN end it; a MOVE carries NONE.
    """

    NONE = ''
    ARRIVED = 'arrived'
    NOT_FOUND = 'tag not found'
    FAILED = 'failed'
    HOLD = 'hold'
    CANCELED = 'canceled'
    SHUTDOWN = 'shutdown'


class WindowStatus(enum.StrEnum):
    """What the motion executor did with a window (MotionResult's STATUS_* names)."""

    DONE = 'done'
    ABORTED = 'aborted'
    REFUSED = 'refused'


class WindowReason(enum.StrEnum):
    """Why a window was not done (MotionResult's REASON_* names)."""

    NONE = 'none'
    STOP = 'stop'
    REPLACED = 'replaced'
    DURATION = 'duration'
    ODOM_STALE = 'odom_stale'
    COMMANDER_LOST = 'commander_lost'
    SHUTDOWN = 'shutdown'
    INVALID = 'invalid'
    SAFETY_STOP = 'safety_stop'
    ODOM_JUMP = 'odom_jump'
    NOT_FOLLOWING = 'not_following'
    NO_BASE = 'no_base'


# The reasons a status may come with (the executor's contract): anything else is malformed.
_REASONS_OF = {
    WindowStatus.DONE: frozenset({WindowReason.NONE}),
    WindowStatus.ABORTED: frozenset(WindowReason) - {WindowReason.NONE, WindowReason.INVALID},
    WindowStatus.REFUSED: frozenset({WindowReason.INVALID}),
}
# How many commanded windows are remembered for their results (the executor reports each
# within its duration; older ones are long over).
WINDOW_MEMORY = 64


# The reasons of the two outcomes whose reason is the outcome itself.
ARRIVED = Outcome.ARRIVED
NOT_FOUND = Outcome.NOT_FOUND
CANCELLED = 'cancelled'

# GateSettings.window_end: the motion executor's report ends a window, or its duration only.
WINDOW_ENDS = ('motion', 'duration')

# Diagnostic status levels (diagnostic_msgs/DiagnosticStatus); a watched node at ERROR holds.
STATUS_ERROR = 2
# An estimate stamped further ahead of the planner's clock than this (s) is refused.
FUTURE_TOLERANCE = 1.0


@dataclass(frozen=True)
class ApproachSettings:
    """Arrival and safety settings; validated on construction (ValueError with the reason).

    Arrived once ``range + arrival_confidence * range_stddev < eps`` (in active mode
    ``active_arrival_confidence`` times the stddev with the reader's scale uncertainty, see
    :func:`effective_stddev`); a window is at most
    ``range - safety_sigma * range_stddev - min_distance`` long, and with ``use_range_lower``
    at most ``range_lower - min_distance`` too (the estimate's lower range bound, when it has
    one) unless that leaves less than ``min_step`` outside eps, where ``creep`` is the limit;
    inside eps a final step shorter than ``min_step`` counts as arrived. In active mode, with
    ``confirm_arrival`` and a level whose believed read range is inside eps, arrival needs the
    scan's evidence (:func:`confirmed`).
    """

    arrival_confidence: float = setting(
        0.5, 'Arrived once range + this many range stddevs is inside eps (0: range alone).',
        0.0, 10.0)
    safety_sigma: float = setting(
        1.0, 'Never drive further than range - safety_sigma * range_stddev - min_distance: '
        'the near edge of the estimate stays min_distance away (0: trust the estimate alone).',
        0.0, 10.0)
    min_step: float = setting(
        0.01, 'Inside eps, a final step shorter than this (m) counts as arrived.', 0.0, 1.0)
    # On by default: against a reader 20 % shorter than its model it cut collisions from 7
    # to 1 in 100 approaches, for 0.1 to 0.4 windows more on the other presets (docs/results.md).
    use_range_lower: bool = setting(
        True, "Also never drive further than the estimate's range_lower - min_distance "
        '(where that leaves room outside eps; else at most creep).')
    creep: float = setting(
        0.1, 'use_range_lower: the longest window (m) when the lower bound leaves no room.',
        0.0, 10.0)
    active_arrival_confidence: float = setting(
        0.5, 'active mode: arrived once range + this many range stddevs (with the scale term, '
        'see scale_stddev) is inside eps; replaces arrival_confidence in that mode.', 0.0, 10.0)
    scale_stddev: float = setting(
        0.0, "active mode: stddev of the ratio of the reader's real read ranges to the model's "
        'assumed when the estimate carries none (range_scale_stddev NaN); it widens the range '
        'stddev of arrival, clamp and probes by scale_stddev * max(range, innermost read '
        'range). 0: trust the model.', 0.0, 1.0)
    confirm_arrival: bool = setting(
        True, 'active mode, with a power level whose believed read range is inside eps: arrive '
        'only on evidence, the last scan having found the tag straight ahead at such a level '
        '(and the estimate inside eps); else a step toward the estimate and another look.')
    confirm_step: float = setting(
        0.05, 'confirm_arrival: the shortest step (m) toward an estimate inside eps that the '
        'scan did not confirm (within the safety clamp).', 0.0, 1.0)
    confirm_max_step: float = setting(
        0.07, 'active mode: the longest step (m) toward an estimate inside eps that is not an '
        "arrival: near the tag the belief's range rests on the innermost read range, which "
        'fading moves by about a quarter (2 dB) from read to read. 0: no limit.', 0.0, 1.0)
    confirm_tries: int = setting(
        4, 'confirm_arrival: after this many unconfirmed looks in a row inside eps, the belief '
        'alone decides the arrival.', 1, 100)
    # 0.5 is 6 dB of forward link at the free-space exponent (20 dB per decade): two stddevs
    # of 2 dB fading per read and 2 dB for a weak tag or a power step; the physical readers'
    # 1st percentile of their low levels' read ranges is 0.78 of the model in a careful site,
    # 0.5 in a typical room (docs/guard.md).
    guard_factor: float = setting(
        0.5, 'active mode, with a scan code: a tag the last scan did not hear at a power level '
        "(at any scan angle) is taken to be at least this fraction of that level's read range "
        '(guard_edges) away, whatever the belief says, and no window drives further than that '
        'bound less guard_clearance. 0: no guard.', 0.0, 1.0)
    guard_confirmations: int = setting(
        2, 'active mode: where the guard allows no step and the scan confirms the arrival '
        '(found straight ahead at a level inside eps), this many such looks in a row arrive, '
        'whatever the belief says.', 1, 100)
    guard_clearance: float = setting(
        0.05, 'The guard keeps the robot this far (m) from the nearest point the reads allow '
        'the tag to be at (the collision distance).', 0.0, 1.0)
    # Off by default: with the antenna at the centre and the default plan's lowest levels, a
    # body's clearance leaves no step within about 0.5 m of the tag (docs/guard.md, "A body").
    guard_body: bool = setting(
        False, "active mode: the guard keeps the footprint's edge, not the base's centre, "
        'guard_clearance from where the reads allow the tag to be. Safer near the tag for a '
        'robot with a body, which then often stops short of it (docs/guard.md).')
    # A fade fixed by the tag's position (half the scatter in the physical readers) can hide
    # the tag at every angle of one scan; a look just before, a few centimetres away, that
    # heard it at a lower level is the evidence that this one is faded.
    guard_memory: int = setting(
        3, 'active mode: the guard remembers this many looks; where one of them heard the tag '
        'at a lower level than the last scan, the tag is taken to be no further than that '
        "look's bound less the path driven since (the reads disagree). 0: no memory.", 0, 20)
    guard_slow_step: float = setting(
        0.05, 'active mode: while the reads disagree with each other (guard_memory) or with '
        'the belief (its range beyond where the lowest level heard reaches, that read range '
        'over guard_factor), a window drives at most half what the guard allows, or this '
        '(m) if that is longer. 0: no slow-down.', 0.0, 1.0)
    # 0.65: the careful site's shortest reads near the tag with a clean code were 0.7 of the
    # model's range (0.8 drove into one tag in 100 there; docs/guard.md).
    guard_agree_factor: float = setting(
        0.65, 'active mode: where the belief sits between the read ranges of the lowest level '
        'heard and the one below, every angle of the scan heard the tag from one level up '
        '(no fade or miss to be seen) and no remembered look disagrees, the guard takes this '
        "fraction of the level below's read range instead of guard_factor (at most 1; no "
        'larger than guard_factor: off).', 0.0, 1.0)
    # Two: a fade fixed by the tag's position is shared by the looks from one spot, but the
    # parts per angle and per read are not, so a deep fade at every level and angle twice
    # in a row is far rarer than once (clutter: one silent look allowed 38 collisions in 400
    # front-edge approaches, two 31, as without the rule; docs/guard.md).
    guard_silent_looks: int = setting(
        2, 'active mode: looks in a row from one position that heard the tag at no level, '
        "after which a window may drive the reads' bound (the top level's, less what a "
        "remembered look allows) however vague the belief; 0: never.", 0, 100)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class GateSettings:
    """Which estimates and statuses the approach listens to."""

    max_estimate_age: float = setting(
        5.0, 'Estimates older than this are ignored (s).', 0.01, 600.0)
    fault_statuses: tuple[str, ...] = setting(
        ('rfid_localizer: localizer', 'rfid_reader: reader'),
        '/diagnostics status names whose ERROR level stops and holds the approach; empty: '
        'watch none.', may_be_empty=True)
    # 'motion': the executor reports each window within 2 to 5 s of motion; waiting out the
    # rest of a 10 s window was most of an approach's time (issue 24).
    window_end: str = setting(
        'motion', "When a window is over for the gate: 'motion', once the motion executor "
        "reports it (done, aborted or refused) or its duration ends, whichever is first; "
        "'duration', at the end of its duration only (the paper's fixed windows).",
        choices=WINDOW_ENDS)

    def __post_init__(self) -> None:
        if isinstance(self.fault_statuses, list):
            object.__setattr__(self, 'fault_statuses', tuple(self.fault_statuses))
        validate(self)


@dataclass(frozen=True)
class PlannerSettings:
    """Everything the approach core is set with (each part validated on its own)."""

    mpc: MpcConfig = MpcConfig()
    approach: ApproachSettings = ApproachSettings()
    search: SearchConfig = SearchConfig()
    watchdog: WatchdogConfig = WatchdogConfig()
    gate: GateSettings = GateSettings()

    def __post_init__(self) -> None:
        reason = cross_check(self)
        if reason:
            raise ValueError(reason)


def cross_check(s: PlannerSettings) -> str | None:
    """Why the parts do not fit together, or None."""
    if s.watchdog.estimate_timeout <= s.mpc.window:
        return (f'estimate_timeout ({s.watchdog.estimate_timeout}) must be longer than the '
                f'window ({s.mpc.window}): no estimate arrives while the robot moves')
    return None


@dataclass(frozen=True)
class PlannerEstimate:
    """The part of a target estimate the planner needs (range in m, bearing in rad).

    ``range_lower``: the tag is at least this far with high probability (NaN: not known).
    ``range_scale``: the ratio of the reader's real read ranges to the model's that the
    localizer has learnt, ``range_scale_stddev`` its stddev (NaN: not learnt; see
    :func:`known_scale`).
    """

    found: bool
    range: float = math.nan
    bearing: float = math.nan
    range_stddev: float = 0.0
    bearing_stddev: float = 0.0
    range_lower: float = math.nan
    range_scale: float = math.nan
    range_scale_stddev: float = math.nan
    # The scan's code (flat, C order: level-major over the scan angles); () when not known.
    code: tuple[bool, ...] = ()

    @classmethod
    def of(cls, source: Any) -> PlannerEstimate:
        """From anything with these attributes (a TargetEstimate, the localizer's estimate);
        a not-found estimate carries no numbers, a source without the scale leaves it NaN."""
        if not bool(source.found):
            return cls(False)
        return cls(True, float(source.range), float(source.bearing),
                   float(source.range_stddev), float(source.bearing_stddev),
                   float(source.range_lower),
                   float(getattr(source, 'range_scale', math.nan)),
                   float(getattr(source, 'range_scale_stddev', math.nan)),
                   _code(getattr(source, 'code', ())))


def _code(value: Any) -> tuple[bool, ...]:
    """A code as a tuple of bools; () when it is not a sequence of bools (or 0/1)."""
    try:
        bits = tuple(value)
    except TypeError:
        return ()
    if not all(isinstance(b, (bool, int, np.bool_, np.integer)) and b in (0, 1) for b in bits):
        return ()
    return tuple(bool(b) for b in bits)


# A learnt range scale outside these bounds is not believed (a message's unset 0.0, garbage).
SCALE_LIMITS = (0.1, 10.0)


def _real(value: Any) -> float:
    """``value`` as a float, NaN when it is not a real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return math.nan
    return float(value)


def known_scale(estimate: PlannerEstimate) -> tuple[float, float]:
    """(range scale, its stddev) as the planner uses them: a scale outside
    :data:`SCALE_LIMITS` (a message's unset 0.0, NaN, garbage) is 1 with an unknown (NaN)
    stddev; a stddev that is not a finite non-negative number is unknown."""
    scale, stddev = _real(estimate.range_scale), _real(estimate.range_scale_stddev)
    if not SCALE_LIMITS[0] <= scale <= SCALE_LIMITS[1]:
        return 1.0, math.nan
    if not (math.isfinite(stddev) and stddev >= 0.0):
        stddev = math.nan
    return scale, stddev


def believed_edges(config: MpcConfig, scale: float) -> MpcConfig:
    """``config`` with its probe edges times ``scale`` (the believed read ranges); the
    nominal ones where the scaled edges would leave their range."""
    if scale == 1.0:
        return config
    try:
        return replace(config, probe_edges=tuple(e * scale for e in config.probe_edges))
    except ValueError:
        return config


def effective_stddev(estimate: PlannerEstimate, config: MpcConfig,
                     settings: ApproachSettings) -> float:
    """The range stddev with the reader's scale uncertainty (active mode; m).

    A read range wrong by a factor s puts the estimate wrong by about (s - 1) times the
    range where the belief was last pinned by a read range, which inside the innermost one is
    that edge: ``hypot(range_stddev, scale_stddev * max(range, innermost edge))``, the scale
    stddev the estimate's when known, else ``settings.scale_stddev``. The other modes, or a
    zero scale stddev, keep the estimate's own stddev exactly.
    """
    sr = estimate.range_stddev
    if config.mode != 'active':
        return sr
    _, stddev = known_scale(estimate)
    sigma = stddev if math.isfinite(stddev) else settings.scale_stddev
    if sigma == 0.0:
        return sr
    return math.hypot(sr, sigma * max(estimate.range, config.probe_edges[0]))


def level_ahead(estimate: PlannerEstimate, config: MpcConfig) -> int | None:
    """The lowest power level (index) at which the estimate's scan found the tag straight
    ahead (the scan angle nearest 0 rad), -1 if at none; None when the estimate carries no
    code of the plan's shape (then no evidence can be read from it)."""
    code = estimate.code
    n_levels, angles = len(config.probe_edges), config.scan_angles
    if not isinstance(code, tuple) or len(code) != n_levels * len(angles):
        return None
    ahead = min(range(len(angles)), key=lambda j: abs(angles[j]))
    for i in range(n_levels):
        if code[i * len(angles) + ahead] is True:
            return i
    return -1


def antenna_offset(config: MpcConfig) -> float:
    """The antenna's distance from the base's centre (m): a tag ``d`` from the antenna is
    at most ``d`` plus this from the centre."""
    return math.hypot(config.antenna_x, config.antenna_y)


def confirms(config: MpcConfig) -> bool:
    """The plan has a level whose (believed) read range, from the antenna, is inside eps of
    the base's centre: a scan can confirm."""
    return config.probe_edges[0] + antenna_offset(config) < config.eps


def confirmed(estimate: PlannerEstimate, config: MpcConfig) -> bool | None:
    """What the scan says of arrival (``config`` with the believed read ranges): True when it
    found the tag straight ahead at a level whose read range is inside eps, False when it did
    not, None when it cannot tell (no such level, or no code).

    Only straight ahead: with beams as wide as the angle step (the default's 45 deg) a tag
    straight ahead is on the edge of the side beams too, so "not at the side angles" tells
    nothing there."""
    if not confirms(config):
        return None
    level = level_ahead(estimate, config)
    if level is None:
        return None
    return level >= 0 and config.probe_edges[level] + antenna_offset(config) < config.eps


def lowest_heard(estimate: PlannerEstimate, config: MpcConfig) -> int | None:
    """The lowest power level (index) at which the estimate's scan heard the tag at any scan
    angle, -1 at none; None when the estimate carries no code of the plan's shape.

    A read counts only with a read at one of the next two levels at its angle (or at the top
    level): a tag heard at a power is heard at more, so a lone read is a reflection (the
    localizer allows 1 % of reads to be false: about one scan of 24 reads in five has one),
    and two misses in a row above it (5 % each) are rare."""
    code = estimate.code
    n, n_levels = len(config.scan_angles), len(config.probe_edges)
    if not isinstance(code, tuple) or len(code) != n_levels * n:
        return None
    for i in range(n_levels):
        for j in range(n):
            if code[i * n + j] and (i == n_levels - 1 or any(
                    code[k * n + j] for k in range(i + 1, min(i + 3, n_levels)))):
                return i
    return -1


def reads_lower(level: int | None, bearing: float, config: MpcConfig,
                settings: ApproachSettings, factor: float | None = None) -> float:
    """How far (m) the reads put the tag at least, whatever the belief says.

    ``level`` is the lowest power level that heard the tag at any scan angle (-1: none;
    :func:`lowest_heard`). Not heard at a level, the tag is beyond ``guard_factor`` times that
    level's read range as the model states it (``config.probe_edges``, not scaled by what the
    localizer learnt, which is the belief): so beyond the level below ``level``, and nowhere
    (0) when the lowest level heard it; heard at no level, beyond the top level's. That holds
    only where the scan looked: toward a ``bearing`` outside the scan angles it is 0 (turn,
    then look). inf when there is no guard (``guard_factor`` 0, or no code). ``factor``
    replaces ``guard_factor`` (:attr:`ApproachSettings.guard_agree_factor`).
    """
    if level is None or settings.guard_factor == 0.0:
        return math.inf
    if abs(bearing) > max(abs(a) for a in config.scan_angles) + 1e-9:
        return 0.0
    if level == 0:
        return 0.0
    f = settings.guard_factor if factor is None else factor
    return f * guard_edges(config)[level - 1 if level > 0 else -1]


def blind_bound(config: MpcConfig, settings: ApproachSettings) -> float:
    """How far (m) a tag that the scan heard at no level is at least, straight ahead:
    :func:`reads_lower` of no level (inf without a guard)."""
    return reads_lower(-1, 0.0, config, settings)


def reads_upper(level: int | None, config: MpcConfig, settings: ApproachSettings) -> float:
    """How far (m) the reads put the tag at most: heard at ``level``, within that level's
    read range (:func:`guard_edges`) over ``guard_factor`` (the same fade margin as
    :func:`reads_lower`, upward); inf when heard at no level, without a code or a guard."""
    if level is None or level < 0 or settings.guard_factor == 0.0:
        return math.inf
    return guard_edges(config)[level] / settings.guard_factor


def clean_code(estimate: PlannerEstimate, config: MpcConfig) -> bool:
    """Every scan angle that heard the tag heard it from one level up to the top and at none
    below it (a hard-edged read range, nothing missed), and one did; False for a code with a
    gap or a lone read, a code heard nowhere or no code of the plan's shape (an angle that
    heard nothing is one whose beam missed the tag)."""
    code = estimate.code
    n, n_levels = len(config.scan_angles), len(config.probe_edges)
    if not isinstance(code, tuple) or len(code) != n_levels * n:
        return False
    heard = False
    for j in range(n):
        column = [code[i * n + j] for i in range(n_levels)]
        if any(column[i] and not column[i + 1] for i in range(n_levels - 1)):
            return False
        heard = heard or column[-1]
    return heard


def guard_edges(config: MpcConfig) -> tuple[float, ...]:
    """The read ranges the guard takes as the reader's (m, one per level): the probe edges,
    none growing from the level below by more than the lowest two levels' ratio.

    The default plan's lower levels follow the link budget (20 dB per decade, 3 dB apart),
    its top three the paper's table (2, 3, 4 m), which a module whose range follows its power
    does not reach (1.4, 2.0, 2.8 m): a range grows with power at most as free space lets it.
    """
    edges = config.probe_edges
    if len(edges) < 2:
        return edges
    ratio = edges[1] / edges[0]
    out = [edges[0]]
    for e in edges[1:]:
        out.append(min(e, out[-1] * ratio))
    return tuple(out)


def clearance(config: MpcConfig, settings: ApproachSettings) -> float:
    """The guard's clearance (m), taken off the distance the reads put the tag at from the
    antenna: ``guard_clearance``, and with ``guard_body`` how much nearer the footprint can be
    than the antenna to a tag within the scan's angles
    (:func:`rfid_core.geometry.body_ahead_of_antenna`: the radius for an antenna at the
    centre, 0.29 of it for one on the front edge of a 45 deg scan). The reads' bound holds
    only where the scan looked (:func:`reads_lower`): the same cone."""
    if not settings.guard_body:
        return settings.guard_clearance
    cone = max((abs(a) for a in config.scan_angles), default=0.0)
    return settings.guard_clearance + body_ahead_of_antenna(
        config.footprint_radius, config.antenna_x, config.antenna_y, config.antenna_yaw, cone)


# The path the base drives may exceed the commanded one by its distance error (the
# evaluator's 5 % stddev per window): the remembered bounds shrink by the commanded path
# plus this fraction of it.
TRAVEL_MARGIN = 0.1


@dataclass(frozen=True)
class Look:
    """One scan as the guard remembers it: the lowest level heard (-1: none), the distance
    (m) the reads put the tag at least from where the scan was taken (:func:`reads_lower`)
    and the path (m) commanded since."""

    level: int
    lower: float
    travel: float = 0.0


@dataclass(frozen=True)
class Decision:
    """What to command: a MOVE of ``plan``'s first window, or a STOP with ``reason``.

    A STOP ends the approach with ``outcome`` (ARRIVED, NOT_FOUND or FAILED). ``detail``
    says more than the reason (e.g. which search budget ran out); ``clamped`` marks a window
    shortened by the safety clamp, ``search`` a search step, ``blocked`` a turn in place where
    the reads allow no step (the guard's bound, less its clearance).
    """

    stop: bool
    reason: str = ''
    plan: Plan | None = None
    outcome: Outcome = Outcome.NONE
    detail: str = ''
    clamped: bool = False
    search: bool = False
    blocked: bool = False

    @property
    def done(self) -> bool:
        """The approach is over."""
        return self.stop

    @property
    def success(self) -> bool:
        """The approach arrived."""
        return self.outcome is Outcome.ARRIVED


def failed(reason: str) -> Decision:
    """A STOP that ends the approach as FAILED, for a planning failure."""
    return Decision(stop=True, reason=f'planning failed: {reason}', outcome=Outcome.FAILED)


ARRIVAL = Decision(stop=True, reason=ARRIVED, outcome=Outcome.ARRIVED)


def check_estimate(estimate: PlannerEstimate) -> str | None:
    """Why the estimate cannot be used, or None. A not-found estimate carries no numbers."""
    if not isinstance(estimate.found, bool):
        return 'found is not a bool'
    if not estimate.found:
        return None
    numbers_ = (estimate.range, estimate.bearing, estimate.range_stddev,
                estimate.bearing_stddev)
    if not all(isinstance(v, numbers.Real) and math.isfinite(v) for v in numbers_):
        return 'non-finite estimate'
    if estimate.range < 0.0 or estimate.range_stddev < 0.0 or estimate.bearing_stddev < 0.0:
        return 'negative range or stddev'
    if abs(estimate.bearing) > math.pi + 1e-6:
        return 'bearing outside [-pi, pi]'
    lower = estimate.range_lower
    if not isinstance(lower, numbers.Real) or math.isinf(lower):
        return 'non-finite range_lower'
    if lower < 0.0 or lower > estimate.range + 1e-9:
        return f'range_lower {lower} outside [0, range]'
    return None


def check_stop_radius(stop_radius: float, config: MpcConfig) -> str | None:
    """Why a goal's stop radius is refused, or None; 0 means the planner's eps (a negative
    radius is refused: it is no radius, and no default either)."""
    if isinstance(stop_radius, bool) or not isinstance(stop_radius, numbers.Real):
        return f'stop_radius must be a number, got {stop_radius!r}'
    if not math.isfinite(stop_radius):
        return f'stop_radius must be finite, got {stop_radius}'
    if stop_radius < 0.0:
        return f"stop_radius must be 0 (the planner's eps) or positive, got {stop_radius}"
    top = MAX_STOP_RADIUS - config.footprint_radius
    if stop_radius > 0.0 and not config.standoff < stop_radius <= top:
        return (f'stop_radius must be in (standoff={config.standoff}, {top:g}] m, got '
                f'{stop_radius}')
    return None


def safe_command(heading: float, distance: float) -> str | None:
    """Why a (heading, distance) window must not be sent to the base, or None."""
    if not (math.isfinite(heading) and math.isfinite(distance)):
        return f'non-finite command ({heading}, {distance})'
    if distance < 0.0:
        return f'negative distance {distance}'
    if abs(heading) > math.pi:
        return f'heading {heading} outside [-pi, pi]'
    return None


def _clip_heading(h: float) -> float:
    return max(-math.pi, min(math.pi, h)) if math.isfinite(h) else h


class Approach:
    """Per-estimate decisions of one approach; keeps the search state between estimates."""

    def __init__(self, search: SearchPolicy | None = None) -> None:
        self.search = search if search is not None else SearchPolicy()
        # Looks in a row inside eps that the scan did not confirm (confirm_arrival).
        self.unconfirmed = 0
        # The guard's last looks, oldest first (guard_memory).
        self.looks: list[Look] = []
        self._look: Look | None = None
        # The longest step the guard allowed at the last estimate (m; inf: no guard).
        self._guard_step = math.inf
        # A scan of this approach had a gap or a lone read (clean_code).
        self.faded = False
        self._forget_position()

    def _forget_position(self) -> None:
        # Looks in a row at this position that the guard let no step follow while the scan
        # confirmed the arrival.
        self.blocked = 0
        # Looks in a row at this position that heard the tag at no level.
        self.silent = 0

    def reset(self) -> None:
        """A new approach: forget any search, any unconfirmed looks, the guard's memory."""
        self.search.reset()
        self.unconfirmed = 0
        self.looks = []
        self.faded = False
        self._forget_position()

    def decide(self, estimate: PlannerEstimate, config: MpcConfig, settings: ApproachSettings,
               eps: float | None = None) -> Decision:
        """The command for ``estimate`` (already checked by :func:`check_estimate`).

        ``eps`` overrides the configuration's stop radius for this approach.
        """
        self._look = None
        self._guard_step = math.inf
        d = self._decide(estimate, config, settings, eps)
        if (not d.stop and d.plan is not None and d.plan.distances[0] == 0.0
                and self._guard_step < settings.min_step):
            d = replace(d, blocked=True)
        if d.stop or d.plan is None or d.plan.distances[0] > 0.0:
            # The robot leaves this position: the looks that confirmed here no longer count.
            self._forget_position()
        step = d.plan.distances[0] if not d.stop and d.plan is not None else 0.0
        if self._look is not None:
            self.looks.append(self._look)
        self.looks = [replace(k, travel=k.travel + step)
                      for k in self.looks[-settings.guard_memory:]] \
            if settings.guard_memory > 0 else []
        return d

    def _guard(self, estimate: PlannerEstimate, cfg: MpcConfig,
               settings: ApproachSettings, clear: float) -> tuple[float, bool]:
        """(the longest window the reads allow, m, inf: no guard; whether to slow down).

        :func:`reads_lower` of the scan's lowest level (:func:`lowest_heard`), at most each
        remembered look's bound less the path driven since where that look heard the tag at a
        lower level (the reads disagree: one of them is faded, and the nearer is the safe
        one to believe), less ``clear`` (:func:`clearance`).
        Where the reads agree with each other and with the belief (:func:`clean_code`, the
        belief's range between the read range of the level below the one heard,
        :func:`guard_edges`, and the model's range of the level heard) the bound takes
        ``guard_agree_factor``. Slow down where the reads disagree, or the belief puts the tag
        beyond :func:`reads_upper`.
        """
        level = lowest_heard(estimate, cfg)
        if level is None or settings.guard_factor == 0.0:
            return math.inf, False
        self._look = Look(level, reads_lower(level, 0.0, cfg, settings))
        rank = len(cfg.probe_edges) if level < 0 else level
        remembered = math.inf
        for look in self.looks:
            if look.level >= 0 and look.level < rank:
                margin = (1.0 + TRAVEL_MARGIN) * look.travel
                remembered = min(remembered, max(0.0, look.lower - margin))
        disagree = math.isfinite(remembered)
        edges = guard_edges(cfg)
        r = estimate.range
        clean = clean_code(estimate, cfg)
        # A fade or a miss seen once in this approach says the room fades: no more relief.
        self.faded = self.faded or not clean
        factor = None
        if (not disagree and not self.faded and 0 < level < len(edges)
                and settings.guard_agree_factor > settings.guard_factor
                and edges[level] == cfg.probe_edges[level] and self.looks
                and edges[level - 1] <= r <= edges[level]):
            # Two clean looks in a row (the last one not receded), the belief in the band of
            # read ranges the reads put the tag in, where the model's ranges follow the link
            # budget (guard_edges: not the table's top levels).
            factor = settings.guard_agree_factor
        lower = min(reads_lower(level, estimate.bearing, cfg, settings, factor), remembered)
        slow = disagree or r > reads_upper(level, cfg, settings)
        return max(0.0, lower - clear), slow

    def _decide(self, estimate: PlannerEstimate, config: MpcConfig,
                settings: ApproachSettings, eps: float | None) -> Decision:
        reason = check_estimate(estimate)
        if reason:
            return failed(reason)
        # The estimate is of the base's centre; eps, the stand-off and min_distance are
        # from the footprint's edge (about_centre leaves the config no footprint: the
        # guard's clearance is taken first).
        clear = clearance(config, settings)
        cfg = about_centre(config, eps)
        if not estimate.found:
            return self._search(cfg, settings, clear)
        self.search.reset()
        active = cfg.mode == 'active'
        # The reads' bound rests on the model's read ranges, not on what the belief learnt.
        guard, disagree = (self._guard(estimate, cfg, settings, clear) if active
                           else (math.inf, False))
        self._guard_step = guard
        if disagree and settings.guard_slow_step > 0.0:
            # Slow down: half the window the reads allow (at least guard_slow_step), then
            # another look.
            guard = min(guard, max(settings.guard_slow_step, 0.5 * guard))
        model = cfg
        if guard < settings.min_step and settings.confirm_arrival and confirmed(estimate, cfg):
            # Heard straight ahead at a level inside eps, too near for any step: after
            # guard_confirmations such looks in a row the reader's word is the arrival,
            # whatever range the belief holds (one look is not: fading carries it beyond eps).
            self.blocked += 1
            if self.blocked >= settings.guard_confirmations:
                return ARRIVAL
        else:
            self.blocked = 0
        if active:
            # Probes put the believed read ranges on the tag, not the nominal ones.
            cfg = believed_edges(cfg, known_scale(estimate)[0])
        r = estimate.range
        sr = effective_stddev(estimate, cfg, settings)
        k = settings.active_arrival_confidence if active else settings.arrival_confidence
        confident = r + k * sr < cfg.eps
        near = r - settings.safety_sigma * sr
        safe = max(0.0, near - cfg.min_distance)
        if settings.use_range_lower and not math.isnan(estimate.range_lower):
            bounded = max(0.0, min(near, estimate.range_lower) - cfg.min_distance)
            # Where the bound leaves no room outside eps (no read range tells the last metre
            # apart) it would stall the approach; the stddev margin alone then holds.
            safe = bounded if bounded >= settings.min_step or r < cfg.eps else min(
                safe, settings.creep)
        # No window drives into where the reads allow the tag to be (see reads_lower).
        safe = min(safe, guard)
        self.silent = self.silent + 1 if self._look is not None and self._look.level < 0 else 0
        if (settings.guard_silent_looks and self.silent >= settings.guard_silent_looks
                and math.isfinite(guard)):
            # Heard at no level, guard_silent_looks times here: the reads put the tag beyond
            # the top level's reach (less what a remembered look allows), whatever the
            # belief's spread. A vague belief's near edge is at the robot, and waiting on it
            # would stall the approach for good (it learns nothing from scans that hear
            # nothing where it stands).
            safe = max(safe, guard)

        # Inside eps but not sure of it yet: step straight at the estimate, toward the
        # stand-off, by the first-window share in paper mode and all the way in the others
        # (the MPC's cost is flat inside eps).
        share = cfg.alpha if cfg.mode == 'paper' else 1.0
        reach = share * max(0.0, r - cfg.standoff)  # the step before the safety clamp
        final_step = min(safe, reach) if r < cfg.eps else math.inf
        # The reader's word is on the model's read ranges: a scale the belief learnt wrong
        # must not make a level that reaches beyond eps count as one inside it.
        evidence = (confirmed(estimate, model)
                    if active and settings.confirm_arrival else None)
        # With the guard on, the belief alone never arrives: the reads must put the tag
        # within the lowest level's read range (heard there at some angle).
        # A body that keeps the antenna beyond the lowest level's read range from a tag
        # straight ahead at the stand-off can never meet that rule: there the belief decides,
        # as with no guard.
        near_heard = (self._look is None or self._look.level == 0
                      or model.probe_edges[0] < math.hypot(model.standoff - model.antenna_x,
                                                           model.antenna_y))
        if evidence is not None and self.unconfirmed < settings.confirm_tries:
            # Arrival on what the reader says: found straight ahead at a level inside eps.
            if evidence and r < cfg.eps:
                return ARRIVAL
            confident = False
            if r < cfg.eps:
                # Inside eps by the belief only: step toward it (at least confirm_step, within
                # the clamp) and look again.
                self.unconfirmed += 1
                final_step = min(safe, max(final_step, settings.confirm_step))
                if final_step < settings.min_step:
                    final_step = 0.0  # turn to face the estimate, then look
            else:
                self.unconfirmed = 0
        elif near_heard and (confident or final_step < settings.min_step and (
                not active or reach < settings.min_step)):
            # (active mode: a step the safety clamp cut short is not an arrival; the robot
            # turns to the estimate and looks again)
            return ARRIVAL
        if active and math.isfinite(final_step) and settings.confirm_max_step > 0.0:
            # Inside eps with no scan to confirm the arrival (none, or no level whose believed
            # read range is inside eps): short steps, each followed by a look.
            final_step = min(final_step, settings.confirm_max_step)
        try:
            if math.isfinite(final_step):
                p = Plan((estimate.bearing, 0.0), (final_step, 0.0), 0.0,
                         ((r - final_step, 0.0), (r - final_step, 0.0)), False)
            else:
                p = plan(r, estimate.bearing, cfg, sr, estimate.bearing_stddev)
        except ValueError as err:
            return failed(str(err))
        checked = self._checked(p)
        if checked.stop or checked.plan.distances[0] <= safe:
            return checked
        # A vague estimate: go no further than its near edge allows, then look again.
        p = checked.plan
        p = Plan(p.headings, (safe,) + p.distances[1:], p.cost, p.predicted, False)
        return Decision(stop=False, plan=p, clamped=True)

    def _search(self, cfg: MpcConfig, settings: ApproachSettings, clear: float) -> Decision:
        # Heard at no level, the tag is beyond the guard's share of the top level's range:
        # a search leg drives no further than that, less the clearance (the look back and
        # the scan before it looked both ways).
        longest = math.inf
        if cfg.mode == 'active' and settings.guard_factor > 0.0 and cfg.probe_edges:
            longest = max(0.0, blind_bound(cfg, settings) - clear)
        step = self.search.next(False, longest)
        if step.done:
            return Decision(stop=True, reason=NOT_FOUND, outcome=Outcome.NOT_FOUND,
                            detail=step.reason)
        p = Plan((step.heading, 0.0), (step.distance, 0.0), 0.0, (), False)
        return self._checked(p, search=True, detail=step.reason)

    @staticmethod
    def _checked(p: Plan, search: bool = False, detail: str = '') -> Decision:
        headings = tuple(_clip_heading(float(h)) for h in p.headings)
        distances = tuple(float(d) for d in p.distances)
        for h, d in zip(headings, distances, strict=True):
            reason = safe_command(h, d)
            if reason:
                return failed(f'unsafe plan, {reason}')
        if not math.isfinite(p.cost):
            return failed(f'unsafe plan, cost {p.cost}')
        out = Plan(headings, distances, float(p.cost), p.predicted, False)
        return Decision(stop=False, plan=out, search=search, detail=detail)


def plan_poses(p: Plan) -> list[tuple[float, float, float]]:
    """Base poses ``(x, y, yaw)`` of a plan: at the start and after each window (base frame)."""
    x = y = yaw = 0.0
    poses = [(x, y, yaw)]
    for h, d in zip(p.headings, p.distances, strict=True):
        yaw += h
        x += d * math.cos(yaw)
        y += d * math.sin(yaw)
        poses.append((x, y, math.atan2(math.sin(yaw), math.cos(yaw))))
    return poses


# --- the approach core: events in, actions out ---------------------------------------------

@dataclass(frozen=True)
class Command:
    """A command for the base: MOVE (``move``) one window, or STOP with ``outcome``.

    ``reason`` says in words why a STOP was sent; ``duration`` is always the planner's own
    window, so a MOVE never outlasts it.
    """

    move: bool
    outcome: Outcome = Outcome.NONE
    reason: str = ''
    heading: float = 0.0
    distance: float = 0.0
    duration: float = 0.0
    next_heading: float = 0.0
    next_distance: float = 0.0
    cost: float = 0.0
    scan_id: int = 0
    plan: Plan | None = None


@dataclass(frozen=True)
class Feedback:
    """A window was commanded: its number, the command and the estimate (``token``)."""

    window: int
    command: Command
    token: Any = None


@dataclass(frozen=True)
class Result:
    """The approach is over: how, why, after how many windows and seconds.

    ``token``: the last estimate a decision was made from, as the caller passed it in.
    """

    outcome: Outcome
    reason: str
    windows: int
    elapsed: float
    token: Any = None

    @property
    def success(self) -> bool:
        return self.outcome is Outcome.ARRIVED


@dataclass(frozen=True)
class Problem:
    """Something wrong with an input or the approach: count it under ``key`` and log it."""

    key: str
    text: str


@dataclass(frozen=True)
class Count:
    """Count ``key`` (nothing to log)."""

    key: str


@dataclass(frozen=True)
class Log:
    """A line for the log at ``level`` ('info' or 'warn')."""

    level: str
    text: str


@dataclass(frozen=True)
class WindowReport:
    """The motion executor's report of one window, as it came (untrusted).

    ``status`` / ``reason`` are None for a value the caller could not name (``code`` keeps
    the raw (status, reason) for the log); the executed turn (rad), distance (m) and the
    window's elapsed time (s) are odometry's; ``distance`` is the commanded one (m);
    ``stamp`` is when the window ended (s, MotionResult's header stamp; NaN: not known).
    """

    status: WindowStatus | None
    reason: WindowReason | None
    scan_id: int
    executed_turn: float
    executed_distance: float
    elapsed: float
    code: tuple[Any, Any] = (None, None)
    token: Any = None
    distance: float = math.nan
    stamp: float = math.nan


@dataclass(frozen=True)
class WindowOutcome:
    """A valid report of window ``window`` (of the current approach: ``current``)."""

    window: int
    current: bool
    report: WindowReport


Act = Command | Feedback | Result | Problem | Count | Log | WindowOutcome
DecideFn = Callable[[Approach, PlannerEstimate, PlannerSettings, 'float | None'], Decision]


def plan_decide(approach: Approach, estimate: PlannerEstimate, settings: PlannerSettings,
                eps: float | None) -> Decision:
    """The planner's decision (:meth:`Approach.decide`)."""
    return approach.decide(estimate, settings.mpc, settings.approach, eps)


class ApproachCore:
    """The planner's approach: the goal, the window gate, the decision and the watchdog.

    ``now`` is the time the core is made at (scans that started before are not planned
    from); ``decide`` replaces the planner's decision (the evaluator's naive baseline).
    """

    def __init__(self, settings: PlannerSettings | None = None, now: float | None = None,
                 decide: DecideFn = plan_decide) -> None:
        self.settings = settings if settings is not None else PlannerSettings()
        self.approach = Approach(SearchPolicy(self.settings.search))
        self.watchdog = Watchdog(self.settings.watchdog)
        self.decide = decide
        self.active = False
        self.goal_active = False
        self.cancelling = False
        self.windows = 0
        self.outcome = Outcome.NONE
        self.reason = ''
        self.eps: float | None = None
        self.ready_at = -math.inf if now is None else now
        self.started = now
        self.final: Any = None
        # The MOVEs commanded and not yet reported: scan_id -> (approach number, window).
        self.approaches = 0
        self._commanded: dict[int, tuple[int, int]] = {}
        self.last_window: WindowOutcome | None = None
        # The last MOVE: (its scan_id key, approach number, window, the time it went out).
        self._moving: tuple[int, int, int, float] | None = None

    # --- settings and goals ----------------------------------------------------------------

    def configure(self, settings: PlannerSettings) -> None:
        """New settings (a runtime parameter change); a new search policy restarts the
        search."""
        if settings.search != self.settings.search:
            self.approach = Approach(SearchPolicy(settings.search))
        self.watchdog.config = settings.watchdog
        self.settings = settings

    def check_goal(self, stop_radius: float) -> str | None:
        """Why a goal must be rejected, or None."""
        if self.goal_active:
            return 'another approach goal is active; cancel it first'
        return check_stop_radius(stop_radius, self.settings.mpc)

    def accept_goal(self, stop_radius: float) -> str | None:
        """Accept a goal (None) or say why not; an accepted goal starts with :meth:`start`."""
        reason = self.check_goal(stop_radius)
        if reason is None:
            self.goal_active = True
        return reason

    def release_goal(self) -> None:
        """The goal's result was sent: another goal may come."""
        self.goal_active = False
        self.cancelling = False
        self.eps = None

    @property
    def stop_radius(self) -> float:
        """The current approach's stop radius (m)."""
        return self.eps if self.eps is not None else self.settings.mpc.eps

    def start(self, now: float | None, stop_radius: float = 0.0) -> list[Act]:
        """An approach begins (autostart or a goal); ``stop_radius`` > 0 overrides eps."""
        self.active = True
        self.cancelling = False
        self.windows = 0
        self.outcome = Outcome.NONE
        self.reason = ''
        self.eps = stop_radius if stop_radius > 0.0 else None
        self.started = now
        self.final = None
        self.approaches += 1
        self.last_window = None
        self.approach.reset()
        return self._watch(self.watchdog.start(now), now)

    def cancel(self, now: float | None) -> list[Act]:
        """Cancel the goal: STOP now; the result follows :meth:`complete_cancel`."""
        if not self.goal_active:
            return []
        self.cancelling = True
        return [self._stop(Outcome.CANCELED, CANCELLED, now=now),
                Log('info', 'approach goal cancelled: robot stopped')]

    def complete_cancel(self, now: float | None) -> list[Act]:
        """End a cancelled approach with the outcome CANCELED."""
        if not self.cancelling:
            return []
        self.cancelling = False
        return self._finish(Outcome.CANCELED, CANCELLED, now)

    # --- inputs ----------------------------------------------------------------------------

    def estimate(self, estimate: PlannerEstimate, now: float | None, stamp: float,
                 scan_start: float, scan_id: int = 0, token: Any = None) -> list[Act]:
        """An estimate from the localizer: stamped ``stamp``, its scan started ``scan_start``.

        ``token`` is handed back in the feedback and result (e.g. the message itself).
        """
        reason = check_estimate(estimate)
        if reason:
            return [Problem('bad_estimates', f'estimate ignored: {reason}')]
        if now is None:
            # Neither its age nor the gate can be judged; the next scan will do.
            return [Count('estimates_before_clock')]
        if not (math.isfinite(stamp) and math.isfinite(scan_start)):
            return [Problem('bad_estimates', 'estimate ignored: non-finite stamp')]
        if now - stamp > self.settings.gate.max_estimate_age:
            return [Problem('stale_estimates', 'estimate too old, ignored')]
        ahead = max(stamp, scan_start) - now
        if ahead > FUTURE_TOLERANCE:
            return [Problem('future_estimates', f'estimate stamped {ahead:.3g} s ahead of the '
                            'clock, ignored')]
        out = self._watch(self.watchdog.estimate(now), now)
        if not self.active or self.cancelling:
            return out
        if self.watchdog.holding:
            return out + [Count('estimates_while_holding')]
        if scan_start < self.ready_at - 1e-6:
            # Taken before or during the last window, or before a STOP: the robot was (or may
            # have been) moving.
            return out + [Count('scans_before_window_end')]
        self.final = token
        decision = self.decide(self.approach, estimate, self.settings, self.eps)
        if decision.stop:
            return out + self._end(decision, estimate, scan_id, now)
        if decision.search:
            out.append(Problem('not_found', f'scan {scan_id}: the tag answered nothing; '
                               f'{decision.detail}'))
        if decision.clamped:
            out.append(Count('clamped_windows'))
        if decision.blocked:
            # Not a fault: a later look may hear the tag otherwise and allow a step.
            out += [Count('guard_blocked_windows'),
                    Log('info', f'scan {scan_id}: the reads allow no step nearer the tag '
                        '(their bound, less the clearance): turning to the estimate and '
                        'looking again')]
        return out + self._move(decision.plan, scan_id, now, token)

    def motion_result(self, report: WindowReport, now: float | None = None) -> list[Act]:
        """The executor's report of a window, received at ``now``: counted
        (``windows.done``, ``windows.aborted.<reason>``, ``windows.refused``) if it is of a
        window this core commanded; a window of the current approach not done is logged at
        WARN (once: a window has one report). Anything else is a problem, never acted on.

        With ``window_end`` 'motion', the report of the last MOVE ends its window for the
        gate: a scan that started from the window's end (the report's stamp, within the
        time the MOVE went out and ``now``) is planned from (:meth:`estimate`).
        """
        st, why = report.status, report.reason
        if st is None or why is None:
            return [Problem('bad_motion_results', f'motion result ignored: unknown status or '
                            f'reason {report.code!r}')]
        if why not in _REASONS_OF[st]:
            return [Problem('bad_motion_results', f'motion result ignored: status {st} with '
                            f'reason {why}')]
        values = (report.executed_turn, report.executed_distance, report.elapsed)
        if not all(isinstance(v, numbers.Real) and math.isfinite(v) for v in values) \
                or report.elapsed < 0.0:
            return [Problem('bad_motion_results', 'motion result ignored: non-finite or '
                            f'negative executed values {values!r}')]
        key = report.scan_id
        known = (self._commanded.pop(key & 0xFFFFFFFF, None) if isinstance(key, int)
                 else None)
        if known is None:
            if report.distance == 0.0:
                # A turn in place of another commander (the reader's base pointing): expected.
                return [Count('other_turn_results')]
            return [Problem('unknown_window_results', f'motion result ignored: scan {key!r} '
                            'is of no window this planner commanded (or already reported)')]
        approach, window = known
        outcome = WindowOutcome(window, approach == self.approaches, report)
        self._window_over(key & 0xFFFFFFFF, approach, window, report.stamp, now)
        out: list[Act] = [Count(f'windows.{st}' if st is not WindowStatus.ABORTED
                                else f'windows.aborted.{why}'), outcome]
        if outcome.current:
            self.last_window = outcome
            if st is not WindowStatus.DONE:
                out.append(Log('warn', f'window {window} (scan {key}) {st}: {why}; executed '
                                       f'turn {report.executed_turn:.3f} rad, distance '
                                       f'{report.executed_distance:.3f} m in '
                                       f'{report.elapsed:.2f} s'))
        return out

    def _window_over(self, key: int, approach: int, window: int, stamp: Any,
                     now: float | None) -> None:
        """The last MOVE's window ended at ``stamp`` (its report's): scans that start from
        then on are planned from. A stamp before the MOVE went out (unset, another clock) is
        not believed: the window ends at ``now`` then; one after ``now`` ends it at ``now``.
        """
        if self.settings.gate.window_end != 'motion' or self._moving is None \
                or self._moving[:3] != (key, approach, window):
            return
        sent = self._moving[3]
        self._moving = None
        known_now = now is not None and math.isfinite(now)
        end = _real(stamp)
        if not (math.isfinite(end) and end >= sent):
            if not known_now:
                return
            end = now
        if known_now:
            end = min(end, now)
        self.ready_at = min(self.ready_at, max(end, sent))

    def tick(self, now: float | None) -> list[Act]:
        """The periodic check of the estimate timeout and the fault budget."""
        if now is None or not self.active or self.cancelling:
            return []
        return self._watch(self.watchdog.tick(now), now)

    def writer(self, alive: bool, now: float | None) -> list[Act]:
        """The estimate publisher's liveliness changed."""
        out: list[Act] = []
        if not alive:
            out.append(Problem('estimate_writers_lost',
                               'the estimate publisher lost its liveliness'))
        return out + self._watch(self.watchdog.writer(alive, now), now)

    def statuses(self, levels: Iterable[tuple[str, int, str]], now: float | None
                 ) -> list[Act]:
        """/diagnostics: (name, level, message) of each status; the watched ones count."""
        watched = self.settings.gate.fault_statuses
        out: list[Act] = []
        for name, level, message in levels:
            if name not in watched:
                continue
            error = level == STATUS_ERROR
            if error and STATUS + name not in self.watchdog.faults:
                out.append(Problem('fault_statuses', f'{name} reports ERROR: {message}'))
            out += self._watch(self.watchdog.status(name, error, now), now)
        return out

    def error(self, where: str, err: BaseException, now: float | None) -> list[Act]:
        """An exception in the caller's handling: STOP and end the approach with it."""
        reason = f'approach failed: planner error in {where}: {type(err).__name__}: {err}'
        out: list[Act] = [Problem('callback_errors', reason),
                          self._stop(Outcome.FAILED, reason, now=now)]
        if self.active:
            out += self._finish(Outcome.FAILED, reason, now)
        return out

    def shutdown(self, now: float | None) -> list[Act]:
        """The planner goes away: it leaves the robot stopped."""
        self.active = False
        return [self._stop(Outcome.SHUTDOWN, 'planner shutdown', now=now)]

    # --- state for people ------------------------------------------------------------------

    @property
    def holding(self) -> bool:
        return self.watchdog.holding

    def status(self) -> tuple[bool, str]:
        """(a warning, the text) for the node's diagnostics."""
        if self.watchdog.holding:
            return True, f'holding: {self.watchdog.reason}'
        if self.outcome is not Outcome.NONE and self.outcome is not Outcome.ARRIVED:
            return True, self.reason
        if self.outcome is Outcome.ARRIVED:
            return False, f'arrived after {self.windows} windows'
        return False, f'approaching, window {self.windows}' if self.active else 'idle'

    # --- actions ---------------------------------------------------------------------------

    def _stop(self, outcome: Outcome, reason: str, scan_id: int = 0,
              now: float | None = None) -> Command:
        if now is not None:
            # The base stops at once: a scan that starts from now on sees it standing.
            self.ready_at = min(self.ready_at, now)
        return Command(False, outcome, reason, scan_id=scan_id)

    def _move(self, p: Plan, scan_id: int, now: float, token: Any) -> list[Act]:
        window = float(self.settings.mpc.window)
        cmd = Command(True, heading=p.headings[0], distance=p.distances[0], duration=window,
                      next_heading=p.headings[1] if len(p.headings) > 1 else 0.0,
                      next_distance=p.distances[1] if len(p.distances) > 1 else 0.0,
                      cost=p.cost, scan_id=scan_id, plan=p)
        self.windows += 1
        self.ready_at = now + window
        # Remembered for its result; a scan planned from twice keeps its latest window.
        key = int(scan_id) & 0xFFFFFFFF  # as the command carries it (uint32)
        self._moving = (key, self.approaches, self.windows, now)
        self._commanded.pop(key, None)
        self._commanded[key] = (self.approaches, self.windows)
        while len(self._commanded) > WINDOW_MEMORY:
            self._commanded.pop(next(iter(self._commanded)))
        return [cmd, Feedback(self.windows, cmd, token)]

    def _end(self, decision: Decision, estimate: PlannerEstimate, scan_id: int,
             now: float) -> list[Act]:
        out: list[Act] = [self._stop(decision.outcome, decision.reason, scan_id, now)]
        if decision.success:
            out.append(Log('info', f'arrived after {self.windows} windows (estimated range '
                                   f'{estimate.range:.3f} +- {estimate.range_stddev:.3f} m)'))
        elif decision.outcome is Outcome.FAILED:
            out.append(Problem('planning_failures', decision.reason))
        else:
            out.append(Log('warn', f'approach failed: {decision.reason}'
                                   + (f' ({decision.detail})' if decision.detail else '')))
        return out + self._finish(decision.outcome, decision.reason, now)

    def _finish(self, outcome: Outcome, reason: str, now: float | None) -> list[Act]:
        self.active = False
        self.outcome = outcome
        self.reason = reason
        self.watchdog.end()
        elapsed = (max(0.0, now - self.started) if now is not None and self.started is not None
                   else 0.0)
        return [Result(outcome, reason, self.windows, elapsed, self.final)]

    def _watch(self, action: Action, now: float | None) -> list[Act]:
        if action.kind == STOP:
            return [Problem('holds', action.reason),
                    self._stop(Outcome.HOLD, action.reason, now=now)]
        if action.kind == RESUME:
            return [Count('resumes'), Log('info', f'approach resumes: {action.reason}')]
        if action.kind == ABORT:
            return [Problem('fault_aborts', action.reason),
                    self._stop(Outcome.FAILED, action.reason, now=now)] + self._finish(
                        Outcome.FAILED, action.reason, now)
        return []
