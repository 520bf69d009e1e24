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

from dataclasses import dataclass
import math

from rfid_core.settings import setting, validate
from rfid_core.units import wrap_angle


@dataclass(frozen=True)
class SearchConfig:
    """Search settings; validated on construction (ValueError with the reason)."""

    leg: float = setting(0.5, 'First leg of the search spiral when the tag is not seen (m); '
                         'legs grow by this every second leg.', 0.01, 10.0)
    # 8 legs of 0.5, 0.5, 1, 1 ... 2 m (10 m, max_travel) walk a square about 3 m across: a
    # reader reaching 20 % short of its model leaves the tags beyond 3.2 m of a 4 m field
    # unseen from the start, and a spiral of 6 legs (4 m) found too few of them.
    max_legs: int = setting(8, 'Search legs before the search gives up.', 0, 100)
    max_steps: int = setting(20, 'Search commands before the search gives up.', 0, 1000)
    max_travel: float = setting(10.0, 'Distance the search may drive before giving up (m).',
                                0.0, 100.0)
    look_back: float = setting(math.pi, 'The half turn that shows the other half (rad).', 0.0,
                               math.pi, lo_open=True)

    def __post_init__(self) -> None:
        validate(self)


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
