"""scripts/soak_localizer.py, briefly: it runs the installed localizer_node, sends what it
says it sends, and the localizer keeps up at a modest rate."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'soak_localizer.py'


def test_a_short_soak_reports_its_reads_and_a_bounded_backlog(tmp_path):
    out = tmp_path / 'soak.json'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    run = subprocess.run(
        [sys.executable, str(SCRIPT), '--duration', '3', '--rate', '100', '--bad-share', '0.1',
         '--method', 'grid', '--json', str(out), '--log-dir', str(tmp_path / 'logs')],
        capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    f = json.loads(out.read_text())
    assert f['reads_sent'] == 300
    assert 'reads sent (malformed)' in run.stdout and '300 (' in run.stdout
    assert 0 < f['malformed_sent'] < 300
    # Every malformed read is one the localizer must drop; it drops nothing else.
    assert f['reads_dropped'] == f['malformed_sent']
    valid = 300 - f['malformed_sent']
    # the installed YAML's scan plan: 8 levels x 3 angles
    n = f['reads_per_scan']
    assert n == 24
    assert f['scans_sent'] == valid // n
    # At a tenth of the soak's default rate nothing is lost: every complete scan sent is
    # completed by the localizer; only the reads of the unfinished last scan are left over.
    assert f['reads_in_complete_scans'] == n * f['scans_sent']
    assert f['reads_unaccounted'] == valid % n
    assert f['estimates_out'] >= 1
    # The localizer keeps up: after the drain, no scan is left without its estimate.
    assert 0 <= f['backlog_final'] <= 1 and 0 <= f['unresolved_final'] <= 1
    assert all(isinstance(v, int) and v > 0 for v in f['rss_kib'].values())
