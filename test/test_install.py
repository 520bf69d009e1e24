"""The install sits on a real ROS 2 Jazzy: a plain ``colcon build`` never overlays an installed
package, and the bootstrap builds the workspace's stand-ins only where nothing provides them.

Runs colcon's own package discovery (``colcon list``) and the bootstrap's package selection;
nothing is built.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
COLCON = shutil.which('colcon')
pytestmark = pytest.mark.skipif(COLCON is None, reason='colcon is not installed')


def _colcon_names(*base_paths: str) -> set[str]:
    args = [COLCON, '--log-base', os.devnull, 'list', '--names-only']
    if base_paths:
        args += ['--base-paths', *base_paths]
    out = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=60,
                         check=True).stdout
    return set(out.split())


def _bootstrap_list(ament_prefix_path: str) -> list[str]:
    env = dict(os.environ, AMENT_PREFIX_PATH=ament_prefix_path)
    out = subprocess.run(['bash', str(ROOT / 'scripts' / 'bootstrap.sh'), '--list-packages'],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=60,
                         check=True).stdout
    return out.split()


def test_a_plain_colcon_build_takes_the_project_and_not_the_tf2_msgs_stand_in():
    names = _colcon_names()
    assert {'rfid_interfaces', 'rfid_core', 'rfid_reader_driver', 'rfid_bringup'} <= names
    assert 'tf2_msgs' not in names


def test_the_bootstrap_builds_the_stand_in_where_no_install_has_tf2_msgs(tmp_path):
    # A prefix like the PyPI wheels' venv, with other packages but no tf2_msgs; this
    # workspace's own install never counts as one that has it.
    (tmp_path / 'share' / 'geometry_msgs').mkdir(parents=True)
    (tmp_path / 'share' / 'geometry_msgs' / 'package.xml').write_text('<package/>')
    listed = _bootstrap_list(f'{ROOT / "install"}:{tmp_path}')
    assert 'tf2_msgs' in _colcon_names(*listed)
    assert {'rfid_interfaces', 'rfid_eval', 'rfid_bringup'} <= _colcon_names(*listed)


def test_the_bootstrap_leaves_an_installed_tf2_msgs_alone(tmp_path):
    (tmp_path / 'share' / 'tf2_msgs').mkdir(parents=True)
    (tmp_path / 'share' / 'tf2_msgs' / 'package.xml').write_text('<package/>')
    listed = _bootstrap_list(str(tmp_path))
    names = _colcon_names(*listed)
    assert 'tf2_msgs' not in names
    assert {'rfid_interfaces', 'rfid_eval', 'rfid_bringup'} <= names


# sha256 of the Apache License 2.0 as apache.org publishes it (LICENSE-2.0.txt).
APACHE_2_SHA256 = 'cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30'


def test_the_licence_file_is_the_apache_2_text_every_manifest_names():
    assert hashlib.sha256((ROOT / 'LICENSE').read_bytes()).hexdigest() == APACHE_2_SHA256
    licences = {p.parent.relative_to(ROOT).as_posix(): ET.parse(p).getroot().findtext('license')
                for p in (*ROOT.glob('*/package.xml'), *ROOT.glob('vendor/*/package.xml'))}
    # The tf2_msgs stand-in copies ROS's definition and keeps its licence.
    assert licences.pop('vendor/tf2_msgs') == 'BSD-3-Clause'
    assert set(licences.values()) == {'Apache-2.0'}, licences
