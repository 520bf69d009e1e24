"""Names under a namespace: frame ids, status names, what a watcher calls a status."""

from __future__ import annotations

import pytest

from rfid_core.names import (
    frame_prefix,
    normalize_namespace,
    relative_status_name,
    resolve_frame,
    status_name,
)


@pytest.mark.parametrize('text, ns', [('', ''), ('/', ''), ('robot1', '/robot1'),
                                      ('/robot1/', '/robot1'), ('fleet/r_2', '/fleet/r_2')])
def test_a_namespace_is_normalized(text, ns):
    assert normalize_namespace(text) == ns


@pytest.mark.parametrize('text', ['1robot', 'robot-1', 'a//b', 'robot 1', '~', 'r1/*'])
def test_a_namespace_that_is_no_ros_name_is_refused_with_the_token(text):
    with pytest.raises(ValueError, match='not a ROS name token'):
        normalize_namespace(text)


def test_a_namespace_too_long_for_its_topics_is_refused_in_one_line():
    assert normalize_namespace(' /' + 'r' * 99 + '/ ') == '/' + 'r' * 99
    with pytest.raises(ValueError, match='251 characters, at most 100') as err:
        normalize_namespace('r' * 250)
    assert len(str(err.value)) < 120


def test_relative_frames_follow_the_namespace_and_absolute_ones_do_not():
    assert frame_prefix('/robot1') == 'robot1/'
    assert resolve_frame('base_link', '/robot1') == 'robot1/base_link'
    assert resolve_frame('odom', '/fleet/r2') == 'fleet/r2/odom'
    assert resolve_frame('/world', '/robot1') == 'world'
    # The root namespace changes nothing.
    assert resolve_frame('base_link', '') == 'base_link'
    assert resolve_frame('base_link', '/') == 'base_link'


def test_a_status_is_named_by_the_nodes_full_name():
    assert status_name('/rfid_localizer', 'localizer') == 'rfid_localizer: localizer'
    assert status_name('/robot1/rfid_localizer', 'localizer') == \
        'robot1/rfid_localizer: localizer'


def test_a_watcher_names_its_own_robots_statuses_relatively_and_others_absolutely():
    mine = status_name('/robot1/rfid_localizer', 'localizer')
    theirs = status_name('/robot2/rfid_localizer', 'localizer')
    assert relative_status_name(mine, '/robot1') == 'rfid_localizer: localizer'
    assert relative_status_name(theirs, '/robot1') == '/robot2/rfid_localizer: localizer'
    # A robot whose name starts like ours is not ours.
    assert relative_status_name(status_name('/robot10/rfid_localizer', 'localizer'),
                                '/robot1') == '/robot10/rfid_localizer: localizer'
    # In the root namespace every status keeps its name (the defaults of one robot).
    assert relative_status_name('rfid_localizer: localizer', '') == 'rfid_localizer: localizer'
    assert relative_status_name(theirs, '') == theirs


def test_odometry_is_followed_in_one_frame():
    from rfid_core.names import OdomFrame
    first = OdomFrame()
    assert first.refuse('odom') is None and first.frame == 'odom'
    assert first.refuse('odom') is None
    assert 'odom_ekf' in first.refuse('odom_ekf') and first.frame == 'odom'
    configured = OdomFrame('odom_ekf')
    assert configured.refuse('odom') is not None and configured.refuse('odom_ekf') is None
