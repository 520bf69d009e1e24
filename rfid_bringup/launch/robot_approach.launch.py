"""The approach on a real robot: `ros2 launch rfid_bringup robot_approach.launch.py
config:=my_robot.yaml`.

The serial reader, the localizer, the planner and the motion executor (rfid_motion) on the
base's cmd_vel and odometry; no simulator and no /clock. Arguments: config (the robot file;
default the installed rfid_bringup/config/robot.yaml) and dry_run (true / false / turns;
empty: the file's robot.dry_run, which is true in the template: nothing moves until it is
false; turns: the reader turns the robot in place to scan, the planner never drives it).
The reader starts as a lifecycle node (launch_ros LifecycleNode) that configures and activates
itself; with the reader's ``autostart: false`` in the robot file a lifecycle manager does.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from rfid_bringup.launch_nodes import launch_action
from rfid_bringup.system import DRY_RUN_TURNS, hardware_system

DEFAULT_CONFIG = os.path.join(get_package_share_directory('rfid_bringup'), 'config',
                              'robot.yaml')
ARGS = {'config': DEFAULT_CONFIG, 'dry_run': ''}


def _dry_run(text: str):
    value = text.strip().lower()
    if value not in ('', 'true', 'false', DRY_RUN_TURNS):
        raise ValueError(f'dry_run must be true, false, {DRY_RUN_TURNS} or empty, got '
                         f'{text!r}')
    if value == DRY_RUN_TURNS:
        return value
    return None if not value else value == 'true'


def _nodes(context):
    value = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
    specs = hardware_system(value['config'], _dry_run(value['dry_run']))
    return [launch_action(s) for s in specs]


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(k, default_value=v) for k, v in ARGS.items()]
                             + [OpaqueFunction(function=_nodes)])
