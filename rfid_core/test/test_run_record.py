import json
import math

import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.run_record import plot_run, RunRecord, window_line, WindowRecord


def _record() -> RunRecord:
    rec = RunRecord((1.2, -1.5), 0.30)
    pose = Pose2D()
    rec.note_pose(0.0, pose)
    for k, (h, d) in enumerate([(-0.9, 0.7), (0.2, 0.5), (0.1, 0.2)], start=1):
        x, y = pose.to_local(1.2, -1.5)
        r, b = math.hypot(x, y), math.atan2(y, x)
        rec.windows.append(WindowRecord(k, 10.0 * k, k, r, b, 0.1, 0.1, h, d, h, d / 2, r, b,
                                        (pose.x, pose.y, pose.yaw)))
        pose = pose.compose_motion(h, d)
        rec.note_pose(10.0 * k, pose)
    rec.outcome = 'arrived'
    return rec


@pytest.mark.parametrize('end_x, outcome, success', [
    (1.0, 'arrived', True),     # stopped 0.20 m short of the tag: inside eps
    (0.8, 'arrived', False),    # stopped 0.40 m short: a false arrival
    (1.0, 'timeout', False),    # close enough, but the planner never said it arrived
])
def test_summary_judges_by_the_true_range_and_the_outcome(end_x, outcome, success):
    rec = RunRecord((1.2, 0.0), 0.30)
    rec.note_pose(0.0, Pose2D())
    rec.note_pose(25.0, Pose2D(end_x, 0.0, 0.0))
    rec.outcome = outcome
    assert rec.final_true_range == pytest.approx(1.2 - end_x)
    assert rec.elapsed == 25.0 and rec.path_length() == pytest.approx(end_x)
    assert rec.success is success
    assert ('SUCCESS' if success else 'FAILURE') in rec.summary()


def test_json_and_plot_are_written(tmp_path):
    rec = _record()
    rec.to_json(tmp_path / 'run.json')
    data = json.loads((tmp_path / 'run.json').read_text())
    assert len(data['windows']) == 3 and data['success'] == rec.success
    plot_run(rec, tmp_path / 'run.png')
    assert (tmp_path / 'run.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_window_line_reports_degrees():
    line = window_line(_record().windows[0])
    assert 'window  1' in line and 'deg' in line and 'drive  0.70 m' in line


def test_plot_leaves_out_what_is_not_known(tmp_path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    rec = _record()
    rec.windows[0].next_heading = math.nan            # no second window (evaluator log)
    rec.windows[1].est_range = math.nan               # estimate not received
    saved = []
    savefig = plt.Figure.savefig

    def keep(fig, *args, **kwargs):
        saved.append(fig)
        return savefig(fig, *args, **kwargs)

    plt.Figure.savefig = keep
    try:
        plot_run(rec, tmp_path / 'run.png', title='custom title')
    finally:
        plt.Figure.savefig = savefig
    (ax,) = saved[0].axes
    dashed = [line for line in ax.lines if line.get_linestyle() == '--']
    crosses = [line for line in ax.lines if line.get_marker() == 'x']
    assert len(dashed) == 2 and len(crosses) == 2
    assert ax.get_title() == 'custom title'
    labels = ax.get_legend_handles_labels()[1]
    assert {'start', 'end', 'planned first window', 'planned second window'} <= set(labels)


def test_the_scan_poses_are_the_windows_and_the_end():
    rec = _record()
    poses = [Pose2D(*w.pose) for w in rec.windows]
    assert rec.scan_poses() == poses  # not over: no final pose yet
    rec.final_pose = (1.0, -1.3, -0.8)
    assert rec.scan_poses() == [*poses, Pose2D(1.0, -1.3, -0.8)]


def test_the_time_to_the_tag_counts_from_the_first_scan(tmp_path):
    rec = RunRecord((1.2, 0.0), 0.30)
    rec.note_pose(10.0, Pose2D())           # the first command, at 10 s
    rec.note_pose(35.0, Pose2D(1.0, 0.0, 0.0))
    assert rec.elapsed == 25.0 and rec.time_to_tag() == 25.0  # the first scan not known
    rec.first_scan_start = 7.6                 # its scan took 2.4 s
    assert rec.time_to_tag() == pytest.approx(27.4)
    assert '27.4 s of simulated time from its first scan' in rec.summary()
    rec.to_json(tmp_path / 'run.json')
    assert json.loads((tmp_path / 'run.json').read_text())['time_to_tag'] == pytest.approx(27.4)
    rec.first_scan_start = 12.0                # after the first command: not believed
    assert rec.time_to_tag() == 25.0
