"""What to do when the tag is not seen: a small, bounded search state machine.

The reader covers only the front half of the robot, so a scan that finds nothing first
turns the robot round to scan the other half. If that fails too, the robot walks a square
spiral of short legs, the first one in the direction it faced when the search began (where
it was sent, or where it last saw the tag; each leg is followed by a front scan, then a half
turn to scan the back), growing the leg every second turn. The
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

    leg: float = setting(1.25, 'First leg of the search spiral when the tag is not seen (m); '
                         'legs grow by this every second leg, and are driven this far at '
                         'most between two looks.', 0.01, 10.0)
    # A real module's top level reaches 2 to 2.8 m (rfid_sim.physical_reader.analysis), not
    # the paper's 4 m: looks 1.25 m apart (inside the guard's blind bound, 1.36 m with the
    # default plan) keep the gaps between them inside its reach. Legs of 1.25, 1.25, 2.5,
    # 2.5, 3.75 ... m walk a square about 4 m across within max_travel (docs/guard.md,
    # "The search", has the figures).
    max_legs: int = setting(8, 'Search legs before the search gives up.', 0, 100)
    max_steps: int = setting(20, 'Search commands before the search gives up.', 0, 1000)
    max_travel: float = setting(20.0, 'Distance the search may drive before giving up (m).',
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
        self._legs = 0
        self._left = 0.0           # of the current leg, still to drive (m)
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

    def next(self, found: bool, longest: float = math.inf) -> SearchStep:
        """The command after a scan that did (``True``) or did not find the tag; no drive
        longer than ``longest`` (m: what the reads allow, the planner's guard)."""
        if not isinstance(found, bool):
            raise ValueError(f'found must be a bool, got {found!r}')
        if not (isinstance(longest, (int, float)) and longest >= 0.0):
            raise ValueError(f'longest must be >= 0, got {longest!r}')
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
        if self._left <= 1e-9:
            if self._legs >= cfg.max_legs:
                return self._fail(f'tag not found after the look back and {cfg.max_legs} '
                                  f'search legs ({self._travel:.2f} m)')
            self._left = cfg.leg * (1 + self._legs // 2)
            self._legs += 1
        # A leg longer than the first is driven a first leg at a time, each step followed by
        # the scans: a spiral that only scanned at its corners would leave gaps wider than
        # the reader reaches.
        most = min(cfg.leg, float(longest))
        if most <= 0.0:
            step = 0.0
        else:
            # In equal steps: a leg the reads cut short leaves no short remainder to look from.
            step = self._left / max(1, math.ceil(self._left / most - 1e-9))
        if self._travel + step > cfg.max_travel + 1e-12:
            return self._fail(f'tag not found within the travel budget of {cfg.max_travel} m '
                              f'({self._travel:.2f} m driven)')
        self._left -= step
        # The first leg goes where the robot faced when the search began, not where the look
        # back left it: a robot is started facing where its tag is looked for, and one that
        # lost its tag faced the last estimate. Later legs follow the square spiral, whatever
        # the look backs did to the heading.
        heading = wrap_angle((self._legs - 1) * (math.pi / 2.0) - self._yaw)
        self._looked_back = False
        return self._command(heading, step, f'search leg {self._legs} of {cfg.max_legs}')
