"""Fit the sensor model to recorded scans, by maximum likelihood.

Recordings are a CSV file with a header row and one row per scan of a tag at a known position
relative to the robot::

    x,y,s0,s1,...,s11
    1.20,-0.35,1,1,0,1,1,0,1,1,0,1,1,1

``x``, ``y``: the tag in the base frame at scan time (m, REP 103: x forward, y left).
``s<k>`` (0 or 1): whether the tag was found at read ``k`` of the code in canonical flattened
order, ``k = i_intensity * n_angles + i_angle`` (intensities ascending, angles ascending, i.e.
right to left). The number of ``s`` columns must match the scan plan (12 by default). The
reads' RSSI may follow as ``r0 .. r11`` (dBm; empty or ``nan`` where unknown or not found).

The fit maximises the summed log-likelihood of the recorded codes over the chosen parameters
of the model (bounded Powell search, started from the given model with the read ranges
re-estimated from the data). A hard-edged range table has a piecewise-constant likelihood,
so its ``edge_width`` is kept at least ``MIN_EDGE_WIDTH`` while fitting.

Recordings may also come from a recorded ROS 2 bag (MCAP or sqlite3) of ``rfid/reads``
(RfidRead) and the robot's ground-truth world pose (geometry_msgs/PoseStamped), with the tag at
a known world position: :func:`read_bag_recordings` assembles the reads into scans and pairs
them with poses by the localizer's own :class:`~rfid_localizer.scan_sync.ScanSync`, and
records each scan the robot stood still through, with the tag in the base frame at the scan's
end. Bags are read through :mod:`rfid_core.bag`.

The file ``calibrate`` writes is a calibration: the fitted model's parameters under
``<node>: ros__parameters:`` and, beside them, a ``calibration:`` mapping with how well the
recordings pin the read ranges down (``range_scale``, ``range_scale_stddev``: the posterior
mean and stddev of a range scale of the fitted model, from the profile likelihood of the
recordings; ``n_scans``) and, when the reads carry RSSI, the module's RSSI offset against the
fitted model's reverse link (``rssi_offset_db``, the median of reported minus predicted over
the reads found; ``rssi_residual_stddev_db``; ``n_rssi_reads``). ``localizer_node`` loads it
as its prior (parameter ``calibration_file``, :func:`load_calibration`): the fitted model
replaces the parameters' sensor model, the scale's stddev sets the scale belief's prior and
the offset ``fusion.rssi_offset_db``.

Command line (``main``)::

    calibrate recordings.csv|bag --out localizer_params.yaml [--model range_table|link_budget]
        [--init params.yaml] [--fit ranges,p_miss] [--codebook codebook.yaml]
        [--node-name rfid_localizer]
        [--tag X Y] [--reads-topic rfid/reads] [--pose-topic ground_truth/pose]
        [--save-csv recordings.csv]
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
import csv
from dataclasses import dataclass
import math
from pathlib import Path
import sys

import numpy as np
import yaml

from rfid_core.cli import finite_float, output_problem, positive_float
from rfid_core.equivalent_models import rssi_model_for, ScaledModel
from rfid_core.kinematics import Pose2D, yaw_from_quaternion
from rfid_core.sensor_model import model_from_params, PROB_CLIP, ScanPlan, SensorModel
from rfid_localizer.assembler import Read, RSSI_RANGE_DBM
from rfid_localizer.codebook import Codebook
from rfid_localizer.scan_sync import ReadyScan, ScanSync, SyncConfig

MIN_EDGE_WIDTH = 0.01
# What recordings must hold for a fit to identify the model: enough scans at enough distinct
# positions (to 1 cm), within reach of a reader and not at the antenna itself, and more than
# one code.
MIN_SCANS = 30
MIN_POSITIONS = 10
MAX_TAG_DISTANCE = 100.0  # m
MIN_TAG_DISTANCE = 0.01  # m
# A fitted parameter this close to a bound of the search (share of its range) was not pinned
# by the recordings but stopped by the bound. Lower bounds of the error rates and of a soft
# edge are answers ("no misses", "a hard edge"), not failures.
AT_BOUND = 0.01
BOUNDS_THAT_ARE_ANSWERS = {('p_miss', 0), ('p_false', 0), ('edge_width', 0),
                           ('front_to_back_db', 0)}
# The profile of a range scale: ln(scale) on this grid (the posterior's support)
SCALE_GRID = np.linspace(-0.5, 0.5, 201)
MAX_CALIBRATION_BYTES = 1 << 20  # a calibration is a few hundred bytes
CALIBRATION_KEY = 'calibration'
PLAN_TOLERANCE = 1e-6  # dB and rad: YAML round trips floats exactly, hand-written files not

DEFAULT_FIT = {
    'range_table': ('ranges', 'beam_half_width', 'p_miss', 'p_false', 'edge_width'),
    'link_budget': ('offset_dbm', 'beamwidth', 'front_to_back_db', 'softness_db', 'p_miss',
                    'p_false'),
}

BOUNDS = {
    'ranges': (0.02, 50.0),
    'beam_half_width': (0.02, math.pi),
    'p_miss': (1e-4, 0.45),
    'p_false': (1e-4, 0.45),
    'edge_width': (MIN_EDGE_WIDTH, 2.0),
    'offset_dbm': (-60.0, 60.0),
    'antenna_gain_dbi': (-20.0, 30.0),
    'beamwidth': (0.05, 2.0 * math.pi),
    'front_to_back_db': (0.0, 60.0),
    'tag_gain_dbi': (-20.0, 20.0),
    'tag_sensitivity_dbm': (-60.0, 10.0),
    'softness_db': (0.05, 20.0),
}


@dataclass(frozen=True)
class Recordings:
    """Scans at known tag positions: x, y (N,) and codes (N, n_intensities, n_angles); the
    reads' RSSI (dBm, NaN unknown; the codes' shape) when they carry it."""

    x: np.ndarray
    y: np.ndarray
    codes: np.ndarray
    rssi: np.ndarray | None = None


@dataclass(frozen=True)
class RssiFit:
    """The module's RSSI against a model's reverse link
    (:func:`rfid_core.equivalent_models.rssi_model_for`): reported minus predicted, over the
    reads found with an RSSI."""

    offset_db: float          # median
    residual_stddev_db: float  # about the median
    n_reads: int


# The fewest reads with RSSI an offset is fitted from.
MIN_RSSI_READS = 10


def fit_rssi_offset(rec: Recordings, model: SensorModel) -> RssiFit | None:
    """The RSSI offset of the recordings against ``model`` (None: fewer than
    :data:`MIN_RSSI_READS` reads found with an RSSI). The median, so that a few reads
    through a reflection do not move it."""
    if rec.rssi is None:
        return None
    rssi = np.asarray(rec.rssi, dtype=float)
    valid = np.isfinite(rssi) & np.asarray(rec.codes, dtype=bool)
    if int(valid.sum()) < MIN_RSSI_READS:
        return None
    predicted = rssi_model_for(model).predicted_dbm(np.asarray(rec.x), np.asarray(rec.y))
    e = (rssi - predicted)[valid]
    offset = float(np.median(e))
    return RssiFit(offset, float(np.sqrt(np.mean((e - offset) ** 2))), int(valid.sum()))


@dataclass(frozen=True)
class FitResult:
    """The fitted model and how well it explains the recordings."""

    model: SensorModel
    neg_log_likelihood: float
    initial_neg_log_likelihood: float
    n_scans: int
    success: bool
    message: str


@dataclass(frozen=True)
class ScaleFit:
    """How well recordings pin down the read ranges of a model: the posterior of a range
    scale s of the model (every read range times s) with a flat prior on ln s."""

    range_scale: float  # exp of the posterior mean of ln s
    range_scale_stddev: float  # posterior stddev of ln s (= relative stddev of s)


def fit_scale(rec: Recordings, model: SensorModel) -> ScaleFit:
    """The posterior of a range scale of ``model`` given the recordings, on
    :data:`SCALE_GRID` (its stddev at least the grid step: a hard-edged model's likelihood is
    piecewise constant and the grid its resolution)."""
    codes = np.asarray(rec.codes, dtype=bool)
    ll = np.array([_ll_many(ScaledModel(model, range_scale=math.exp(v)), codes, rec).sum()
                   for v in SCALE_GRID])
    w = np.exp(ll - ll.max())
    w /= w.sum()
    mean = float((w * SCALE_GRID).sum())
    sd = math.sqrt(float((w * (SCALE_GRID - mean) ** 2).sum()))
    step = float(SCALE_GRID[1] - SCALE_GRID[0])
    return ScaleFit(math.exp(mean), max(sd, step))


@dataclass(frozen=True)
class Calibration:
    """A calibration file as the localizer uses it: the model, and the range scale's prior
    (NaN when the file gives none)."""

    model: SensorModel
    range_scale: float = 1.0
    range_scale_stddev: float = math.nan
    rssi_offset_db: float = math.nan  # NaN: the file has none


def scaled_model(model: SensorModel, scale: float) -> SensorModel:
    """``model`` with every read range times ``scale``: a range table's ranges and edges; a
    link budget's transmit power up by 20 log10 scale (free-space forward link)."""
    params = model.to_params()
    if params['model'] == 'range_table':
        params['ranges'] = [float(r) * scale for r in params['ranges']]  # type: ignore
        params['edge_width'] = float(params['edge_width']) * scale  # type: ignore[arg-type]
    else:
        params['offset_dbm'] = float(params['offset_dbm']) + 20.0 * math.log10(scale)  # type: ignore
    return model_from_params(params)


