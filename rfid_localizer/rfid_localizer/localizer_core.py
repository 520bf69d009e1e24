"""The localizer's decisions (ROS-free): reads, odometry and clock ticks in; estimates,
problems and counts out.

The node (``localizer_node``) converts messages and publishes what this core decides; the
headless evaluator (``rfid_eval.evaluate``) hands it the scans it simulates at
:meth:`LocalizerCore.scan`, the same step the node's scans take once the
:class:`~rfid_localizer.scan_sync.ScanSync` has paired them with a pose. The rules:

* a scan with the code and the pose of the last one (``ReadyScan.repeated``) is not fused
  again: the last estimate is published once more (counted in ``repeated_scans``; every
  estimate published, fresh or again, in ``estimates``);
* a scan that names another tag alone than the scans before starts the belief afresh (a learnt
  RSSI offset is the module's and stays; ``tag_changes``); one that names several tags is a
  problem (``several_tags``), its estimate mixes them;
* the estimator works in the antenna's frame at the antenna's pose; the estimate goes out in
  the base frame (:func:`~rfid_localizer.estimators.in_base`);
* an estimate that found the tag with a non-finite number is never published
  (``bad_estimates``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

from rfid_core.geometry import AntennaMount
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import ScanPlan
from rfid_localizer.assembler import Read, Scan, TagChange, TagTracker
from rfid_localizer.estimators import Estimate, Estimator, in_base
from rfid_localizer.scan_sync import Problem, ScanSync, SyncConfig, SyncOutput


@dataclass(frozen=True)
class Published:
    """An estimate to publish: of ``scan``, in the base frame, with the robot's odom pose at
    the scan's end (None: unknown)."""

    scan: Scan
    estimate: Estimate
    pose: Pose2D | None


@dataclass
class LocalizerOutput:
    """What one event decided: estimates to publish, problems (a counter and a message),
    counters to count and lines to log, in order."""

    published: list[Published] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    counts: list[str] = field(default_factory=list)
    logs: list[str] = field(default_factory=list)


class LocalizerCore:
    """One tag's localizer: a :class:`ScanSync` and an estimator (module docs)."""

    def __init__(self, estimator: Estimator, plan: ScanPlan, sync: SyncConfig | None = None,
                 mount: AntennaMount | None = None) -> None:
        self.sync = ScanSync(plan, sync)
        self._tags = TagTracker()
        self.configure(estimator, plan, self.sync.config, mount)

    def configure(self, estimator: Estimator, plan: ScanPlan, sync: SyncConfig,
                  mount: AntennaMount | None = None) -> None:
        """New parameters: a new estimator (a belief afresh), the synchroniser's new rules
        (:meth:`ScanSync.reconfigure`: odometry kept), the antenna's mount."""
        self.estimator = estimator
        self.mount = mount if mount is not None else AntennaMount()
        self.sync.reconfigure(plan, sync)
        self._last: Estimate | None = None

    @property
    def completed(self) -> int:
        """Scans assembled so far."""
        return self.sync.assembler.completed

    def rssi_offset(self) -> tuple[float, float] | None:
        """The belief's learnt RSSI offset (mean, stddev; dB), None where it learns none."""
        belief = getattr(self.estimator, 'belief', None)
        return belief.rssi_offset() if belief is not None else None

    def add_read(self, read: Read, now: float) -> LocalizerOutput:
        """One read at clock time ``now``."""
        return self._released(self.sync.add_read(read, now))

    def add_odom(self, stamp: float, pose: Pose2D, now: float) -> LocalizerOutput:
        """The robot's odom pose at ``stamp``, received at clock time ``now``."""
        return self._released(self.sync.add_odom(stamp, pose, now))

    def tick(self, now: float) -> LocalizerOutput:
        """The clock: a silent scan times out, a wait for odometry ends."""
        return self._released(self.sync.tick(now))

    def scan(self, scan: Scan, pose: Pose2D | None) -> LocalizerOutput:
        """A complete scan made standing at odom ``pose`` (None: unknown), past the
        synchroniser: the evaluator's scans, which need no assembling. Repeated as the
        synchroniser tells it (same code, same pose as the last scan with a pose)."""
        return self._released(SyncOutput(scans=[self.sync.release(scan, pose)]))

    def _released(self, sync: SyncOutput) -> LocalizerOutput:
        out = LocalizerOutput(problems=list(sync.problems))
        for ready in sync.scans:
            if ready.repeated and self._last is not None:
                out.counts += ['repeated_scans', 'estimates']
                out.published.append(Published(ready.scan, self._last, ready.pose))
                continue
            self._follow_tag(ready.scan, out)
            antenna = None if ready.pose is None else self.mount.antenna_pose(ready.pose)
            estimate = in_base(self.mount, self.estimator.update(ready.scan.code, antenna,
                                                                 ready.scan.rssi))
            numbers = (estimate.range, estimate.bearing, estimate.range_stddev,
                       estimate.bearing_stddev, estimate.x, estimate.y)
            if estimate.found and not all(math.isfinite(v) for v in numbers):
                # Never hand the planner a number it cannot trust.
                out.problems.append(Problem('bad_estimates', 'non-finite estimate for scan '
                                            f'{ready.scan.scan_id}'))
                continue
            if ready.pose is not None:
                self._last = estimate
            out.counts.append('estimates')
            out.published.append(Published(ready.scan, estimate, ready.pose))
        return out

    def _follow_tag(self, scan: Scan, out: LocalizerOutput) -> None:
        change = self._tags.observe(scan.tags)
        if change is TagChange.CHANGED:
            self.estimator.reset()
            self._last = None
            out.counts.append('tag_changes')
            out.logs.append(f'scan {scan.scan_id} is of tag {self._tags.tag}: the belief of '
                            'the tag before is dropped')
        elif change is TagChange.SEVERAL:
            out.problems.append(Problem(
                'several_tags', f'scan {scan.scan_id} found {len(scan.tags)} tags '
                f'({", ".join(sorted(scan.tags))}): its estimate mixes them; set the '
                "reader's target_epc"))
