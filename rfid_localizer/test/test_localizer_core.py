"""LocalizerCore: what the localizer decides between a complete scan and a published
estimate, without ROS (the node only converts and publishes)."""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np
import pytest

from rfid_core.geometry import AntennaMount
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import range_table_for_levels
from rfid_localizer.assembler import Read, Scan
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import Estimate, in_base, make_estimator
from rfid_localizer.localizer_core import LocalizerCore
from rfid_localizer.scan_sync import SyncConfig

MODEL = range_table_for_levels(4)
PLAN = MODEL.plan
NOW = 100.0
MOUNT = AntennaMount(x=0.2, y=0.05)


class Counting:
    """An estimator that says where it was asked and counts updates and resets."""

    def __init__(self, result: Estimate | None = None) -> None:
        self.updates: list[tuple[tuple[bool, ...], Pose2D | None]] = []
        self.resets = 0
        self.result = result

    def update(self, code, pose, rssi=None) -> Estimate:
        self.updates.append((tuple(bool(b) for b in np.ravel(code)), pose))
        if self.result is not None:
            return self.result
        return Estimate(True, 1.0 + len(self.updates), 0.1, 0.2, 0.05, 1.0, 0.1,
                        tuple(bool(b) for b in np.ravel(code)))

    def reset(self) -> None:
        self.resets += 1


def reads(scan_id: int, t: float, found=lambda k: k < 3, epc='E1', rssi=math.nan):
    order = PLAN.read_order()
    return [Read(scan_id, k, PLAN.n_reads, PLAN.intensities_db[order[k][0]],
                 PLAN.angles[order[k][1]], True, found(k), t + 0.01 * k,
                 rssi if found(k) else math.nan, epc if found(k) else '')
            for k in range(PLAN.n_reads)]


def run(core: LocalizerCore, scan_reads: list[Read], pose: Pose2D, now: float):
    """One scan's reads with odometry standing at ``pose`` through it; every output."""
    outs = [core.add_odom(scan_reads[0].stamp - 0.1, pose, now)]
    outs += [core.add_read(r, now) for r in scan_reads]
    outs.append(core.add_odom(scan_reads[-1].stamp + 0.1, pose, now + 1.0))
    return outs


def published(outs):
    return [p for o in outs for p in o.published]


def test_a_scan_is_estimated_at_the_antenna_and_published_in_the_base_frame():
    model_estimator = make_estimator('fused', MODEL, Codebook.generate(MODEL), 0.02)
    twin = make_estimator('fused', MODEL, Codebook.generate(MODEL), 0.02)
    core = LocalizerCore(model_estimator, PLAN, SyncConfig(require_pose=True), MOUNT)
    pose = Pose2D(1.0, -0.5, 0.3)
    p, = published(run(core, reads(1, NOW), pose, NOW))
    scan_code = p.scan.code
    expected = in_base(MOUNT, twin.update(scan_code, MOUNT.antenna_pose(pose), None))
    assert p.estimate == expected and p.pose == pose
    assert p.estimate != twin.update(scan_code, MOUNT.antenna_pose(pose), None)  # moved on


def test_the_same_code_from_the_same_pose_is_published_again_not_fused_again():
    est = Counting()
    core = LocalizerCore(est, PLAN)
    pose = Pose2D(0.0, 0.0, 0.0)
    first, = published(run(core, reads(1, NOW), pose, NOW))
    outs = run(core, reads(2, NOW + 2.0), pose, NOW + 2.0)
    again, = published(outs)
    assert len(est.updates) == 1
    assert again.estimate == first.estimate and again.scan.scan_id == 2
    assert [c for o in outs for c in o.counts] == ['repeated_scans', 'estimates']
    # a step away: fused
    moved, = published(run(core, reads(3, NOW + 4.0), Pose2D(0.1, 0.0, 0.0), NOW + 4.0))
    assert len(est.updates) == 2 and moved.estimate != first.estimate


def test_the_evaluators_scans_follow_the_same_rules():
    est = Counting()
    core = LocalizerCore(est, PLAN, mount=MOUNT)
    code = np.zeros(PLAN.shape, dtype=bool)
    code[-1, :] = True
    pose = Pose2D(0.5, 0.0, 0.0)
    first, = core.scan(Scan(1, code, NOW, NOW), pose).published
    again = core.scan(Scan(2, code, NOW + 1, NOW + 1), pose)
    assert again.counts == ['repeated_scans', 'estimates']
    assert again.published[0].estimate == first.estimate
    assert est.updates == [(tuple(code.ravel()), MOUNT.antenna_pose(pose))]


def test_another_tag_alone_starts_the_belief_afresh_and_several_are_a_problem():
    est = Counting()
    core = LocalizerCore(est, PLAN)
    run(core, reads(1, NOW, epc='E1'), Pose2D(), NOW)
    outs = run(core, reads(2, NOW + 2.0, epc='E2'), Pose2D(0.2, 0.0, 0.0), NOW + 2.0)
    assert est.resets == 1
    assert 'tag_changes' in [c for o in outs for c in o.counts]
    assert any('is of tag E2' in line for o in outs for line in o.logs)
    mixed = reads(3, NOW + 4.0, epc='E2')
    mixed[1] = replace(mixed[1], epc='E3')
    outs = run(core, mixed, Pose2D(0.4, 0.0, 0.0), NOW + 4.0)
    problems = [p.counter for o in outs for p in o.problems]
    assert problems == ['several_tags'] and est.resets == 1
    assert len(published(outs)) == 1  # its estimate still goes out, and says it mixes


def test_a_non_finite_estimate_is_never_published():
    bad = Estimate(True, math.nan, 0.1, 0.2, 0.05, math.nan, 0.0, ())
    core = LocalizerCore(Counting(bad), PLAN)
    outs = run(core, reads(1, NOW), Pose2D(), NOW)
    assert published(outs) == []
    assert [p.counter for o in outs for p in o.problems] == ['bad_estimates']
    assert 'estimates' not in [c for o in outs for c in o.counts]


@pytest.mark.parametrize(('rssi', 'reason'), [(math.inf, 'non_finite'),
                                              (500.0, 'out_of_range')])
def test_an_rssi_that_cannot_be_right_is_a_problem_and_the_read_still_counts(rssi, reason):
    core = LocalizerCore(Counting(), PLAN)
    outs = run(core, reads(1, NOW, found=lambda k: k == 0, rssi=rssi), Pose2D(), NOW)
    problems = [p for o in outs for p in o.problems]
    assert [p.counter for p in problems] == [f'rssi_ignored.{reason}']
    assert 'read 0 of scan 1' in problems[0].message
    p, = published(outs)
    assert p.scan.code.sum() == 1 and p.scan.rssi is None


def test_new_settings_forget_the_last_estimate_but_keep_the_odometry():
    est = Counting()
    core = LocalizerCore(est, PLAN)
    pose = Pose2D()
    run(core, reads(1, NOW), pose, NOW)
    fresh = Counting()
    core.configure(fresh, PLAN, SyncConfig())
    # the same code from the same pose, after new settings: a new estimator estimates it
    p, = published(run(core, reads(2, NOW + 2.0), pose, NOW + 2.0))
    assert len(fresh.updates) == 1 and p.estimate.range == 2.0
