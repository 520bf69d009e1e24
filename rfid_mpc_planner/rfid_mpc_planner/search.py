"""What to do when the tag is not seen: a small, bounded search state machine.

The reader covers only the front half of the robot, so a scan that finds nothing first
turns the robot round to scan the other half. If that fails too, the robot walks a square
spiral of short legs, the first one in the direction it then faces (each leg is followed by
a front scan, then a half turn to scan the back), growing the leg every second turn. The
search gives up, with a reason, when the pattern, the number of commands or the distance
budget is used up. A tag lost in the middle of an approach starts the same sequence.
Finding the tag resets the policy.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
import numbers

from rfid_core.units import wrap_angle


@dataclass(frozen=True)
class SearchConfig:
    """Search settings; validated on construction (ValueError with the reason)."""

    leg: float = 0.5             # m, first leg of the spiral; legs grow by this every 2 legs
    max_legs: int = 6
    max_steps: int = 20          # commands issued before giving up
    max_travel: float = 4.0      # m driven before giving up
    look_back: float = math.pi   # rad, the half turn that shows the other half

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f'{f.name} must be a number, got {value!r}')
            if not math.isfinite(float(value)):
                raise ValueError(f'{f.name} must be finite, got {value!r}')
        for name in ('max_legs', 'max_steps'):
            if not isinstance(getattr(self, name), numbers.Integral):
                raise ValueError(f'{name} must be an integer, got {getattr(self, name)!r}')
            if getattr(self, name) < 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        if self.leg <= 0.0:
            raise ValueError(f'leg must be > 0, got {self.leg}')
        if self.max_travel < 0.0:
            raise ValueError(f'max_travel must be >= 0, got {self.max_travel}')
        if not 0.0 < self.look_back <= math.pi:
            raise ValueError(f'look_back must be in (0, pi], got {self.look_back}')


@dataclass(frozen=True)
class SearchStep:
    """One command: turn by ``heading`` (rad, CCW +) then drive ``distance`` (m).

    ``done`` ends the search: either the tag was found (``failed`` false) or the budget is
    spent (``failed`` true, ``reason`` says why). A done step carries zero controls.
    """

    heading: float
    distance: float
    done: bool
    failed: bool
    reason: str


class SearchPolicy:
    """``next(found)`` after every scan returns the next command."""

    def __init__(self, config: SearchConfig | None = None) -> None:
        if config is None:
            config = SearchConfig()
        if not isinstance(config, SearchConfig):
            raise ValueError(f'config must be a SearchConfig, got {type(config).__name__}')
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the search: the next miss starts again with the look back."""
        self._steps = 0
        self._travel = 0.0
        self._yaw = 0.0            # robot yaw relative to where the search began
        self._base = 0.0           # direction of the first leg
        self._legs = 0
        self._looked_back = False  # at the current spot
        self._failure: str | None = None

    @property
    def steps(self) -> int:
        """Commands issued since the last reset."""
        return self._steps

    @property
    def travelled(self) -> float:
        """Distance commanded since the last reset (m)."""
        return self._travel

    def _fail(self, reason: str) -> SearchStep:
        self._failure = reason
        return SearchStep(0.0, 0.0, True, True, reason)

    def _command(self, heading: float, distance: float, reason: str) -> SearchStep:
        self._steps += 1
        self._travel += distance
        self._yaw = wrap_angle(self._yaw + heading)
        return SearchStep(heading, distance, False, False, reason)

    def next(self, found: bool) -> SearchStep:
        """The command after a scan that did (``True``) or did not find the tag."""
        if not isinstance(found, bool):
            raise ValueError(f'found must be a bool, got {found!r}')
        if found:
            self.reset()
            return SearchStep(0.0, 0.0, True, False, 'found')
        if self._failure is not None:
            return SearchStep(0.0, 0.0, True, True, self._failure)
        cfg = self.config
        if self._steps >= cfg.max_steps:
            return self._fail(f'tag not found within {cfg.max_steps} search commands')
        if not self._looked_back:
            self._looked_back = True
            return self._command(cfg.look_back, 0.0, 'scan the other half')
        if self._legs >= cfg.max_legs:
            return self._fail(f'tag not found after the look back and {cfg.max_legs} search '
                              f'legs ({self._travel:.2f} m)')
        length = cfg.leg * (1 + self._legs // 2)
        if self._travel + length > cfg.max_travel + 1e-12:
            return self._fail(f'tag not found within the travel budget of {cfg.max_travel} m '
                              f'({self._travel:.2f} m driven)')
        if self._legs == 0:
            self._base = self._yaw   # the first leg goes where the robot now faces
        # Later legs follow the square spiral, whatever the look backs did to the heading.
        heading = wrap_angle(self._base + self._legs * (math.pi / 2.0) - self._yaw)
        self._legs += 1
        self._looked_back = False
        return self._command(heading, length, f'search leg {self._legs} of {cfg.max_legs}')
