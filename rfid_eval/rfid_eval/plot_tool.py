"""plot_run: draw one approach from a recorded bag or from the evaluator's JSON (ROS-free).

    python3 -m rfid_eval.plot_tool <bag dir | evaluator json> [--run N] -o out.png

A bag (written by bag_recorder) gives the whole run: the true path, every estimate, both
windows of every plan and the outcome of the planner's STOP; the tag position and the stop
radius come from the bag's metadata or from --target / --eps. An evaluator JSON
(`python3 -m rfid_eval.evaluate ... --json F`) holds many runs; --run picks one. Its windows
are the same records, second planned window included; its path joins the scan poses.
The figure is run_record.plot_run's, the one approach_monitor writes as run.png.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys

from rfid_core.cli import finite_problem, output_problem, write_atomically
from rfid_core.kinematics import Pose2D
from rfid_core.run_data import read_run, RunData, STOP
from rfid_core.run_monitor import RunMonitor
from rfid_core.run_record import plot_run, RunRecord, WindowRecord
from rfid_eval.evaluate import Scenario


def record_from_bag(data: RunData, target: tuple[float, float] | None = None,
                    eps: float | None = None) -> RunRecord:
    """The RunRecord of a bag's run, as approach_monitor keeps it live: the bag's true
    poses, estimates and commands in time order through the same
    :class:`~rfid_core.run_monitor.RunMonitor`. A run without the STOP that ends an approach
    ends at its last STOP ('stopped'), else it is 'unfinished'.

    ``target`` / ``eps`` override the bag's metadata; ValueError if the tag is unknown.
    """
    target = target if target is not None else data.target
    if target is None:
        raise ValueError('the tag position is not in the bag: give it with --target X Y')
    monitor = RunMonitor(target, float(eps if eps is not None else data.eps))
    # At one stamp the pose comes first: the record's pose of a command is the last one
    # stamped at or before it.
    events = sorted([(p.t, 0, k) for k, p in enumerate(data.truth)]
                    + [(e.t, 1, k) for k, e in enumerate(data.estimates)]
                    + [(c.t, 2, k) for k, c in enumerate(data.commands)])
    for _, kind, k in events:
        if monitor.done:
            break
        if kind == 0:
            monitor.pose(data.truth[k])
        elif kind == 1:
            monitor.estimate(data.estimates[k])
        else:
            monitor.command(data.commands[k])
    if not monitor.done:
        stops = [c for c in data.commands if c.mode == STOP]
        end = stops[-1].t if stops else math.inf
        monitor.finish(*(('stopped', stops[-1].reason) if stops
                         else ('unfinished', 'no final STOP in the recording')))
        last = data.truth_at(end) if math.isfinite(end) else None
        if last is not None and monitor.started:
            monitor.end_at(end)
            monitor.record.final_pose = (last.x, last.y, last.yaw)
    return monitor.record


def record_from_evaluator(doc: dict, run: int = 0) -> RunRecord:
    """The RunRecord of run ``run`` of an evaluator JSON document; IndexError / ValueError
    when there is no such run or it is malformed."""
    runs = doc.get('runs') if isinstance(doc, dict) else None
    if not isinstance(runs, list) or not runs:
        raise ValueError('not an evaluator JSON: no runs')
    if not 0 <= run < len(runs):
        raise IndexError(f'run {run} out of range: the file has {len(runs)} runs')
    scenario = doc.get('scenario') or {}
    window = float(scenario.get('window', Scenario.window))
    r = runs[run]
    try:
        record = RunRecord((float(r['target'][0]), float(r['target'][1])),
                           float(scenario.get('eps', Scenario.eps)))
        for w in r['log']:
            pose = tuple(float(v) for v in w['pose'])
            k = int(w['window'])
            record.windows.append(WindowRecord(
                k, float(w.get('time', (k - 1) * window)), int(w.get('scan_id', k)),
                float(w['est_range']), float(w['est_bearing']),
                float(w['est_range_stddev']), float(w['est_bearing_stddev']),
                float(w['heading']), float(w['distance']),
                float(w.get('next_heading', math.nan)), float(w.get('next_distance', math.nan)),
                float(w['true_range']), float(w['true_bearing']), pose))
            record.note_pose(record.windows[-1].time, Pose2D(*pose))
        final = Pose2D(*(float(v) for v in r['final_pose']))
        record.note_pose(float(r.get('travel_time', len(record.windows) * window)), final)
        record.final_pose = (final.x, final.y, final.yaw)
        record.closest_approach = float(r.get('closest_approach', record.closest_approach))
        record.final_true_range = float(r.get('final_range', record.final_true_range))
        outcome = str(r.get('outcome', ''))
    except (KeyError, TypeError, ValueError, IndexError) as err:
        raise ValueError(f'run {run} is malformed: {err!r}') from None
    record.outcome = 'arrived' if outcome == 'arrived' else 'stopped'
    record.reason = '' if outcome == 'arrived' else outcome
    return record


def run_summary(record: RunRecord, plot: Path | None = None, bag: Path | None = None) -> str:
    """One plain-English paragraph on the run and where its plot and bag are."""
    verdict = ('reached the tag' if record.success
               else f'did not reach the tag ({record.outcome}'
                    f'{": " + record.reason if record.reason else ""})')
    inside = 'inside' if record.final_true_range < record.eps else 'outside'
    text = (f'The robot {verdict} in {len(record.windows)} windows and '
            f'{record.time_to_tag():.1f} s of simulated time from its first scan. It ended '
            f'{record.final_true_range:.2f} m from the tag, {inside} the stop radius of '
            f'{record.eps:.2f} m; its closest approach was {record.closest_approach:.2f} m '
            f'and it drove a path of {record.path_length():.2f} m.')
    where = [f'the plot is {plot}' if plot else '', f'the bag is {bag}' if bag else '']
    where = [w for w in where if w]
    if where:
        # Only the first letter: str.capitalize() would lowercase the paths.
        joined = ' and '.join(where)
        text += ' ' + joined[0].upper() + joined[1:] + '.'
    return text


def load(source: Path, run: int = 0, target: tuple[float, float] | None = None,
         eps: float | None = None) -> RunRecord:
    """A RunRecord from a bag directory (or its .mcap / .db3) or an evaluator JSON."""
    if source.is_file() and source.suffix == '.json':
        return record_from_evaluator(json.loads(source.read_text()), run)
    return record_from_bag(read_run(source), target, eps)


def source_problem(source: Path) -> str | None:
    """Why ``source`` is not something plot_run reads (a bag or an evaluator JSON), or None."""
    if not source.exists():
        return f'{source} does not exist'
    if source.is_dir():
        return None if (source / 'metadata.yaml').is_file() else \
            f'{source} is a folder but not a bag (no metadata.yaml)'
    if source.suffix not in ('.json', '.mcap', '.db3', '.yaml'):
        return f'{source}: not a bag (folder, .mcap, .db3) or an evaluator JSON'
    return None


# Figure formats by the output's suffix (matplotlib's savefig picks the format from it and
# adds .png to a name without one, so the plot would not be where it was asked for).
IMAGE_SUFFIXES = ('.png', '.pdf', '.svg')


def output_format_problem(path: Path) -> str | None:
    """Why ``path`` is not the name of a figure plot_run writes, or None."""
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        return (f'--output {path}: the name must end in {", ".join(IMAGE_SUFFIXES)} (the '
                "figure's format)")
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_eval plot_run`: exit 0, 1 when the figure cannot be
    written, 2 on a bad argument or source, 130 on Ctrl-C."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print('plot_run: interrupted', file=sys.stderr)
        return 130


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('source', type=Path, help='bag directory (or .mcap) or evaluator JSON')
    ap.add_argument('--run', type=int, default=0, help='which run of an evaluator JSON')
    ap.add_argument('-o', '--output', type=Path, default=Path('run.png'), help='PNG to write')
    ap.add_argument('--target', nargs=2, type=float, metavar=('X', 'Y'),
                    help='tag in the world frame (m), when the bag does not say')
    ap.add_argument('--eps', type=float, help='stop radius (m), when the bag does not say')
    args = ap.parse_args(argv)
    if args.eps is not None and not (math.isfinite(args.eps) and args.eps > 0.0):
        ap.error('--eps must be positive')
    problem = (source_problem(args.source) or finite_problem(args.target, '--target')
               or output_format_problem(args.output)
               or output_problem(args.output, '--output', make_dirs=True))
    if problem:
        ap.error(problem)
    try:
        record = load(args.source, args.run, tuple(args.target) if args.target else None,
                      args.eps)
    except (OSError, ValueError, IndexError, json.JSONDecodeError) as err:
        print(f'plot_run: {args.source}: {err}', file=sys.stderr)
        return 2
    status = 'SUCCESS' if record.success else 'FAILURE'
    title = (f'{status}: {record.outcome}{" (" + record.reason + ")" if record.reason else ""}'
             f', {len(record.windows)} windows, final range {record.final_true_range:.2f} m')
    try:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(args.output, lambda tmp: plot_run(record, tmp, title))
    except OSError as err:
        print(f'plot_run: cannot write {args.output}: {err.strerror or err}', file=sys.stderr)
        return 1
    print(run_summary(record, args.output,
                      None if args.source.suffix == '.json' else args.source))
    return 0


if __name__ == '__main__':
    sys.exit(main())
