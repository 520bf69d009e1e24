"""The planner's decision for one estimate: arrive, step, plan, clamp, or search.

ROS-free: the node hands every accepted estimate to :meth:`Approach.decide` and publishes
what comes back. A found tag is approached with the MPC (:mod:`rfid_mpc_planner.mpc`); inside
the stop circle but not yet sure of it, a short straight step toward the stand-off is taken;
every window is clamped so that it never drives through the near edge of the estimate. A tag
that is not seen starts the search of :mod:`rfid_mpc_planner.search`; finding it again resets
the search, and a search that gives up ends the approach with the reason 'tag not found'.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math
import numbers

from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.mpc import Plan, plan
from rfid_mpc_planner.search import SearchPolicy

ARRIVED = 'arrived'
NOT_FOUND = 'tag not found'


@dataclass(frozen=True)
class ApproachSettings:
    """Arrival and safety settings; validated on construction (ValueError with the reason).

    Arrived once ``range + arrival_confidence * range_stddev < eps``; a window is at most
    ``range - safety_sigma * range_stddev - min_distance`` long, and with ``use_range_lower``
    at most ``range_lower - min_distance`` too (the estimate's lower range bound, when it has
    one) unless that leaves less than ``min_step`` outside eps, where ``creep`` is the limit;
    inside eps a final step shorter than ``min_step`` counts as arrived.
    """

    arrival_confidence: float = 0.5
    safety_sigma: float = 1.0
    min_step: float = 0.01
    use_range_lower: bool = False
    creep: float = 0.1

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'use_range_lower':
                if not isinstance(value, bool):
                    raise ValueError(f'use_range_lower must be a bool, got {value!r}')
                continue
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f'{f.name} must be a number, got {value!r}')
            if not math.isfinite(float(value)) or value < 0.0:
                raise ValueError(f'{f.name} must be finite and >= 0, got {value!r}')


@dataclass(frozen=True)
class Estimate:
    """The part of a TargetEstimate the decision needs (range in m, bearing in rad).

    ``range_lower``: the tag is at least this far with high probability (NaN: not known).
    """

    found: bool
    range: float = math.nan
    bearing: float = math.nan
    range_stddev: float = 0.0
    bearing_stddev: float = 0.0
    range_lower: float = math.nan


@dataclass(frozen=True)
class Decision:
    """What to command: a MOVE of ``plan``'s first window, or a STOP with ``reason``.

    ``done`` ends the approach (always with a STOP); ``success`` tells arrival from failure.
    ``detail`` says more than the STOP reason (e.g. which search budget ran out); ``clamped``
    marks a window shortened by the safety clamp, ``search`` a search step.
    """

    stop: bool
    reason: str = ''
    plan: Plan | None = None
    done: bool = False
    success: bool = False
    detail: str = ''
    clamped: bool = False
    search: bool = False


def check_estimate(estimate: Estimate) -> str | None:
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
    """Why a goal's stop radius is refused, or None; 0 or less means the planner's eps."""
    if isinstance(stop_radius, bool) or not isinstance(stop_radius, numbers.Real):
        return f'stop_radius must be a number, got {stop_radius!r}'
    if not math.isfinite(stop_radius):
        return f'stop_radius must be finite, got {stop_radius}'
    if stop_radius > 0.0 and not config.standoff < stop_radius <= 10.0:
        return f'stop_radius must be in (standoff={config.standoff}, 10] m, got {stop_radius}'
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

    def reset(self) -> None:
        """A new approach: forget any search."""
        self.search.reset()

    def decide(self, estimate: Estimate, config: MpcConfig, settings: ApproachSettings,
               eps: float | None = None) -> Decision:
        """The command for ``estimate`` (already checked by :func:`check_estimate`).

        ``eps`` overrides the configuration's stop radius for this approach.
        """
        reason = check_estimate(estimate)
        if reason:
            return Decision(stop=True, reason=f'planning failed: {reason}', done=True)
        if not estimate.found:
            return self._search()
        self.search.reset()
        cfg = config if eps is None or eps == config.eps else replace(config, eps=eps)
        r, sr = estimate.range, estimate.range_stddev
        confident = r + settings.arrival_confidence * sr < cfg.eps
        near = r - settings.safety_sigma * sr
        safe = max(0.0, near - cfg.min_distance)
        if settings.use_range_lower and not math.isnan(estimate.range_lower):
            bounded = max(0.0, min(near, estimate.range_lower) - cfg.min_distance)
            # Where the bound leaves no room outside eps (no read range tells the last metre
            # apart) it would stall the approach; the stddev margin alone then holds.
            safe = bounded if bounded >= settings.min_step or r < cfg.eps else min(
                safe, settings.creep)

        # Inside eps but not sure of it yet: step straight at the estimate, toward the
        # stand-off, by the first-window share in paper mode and all the way in the others
        # (the MPC's cost is flat inside eps).
        share = cfg.alpha if cfg.mode == 'paper' else 1.0
        final_step = (min(safe, share * max(0.0, r - cfg.standoff)) if r < cfg.eps
                      else math.inf)
        if confident or final_step < settings.min_step:
            return Decision(stop=True, reason=ARRIVED, done=True, success=True)
        try:
            if math.isfinite(final_step):
                p = Plan((estimate.bearing, 0.0), (final_step, 0.0), 0.0,
                         ((r - final_step, 0.0), (r - final_step, 0.0)), False)
            else:
                p = plan(r, estimate.bearing, cfg, sr, estimate.bearing_stddev)
        except ValueError as err:
            return Decision(stop=True, reason=f'planning failed: {err}', done=True)
        checked = self._checked(p)
        if checked.stop or checked.plan.distances[0] <= safe:
            return checked
        # A vague estimate: go no further than its near edge allows, then look again.
        p = checked.plan
        p = Plan(p.headings, (safe,) + p.distances[1:], p.cost, p.predicted, False)
        return Decision(stop=False, plan=p, clamped=True)

    def _search(self) -> Decision:
        step = self.search.next(False)
        if step.done:
            return Decision(stop=True, reason=NOT_FOUND, done=True, detail=step.reason)
        p = Plan((step.heading, 0.0), (step.distance, 0.0), 0.0, (), False)
        return self._checked(p, search=True, detail=step.reason)

    @staticmethod
    def _checked(p: Plan, search: bool = False, detail: str = '') -> Decision:
        headings = tuple(_clip_heading(float(h)) for h in p.headings)
        distances = tuple(float(d) for d in p.distances)
        for h, d in zip(headings, distances, strict=True):
            reason = safe_command(h, d)
            if reason:
                return Decision(stop=True, reason=f'planning failed: unsafe plan, {reason}',
                                done=True)
        if not math.isfinite(p.cost):
            return Decision(stop=True, reason=f'planning failed: unsafe plan, cost {p.cost}',
                            done=True)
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
