"""motion_executor's parameters: the installed YAML holds exactly the declared defaults, and
twist_stamped takes auto / true / false as strings and older files' booleans."""

from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
import pytest
import yaml

from rfid_motion.motion_executor import (
    choose_type,
    PARAMS,
    stamped_mode,
    TWIST,
    TWIST_STAMPED,
)


def test_installed_yaml_holds_exactly_the_declared_defaults():
    path = Path(get_package_share_directory('rfid_motion')) / 'config' / 'motion_executor.yaml'
    (_, section), = yaml.safe_load(path.read_text()).items()
    assert section['ros__parameters'] == {p.name: p.default for p in PARAMS}


@pytest.mark.parametrize('value, mode', [('auto', None), ('AUTO', None), ('true', True),
                                         (True, True), ('false', False), (False, False)])
def test_twist_stamped_takes_strings_and_booleans(value, mode):
    spec, = (p for p in PARAMS if p.name == 'twist_stamped')
    assert spec.check(value) is None and stamped_mode(value) is mode
    assert spec.descriptor().dynamic_typing


@pytest.mark.parametrize('value', ['yes', 1, 0.0, ''])
def test_twist_stamped_refuses_anything_else(value):
    spec, = (p for p in PARAMS if p.name == 'twist_stamped')
    assert 'one of' in spec.check(value)


def test_auto_takes_the_type_the_subscribers_take_and_says_when_none_does():
    assert choose_type(None, [TWIST_STAMPED], None) == (TWIST_STAMPED, None)
    assert choose_type(None, [TWIST], None) == (TWIST, None)
    # A second subscriber of the other type (a recorder) does not make it switch.
    assert choose_type(None, [TWIST, TWIST_STAMPED], TWIST) == (TWIST, None)
    chosen, problem = choose_type(None, [], TWIST)
    assert chosen == TWIST and 'no subscriber' in problem
    chosen, problem = choose_type(False, [TWIST_STAMPED], None)
    assert chosen == TWIST and 'take TwistStamped' in problem
    chosen, problem = choose_type(None, ['std_msgs/msg/String'], None)
    assert chosen is None and 'std_msgs/msg/String' in problem
