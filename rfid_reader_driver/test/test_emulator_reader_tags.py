"""ReaderTags: the emulator answering as a (mismatched) simulated reader would."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import RangeTableModel
from rfid_reader_driver.emulator import ReaderTags
from rfid_reader_driver.sim_backend import SimBackend
from rfid_sim.truth_readers import TruthReader

EPC = 'E2003412AABB'


def _tags(scale: float, tag=(1.1, 0.0), angle: float | None = 0.0) -> ReaderTags:
    model = RangeTableModel()
    backend = SimBackend(model, *tag, EPC, pose=lambda: Pose2D(), seed=1,
                         truth=TruthReader(model, range_scale=scale))
    return ReaderTags(backend, 8.0, lambda: angle)


@pytest.mark.parametrize('scale', [0.5, 0.8, 1.0, 1.2])
def test_answers_as_the_scaled_reader_at_the_plans_powers(scale):
    # a tag 1.1 m ahead is read at intensity i when 1.1 m is inside scale x the model's range
    tags = _tags(scale)
    for intensity, r in zip((3.0, 6.0, 9.0, 12.0), (1.0, 2.0, 3.0, 4.0), strict=True):
        answer = tags(8.0 + intensity)
        assert bool(answer) == (1.1 < scale * r), (scale, intensity, answer)
        if answer:
            (epc, rssi), = answer
            assert epc == EPC and math.isfinite(rssi) and rssi == round(rssi)
    assert tags.unknown == 0


def test_a_longer_reader_reports_a_stronger_rssi():
    near, far = [], []
    for seed in range(20):
        for scale, out in ((1.0, near), (1.5, far)):
            model = RangeTableModel()
            backend = SimBackend(model, 1.5, 0.0, EPC, pose=lambda: Pose2D(), seed=seed,
                                 truth=TruthReader(model, range_scale=scale))
            (_, rssi), = ReaderTags(backend, 8.0, lambda: 0.0)(20.0)
            out.append(rssi)
    # 40 log10 1.5 = 7 dB stronger, within the noise of 20 draws
    assert np.mean(far) - np.mean(near) == pytest.approx(40 * math.log10(1.5), abs=1.5)


def test_reads_it_cannot_make_answer_nothing_and_count():
    tags = _tags(1.0, angle=None)
    assert tags(14.0) == [] and tags.unknown == 1
    tags = _tags(1.0)
    assert tags(8.0 + 4.5) == [] and tags.unknown == 1  # not an intensity of the plan
    with pytest.raises(ValueError):
        ReaderTags(object(), 8.0, lambda: 0.0)
    with pytest.raises(ValueError):
        ReaderTags(tags.backend, math.nan, lambda: 0.0)
