"""Headless evaluator: the closed loop in-process without ROS, from the nodes' own modules.

One run: the robot starts at the origin facing +x, the tag is static at (x, y). Each window
the reader scans from the robot's true pose with the run's *truth* reader, the localizer's
estimator (with its own *belief* model) updates from the code and the odometry pose, the
planner decides (:class:`rfid_mpc_planner.approach.ApproachCore`, the object planner_node
adapts, fed the scan as that node feeds it: stamped at the scan, which starts when the last
window ends, so it passes the same window gate) and the command's window is executed as
in the processes: the motion executor's core (:class:`rfid_motion.executor_core
.ExecutorCore`, what motion_executor adapts) closes the loop on odometry and sends
velocities to the differential-drive base (:class:`wmr_sim.diff_drive.DiffDriveBase`, what
wmr_sim_node steps), both ticked at the same rate on simulated time; the next scan starts
once the base stands still. Thousands of approaches take minutes. :meth:`Evaluator.replay`
gives the commands of the same localizer and planner for scans at given poses (a recorded
run's, without a base in the loop).

The truth (:attr:`Scenario.truth`) is a spec of :mod:`rfid_eval.truths` (``--truth`` on the
command line: ``scale:0.8``, ``per-tag:2``, ``link-budget``, ``realistic``, and readers
written from the link budget rather than the belief, ``physical-typical``...), a
:class:`~rfid_core.sensor_model.SensorModel` or a ``TruthFactory``; the factory is called
once per run with ``np.random.default_rng([seed, 7])``, a stream of its own, so a truth drawn
per run does not shift the reads' stream. ``mismatch`` scales every read range of it by
``1 + mismatch``. The belief is the range table of the scenario's ``levels``
(:func:`rfid_core.sensor_model.level_set`; 4: the paper's; 0, the default: the reader's own,
:data:`DEFAULT_LEVELS` for the default reader) with its p_miss, p_false and
``belief_edge_width``; the nominal truth is the same reader with hard edges; the planner's
probe edges are its read ranges.

With ``rssi`` (``--rssi``) the reads carry RSSI the way the M100 reports it (the truth
reader's :meth:`~rfid_sim.truth_readers.TruthReader.sample_with_rssi`: the reverse-link budget
at the geometry that decided the read, noise, whole dBm) and the localizer (fused or
adaptive) uses it (its ``use_rssi``). The RSSI noise is drawn from a stream of its own
(``default_rng([seed, 11])``), so a run with RSSI reads the same codes as without it.

The planner settings of a :class:`Scenario` default to the planner's own
(:class:`rfid_mpc_planner.config.MpcConfig` and :class:`~rfid_mpc_planner.approach
.ApproachSettings`); :meth:`Scenario.planner_settings` makes the core's settings from them.

Besides the planner's modes ('paper', 'free', 'robust', 'active'), ``mode='naive'`` is a
baseline with no MPC and no safety clamp: aim at the estimate and drive all the way,
``heading = bearing``, ``distance = range - eps / 2`` clipped to the window's reach
(``planner_max_speed * window``), and stop once the estimate is inside eps. A tag not seen
is searched for as the planner does.

The reader (:attr:`Scenario.reader`, ``--reader``) is a preset of :mod:`rfid_core.readers`:
the belief and the nominal truth are that reader, and in active mode the planner's probe
edges are its read ranges. Besides the localizer's methods, ``method='oracle'``
(:mod:`rfid_eval.oracle`) is the paper's simulation assumption: the true position plus an
error bounded by the grid's cell size there, ``oracle_error`` times half its smaller side.

Run ``python3 -m rfid_eval.evaluate --help`` (or the installed ``evaluate`` executable).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
import json
import math
from pathlib import Path
import sys
from typing import Any

import numpy as np

from rfid_core import sensor_model
from rfid_core.cli import finite_problem, integer_in, output_problem, write_atomically
from rfid_core.geometry import AntennaMount
from rfid_core.kinematics import Pose2D, target_in_base
from rfid_core.readers import DEFAULT as DEFAULT_READER
from rfid_core.readers import reader_model, READERS
from rfid_core.rssi import RssiModel
from rfid_core.run_record import WindowRecord
from rfid_core.sensor_model import (
    BELIEF_P_FALSE,
    level_set,
    range_table_for_levels,
    ScanPlan,
    SensorModel,
)
from rfid_core.units import paper_xy_to_base
from rfid_eval.oracle import ORACLE, OracleEstimator
from rfid_eval.truths import describe, NOMINAL, parse_truth, truth_factory
from rfid_localizer.assembler import Scan
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import DEFAULT_METHOD, FUSED_METHODS, in_base, make_estimator
from rfid_localizer.estimators import METHODS as LOCALIZER_METHODS
from rfid_localizer.fusion import FusionConfig
from rfid_localizer.localizer_core import LocalizerCore
from rfid_motion import executor_core
from rfid_motion.executor_core import ExecutorConfig, ExecutorCore, Velocity
from rfid_mpc_planner.approach import (
    Approach,
    ApproachCore,
    ApproachSettings,
    ARRIVAL,
    Command,
    Decision,
    failed,
    GateSettings,
    Outcome,
    plan_decide,
    PlannerEstimate,
    PlannerSettings,
    WINDOW_ENDS,
    WindowReason,
    WindowReport,
    WindowStatus,
)
from rfid_mpc_planner.config import MODES as PLANNER_MODES
from rfid_mpc_planner.config import MpcConfig, with_model_edges
from rfid_mpc_planner.mpc import Plan
from rfid_mpc_planner.watchdog import WatchdogConfig
from rfid_sim.physical_reader import PhysicalReader
from rfid_sim.truth_readers import TruthFactory, TruthReader
from wmr_sim.diff_drive import DiffDriveBase, DriveLimits, DriveNoise

# A run's reader: one the belief's code makes (a SensorModel) or one physics makes
Truth = SensorModel | PhysicalReader

NAIVE = 'naive'
MODES = (*PLANNER_MODES, NAIVE)
METHODS = (*LOCALIZER_METHODS, ORACLE)
# A run that used its window budget without the planner ending it.
MAX_WINDOWS = 'max windows'

_MPC = MpcConfig()
_APPROACH = ApproachSettings()
_FUSION = FusionConfig()

# Power levels of the default reader's scan plan: the nodes' default (sensor.levels).
DEFAULT_LEVELS = sensor_model.DEFAULT_LEVELS
BELIEF_MODELS = ('link_budget', 'range_table', 'power_table')
BELIEF_MODEL = 'range_table'
# The paper's system as printed, where it differs from the project's defaults: its four
# power levels, no near-edge clamp, no RSSI and a belief that is the nominal reader. The
# reproduction's rows, curves and cases start here.
AS_PRINTED: dict[str, Any] = {'levels': 4, 'use_range_lower': False, 'rssi': False,
                              'belief_p_false': None}
# The paper's clock: every window lasts its full duration and a scan takes no time (its
# simulation), so an approach takes windows x 10 s. The reproduction counts time so.
PAPER_TIMING: dict[str, Any] = {'window_end': 'duration', 'read_period': 0.0}
# reader_node's read_period (s): one read of the scan plan per period.
READ_PERIOD = 0.1
# reader_node's base_turn_duration (s): the window of each of its turns.
TURN_WINDOW = 5.0
# How the reader points the antenna (reader_node's pointing): the time a scan takes.
POINTINGS = ('none', 'pan', 'base')


@dataclass(frozen=True)
class Scenario:
    """Everything one batch of runs shares."""

    mode: str = _MPC.mode          # a planner mode (see MODES) or 'naive'
    alpha: float = _MPC.alpha
    method: str = DEFAULT_METHOD   # the localizer's default (localizer_node's method)
    eps: float = _MPC.eps
    window: float = _MPC.window
    max_windows: int = 30
    p_miss: float = 0.0
    mismatch: float = 0.0          # truth read ranges = belief ranges * (1 + mismatch)
    distance_noise: float = 0.0    # distance scale stddev per start from standstill (fraction)
    heading_noise: float = 0.0     # heading slip stddev per start from standstill (rad)
    collision: float = 0.05        # closer than this to the tag counts as hitting it
    rate_hz: float = 20.0          # step of the base and tick of the executor, as the nodes
    max_speed: float = 0.25        # the executor's top speeds (m/s, rad/s)
    max_turn_rate: float = 1.0
    planner_max_speed: float = _MPC.max_speed
    arrival_confidence: float = _APPROACH.arrival_confidence
    safety_sigma: float = _APPROACH.safety_sigma
    scenario_sigma: float = _MPC.scenario_sigma  # robust mode
    min_distance: float = _MPC.min_distance  # the planner's clearance from the near edge (m)
    standoff: float = _MPC.standoff  # where the planner's plans end, short of the tag (m)
    lower_quantile: float = 0.02   # the localizer's, for each estimate's range_lower
    use_range_lower: bool = _APPROACH.use_range_lower
    creep: float = _APPROACH.creep
    belief_edge_width: float = 0.0  # the localizer's model: logistic edges this wide (m)
    # The reader the simulation reads with: a spec of rfid_eval.truths, a SensorModel or a
    # TruthFactory (called per run; see the module docstring). Last, so positional use of
    # the fields above is unchanged.
    truth: Any = NOMINAL
    p_false: float = 0.0           # false reads of the belief and the nominal reader
    # The localizer's false-read rate (None: the nominal reader's p_false); the default is the
    # localizer's own (its sensor.p_false), which allows for reflections the reader has not.
    belief_p_false: float | None = BELIEF_P_FALSE
    # The reads carry RSSI, as the M100's do, and a fused or adaptive localizer uses it.
    rssi: bool = True
    # The truth reader's RSSI this many dB above its link budget (a module's calibration
    # error), and its noise (None: the truth's own, the M100's few dB).
    rssi_offset_db: float = 0.0
    rssi_noise_db: float | None = None
    # The localizer's stddev of an RSSI offset it does not know (FusionConfig).
    rssi_offset_sigma_db: float = _FUSION.rssi_offset_sigma_db
    # The localizer learns that offset across the scans (FusionConfig.learn_rssi_offset).
    learn_rssi_offset: bool = _FUSION.learn_rssi_offset
    # The offset the localizer takes as known (its fusion.rssi_offset_db: a calibration's, or
    # what an earlier approach learnt), with rssi_offset_sigma_db its uncertainty.
    belief_rssi_offset_db: float = _FUSION.rssi_offset_db
    reader: str = DEFAULT_READER   # a preset of rfid_core.readers: belief and nominal truth
    oracle_error: float = 1.0      # method 'oracle': error bound, times the grid's cell size
    # False: the paper's cost (3.2) as printed, its heading term inside eps too
    gate_heading: bool = _MPC.gate_heading
    # Power levels of the scan plan (rfid_core.sensor_model.level_set): the belief's and the
    # nominal reader's intensities and read ranges, and so the planner's probe edges.
    # 0: the reader's own set, DEFAULT_LEVELS for the default reader (the nodes' shipped
    # sensor.levels) and a preset's own four; the paper's reproduction asks for 4.
    levels: int = 0
    # The active planner's arrival on evidence and slow-down (ApproachSettings).
    confirm_arrival: bool = _APPROACH.confirm_arrival
    confirm_step: float = _APPROACH.confirm_step
    confirm_tries: int = _APPROACH.confirm_tries
    confirm_max_step: float = _APPROACH.confirm_max_step
    active_arrival_confidence: float = _APPROACH.active_arrival_confidence
    scale_stddev: float = _APPROACH.scale_stddev
    # The robot's footprint radius (m; 0: a point, the paper's robot): the planner's eps,
    # stand-off and clearance are from its edge, and so are the closest approach (collision)
    # and the final range.
    footprint_radius: float = 0.0
    # The antenna's position ahead of the base's centre (m; rfid_core.geometry.AntennaMount,
    # looking ahead): the reader reads from there, the localizer works in its frame and the
    # planner is told the mount, as the robot file tells the nodes.
    antenna_x: float = 0.0
    # The active planner's guard on what the reads allow (ApproachSettings; 0: none).
    guard_factor: float = _APPROACH.guard_factor
    guard_confirmations: int = _APPROACH.guard_confirmations
    guard_clearance: float = _APPROACH.guard_clearance
    guard_body: bool = _APPROACH.guard_body
    guard_memory: int = _APPROACH.guard_memory
    guard_slow_step: float = _APPROACH.guard_slow_step
    guard_agree_factor: float = _APPROACH.guard_agree_factor
    guard_silent_looks: int = _APPROACH.guard_silent_looks
    # The localizer's model of the reader: 'link_budget' (the default belief,
    # rfid_core.sensor_model.link_budget_for_levels: the link budget's read ranges, a gain
    # pattern, edges as soft as a fade of belief_fade_db) or 'range_table' (the nominal
    # reader's table, hard edges unless belief_edge_width) or 'power_table' (a table of the
    # link budget's read ranges, rfid_core.sensor_model.link_budget_ranges, hard edges unless
    # belief_edge_width). Only for the default reader.
    belief_model: str = BELIEF_MODEL
    belief_fade_db: float = sensor_model.BELIEF_FADE_DB
    # The localizer's RSSI: reports at or above the ceiling are left out (a receiver
    # saturates near the antenna), and a scan's RSSI may be an outlier (FusionConfig).
    rssi_ceiling_dbm: float = _FUSION.rssi_ceiling_dbm
    rssi_outlier_share: float = _FUSION.rssi_outlier_share
    rssi_fading_db: float = _FUSION.rssi_fading_db
    range_sd_share: float = _FUSION.range_sd_share
    # A calibration's sensor model as (name, value) pairs of sensor.* parameters
    # (rfid_core.guided_calibration.range_table_params): the localizer's belief and the
    # planner's probe edges instead of the reader preset's; None: the preset's.
    sensor: tuple[tuple[str, Any], ...] | None = None
    # When a window ends (the planner's window_end): 'motion', once the executor reports it;
    # 'duration', after its full duration (the paper's fixed windows, PAPER_TIMING).
    window_end: str = GateSettings().window_end
    # The reader's time per read (s; 0: scans take no time, the paper's simulation) and its
    # pointing ('base': the robot turns to each scan angle and back; see scan_duration).
    read_period: float = READ_PERIOD
    pointing: str = 'none'

    def planner_settings(self) -> PlannerSettings:
        """The approach core's settings of this scenario (ValueError for bad values).

        The naive baseline plans nothing; its config only carries eps, window and speed. The
        estimate timeout outlasts the window, as the planner node requires.
        """
        # The modelled reader's read ranges straight ahead are the active planner's edges.
        mpc = MpcConfig(mode='paper' if self.mode == NAIVE else self.mode, alpha=self.alpha,
                        eps=self.eps, window=self.window, max_speed=self.planner_max_speed,
                        scenario_sigma=self.scenario_sigma, min_distance=self.min_distance,
                        standoff=self.standoff, gate_heading=self.gate_heading,
                        footprint_radius=self.footprint_radius, antenna_x=self.antenna_x)
        mpc = with_model_edges(mpc, nominal_model(self))
        # Every approach setting the scenario names, by its name (they mean the same).
        approach = ApproachSettings(**{f.name: getattr(self, f.name)
                                       for f in fields(ApproachSettings) if hasattr(self, f.name)})
        timeout = max(WatchdogConfig().estimate_timeout, 1.5 * self.window)
        return PlannerSettings(mpc=mpc, approach=approach,
                               watchdog=WatchdogConfig(estimate_timeout=timeout),
                               gate=GateSettings(window_end=self.window_end))


@dataclass
class RunResult:
    """One approach."""

    target: tuple[float, float]
    seed: int
    # How the planner ended the run (an Outcome; its text is the word), or MAX_WINDOWS.
    outcome: str = MAX_WINDOWS
    reason: str = ''               # the planner's STOP reason, for people
    success: bool = False
    windows: int = 0
    # Seconds from the start to the end of the approach (the scan the planner stopped on),
    # scans included; ``scan_time`` of them scanning.
    travel_time: float = 0.0
    scan_time: float = 0.0
    path_length: float = 0.0
    # From the footprint's edge (the base's centre for a point robot), as the final range.
    closest_approach: float = math.inf
    final_range: float = math.nan
    final_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    log: list[WindowRecord] = field(default_factory=list)
    # The localizer's RSSI offset (mean, stddev; dB) after the run: a learnt one for the next
    # approach (None: no RSSI).
    rssi_offset: tuple[float, float] | None = None
    # (estimated range, its stddev, true range) of the last two windows, kept when a batch
    # drops the log (range_coverage).
    last_ranges: tuple[tuple[float, float, float], ...] = ()


def calibrated(s: Scenario, params: dict[str, dict[str, Any]],
               rssi_offset_sigma_db: float | None = None) -> Scenario:
    """``s`` as the nodes run with a calibration file: ``params`` is
    :func:`rfid_core.guided_calibration.node_parameters` of the fit (the reader's range table
    as the belief and the planner's edges; the localizer's RSSI offset, its prior stddev and
    ceiling where the file has them). ``rssi_offset_sigma_db`` stands for a robot file's own
    ``fusion.rssi_offset_sigma_db`` beside the calibration (None: the file's)."""
    from rfid_core.guided_calibration import LOCALIZER, READER
    local = params[LOCALIZER]
    sensor = tuple((k, tuple(v) if isinstance(v, list) else v)
                   for k, v in params[READER].items())
    sigma = local.get('fusion.rssi_offset_sigma_db', s.rssi_offset_sigma_db)
    return replace(s, sensor=sensor,
                   belief_rssi_offset_db=local.get('fusion.rssi_offset_db',
                                                   s.belief_rssi_offset_db),
                   rssi_offset_sigma_db=sigma if rssi_offset_sigma_db is None
                   else rssi_offset_sigma_db,
                   rssi_ceiling_dbm=local.get('fusion.rssi_ceiling_dbm', s.rssi_ceiling_dbm))


def nominal_model(s: Scenario, p_miss: float = 0.0, p_false: float = 0.0,
                  edge_width: float = 0.0) -> SensorModel:
    """The scenario's reader as the localizer models it: a preset of :mod:`rfid_core.readers`
    (its own four levels), or the default reader with ``s.levels`` power levels (0:
    :data:`DEFAULT_LEVELS`); a calibration's (``s.sensor``) when the scenario has one, its soft
    edge at least ``edge_width``."""
    if s.sensor is not None:
        params = {k.removeprefix('sensor.'): list(v) if isinstance(v, tuple) else v
                  for k, v in s.sensor if k not in ('sensor.reader', 'sensor.levels')}
        params.update(p_miss=p_miss, p_false=p_false,
                      edge_width=max(float(edge_width), float(params.get('edge_width', 0.0))))
        return sensor_model.model_from_params(params)
    if s.reader != DEFAULT_READER:
        if s.levels not in (0, 4):
            raise ValueError(f'levels apply to the {DEFAULT_READER} reader; the {s.reader} '
                             f'reader has its own four, got levels {s.levels}')
        return reader_model(s.reader, p_miss=p_miss, p_false=p_false, edge_width=edge_width)
    return range_table_for_levels(s.levels or DEFAULT_LEVELS, p_miss=p_miss, p_false=p_false,
                                  edge_width=edge_width)


def belief_model(s: Scenario, p_miss: float = 0.0, p_false: float = 0.0) -> SensorModel:
    """The localizer's model of the scenario's reader (:attr:`Scenario.belief_model`)."""
    if s.belief_model not in BELIEF_MODELS:
        raise ValueError(f'belief_model must be one of {BELIEF_MODELS}, got {s.belief_model!r}')
    if s.belief_model == 'range_table' or s.reader != DEFAULT_READER:
        return nominal_model(s, p_miss=p_miss, p_false=p_false, edge_width=s.belief_edge_width)
    if s.belief_model == 'power_table':
        intensities = level_set(s.levels or DEFAULT_LEVELS)[0]
        return sensor_model.RangeTableModel(
            sensor_model.ScanPlan(intensities),
            ranges=sensor_model.link_budget_ranges(intensities), p_miss=p_miss,
            p_false=p_false, edge_width=s.belief_edge_width)
    return sensor_model.link_budget_for_levels(s.levels or DEFAULT_LEVELS, s.belief_fade_db,
                                               p_miss=p_miss, p_false=p_false)


def models_of(s: Scenario) -> tuple[TruthFactory, SensorModel]:
    """The scenario's truth factory and the localizer's belief (ValueError with the reason)."""
    belief_p_false = s.p_false if s.belief_p_false is None else s.belief_p_false
    belief = belief_model(s, p_miss=s.p_miss, p_false=belief_p_false)
    reader = nominal_model(s, p_miss=s.p_miss, p_false=s.p_false)
    mismatch = float(s.mismatch)
    if not (math.isfinite(mismatch) and mismatch > -1.0):
        raise ValueError(f'mismatch must be a finite number > -1, got {s.mismatch!r}')
    return truth_factory(s.truth, reader, belief, 1.0 + mismatch), belief


@dataclass(frozen=True)
class OwnStreamRssi(RssiModel):
    """An RSSI model whose noise comes from a stream of its own, not the reads' one."""

    stream: np.random.Generator | None = field(default=None, compare=False)

    def observe(self, predicted: Any, found: Any, rng: np.random.Generator) -> np.ndarray:
        return super().observe(predicted, found, self.stream if self.stream is not None else rng)


def with_rssi_stream(truth: Truth, stream: np.random.Generator, offset_db: float = 0.0,
                     noise_db: float | None = None) -> TruthReader | PhysicalReader:
    """The truth reader reporting RSSI with noise from ``stream``: its codes (and the reads'
    random stream) are those of ``truth.sample``, bit for bit. ``offset_db`` is added to its
    RSSI; ``noise_db`` replaces its noise (None keeps it; a physical reader's is its
    receiver's)."""
    if isinstance(truth, PhysicalReader):
        return truth.with_rssi(stream, offset_db, noise_db)
    reader = truth if isinstance(truth, TruthReader) else TruthReader(truth)
    rm = reader.rssi
    kw = {f.name: getattr(rm, f.name) for f in fields(RssiModel)}
    kw['offset_db'] = kw['offset_db'] + float(offset_db)
    if noise_db is not None:
        kw['noise_db'] = float(noise_db)
    own = OwnStreamRssi(**kw, stream=stream)
    return reader.replace(rssi=own)


def rssi_rng(seed: int) -> np.random.Generator:
    """The generator of a run's RSSI noise: a stream apart from the reads' and the truth's."""
    return np.random.default_rng([seed, 11])


def truth_rng(seed: int) -> np.random.Generator:
    """The generator a run's truth is drawn from: a stream apart from the reads' one."""
    return np.random.default_rng([seed, 7])


def scenario_json(s: Scenario) -> dict[str, Any]:
    """The scenario as JSON-able values (a truth that is not a spec: its description)."""
    return {**asdict(replace(s, truth=NOMINAL)), 'truth': describe(s.truth)}


class Evaluator:
    """Runs approaches of one scenario; the codebook is built once."""

    def __init__(self, scenario: Scenario) -> None:
        self.s = scenario
        # ``truth``: the factory; each run draws its reader from it (``truth_of``).
        self.truth, self.belief = models_of(scenario)
        if not isinstance(scenario.rssi, bool):
            raise ValueError(f'rssi must be a bool, got {scenario.rssi!r}')
        for name in ('rssi_offset_db', 'rssi_offset_sigma_db', 'belief_rssi_offset_db'):
            v = getattr(scenario, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f'{name} must be a finite number, got {v!r}')
        if scenario.rssi_noise_db is not None and not (
                isinstance(scenario.rssi_noise_db, (int, float))
                and 0.0 <= scenario.rssi_noise_db <= 50.0):
            raise ValueError(f'rssi_noise_db must be None or in [0, 50], got '
                             f'{scenario.rssi_noise_db!r}')
        if not (isinstance(scenario.read_period, (int, float))
                and math.isfinite(scenario.read_period) and 0.0 <= scenario.read_period <= 10.0):
            raise ValueError(f'read_period must be in [0, 10] s, got {scenario.read_period!r}')
        if scenario.pointing not in POINTINGS:
            raise ValueError(f'pointing must be one of {", ".join(POINTINGS)}, got '
                             f'{scenario.pointing!r}')
        # Only the fused and adaptive localizers use RSSI; the others read without it.
        self.uses_rssi = scenario.rssi and scenario.method in FUSED_METHODS
        self.codebook = Codebook.generate(self.belief)
        self.planner = scenario.planner_settings()
        self.config = self.planner.mpc
        self.settings = self.planner.approach
        self.scan_duration = scan_duration(scenario, self.belief.plan)

    def naive_decision(self, approach: Approach, estimate: PlannerEstimate,
                       settings: PlannerSettings, eps: float | None = None) -> Decision:
        """Aim at the estimate and drive all the way (less eps / 2), within one window's reach.

        Not found: the planner's search. Inside eps (by the estimate alone): arrived.
        """
        if not estimate.found:
            return plan_decide(approach, estimate, settings, eps)
        approach.search.reset()
        r, b = estimate.range, estimate.bearing
        if not (math.isfinite(r) and math.isfinite(b)) or r < 0.0:
            return failed(f'estimate ({r}, {b})')
        edge = r - self.s.footprint_radius  # eps is from the footprint's edge
        if edge < self.s.eps:
            return ARRIVAL
        reach = self.s.planner_max_speed * self.s.window
        distance = min(max(0.0, edge - 0.5 * self.s.eps), reach)
        heading = max(-math.pi, min(math.pi, b))
        left = r - distance
        return Decision(stop=False, plan=Plan((heading, 0.0), (distance, 0.0), 0.0,
                                              ((left, 0.0), (left, 0.0)), False))

    def truth_of(self, seed: int) -> Truth:
        """The truth reader of run ``seed``."""
        return self.truth(truth_rng(seed))

    def core(self) -> ApproachCore:
        """A fresh approach core of this scenario, started at time 0 (autostart)."""
        core = ApproachCore(self.planner, 0.0,
                            self.naive_decision if self.s.mode == NAIVE else plan_decide)
        core.start(0.0)
        return core

    def _step(self, robot: DiffDriveBase, executor: ExecutorCore, now: float,
              target: tuple[float, float], result: RunResult) -> float:
        """One tick of the base (the executor's rate): step it, give the executor its
        odometry, keep the closest approach; the new time."""
        dt = 1.0 / self.s.rate_hz
        now += dt
        robot.step(now, dt)
        _odometry(executor, robot, now)
        d = math.hypot(target[0] - robot.true_pose.x, target[1] - robot.true_pose.y)
        result.closest_approach = min(result.closest_approach, d - self.s.footprint_radius)
        return now

    @staticmethod
    def _act(actions: Iterable[Any], robot: DiffDriveBase, core: ApproachCore,
             now: float) -> None:
        """The executor's actions at ``now``: its velocity to the base, its report of the
        window to the planner (as motion_executor publishes it, stamped ``now``)."""
        actions = list(actions)
        _drive(actions, robot, now)
        for a in actions:
            if isinstance(a, executor_core.Result):
                core.motion_result(window_report(a, now), now)

    def sensing(self, seed: int = 0) -> Sensing:
        """Run ``seed``'s reader and localizer, before its first scan."""
        s = self.s
        truth = self.truth_of(seed)
        if s.method == ORACLE:
            # its own stream, so the reads' one is the same as any other method's
            estimator = OracleEstimator(self.belief, self.codebook, np.random.default_rng(
                [seed, 11]), s.oracle_error)
        else:
            fusion = ({'use_rssi': self.uses_rssi,
                       'rssi_offset_db': s.belief_rssi_offset_db,
                       'rssi_offset_sigma_db': s.rssi_offset_sigma_db,
                       'learn_rssi_offset': s.learn_rssi_offset,
                       'rssi_ceiling_dbm': s.rssi_ceiling_dbm,
                       'rssi_outlier_share': s.rssi_outlier_share,
                       'rssi_fading_db': s.rssi_fading_db,
                       'range_sd_share': s.range_sd_share}
                      if s.method in FUSED_METHODS else {})
            if s.method in FUSED_METHODS and isinstance(self.belief,
                                                        sensor_model.LinkBudgetModel):
                fusion['radius'] = sensor_model.BELIEF_RADIUS
            estimator = make_estimator(s.method, self.belief, self.codebook, s.lower_quantile,
                                       **fusion)
        reader = (with_rssi_stream(truth, rssi_rng(seed), s.rssi_offset_db, s.rssi_noise_db)
                  if self.uses_rssi else None)
        swing = self.belief.plan.angles if s.pointing == 'base' else ()
        mount = AntennaMount(s.antenna_x)
        core = (None if isinstance(estimator, OracleEstimator)
                else LocalizerCore(estimator, self.belief.plan, mount=mount))
        return Sensing(truth, np.random.default_rng(seed), reader, estimator, mount,
                       tuple(swing), core)

    def replay(self, target: tuple[float, float], poses: Sequence[Pose2D],
               seed: int = 0) -> list[Command | None]:
        """The planner's commands for scans taken at ``poses``, without a base in the loop.

        ``poses`` are where the robot stood at each scan (world frame, the tag at
        ``target``), e.g. a recorded run's; the odometry is the same poses (an exact base
        that starts at the origin). Each scan is stamped when the last command's window
        ends, as :meth:`run` stamps it. Ends at the first command that is no move (or
        none); what a run of the same modules would have decided where that robot stood.
        """
        sensing = self.sensing(seed)
        core = self.core()
        commands: list[Command | None] = []
        now = 0.0
        for k, pose in enumerate(poses, start=1):
            core.tick(now)
            cmd = command_of(core.estimate(sensing.scan(pose, pose, target), now, now, now, k))
            commands.append(cmd)
            if cmd is None or not cmd.move:
                break
            now += cmd.duration
        return commands

    def run(self, target: tuple[float, float], seed: int = 0) -> RunResult:
        """One approach to a tag at ``target`` (world frame, m)."""
        s = self.s
        robot = DiffDriveBase(DriveLimits(), DriveNoise(s.distance_noise, s.heading_noise),
                              Pose2D(), seed=seed)
        executor = ExecutorCore(ExecutorConfig(max_linear_speed=s.max_speed,
                                               max_angular_speed=s.max_turn_rate,
                                               rate_hz=s.rate_hz))
        sensing = self.sensing(seed)
        core = self.core()
        result = RunResult(target, seed)
        result.closest_approach = math.hypot(*target) - s.footprint_radius
        now = 0.0
        for k in range(1, s.max_windows + 1):
            core.tick(now)
            # The scan starts at ``now`` (the last window is over) and the robot stands still
            # through it; its estimate is stamped at its end, as the localizer stamps it.
            start = now
            estimate = sensing.scan(robot.true_pose, robot.odom_pose, target)
            now += self.scan_duration
            result.scan_time += self.scan_duration
            cmd = command_of(core.estimate(estimate, now, now, start, k))
            if cmd is None:
                result.outcome = 'no command'
                result.reason = f'the planner commanded nothing at window {k}'
                break
            if not cmd.move:
                result.outcome, result.reason = cmd.outcome, cmd.reason
                break
            heading, distance = cmd.heading, cmd.distance
            tr, tb = target_in_base(robot.true_pose, *target)
            result.log.append(WindowRecord(
                k, now, k, estimate.range, estimate.bearing, estimate.range_stddev,
                estimate.bearing_stddev, heading, distance, cmd.next_heading,
                cmd.next_distance, tr, tb,
                (robot.true_pose.x, robot.true_pose.y, robot.true_pose.yaw)))
            end = now + cmd.duration
            _odometry(executor, robot, now)
            executor.command(executor_core.Command(executor_core.MOVE, now, heading, distance,
                                                   cmd.duration, scan_id=k), now)
            while (executor.busy or robot.moving) and now < end - 1e-9:
                self._act(executor.tick(now), robot, core, now)
                now = self._step(robot, executor, now, target, result)
            # The executor's last word (a stop, if it was still driving at the window's end);
            # the reader scans once the base stands still, as it does in the processes, and
            # the planner plans from a scan that started once the window was over: when the
            # executor reported it (window_end 'motion') or at its end ('duration').
            if s.window_end == 'duration' or executor.busy:
                now = max(now, end)
            self._act(executor.tick(now), robot, core, now)
            while robot.moving:
                now = self._step(robot, executor, now, target, result)
            now = max(now, core.ready_at)
        result.windows = len(result.log)
        result.last_ranges = tuple((w.est_range, w.est_range_stddev, w.true_range)
                                   for w in result.log[-2:])
        result.rssi_offset = sensing.rssi_offset()
        result.travel_time = now
        result.path_length = robot.path_length
        result.final_pose = (robot.true_pose.x, robot.true_pose.y, robot.true_pose.yaw)
        result.final_range = math.hypot(target[0] - robot.true_pose.x,
                                        target[1] - robot.true_pose.y) - s.footprint_radius
        result.success = (result.outcome == Outcome.ARRIVED and result.final_range < s.eps
                          and result.closest_approach >= s.collision)
        return result


@dataclass
class Sensing:
    """A run's reader and localizer: a scan from where the robot stands, an estimate of it."""

    truth: Truth
    rng: np.random.Generator       # the reads' stream
    # the truth reporting RSSI; None: reads without it
    reader: TruthReader | PhysicalReader | None
    estimator: Any                 # a localizer estimator, or the oracle
    mount: AntennaMount = AntennaMount()  # where the antenna sits on the base
    # The scan angles when the base turns the antenna to them (pointing base): an antenna
    # off the base's centre then reads each angle from where the turn took it. Empty: the
    # antenna turns about itself (pan, or fixed).
    swing: tuple[float, ...] = ()
    # The localizer's core around ``estimator``, as the node drives it (None: the oracle).
    core: LocalizerCore | None = None
    scans: int = 0

    def scan(self, true_pose: Pose2D, odom_pose: Pose2D,
             target: tuple[float, float]) -> PlannerEstimate:
        """The reader scans from the antenna at ``true_pose``, the localizer updates at the
        antenna's pose by odometry (``odom_pose``, the base's); the estimate comes back in
        the base frame, as the localizer node publishes it. The localizer takes a scan as
        made from one pose, as the node does, also where the antenna swung between angles."""
        x, y = self.mount.antenna_pose(true_pose).to_local(*target)
        if isinstance(self.estimator, OracleEstimator):
            self.truth.sample(np.array([x]), np.array([y]), self.rng)  # the stream moves on
            return PlannerEstimate.of(in_base(self.mount, self.estimator.observe(float(x),
                                                                                 float(y))))
        if self.swing and not self.mount.at_origin:
            code, rssi = self._swung(true_pose, target)
        else:
            code, rssi = self._reads(x, y)
        # the node's path from a complete scan: its rules (a repeated scan is not fused
        # again), the antenna's pose, the estimate in the base frame
        self.scans += 1
        out = self.core.scan(Scan(self.scans, np.asarray(code, dtype=bool), 0.0, 0.0, rssi),
                             odom_pose)
        if not out.published:
            raise RuntimeError('; '.join(p.message for p in out.problems))
        return PlannerEstimate.of(out.published[0].estimate)

    def _reads(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray | None]:
        """One scan's (found, rssi) for a tag at ``x, y`` in the antenna's frame at angle 0."""
        if self.reader is None:
            return self.truth.sample(np.array([x]), np.array([y]), self.rng)[0], None
        codes, rssis = self.reader.sample_with_rssi(np.array([x]), np.array([y]), self.rng)
        return codes[0], rssis[0]

    def _swung(self, true_pose: Pose2D,
               target: tuple[float, float]) -> tuple[np.ndarray, np.ndarray | None]:
        """A base-pointed scan: each angle's reads from where the antenna is with the base
        turned to that angle (a column of a scan made there, the tag seen in a frame that
        faces the scan's heading, as the reader's angles are)."""
        code = rssi = None
        for j, a in enumerate(self.swing):
            turned = Pose2D(true_pose.x, true_pose.y, true_pose.yaw + a)
            antenna = self.mount.antenna_pose(turned)
            x, y = Pose2D(antenna.x, antenna.y, antenna.yaw - a).to_local(*target)
            c, r = self._reads(x, y)
            code = np.array(c, copy=True) if code is None else code
            code[:, j] = c[:, j]
            if r is not None:
                rssi = np.array(r, copy=True) if rssi is None else rssi
                rssi[:, j] = r[:, j]
        return code, rssi

    def rssi_offset(self) -> tuple[float, float] | None:
        """The localizer's RSSI offset (mean, stddev; dB), None when it uses no RSSI."""
        return self.core.rssi_offset() if self.reader is not None and self.core else None


def window_report(r: executor_core.Result, now: float) -> WindowReport:
    """The planner's event of an executor's result, as the nodes carry it (MotionResult,
    stamped ``now``)."""
    return WindowReport(WindowStatus(r.status), _REASON_OF[r.reason], r.scan_id, r.turned,
                        r.driven, r.elapsed, (r.status, r.reason), None, r.distance, now)


# The executor's reasons by the planner's names (MotionResult's REASON_*, as the nodes map).
_REASON_OF = {getattr(executor_core, name): WindowReason[name]
              for name in ('NONE', 'REPLACED', 'DURATION', 'ODOM_STALE', 'COMMANDER_LOST',
                           'SHUTDOWN', 'INVALID', 'ODOM_JUMP', 'NOT_FOLLOWING', 'NO_BASE')}
_REASON_OF.update({executor_core.STOPPED: WindowReason.STOP,
                   executor_core.SAFETY: WindowReason.SAFETY_STOP})


def scan_duration(s: Scenario, plan: ScanPlan) -> float:
    """How long one scan of ``plan`` takes (s): a read per ``read_period`` and, with base
    pointing, the turns to each angle and back to the heading the scan began at, each as
    long as the executor and the base take to make it from standstill (noise-free)."""
    reads = plan.n_reads * s.read_period
    if s.pointing != 'base':
        return reads
    angles = [0.0, *plan.angles, 0.0]
    return reads + sum(turn_duration(b - a, s) for a, b in zip(angles, angles[1:],
                                                                  strict=False))


def turn_duration(turn: float, s: Scenario) -> float:
    """Seconds from a turn in place of ``turn`` rad being commanded to the executor
    reporting it done and the base standing still (0 for no turn)."""
    if abs(turn) < 1e-9:
        return 0.0
    robot = DiffDriveBase(DriveLimits(), DriveNoise(), Pose2D())
    executor = ExecutorCore(ExecutorConfig(max_linear_speed=s.max_speed,
                                           max_angular_speed=s.max_turn_rate,
                                           rate_hz=s.rate_hz))
    dt = 1.0 / s.rate_hz
    now = 0.0
    _odometry(executor, robot, now)
    executor.command(executor_core.Command(executor_core.MOVE, now, turn, 0.0, TURN_WINDOW),
                     now)
    while (executor.busy or robot.moving) and now < TURN_WINDOW:
        _drive(executor.tick(now), robot, now)
        now += dt
        robot.step(now, dt)
        _odometry(executor, robot, now)
    return now


def _odometry(executor: ExecutorCore, robot: DiffDriveBase, now: float) -> None:
    """The base's odometry to the executor, as the node's odometry message gives it."""
    executor.odom(robot.odom_pose, now, None, robot.linear_velocity, robot.angular_velocity)


def _drive(actions, robot: DiffDriveBase, now: float) -> None:
    """Send the executor's velocity among ``actions`` (if any) to the base."""
    for a in actions:
        if isinstance(a, Velocity):
            robot.cmd_vel(a.linear, a.angular, now)


def command_of(actions) -> Command | None:
    """The command among the core's actions, None when there is none."""
    return next((a for a in actions if isinstance(a, Command)), None)


def random_targets(n: int, seed: int, r_min: float = 0.5, r_max: float = 4.0,
                   half_fov: float = math.pi / 2) -> list[tuple[float, float]]:
    """Tags uniform (by area) in the reader's field: ranges r_min..r_max, bearings +-half_fov."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(r_min ** 2, r_max ** 2, n))
    b = rng.uniform(-half_fov, half_fov, n)
    return [(float(ri * math.cos(bi)), float(ri * math.sin(bi))) for ri, bi in zip(r, b,
                                                                                 strict=True)]


def _stats(values: Sequence[float]) -> tuple[float, float, float]:
    if not len(values):
        return math.nan, math.nan, math.nan
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(np.median(a)), float(np.percentile(a, 95))


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    d = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def summarize(results: Iterable[RunResult], collision: float = Scenario.collision,
              eps: float = Scenario.eps) -> dict[str, Any]:
    """Metrics of one strategy's runs.

    Windows, time to the tag (s: the simulated clock from the start to the approach's end,
    scans included; ``travel_time``) and path length (m): mean, median and 95th percentile
    over all runs, and the time spent scanning (``scan_time``: mean and median); closest
    approach (m): minimum and median; collisions: runs that came closer than ``collision`` to
    the tag; false arrivals: runs that stopped as arrived with the true range
    not below ``eps``; outcomes: how many runs ended with each outcome.
    """
    rs = list(results)
    n = len(rs)
    wins = sum(bool(r.success) for r in rs)
    w = _stats([r.windows for r in rs])
    t = _stats([r.travel_time for r in rs])
    sc = _stats([r.scan_time for r in rs])
    p = _stats([r.path_length for r in rs])
    closest = [r.closest_approach for r in rs]
    outcomes: dict[str, int] = {}
    for r in rs:
        outcomes[str(r.outcome)] = outcomes.get(str(r.outcome), 0) + 1
    lo, hi = wilson_interval(wins, n)
    return {
        'runs': n,
        'successes': wins,
        'success_rate': wins / n if n else math.nan,
        'success_ci95': [lo, hi],
        'windows_mean': w[0], 'windows_median': w[1], 'windows_p95': w[2],
        'time_mean': t[0], 'time_median': t[1], 'time_p95': t[2],
        'scan_time_mean': sc[0], 'scan_time_median': sc[1],
        'path_mean': p[0], 'path_median': p[1], 'path_p95': p[2],
        'closest_min': float(min(closest)) if n else math.nan,
        'closest_median': float(np.median(closest)) if n else math.nan,
        'collisions': sum(c < collision for c in closest),
        'false_arrivals': sum(r.outcome == Outcome.ARRIVED and not r.final_range < eps
                              for r in rs),
        'outcomes': dict(sorted(outcomes.items())),
    }


def range_coverage(results: Iterable[RunResult], last: int = 2,
                   sigmas: Sequence[float] = (1.0, 2.0)) -> dict[str, Any]:
    """How often the reported range stddev covers the truth over each run's ``last`` windows.

    For every window record (the estimate a command was planned from, and the true range at
    that scan), whether ``|est_range - true_range| <= k * est_range_stddev`` for each k of
    ``sigmas``; records without a finite estimate or stddev are left out (``n`` counts the
    rest). A calibrated belief covers 68 % at 1 sigma and 95 % at 2. Runs without their log
    (a batch's) count their ``last_ranges`` (two windows at most).
    """
    hits = {float(k): 0 for k in sigmas}
    n = 0
    for r in results:
        records = ([(w.est_range, w.est_range_stddev, w.true_range) for w in r.log]
                   if r.log else list(r.last_ranges))
        for est, sd, true in (records[-last:] if last > 0 else []):
            err = abs(est - true)
            if not (math.isfinite(err) and math.isfinite(sd)):
                continue
            n += 1
            for k in hits:
                hits[k] += err <= k * sd
    return {'n': n, **{f'{k:g}sigma': (hits[k] / n if n else math.nan) for k in hits}}


def progress_bar(done: int, total: int, unit: str = '', force: bool = False) -> None:
    """A progress bar on stderr, drawn when stderr is a terminal (or ``force``) and the batch
    is long enough to need one; redrawn about 50 times over a batch."""
    if not (force or (total >= 20 and sys.stderr.isatty())):
        return
    if done % max(1, total // 50) and done != total:
        return
    width = 40
    k = int(width * done / total)
    sys.stderr.write(f'\r[{"#" * k}{"." * (width - k)}] {done}/{total}{unit}')
    if done == total:
        sys.stderr.write('\n')
    sys.stderr.flush()


def _truth_spec(text: str) -> str:
    try:
        parse_truth(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def _check_args(args: argparse.Namespace) -> str | None:
    """Why the command line's numbers are refused, or None (the models check the rest)."""
    for name in ('p_miss', 'p_false'):
        v = getattr(args, name)
        if not 0.0 <= v < 0.5:
            return f'--{name.replace("_", "-")} must be in [0, 0.5), got {v}'
    if not (args.belief_p_false == -1.0 or 0.0 <= args.belief_p_false < 0.5):
        return f'--belief-p-false must be -1 or in [0, 0.5), got {args.belief_p_false}'
    if not (math.isfinite(args.rssi_offset) and abs(args.rssi_offset) <= 50.0):
        return f'--rssi-offset must be within +-50 dB, got {args.rssi_offset}'
    if not (math.isfinite(args.mismatch) and args.mismatch > -1.0):
        return f'--mismatch must be a finite number > -1, got {args.mismatch}'
    for name in ('distance_noise', 'heading_noise'):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0.0):
            return f'--{name.replace("_", "-")} must be a finite number >= 0, got {v}'
    if args.max_windows < 1:
        return f'--max-windows must be >= 1, got {args.max_windows}'
    if not (math.isfinite(args.oracle_error) and args.oracle_error >= 0.0):
        return f'--oracle-error must be a finite number >= 0, got {args.oracle_error}'
    if not (math.isfinite(args.read_period) and 0.0 <= args.read_period <= 10.0):
        return f'--read-period must be in [0, 10] s, got {args.read_period}'
    for flag in ('target', 'paper_target', 'alpha', 'window', 'eps', 'min_distance', 'creep'):
        value = getattr(args, flag, None)
        problem = finite_problem(value if isinstance(value, list) or value is None
                                 else [value], f'--{flag.replace("_", "-")}')
        if problem:
            return problem
    if args.json is not None:
        return output_problem(args.json, '--json')
    try:
        if args.levels:
            level_set(args.levels)
    except ValueError as err:
        return f'--levels: {err}'
    return None


# Bounds of the command line: a batch beyond MAX_RANDOM runs would take days; numpy's seeds
# are non-negative, and seed + i must stay one.
MAX_RANDOM = 100_000
MAX_SEED = 2 ** 32 - 1 - MAX_RANDOM


def main(argv: list[str] | None = None) -> int:
    """Command line: one target or a random batch; a per-run table and a summary. Exit 0, 1
    when the JSON cannot be written, 2 on a bad argument, 130 on Ctrl-C."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print('evaluate: interrupted; nothing written', file=sys.stderr)
        return 130


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--target', nargs=2, type=float, metavar=('X', 'Y'),
                       help='tag in the world frame (m, REP 103)')
    where.add_argument('--paper-target', nargs=2, type=float, metavar=('X_CM', 'Y_CM'),
                       help="tag in the paper's frame (cm; x right, y forward)")
    where.add_argument('--random', type=integer_in(1, MAX_RANDOM), metavar='N',
                       help=f'N tags uniform in the field, 0.5 to 4 m, +-90 deg (at most '
                            f'{MAX_RANDOM})')
    ap.add_argument('--seed', type=integer_in(0, MAX_SEED), default=0,
                    help=f'seed of the first run (run i: seed + i), 0 to {MAX_SEED}')
    ap.add_argument('--mode', default=Scenario.mode, choices=MODES,
                    help="planner mode, or 'naive': aim at the estimate and drive all the way")
    ap.add_argument('--alpha', type=float, default=Scenario.alpha,
                    help='first-window share (paper mode; default: %(default)s)')
    ap.add_argument('--method', default=Scenario.method, choices=METHODS,
                    help="localizer method, or 'oracle': the true position plus an error "
                         "bounded by the grid's cell size there (default: %(default)s)")
    ap.add_argument('--reader', default=DEFAULT_READER, choices=READERS,
                    help='reader preset of the belief and the simulated reader '
                         '(rfid_core.readers; default: %(default)s)')
    ap.add_argument('--no-gate-heading', action='store_true',
                    help="keep the heading term inside eps (the paper's cost as printed)")
    ap.add_argument('--oracle-error', type=float, default=1.0,
                    help='--method oracle: the error bound in grid cell sizes (default 1)')
    ap.add_argument('--p-miss', type=float, default=0.0,
                    help='read-miss probability (belief and nominal reader), [0, 0.5)')
    ap.add_argument('--p-false', type=float, default=0.0,
                    help="false-read probability of the nominal reader (and the belief's, "
                         'with --belief-p-false -1), [0, 0.5)')
    ap.add_argument('--belief-p-false', type=float, default=Scenario.belief_p_false,
                    help="the localizer's false-read probability (its sensor.p_false); -1: "
                         '--p-false')
    ap.add_argument('--mismatch', type=float, default=0.0,
                    help='truth read ranges = belief ranges * (1 + mismatch), > -1')
    ap.add_argument('--truth', default=NOMINAL, type=_truth_spec, metavar='SPEC',
                    help='the simulated reader: terms joined by +, applied in order, e.g. '
                         'nominal, scale:S, per-tag:SIGMA_DB, dipole:MAX_TILT_DEG, soft:EDGE, '
                         'softness:DB, beam:S, link-budget, fade:SIGMA_DB, miss:P, false:P, '
                         'realistic, physical-typical (see rfid_eval.truths)')
    ap.add_argument('--rssi', action=argparse.BooleanOptionalAction, default=Scenario.rssi,
                    help='the reads carry M100-style RSSI and a fused or adaptive localizer '
                         'uses it')
    ap.add_argument('--rssi-offset', type=float, default=0.0, metavar='DB',
                    help="the simulated reader's RSSI this many dB above the model's (an "
                         'uncalibrated module)')
    ap.add_argument('--distance-noise', type=float, default=0.0,
                    help='distance scale error stddev of the base, drawn at each start from '
                         'standstill (fraction)')
    ap.add_argument('--heading-noise', type=float, default=0.0,
                    help='heading slip stddev of the base at each start from standstill (rad)')
    ap.add_argument('--window', type=float, default=Scenario.window,
                    help='control window (s): the longest a window may last')
    ap.add_argument('--window-end', default=Scenario.window_end, choices=WINDOW_ENDS,
                    help="when a window is over: 'motion', once the executor reports it; "
                         "'duration', after its full duration (the paper's fixed windows)")
    ap.add_argument('--read-period', type=float, default=Scenario.read_period,
                    help="the reader's time per read (s; 0: scans take no time, as in the "
                         "paper's simulation)")
    ap.add_argument('--pointing', default=Scenario.pointing, choices=POINTINGS,
                    help="the reader's pointing ('base': each scan turns the robot to its "
                         'angles and back, which takes time)')
    ap.add_argument('--eps', type=float, default=Scenario.eps,
                    help='stop radius (m; default: %(default)s)')
    ap.add_argument('--max-windows', type=int, default=30)
    ap.add_argument('--use-range-lower', action=argparse.BooleanOptionalAction,
                    default=Scenario.use_range_lower,
                    help="the planner's near-edge clamp: never drive nearer the tag than the "
                         "estimate's range_lower (the grid: its cell's inner edge) less "
                         '--min-distance')
    ap.add_argument('--min-distance', type=float, default=Scenario.min_distance,
                    help="the planner's clearance from the estimate's near edge (m)")
    ap.add_argument('--creep', type=float, default=Scenario.creep,
                    help='--use-range-lower: the longest window (m) where the near edge '
                         'leaves no room outside eps (0: turn to the estimate and look again)')
    ap.add_argument('--levels', type=int, default=Scenario.levels,
                    help='power levels of the scan plan (rfid_core.sensor_model.level_set): 4 '
                         "is the paper's 3/6/9/12 dB; more add levels below, down to a 0.25 m "
                         f"read range; 0: the reader's own ({DEFAULT_LEVELS} for the default "
                         "reader, a preset's four) (default: %(default)s)")
    ap.add_argument('--json', type=Path, help='write the runs and the summary as JSON')
    ap.add_argument('--quiet', action='store_true', help='no per-run table')
    ap.add_argument('--progress', action='store_true',
                    help='a progress bar on stderr even when it is not a terminal')
    args = ap.parse_args(argv)
    problem = _check_args(args)
    if problem:
        ap.error(problem)
    scenario = Scenario(mode=args.mode, alpha=args.alpha, method=args.method, eps=args.eps,
                        window=args.window, max_windows=args.max_windows, p_miss=args.p_miss,
                        mismatch=args.mismatch, distance_noise=args.distance_noise,
                        heading_noise=args.heading_noise, truth=args.truth,
                        p_false=args.p_false, rssi=args.rssi, reader=args.reader,
                        belief_p_false=(None if args.belief_p_false == -1.0
                                        else args.belief_p_false),
                        rssi_offset_db=args.rssi_offset,
                        oracle_error=args.oracle_error,
                        gate_heading=not args.no_gate_heading, levels=args.levels,
                        use_range_lower=args.use_range_lower, min_distance=args.min_distance,
                        creep=args.creep, window_end=args.window_end,
                        read_period=args.read_period, pointing=args.pointing)
    if args.random:
        targets = random_targets(args.random, args.seed)
    elif args.target:
        targets = [tuple(args.target)]
    else:
        targets = [paper_xy_to_base(*(args.paper_target or (150.0, 120.0)))]
    try:
        evaluator = Evaluator(scenario)
    except ValueError as err:
        ap.error(str(err))
    results = []
    for i, target in enumerate(targets):
        results.append(evaluator.run(target, seed=args.seed + i))
        progress_bar(i + 1, len(targets), force=args.progress)
    if not args.quiet:
        print('| run | target x, y (m) | outcome | windows | time (s) | of it scanning (s) '
              '| final range (m) | closest (m) |')
        print('|---|---|---|---|---|---|---|---|')
        for i, r in enumerate(results):
            print(f'| {i} | {r.target[0]:.2f}, {r.target[1]:.2f} | {r.outcome} | {r.windows} | '
                  f'{r.travel_time:.1f} | {r.scan_time:.1f} | '
                  f'{r.final_range:.3f} | {r.closest_approach:.3f} |')
    summary = summarize(results, scenario.collision, scenario.eps)
    print(json.dumps(summary, indent=1))
    if args.json:
        text = json.dumps({'scenario': scenario_json(scenario), 'summary': summary,
                           'runs': [asdict(r) for r in results]}, indent=1)
        try:
            write_atomically(args.json, lambda tmp: tmp.write_text(text))
        except OSError as err:
            print(f'evaluate: cannot write {args.json}: {err.strerror or err}', file=sys.stderr)
            return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