def load_calibration(path: str | Path, plan: ScanPlan | None = None) -> Calibration:
    """A calibration written by ``calibrate`` (or by hand in its format); ValueError with the
    reason if it is unreadable, malformed, or (``plan`` given) for another scan plan.

    A ``range_scale`` other than 1 is folded into the model (:func:`scaled_model`), so the
    scale belief's prior stays about 1 of the returned model.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_CALIBRATION_BYTES:
            raise ValueError(f'{path}: {size} bytes is too big for a calibration')
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f'{path}: cannot read: {exc}') from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: expected a mapping, as calibrate writes')
    nodes = [v['ros__parameters'] for v in doc.values()
             if isinstance(v, dict) and 'ros__parameters' in v]
    if len(nodes) != 1 or not isinstance(nodes[0], dict):
        raise ValueError(f'{path}: expected one <node>: ros__parameters: mapping of model '
                         'parameters')
    try:
        model = model_from_params(dict(nodes[0]))
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{path}: not a sensor model: {exc}') from None
    if plan is not None and not _same_plan(model.plan, plan):
        raise ValueError(f'{path}: calibrated for the scan plan intensities '
                         f'{list(model.plan.intensities_db)} dB, angles '
                         f'{[round(a, 4) for a in model.plan.angles]} rad; the localizer scans '
                         f'{list(plan.intensities_db)} dB, '
                         f'{[round(a, 4) for a in plan.angles]} rad')
    extra = doc.get(CALIBRATION_KEY, {})
    if extra is None:
        extra = {}
    if not isinstance(extra, dict):
        raise ValueError(f'{path}: {CALIBRATION_KEY} must be a mapping')
    scale = _number(extra, 'range_scale', 1.0, path)
    sd = _number(extra, 'range_scale_stddev', math.nan, path)
    if not 0.05 <= scale <= 20.0:
        raise ValueError(f'{path}: range_scale must be in [0.05, 20], got {scale}')
    if not (math.isnan(sd) or 0.0 < sd <= 5.0):
        raise ValueError(f'{path}: range_scale_stddev must be in (0, 5], got {sd}')
    offset = _number(extra, 'rssi_offset_db', math.nan, path)
    if not (math.isnan(offset) or -50.0 <= offset <= 50.0):
        raise ValueError(f'{path}: rssi_offset_db must be in [-50, 50] dB, got {offset}')
    if abs(math.log(scale)) > 1e-9:
        try:
            model = scaled_model(model, scale)
        except ValueError as exc:
            raise ValueError(f'{path}: range_scale {scale}: {exc}') from None
    return Calibration(model, scale, sd, offset)


def _number(extra: Mapping[str, object], key: str, default: float, path: str | Path) -> float:
    v = extra.get(key)
    if v is None:
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f'{path}: {CALIBRATION_KEY}.{key} must be a finite number, got {v!r}')
    return float(v)


def _same_plan(a: ScanPlan, b: ScanPlan) -> bool:
    return (a.shape == b.shape
            and all(abs(x - y) <= PLAN_TOLERANCE for x, y in zip(a.intensities_db,
                                                                 b.intensities_db, strict=True))
            and all(abs(x - y) <= PLAN_TOLERANCE for x, y in zip(a.angles, b.angles,
                                                                 strict=True)))


def read_recordings(path: str | Path, plan: ScanPlan | None = None) -> Recordings:
    """Read a recordings CSV (see the module docstring); ValueError on any bad row."""
    plan = plan if plan is not None else ScanPlan()
    expected = ['x', 'y'] + [f's{k}' for k in range(plan.n_reads)]
    with_rssi = expected + [f'r{k}' for k in range(plan.n_reads)]
    xs, ys, codes, rssis = [], [], [], []
    # utf-8-sig: a spreadsheet's CSV often starts with a byte order mark
    with open(path, newline='', encoding='utf-8-sig') as f:
        reader = csv.reader(f)
        header = next(reader, None)
        names = [h.strip() for h in header] if header is not None else None
        if names == with_rssi:
            expected = with_rssi
        elif names != expected:
            raise ValueError(f'{path}: header must be {",".join(expected)} (then, with RSSI, '
                             f'r0..r{plan.n_reads - 1}), got {header}')
        for line, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(expected):
                raise ValueError(f'{path}:{line}: expected {len(expected)} fields, '
                                 f'got {len(row)}')
            try:
                x, y = float(row[0]), float(row[1])
            except ValueError:
                raise ValueError(f'{path}:{line}: x and y must be numbers') from None
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f'{path}:{line}: x and y must be finite')
            problem = _position_problem(x, y)
            if problem:
                raise ValueError(f'{path}:{line}: {problem}')
            bits = [c.strip() for c in row[2:2 + plan.n_reads]]
            if any(b not in ('0', '1') for b in bits):
                raise ValueError(f'{path}:{line}: read flags must be 0 or 1, got {bits}')
            xs.append(x)
            ys.append(y)
            codes.append(plan.unflatten([b == '1' for b in bits]))
            if expected is with_rssi:
                rssis.append(_rssi_row(row[2 + plan.n_reads:], plan, path, line))
    if not xs:
        raise ValueError(f'{path}: no recordings')
    rssi = np.array(rssis) if rssis else None
    return Recordings(np.array(xs), np.array(ys), np.array(codes, dtype=bool), rssi)


def _position_problem(x: float, y: float) -> str | None:
    r = math.hypot(x, y)
    if r > MAX_TAG_DISTANCE:
        return (f'the tag at ({x:.3g}, {y:.3g}) m is beyond {MAX_TAG_DISTANCE:g} m of the '
                'robot: no reader reads that far')
    if r < MIN_TAG_DISTANCE:
        return (f"the tag at ({x:.3g}, {y:.3g}) m is at the robot's origin (the antenna): "
                'it has no bearing')
    return None


def identification_problem(rec: Recordings) -> str | None:
    """Why the recordings cannot identify a sensor model (too few scans or positions, a
    tag out of reach or at the antenna, a single code), or None."""
    n = len(rec.x)
    if n < MIN_SCANS:
        return f'{n} scan(s): a calibration needs at least {MIN_SCANS}'
    for x, y in zip(rec.x, rec.y, strict=True):
        problem = _position_problem(float(x), float(y))
        if problem:
            return problem
    positions = len({(round(float(x), 2), round(float(y), 2))
                     for x, y in zip(rec.x, rec.y, strict=True)})
    if positions < MIN_POSITIONS:
        return (f'the scans were taken at {positions} distinct tag position(s): a '
                f'calibration needs at least {MIN_POSITIONS}, spread over range and bearing')
    flat = np.asarray(rec.codes, dtype=bool).reshape(n, -1)
    if (flat == flat[0]).all():
        return ('every scan has the same code: the recordings do not vary, nothing can be '
                'fitted (spread the scans from 0 to beyond the longest read range)')
    return None


def bound_problem(result: FitResult, fit: Sequence[str] | None = None) -> str | None:
    """Why a fit did not identify its parameters: one ended at a bound of the search (the
    recordings do not pin it), or None."""
    params = result.model.to_params()
    keys = tuple(fit) if fit is not None else DEFAULT_FIT[str(params['model'])]
    stuck = []
    for k in keys:
        lo, hi = BOUNDS[k]
        values = params[k] if isinstance(params[k], (list, tuple)) else [params[k]]
        margin = AT_BOUND * (hi - lo)
        # Near a small positive lower bound (a 0.25 m read range), a share of the span
        # would be too coarse.
        low_margin = min(margin, 0.5 * lo) if lo > 0 else margin
        for v in values:
            v = float(v)  # type: ignore[arg-type]
            if v <= lo + low_margin and (k, 0) not in BOUNDS_THAT_ARE_ANSWERS:
                stuck.append(f'{k} {v:.4g} at its lower bound {lo:g}')
            elif v >= hi - margin:
                stuck.append(f'{k} {v:.4g} at its upper bound {hi:g}')
    if not stuck:
        return None
    return ('the recordings do not identify the model: ' + ', '.join(stuck)
            + ' (record more scans, spread over range and bearing, or fix these with --fit)')


def _rssi_row(cells: Sequence[str], plan: ScanPlan, path: str | Path, line: int) -> np.ndarray:
    values = []
    for c in cells:
        c = c.strip()
        try:
            v = float(c) if c else math.nan
        except ValueError:
            raise ValueError(f'{path}:{line}: RSSI must be a number or empty, got {c!r}') from None
        if math.isinf(v) or not (math.isnan(v) or RSSI_RANGE_DBM[0] <= v <= RSSI_RANGE_DBM[1]):
            raise ValueError(f'{path}:{line}: RSSI {c} dBm is outside what a reader reports '
                             f'({RSSI_RANGE_DBM[0]:g} to {RSSI_RANGE_DBM[1]:g} dBm)')
        values.append(v)
    return np.array(values, dtype=float).reshape(plan.shape)


def write_recordings(path: str | Path, rec: Recordings, plan: ScanPlan | None = None) -> None:
    """Write recordings in the CSV format :func:`read_recordings` reads."""
    plan = plan if plan is not None else ScanPlan()
    rssi_cols = [f'r{k}' for k in range(plan.n_reads)] if rec.rssi is not None else []
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['x', 'y'] + [f's{k}' for k in range(plan.n_reads)] + rssi_cols)
        for i, (x, y, code) in enumerate(zip(rec.x, rec.y, rec.codes, strict=False)):
            rssi = ([] if rec.rssi is None else
                    ['' if not math.isfinite(v) else repr(float(v))
                     for v in np.asarray(rec.rssi[i], dtype=float).reshape(-1)])
            w.writerow([repr(float(x)), repr(float(y))]
                       + ['1' if b else '0' for b in plan.flatten(code)] + rssi)


BAG_SUFFIXES = ('.mcap', '.db3')
RFID_READ = 'rfid_interfaces/msg/RfidRead'
READ_OK, READ_FAILED = 0, 1  # RfidRead.STATUS_OK, STATUS_FAILED
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'


def is_bag(path: str | Path) -> bool:
    """A rosbag2 directory (with metadata.yaml) or one of its storage files."""
    p = Path(path)
    return (p.is_dir() and (p / 'metadata.yaml').is_file()) or p.suffix in BAG_SUFFIXES


def _topic(name: str) -> str:
    return '/' + name.lstrip('/')


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def read_bag_recordings(path: str | Path, tag_xy: tuple[float, float],
                        plan: ScanPlan | None = None, reads_topic: str = 'rfid/reads',
                        pose_topic: str = 'ground_truth/pose',
                        scan_timeout: float = 5.0) -> tuple[Recordings, dict[str, int]]:
    """Recordings from a bag of RfidRead and ground-truth PoseStamped, the tag at world
    ``tag_xy``; also the counts of what was left out (dropped reads, incomplete scans,
    scans the robot moved through or that have no pose). ValueError if nothing is usable.

    The reads and poses go through the localizer's :class:`ScanSync` in the bag's order,
    its clock the bag's receive times (so receive times and header stamps must be on one
    clock, as the project's bag_recorder writes them); a scan waits for poses until the end
    of the bag, and is kept only if the robot stood still from its start to its end.
    """
    from rfid_core.bag import make_typestore, read_messages
    plan = plan if plan is not None else ScanPlan()
    tx, ty = (float(v) for v in tag_xy)
    if not (math.isfinite(tx) and math.isfinite(ty)):
        raise ValueError('the tag position must be finite')
    wanted = {_topic(reads_topic): RFID_READ, _topic(pose_topic): POSE_STAMPED}
    sync = ScanSync(plan, SyncConfig(scan_timeout=scan_timeout, odom_wait=math.inf,
                                     require_pose=True, require_start_pose=True))
    ready: list[ReadyScan] = []
    skipped: dict[str, int] = {'bad_pose': 0, 'bad_read': 0}
    seen: dict[str, set[str]] = {}
    try:
        for m in read_messages(path, wanted, make_typestore()):
            seen.setdefault(m.topic, set()).add(m.msgtype)
            if wanted[m.topic] != m.msgtype:
                continue
            now = m.stamp_ns * 1e-9
            ready += sync.tick(now).scans
            msg = m.msg
            if m.msgtype == POSE_STAMPED:
                p, q = msg.pose.position, msg.pose.orientation
                if not all(math.isfinite(v) for v in (p.x, p.y, q.x, q.y, q.z, q.w)):
                    skipped['bad_pose'] += 1
                    continue
                pose = Pose2D(p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
                ready += sync.add_odom(_seconds(msg.header.stamp), pose, now).scans
                continue
            if msg.status not in (READ_OK, READ_FAILED):
                skipped['bad_read'] += 1
                continue
            read = Read(msg.scan_id, msg.index, msg.count, msg.intensity_db, msg.angle,
                        msg.status == READ_OK, bool(msg.found), _seconds(msg.header.stamp),
                        float(msg.rssi))
            ready += sync.add_read(read, now).scans
        ready += sync.finish().scans
    except Exception as exc:
        raise ValueError(f'{path}: cannot read the bag: {exc}') from None
    if any(wanted[t] not in seen.get(t, ()) for t in wanted):
        have = sorted(f'{t} ({", ".join(sorted(types))})' for t, types in seen.items())
        raise ValueError(f'{path}: needs {sorted(wanted)} of types '
                         f'{sorted(wanted.values())}; the bag has {have or "neither"}')
    a = sync.assembler
    skipped.update({f'dropped.{k}': v for k, v in a.dropped.items()})
    skipped.update({k: v for k, v in sync.counters.items() if k.startswith('dropped.')})
    skipped.update({f'incomplete.{k}': v for k, v in a.incomplete.items()})
    skipped['bad_pose'] += sync.counters['bad_odom'] + sync.counters['odom_out_of_order']
    skipped['moved'] = sync.counters['moving_scans']
    skipped['no_pose'] = sync.counters['odom_lag']
    xs, ys, codes, rssis = [], [], [], []
    for r in ready:
        end = r.pose
        if end is None:  # never: the synchroniser requires a pose
            continue
        dx, dy = tx - end.x, ty - end.y
        c, s = math.cos(end.yaw), math.sin(end.yaw)
        xs.append(c * dx + s * dy)
        ys.append(-s * dx + c * dy)
        codes.append(r.scan.code)
        rssis.append(np.full(plan.shape, np.nan) if r.scan.rssi is None
                     else np.asarray(r.scan.rssi, dtype=float).reshape(plan.shape))
    if not xs:
        raise ValueError(f'{path}: no complete scan with a ground-truth pose ({skipped})')
    rssi = np.array(rssis)
    return Recordings(np.array(xs), np.array(ys), np.array(codes, dtype=bool),
                      rssi if np.isfinite(rssi).any() else None), skipped


def _initial_ranges(rec: Recordings, plan: ScanPlan) -> list[float]:
    # per intensity, the range threshold that best splits "found at any angle" from not,
    # among the tags within the span of antenna angles (where every beam can reach)
    r = np.hypot(rec.x, rec.y)
    bearing = np.arctan2(rec.y, rec.x)
    front = (bearing >= plan.angles[0]) & (bearing <= plan.angles[-1])
    use = np.flatnonzero(front) if np.count_nonzero(front) >= 20 else np.arange(r.size)
    order = use[np.argsort(r[use])]
    rs = r[order]
    out = []
    for i in range(plan.n_intensities):
        found = rec.codes[order, i, :].any(axis=1)
        # errors if the threshold sits after sample j: misses beyond plus false reads within
        miss_after = np.concatenate([[found.sum()], found.sum() - np.cumsum(found)])
        false_within = np.concatenate([[0], np.cumsum(~found)])
        j = int(np.argmin(miss_after + false_within))
        if j == 0:
            out.append(float(rs[0]))
        elif j == rs.size:
            out.append(float(rs[-1]))
        else:
            out.append(float(0.5 * (rs[j - 1] + rs[j])))
    return list(np.maximum.accumulate(np.maximum(out, BOUNDS['ranges'][0])))


def fit_model(rec: Recordings, initial: SensorModel | Mapping[str, object],
              fit: Sequence[str] | None = None, max_iterations: int = 4000) -> FitResult:
    """Maximum-likelihood fit of ``fit`` parameters of ``initial`` to the recordings."""
    params = dict(initial.to_params() if isinstance(initial, SensorModel) else initial)
    model0 = model_from_params(params)
    params = model0.to_params()
    kind = str(params['model'])
    keys = tuple(fit) if fit is not None else DEFAULT_FIT[kind]
    unknown = [k for k in keys if k not in params or k not in BOUNDS]
    if unknown:
        raise ValueError(f'cannot fit {unknown} of a {kind} model; fittable: '
                         f'{sorted(k for k in BOUNDS if k in params)}')
    codes = np.asarray(rec.codes, dtype=bool)
    n = codes.shape[0]
    if n == 0 or codes.shape[1:] != model0.plan.shape or rec.x.shape != (n,) \
            or rec.y.shape != (n,):
        raise ValueError('recordings do not match the model scan plan')
    if kind == 'range_table' and 'ranges' in keys:
        params['ranges'] = _initial_ranges(rec, model0.plan)
    nll0 = float(-_ll_many(model0, codes, rec).sum())
    stages: list[float | None] = [None]
    restore_edge = None
    if kind == 'range_table' and 'edge_width' in keys:
        params['edge_width'] = max(float(params['edge_width']), 0.05)  # type: ignore[arg-type]
    elif kind == 'range_table' and float(params['edge_width']) < MIN_EDGE_WIDTH:  # type: ignore
        # a hard edge gives no slope to follow: fit with ever harder soft edges, then
        # report the hard one
        restore_edge = params['edge_width']
        stages = [0.1, 0.03, MIN_EDGE_WIDTH]
    message, success = '', True
    others = tuple(k for k in keys if k != 'ranges')
    if kind == 'range_table' and 'ranges' in keys and others:
        # the error rates first, with the data's ranges: started at zero error rates the
        # search may rather push a range beyond the data and call every read there a miss
        params, success, message = _powell(params, others, codes, rec, max_iterations)
    for edge in stages:
        if edge is not None:
            params['edge_width'] = edge
        params, ok, message = _powell(params, keys, codes, rec, max_iterations)
        success = success and ok
    if restore_edge is not None:
        params['edge_width'] = restore_edge
    best = model_from_params(params)
    nll_best = float(-_ll_many(best, codes, rec).sum())
    return FitResult(best, nll_best, nll0, n, success, message)


def _powell(params: dict[str, object], keys: Sequence[str], codes: np.ndarray,
            rec: Recordings, max_iterations: int) -> tuple[dict[str, object], bool, str]:
    layout: list[tuple[str, int]] = []
    x0: list[float] = []
    bounds: list[tuple[float, float]] = []
    for k in keys:
        v = params[k]
        lo, hi = BOUNDS[k]
        if k == 'ranges':
            # the first range and the non-negative steps between ranges keep them ordered
            rs = [min(max(float(r), lo), hi) for r in v]  # type: ignore[union-attr]
            for idx, item in enumerate(rs):
                layout.append((k, idx))
                x0.append(item if idx == 0 else max(item - rs[idx - 1], 0.0))
                bounds.append((lo, hi) if idx == 0 else (0.0, hi))
            continue
        layout.append((k, -1))
        x0.append(min(max(float(v), lo), hi))  # type: ignore[arg-type]
        bounds.append((lo, hi))
    # search directions that move one range at a time (its step up, the next step down)
    direc = np.eye(len(x0))
    for i, (k, idx) in enumerate(layout):
        if k == 'ranges' and i + 1 < len(layout) and layout[i + 1] == (k, idx + 1):
            direc[i, i + 1] = -1.0

    def build(vec: np.ndarray) -> dict[str, object]:
        p = dict(params)
        for (k, idx), val in zip(layout, vec, strict=False):
            if idx < 0:
                p[k] = float(val)
            else:
                seq = list(p[k])  # type: ignore[call-overload]
                seq[idx] = float(val) + (seq[idx - 1] if idx > 0 else 0.0)
                p[k] = seq
        return p

    def nll(vec: np.ndarray) -> float:
        try:
            m = model_from_params(build(vec))
        except ValueError:
            return 1e30
        return -float(_ll_many(m, codes, rec).sum())

    from scipy.optimize import minimize  # here: the localizer loads calibrations without it

    start = np.array(x0)
    res = minimize(nll, start, method='Powell', bounds=bounds,
                   options={'maxiter': max_iterations, 'xtol': 1e-4, 'ftol': 1e-9,
                            'direc': direc})
    # a bounded Powell line search can end above its start on a rugged likelihood
    best = res.x if res.fun <= nll(start) else start
    return build(best), bool(res.success), str(res.message)


def _ll_many(model: SensorModel, codes: np.ndarray, rec: Recordings) -> np.ndarray:
    # log P(code_n | x_n, y_n) per recording
    p = np.clip(model.p_found(rec.x, rec.y), PROB_CLIP, 1.0 - PROB_CLIP)
    return np.where(codes, np.log(p), np.log1p(-p)).sum(axis=(1, 2))


def empirical_codebook(rec: Recordings, model: SensorModel, min_count: int = 3) -> Codebook:
    """A codebook of the codes actually recorded, nominal points from their positions.

    Read errors make rare variants of every real code. A code becomes a cell only if it was
    recorded at least ``min_count`` times and not so rarely that it is explained as a
    variant of a code one read away: a code seen ``n`` times has about ``q n`` one-error
    variants, ``q`` the larger of the model's ``p_miss`` and ``p_false``, and a code seen no
    more than ``q n + 3 sqrt(q n)`` times next to it is taken for one. The scans of the
    dropped codes go to their most likely remaining cell, so that frequencies still sum to
    one with the not-found share.
    """
    if isinstance(min_count, bool) or not isinstance(min_count, int) or min_count < 1:
        raise ValueError(f'min_count must be an int >= 1, got {min_count!r}')
    plan = model.plan
    flat = np.asarray(rec.codes, dtype=bool).reshape(len(rec.x), plan.n_reads)
    uniq, inverse, counts = np.unique(flat, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    nonzero = uniq.any(axis=1)
    distance = (uniq[:, None, :] != uniq[None, :, :]).sum(axis=2)
    q = max(model.p_miss, model.p_false)
    variants = q * counts + 3.0 * np.sqrt(q * counts)
    dominated = ((distance == 1) & (counts[:, None] <= variants[None, :])).any(axis=1)
    keep = nonzero & (counts >= min_count) & ~dominated
    kept_rows = np.flatnonzero(np.isin(inverse, np.flatnonzero(keep)) | ~nonzero[inverse])
    if not keep.any():
        return Codebook.from_samples(plan, rec.x, rec.y, rec.codes, model.p_miss,
                                     model.p_false)
    base = Codebook.from_samples(plan, rec.x[kept_rows], rec.y[kept_rows], flat[kept_rows],
                                 model.p_miss, model.p_false)
    relabelled = flat.copy()
    for u in np.flatnonzero(nonzero & ~keep):
        cell = base.decode(uniq[u]).cell
        if cell is not None:
            relabelled[inverse == u] = cell.code
    return Codebook.from_samples(plan, rec.x, rec.y, relabelled, model.p_miss, model.p_false)


def _plain(value: object) -> object:
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)
    return value


def write_params_yaml(path: str | Path, model: SensorModel,
                      node_name: str = 'rfid_localizer', scale: ScaleFit | None = None,
                      n_scans: int | None = None, rssi: RssiFit | None = None) -> None:
    """Write the model's parameters as a ROS 2 parameters file for ``node_name``; with
    ``scale`` (and ``rssi``), also the ``calibration`` mapping (see the module docstring)."""
    params = {k: _plain(v) for k, v in model.to_params().items()}
    doc: dict[str, object] = {node_name: {'ros__parameters': params}}
    if scale is not None:
        extra: dict[str, object] = {'range_scale': float(scale.range_scale),
                                    'range_scale_stddev': float(scale.range_scale_stddev)}
        if n_scans is not None:
            extra['n_scans'] = int(n_scans)
        if rssi is not None:
            extra.update(rssi_offset_db=round(rssi.offset_db, 3),
                         rssi_residual_stddev_db=round(rssi.residual_stddev_db, 3),
                         n_rssi_reads=rssi.n_reads)
        doc[CALIBRATION_KEY] = extra
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False))


def load_params_yaml(path: str | Path) -> dict[str, object]:
    """Model parameters from a flat YAML dict or a ROS 2 parameters file (first node)."""
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: expected a mapping')
    for value in doc.values():
        if isinstance(value, dict) and 'ros__parameters' in value:
            doc = value['ros__parameters']
            break
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: ros__parameters must be a mapping')
    if any(str(k).startswith(SENSOR_PREFIX) for k in doc):
        return node_model_params(doc, path)
    return dict(doc)


SENSOR_PREFIX = 'sensor.'


def node_model_params(values: Mapping[str, object], path: str | Path = '') -> dict[str, object]:
    """The model parameters of a node's own parameters file (the reader's or localizer's
    YAML, ``sensor.*`` among its other parameters): the model the node builds from them,
    ``sensor.levels`` and ``sensor.reader`` included, the others' defaults the localizer's."""
    from rfid_ros.sensor_params import BELIEF_SENSOR_PARAMS, sensor_model_from
    merged: dict[str, object] = {p.name: p.default for p in BELIEF_SENSOR_PARAMS}
    merged.update({str(k): v for k, v in values.items() if str(k).startswith(SENSOR_PREFIX)})
    merged = {k: list(v) if isinstance(v, tuple) else v for k, v in merged.items()}
    try:
        return dict(sensor_model_from(merged).to_params())
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{path}: its sensor.* parameters are not a sensor model: {exc}') \
            from None


def installed_model() -> SensorModel:
    """The sensor model the system ships (the localizer's defaults: 8 levels)."""
    return model_from_params(node_model_params({}))


def bag_scan_plan(path: str | Path, reads_topic: str = 'rfid/reads') -> ScanPlan:
    """The scan plan the reads of a bag were taken with (their intensities and angles);
    ValueError when the reads do not make one plan."""
    from rfid_core.bag import make_typestore, read_messages
    intensities: set[float] = set()
    angles: set[float] = set()
    counts: set[int] = set()
    try:
        for m in read_messages(path, [_topic(reads_topic)], make_typestore()):
            if m.msgtype != RFID_READ or m.msg.status not in (READ_OK, READ_FAILED):
                continue
            if not (math.isfinite(m.msg.intensity_db) and math.isfinite(m.msg.angle)):
                continue
            intensities.add(round(float(m.msg.intensity_db), 3))
            angles.add(round(float(m.msg.angle), 3))
            counts.add(int(m.msg.count))
    except Exception as exc:
        raise ValueError(f'{path}: cannot read the bag: {exc}') from None
    if not intensities:
        raise ValueError(f'{path}: no RfidRead on {_topic(reads_topic)} to take the scan '
                         'plan from (give --init)')
    plan = ScanPlan(sorted(intensities), sorted(angles))
    if counts != {plan.n_reads}:
        raise ValueError(f'{path}: the reads do not make one scan plan ({len(intensities)} '
                         f'intensities x {len(angles)} angles, scans of {sorted(counts)} '
                         'reads): give --init')
    # The plan as the system writes it, where it is that one (the reads carry float32).
    for known in (installed_model().plan, ScanPlan()):
        if _same_plan_within(known, plan, 1e-3):
            return known
    return plan


def _csv_reads(path: str | Path) -> int:
    """The number of ``s<k>`` columns of a recordings CSV's header (0 if unreadable)."""
    try:
        with open(path, newline='', encoding='utf-8-sig') as f:
            header = next(csv.reader(f), [])
    except (OSError, UnicodeDecodeError, csv.Error):
        return 0
    return sum(1 for h in header if h.strip().startswith('s') and h.strip()[1:].isdigit())


def _same_plan_within(a: ScanPlan, b: ScanPlan, tolerance: float) -> bool:
    return (a.shape == b.shape
            and np.allclose(a.intensities_db, b.intensities_db, atol=tolerance, rtol=0)
            and np.allclose(a.angles, b.angles, atol=tolerance, rtol=0))


def initial_for_plan(plan: ScanPlan) -> SensorModel:
    """A starting model for recordings of ``plan`` (its ranges are estimated from the data
    by the fit): the installed model for its plan, else a range table over the plan."""
    for model in (installed_model(), model_from_params({})):
        if _same_plan_within(model.plan, plan, 1e-9):
            return model
    n = plan.n_intensities
    return model_from_params({'intensities_db': list(plan.intensities_db),
                              'angles': list(plan.angles),
                              'ranges': [float(v) for v in np.linspace(1.0, 4.0, n)]})


def main(argv: Sequence[str] | None = None) -> int:
    """Fit a sensor model to recordings (a CSV or a ROS 2 bag) and write a localizer
    parameters file."""
    ap = argparse.ArgumentParser(prog='calibrate', description=main.__doc__,
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('recordings', help='CSV: x,y,s0..s11 (see the module docs), or a ROS 2 '
                    'bag (directory, .mcap or .db3) of RfidRead and ground-truth poses')
    ap.add_argument('--out', required=True, help='parameters YAML to write')
    ap.add_argument('--model', choices=sorted(DEFAULT_FIT), default=None,
                    help="model to fit (default: the --init file's, else range_table)")
    ap.add_argument('--init', help='starting parameters YAML (flat or ROS 2 params file)')
    ap.add_argument('--fit', help='comma-separated parameters to fit (default: per model)')
    ap.add_argument('--codebook', help='also write the empirical codebook YAML here')
    ap.add_argument('--node-name', default='rfid_localizer')
    bag = ap.add_argument_group('bags')
    bag.add_argument('--tag', nargs=2, type=finite_float, metavar=('X', 'Y'),
                     help='world position of the tag (m); required for a bag')
    bag.add_argument('--reads-topic', default='rfid/reads', help='RfidRead topic')
    bag.add_argument('--pose-topic', default='ground_truth/pose',
                     help='geometry_msgs/PoseStamped topic of the robot world pose')
    bag.add_argument('--scan-timeout', type=positive_float, default=5.0,
                     help='a scan with no new read for this long is dropped (s)')
    bag.add_argument('--save-csv', help="also write the bag's recordings as CSV here")
    args = ap.parse_args(argv)
    # Everything that can be refused is refused before the (slow) fit.
    problem = None if Path(args.recordings).exists() else f'{args.recordings} does not exist'
    for flag in ('out', 'codebook', 'save_csv'):
        if problem is None and getattr(args, flag):
            problem = output_problem(getattr(args, flag), f'--{flag.replace("_", "-")}')
    if problem is None and args.init and not Path(args.init).is_file():
        problem = f'--init: {args.init} does not exist'
    if problem:
        print(f'calibrate: error: {problem}', file=sys.stderr)
        return 2
    try:
        params: dict[str, object] = load_params_yaml(args.init) if args.init else {}
        if args.model is not None and params.get('model', args.model) != args.model:
            params = {k: v for k, v in params.items() if k in ('intensities_db', 'angles')}
        if args.model is not None:
            params['model'] = args.model
        initial = model_from_params(params)
        if is_bag(args.recordings):
            if args.tag is None:
                raise ValueError('a bag needs --tag X Y, the world position of the tag')
            if not args.init:
                # The plan the bag's reads were taken with (the shipped 8 levels, ...).
                initial = initial_for_plan(bag_scan_plan(args.recordings, args.reads_topic))
                if args.model is not None and args.model != initial.to_params()['model']:
                    initial = model_from_params({
                        'model': args.model, 'intensities_db': list(initial.plan.intensities_db),
                        'angles': list(initial.plan.angles)})
            rec, skipped = read_bag_recordings(args.recordings, tuple(args.tag), initial.plan,
                                               args.reads_topic, args.pose_topic,
                                               args.scan_timeout)
            left_out = {k: v for k, v in skipped.items() if v}
            print(f'{len(rec.x)} scans from the bag; left out: {left_out or "nothing"}')
            if args.save_csv:
                write_recordings(args.save_csv, rec, initial.plan)
        else:
            if not args.init and _csv_reads(args.recordings) == installed_model().plan.n_reads:
                initial = initial_for_plan(installed_model().plan)  # the shipped 8 levels
            rec = read_recordings(args.recordings, initial.plan)
        fit = [k.strip() for k in args.fit.split(',') if k.strip()] if args.fit else None
        problem = identification_problem(rec)
        if problem:
            raise ValueError(f'{args.recordings}: {problem}; no calibration written')
        result = fit_model(rec, initial, fit)
        problem = bound_problem(result, fit)
        if problem:
            raise ValueError(f'{args.recordings}: {problem}; no calibration written')
        scale = fit_scale(rec, result.model)
        rssi = fit_rssi_offset(rec, result.model)
        write_params_yaml(args.out, result.model, args.node_name, scale, result.n_scans, rssi)
        if args.codebook:
            empirical_codebook(rec, result.model).to_yaml(args.codebook)
    except (OSError, ValueError) as exc:
        print(f'calibrate: error: {exc}', file=sys.stderr)
        return 2
    print(f'{result.n_scans} scans; -log L {result.initial_neg_log_likelihood:.1f} -> '
          f'{result.neg_log_likelihood:.1f} ({result.message})')
    for k, v in result.model.to_params().items():
        print(f'  {k}: {_plain(v)}')
    print(f'  range scale: {scale.range_scale:.3f} +- {scale.range_scale_stddev:.3f} '
          "(ln stddev; the localizer's scale prior when it loads this file)")
    if rssi is None:
        print('  RSSI offset: not fitted (the recordings carry RSSI on fewer than '
              f'{MIN_RSSI_READS} reads found)')
    else:
        print(f'  RSSI offset: {rssi.offset_db:+.1f} dB against the model, residual '
              f'{rssi.residual_stddev_db:.1f} dB over {rssi.n_reads} reads '
              '(fusion.rssi_offset_db when the localizer loads this file)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
