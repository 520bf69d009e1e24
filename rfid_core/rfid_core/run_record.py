"""What one approach did, window by window (ROS-free), its summary and its plot."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
import json
import math
from pathlib import Path

from rfid_core.kinematics import Pose2D


@dataclass
class WindowRecord:
    """One control window: the estimate it was planned from, the command, the truth."""

    window: int
    time: float                 # s, when the command was issued
    scan_id: int
    est_range: float
    est_bearing: float
    est_range_stddev: float
    est_bearing_stddev: float
    heading: float
    distance: float
    next_heading: float
    next_distance: float
    true_range: float
    true_bearing: float
    pose: tuple[float, float, float]   # true pose (x, y, yaw) when the command was issued
    # What the motion executor reported of the window (motion_result): status ('done',
    # 'aborted', 'refused'; '' none received), reason ('none' when done), the executed turn
    # (rad) and distance (m).
    motion_status: str = ''
    motion_reason: str = ''
    executed_turn: float = math.nan
    executed_distance: float = math.nan


@dataclass
class RunRecord:
    """A whole approach."""

    target: tuple[float, float]
    eps: float
    config: dict[str, object] = field(default_factory=dict)
    windows: list[WindowRecord] = field(default_factory=list)
    path: list[tuple[float, float, float]] = field(default_factory=list)  # (t, x, y) truth
    outcome: str = 'running'
    reason: str = ''
    final_true_range: float = math.nan
    closest_approach: float = math.inf
    elapsed: float = 0.0
    start_time: float = math.nan
    # The true pose (x, y, yaw) when the planner ended the approach: its last scan's.
    final_pose: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    # When the scan the first window was planned from started (s, the clock of start_time;
    # NaN: not known): the time to the tag counts from it (time_to_tag).
    first_scan_start: float = math.nan

    def note_pose(self, t: float, pose: Pose2D) -> None:
        """Track the true path and the closest approach to the tag.

        The approach's clock starts with its first command (start_time), not with the sim.
        """
        if math.isnan(self.start_time):
            self.start_time = t
        if self.path and (self.path[-1][1], self.path[-1][2]) == (pose.x, pose.y):
            self.path[-1] = (t, pose.x, pose.y)
        else:
            self.path.append((t, pose.x, pose.y))
        d = math.hypot(self.target[0] - pose.x, self.target[1] - pose.y)
        self.closest_approach = min(self.closest_approach, d)
        self.final_true_range = d
        self.elapsed = t - self.start_time

    def scan_poses(self) -> list[Pose2D]:
        """Where the robot stood at each scan the planner decided on: each window's pose and,
        once the approach has ended, its final pose (what :meth:`rfid_eval.evaluate.Evaluator
        .replay` takes)."""
        poses = [Pose2D(*w.pose) for w in self.windows]
        if all(math.isfinite(v) for v in self.final_pose):
            poses.append(Pose2D(*self.final_pose))
        return poses

    def time_to_tag(self) -> float:
        """Seconds from the start of the first scan to the end of the approach, scans
        included (``elapsed`` counts from the first command); ``elapsed`` when the first
        scan's start is not known."""
        lead = self.start_time - self.first_scan_start
        return self.elapsed + lead if math.isfinite(lead) and lead >= 0.0 else self.elapsed

    @property
    def success(self) -> bool:
        """Stopped inside the stop circle."""
        return self.outcome == 'arrived' and self.final_true_range < self.eps

    def summary(self) -> str:
        """One readable paragraph."""
        status = 'SUCCESS' if self.success else 'FAILURE'
        text = (f'{status}: {self.outcome}{" (" + self.reason + ")" if self.reason else ""} '
                f'after {len(self.windows)} windows and {self.time_to_tag():.1f} s of '
                f'simulated time from its first scan; '
                f'final true range {self.final_true_range:.3f} m (stop radius {self.eps:.2f} m), '
                f'closest approach {self.closest_approach:.3f} m, '
                f'path length {self.path_length():.2f} m.')
        motion = self.motion_summary()
        return f'{text} {motion}' if motion else text

    def motion_summary(self) -> str:
        """How many windows the base reported done, aborted (and why), refused, or not at
        all; '' when no window has a report (a record without the executor's results)."""
        if not any(w.motion_status for w in self.windows):
            return ''
        counts = Counter(w.motion_status for w in self.windows)
        aborted = Counter(w.motion_reason for w in self.windows if w.motion_status == 'aborted')
        parts = [f'{counts["done"]} done', f'{counts["aborted"]} aborted' + (
            ' (' + ', '.join(f'{r} {n}' for r, n in sorted(aborted.items())) + ')'
            if aborted else '')]
        known = {'done', 'aborted', ''}
        parts += [f'{n} {s}' for s, n in sorted(counts.items()) if s not in known]
        if counts['']:
            parts.append(f'{counts[""]} not reported')
        return 'Windows executed: ' + ', '.join(parts) + '.'

    def path_length(self) -> float:
        """Length of the true path (m)."""
        steps = zip(self.path, self.path[1:], strict=False)
        return sum(math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in steps)

    def to_json(self, path: Path) -> None:
        """Write the record (windows, path, outcome) as JSON."""
        data = asdict(self)
        data['success'] = self.success
        data['time_to_tag'] = self.time_to_tag()
        data['path_length'] = self.path_length()
        path.write_text(json.dumps(data, indent=1, allow_nan=True))


