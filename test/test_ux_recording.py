"""Recordings that keep everything: a recorded demo run holds every read the reader
published, the offered QoS of each topic (latched markers stay latched) and the action's
topics; the recorder reports ready only once the expected topics are recorded."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import pytest

from rfid_core.bag import offered_qos, read_messages

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'bringup.py'


@pytest.fixture(scope='module')
def recorded_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp('ux_rec') / 'run'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    # A slower simulation than the demo's: on a loaded machine the run still ends in time.
    # Arriving is not what is tested here (1: a run that did not arrive is recorded too).
    run = subprocess.run([sys.executable, str(SCRIPT), '--record', '--rtf', '5',
                          '--out', str(out)],
                         capture_output=True, text=True, timeout=600, env=env)
    assert run.returncode in (0, 1), run.stdout + run.stderr
    assert (out / 'bag' / 'metadata.yaml').is_file(), run.stdout + run.stderr
    return out / 'bag'


def test_the_bag_holds_every_read_the_reader_published(recorded_run):
    reads, published = [], 0
    for m in read_messages(recorded_run, ['/rfid/reads', '/diagnostics']):
        if m.topic == '/rfid/reads':
            reads.append(m.msg)
            continue
        for s in m.msg.status:
            if s.name == 'rfid_reader: reader':
                values = {kv.key: kv.value for kv in s.values}
                published = max(published, int(values.get('count.reads', 0)))
    assert published > 0
    # The reader's own count of what it published, at its last report: all in the bag.
    assert len(reads) >= published
    scans: dict[int, set[int]] = {}
    for r in reads:
        scans.setdefault(r.scan_id, set()).add(r.index)
    assert min(scans) == 1
    last = max(scans)
    for scan_id in range(1, last):
        count = next(r.count for r in reads if r.scan_id == scan_id)
        assert scans.get(scan_id) == set(range(count)), scan_id
    estimates = {m.msg.scan_id for m in read_messages(recorded_run, ['/rfid/estimate'])}
    assert estimates and estimates <= set(scans)


def test_the_bag_keeps_the_offered_qos_and_the_action_topics(recorded_run):
    qos = offered_qos(recorded_run)
    assert [p['durability'] for p in qos['/rfid/markers']] == ['transient_local'] * len(
        qos['/rfid/markers']) and qos['/rfid/markers']
    assert all(p['liveliness'] == 'manual_by_topic' for p in qos['/cmd_motion'])
    # The reads are kept by the reader: a late subscriber (the recorder) still gets them all.
    assert [p['durability'] for p in qos['/rfid/reads']] == ['transient_local']
    assert '/approach_tag/_action/status' in qos and '/approach_tag/_action/feedback' in qos


def test_the_monitor_and_the_bag_time_the_run_alike(recorded_run):
    import json

    from rfid_core.run_data import read_run
    from rfid_eval.plot_tool import record_from_bag
    monitor = json.loads((recorded_run.parent / 'run.json').read_text())
    bag = record_from_bag(read_run(recorded_run))
    # Both from the messages' stamps: the same sim times, not ~0.1 s apart.
    assert [w['time'] for w in monitor['windows']] == pytest.approx(
        [w.time for w in bag.windows], abs=1e-6)
    if monitor['outcome'] != 'timeout':
        assert monitor['elapsed'] == pytest.approx(bag.elapsed, abs=1e-6)
        # The monitor may not have received the last pose stamped before the STOP when the
        # STOP arrives: at most one pose step (0.25 m/s for 1/20 s) apart.
        assert monitor['final_true_range'] == pytest.approx(bag.final_true_range, abs=0.02)
        assert monitor['final_pose'][:2] == pytest.approx(bag.final_pose[:2], abs=0.02)
