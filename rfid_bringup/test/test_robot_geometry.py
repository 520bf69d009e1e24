"""The robot file's geometry: footprint_radius and the antenna mount in its robot section,
given to the planner and the localizer, refused with the reason when wrong."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from rfid_bringup.system import hardware_system, load_robot_config
from rfid_core.geometry import AntennaMount, RobotGeometry

TEMPLATE = Path(__file__).resolve().parents[1] / 'config' / 'robot.yaml'


def _write(tmp_path: Path, robot: dict, **sections) -> str:
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot'].update(robot)
    data.update(sections)
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_the_template_is_a_point_robot_with_the_antenna_at_the_origin():
    assert load_robot_config(str(TEMPLATE))['geometry'] == RobotGeometry()
    specs = {s.name: s for s in hardware_system(str(TEMPLATE))}
    assert specs['rfid_planner'].parameters['footprint_radius'] == 0.0
    assert {k: v for k, v in specs['rfid_localizer'].parameters.items()
            if k.startswith('antenna.')} == {'antenna.x': 0.0, 'antenna.y': 0.0,
                                             'antenna.yaw': 0.0}


def test_the_geometry_goes_to_the_nodes_that_use_it(tmp_path):
    path = _write(tmp_path, {'footprint_radius': 0.17, 'antenna_x': 0.12, 'antenna_y': -0.03,
                             'antenna_yaw': 0.2})
    assert load_robot_config(path)['geometry'] == RobotGeometry(
        0.17, AntennaMount(0.12, -0.03, 0.2))
    specs = {s.name: s for s in hardware_system(path)}
    plan = specs['rfid_planner'].parameters
    assert plan['footprint_radius'] == 0.17
    # the planner bounds the tag from the antenna: it takes the mount too
    assert (plan['antenna_x'], plan['antenna_y'], plan['antenna_yaw']) == (0.12, -0.03, 0.2)
    local = specs['rfid_localizer'].parameters
    assert (local['antenna.x'], local['antenna.y'], local['antenna.yaw']) == (0.12, -0.03, 0.2)
    assert not any(k.startswith('antenna') or k == 'footprint_radius'
                   for k in specs['rfid_reader'].parameters)
    assert 'footprint_radius' not in specs['motion_executor'].parameters


def test_the_nodes_take_the_geometry_as_they_declare_it(tmp_path):
    from rfid_localizer.localizer_node import build_pipeline
    from rfid_localizer.localizer_node import PARAMS as LOCALIZER
    from rfid_mpc_planner.planner_node import PARAMS as PLANNER
    path = _write(tmp_path, {'footprint_radius': 0.17, 'antenna_x': 0.12})
    specs = {s.name: s for s in hardware_system(path)}
    assert 'footprint_radius' in {p.name for p in PLANNER}
    values = {p.name: p.default for p in LOCALIZER}
    values.update({k: v for k, v in specs['rfid_localizer'].parameters.items()
                   if k in values})
    assert build_pipeline(values).mount == AntennaMount(0.12, 0.0, 0.0)
    from rfid_mpc_planner.planner_node import planner_settings
    values = {p.name: p.default for p in PLANNER}
    values.update({k: v for k, v in specs['rfid_planner'].parameters.items() if k in values})
    mpc = planner_settings(values).mpc
    assert (mpc.footprint_radius, mpc.antenna_x, mpc.antenna_y) == (0.17, 0.12, 0.0)


@pytest.mark.parametrize('robot, says', [
    ({'footprint_radius': -0.17}, 'robot.footprint_radius must be >= 0'),
    ({'footprint_radius': math.nan}, 'robot.footprint_radius must be finite'),
    ({'footprint_radius': 'big'}, 'robot.footprint_radius must be a real number'),
    ({'footprint_radius': None}, 'robot.footprint_radius must be a real number'),
    ({'antenna_x': math.inf}, 'robot.antenna_x must be finite'),
    ({'antenna_yaw': -4.0}, 'robot.antenna_yaw must be >= -3.14159'),
    ({'antenna_z': 0.1}, 'unknown robot setting(s) antenna_z'),
])
def test_a_bad_geometry_is_refused_with_the_reason(tmp_path, robot, says):
    with pytest.raises(ValueError) as err:
        hardware_system(_write(tmp_path, robot))
    assert says in str(err.value)


@pytest.mark.parametrize('node, key', [('rfid_planner', 'footprint_radius'),
                                       ('rfid_planner', 'antenna_x'),
                                       ('rfid_localizer', 'antenna.x')])
def test_the_geometry_is_set_once_in_the_robot_section(tmp_path, node, key):
    data = yaml.safe_load(TEMPLATE.read_text())
    section = data[node]['ros__parameters']
    section[key] = 0.1
    with pytest.raises(ValueError) as err:
        hardware_system(_write(tmp_path, {}, **{node: {'ros__parameters': section}}))
    assert f'{node} sets {key}' in str(err.value)
