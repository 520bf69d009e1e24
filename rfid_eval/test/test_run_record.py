import json
import math

from rfid_core.kinematics import Pose2D
from rfid_eval.run_record import plot_run, RunRecord, window_line, WindowRecord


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


def test_summary_judges_by_the_true_range():
    rec = _record()
    assert rec.elapsed == 30.0
    assert rec.path_length() > 1.3
    assert rec.success == (rec.final_true_range < 0.30)
    assert ('SUCCESS' if rec.success else 'FAILURE') in rec.summary()
    rec.outcome = 'timeout'
    assert not rec.success and 'FAILURE' in rec.summary()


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