def window_line(w: WindowRecord) -> str:
    """The per-window line the demo prints."""
    return (f'window {w.window:2d}  t={w.time:7.1f} s  estimate r={w.est_range:5.2f} m '
            f'b={math.degrees(w.est_bearing):7.1f} deg  ->  '
            f'turn {math.degrees(w.heading):7.1f} deg drive {w.distance:5.2f} m  |  '
            f'true r={w.true_range:5.2f} m '
            f'b={math.degrees(w.true_bearing):7.1f} deg')


def plot_run(record: RunRecord, path: Path, title: str = '') -> None:
    """Trajectory plot in the manner of the paper's figures (top view, metres, x forward):
    the true path with start and end, the tag and stop circle, each window's estimate with
    its 1-sigma uncertainty (an ellipse at the estimate, in the world frame at the scan
    pose) and the planned windows (first solid, second dashed; a second window that is not
    known, NaN, is not drawn). The title carries the outcome."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.patches import Circle, Ellipse
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    tx, ty = record.target
    ax.add_patch(Circle((tx, ty), record.eps, fill=False, ls=':', color='tab:red',
                        label=f'stop radius {record.eps:.2f} m'))
    ax.plot([tx], [ty], marker='*', ms=14, color='tab:red', ls='none', label='tag (truth)')
    if record.path:
        xs = [p[1] for p in record.path]
        ys = [p[2] for p in record.path]
        ax.plot(xs, ys, color='black', lw=1.5, label='robot path (truth)')
        ax.plot([xs[0]], [ys[0]], marker='o', color='black', ls='none', label='start')
        ax.plot([xs[-1]], [ys[-1]], marker='s', color='black', mfc='none', ls='none',
                label='end')
    second = False
    for i, w in enumerate(record.windows):
        pose = Pose2D(*w.pose)
        if all(math.isfinite(v) for v in (w.est_range, w.est_bearing)):
            ex, ey = pose.to_world(w.est_range * math.cos(w.est_bearing),
                                   w.est_range * math.sin(w.est_bearing))
            ax.plot([ex], [ey], marker='x', color='tab:blue', ls='none',
                    label='estimate (1 sigma)' if i == 0 else None)
            sr = w.est_range_stddev if math.isfinite(w.est_range_stddev) else 0.0
            sb = w.est_bearing_stddev if math.isfinite(w.est_bearing_stddev) else 0.0
            width = 2.0 * max(sr, 1e-3)
            height = 2.0 * max(w.est_range * sb, 1e-3)
            angle = math.degrees(pose.yaw + w.est_bearing)
            ax.add_patch(Ellipse((ex, ey), width, height, angle=angle, fill=False,
                                 color='tab:blue', alpha=0.5))
        p1 = pose.compose_motion(w.heading, w.distance)
        ax.plot([pose.x, p1.x], [pose.y, p1.y], color='tab:green', lw=1,
                label='planned first window' if i == 0 else None)
        if math.isfinite(w.next_heading) and math.isfinite(w.next_distance):
            p2 = p1.compose_motion(w.next_heading, w.next_distance)
            ax.plot([p1.x, p2.x], [p1.y, p2.y], color='tab:green', lw=1, ls='--',
                    label=None if second else 'planned second window')
            second = True
        ax.annotate(str(w.window), (pose.x, pose.y), textcoords='offset points', xytext=(4, 4),
                    fontsize=8)
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x (m, forward at start)')
    ax.set_ylabel('y (m, left at start)')
    ax.grid(True, alpha=0.3)
    ax.set_title(title or record.summary().split(';')[0], fontsize=10)
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
