"""The closed loop in simulation: `ros2 launch rfid_bringup sim_approach.launch.py`.

The chain of a real robot: planner -> cmd_motion -> motion_executor -> cmd_vel -> wmr_sim
(the nodes of rfid_bringup.system.sim_system).

Arguments: target_x, target_y (m, world frame), alpha, mode, method, real_time_factor,
reader (a preset of rfid_core.readers, e.g. paper: the simulated reader, the localizer and
the planner's probe edges all take it; default: the nodes' YAMLs), record (a bag directory,
not existing yet; empty: no bag) to record every topic with bag_recorder, and namespace (e.g.
robot1; empty: the root) to run the robot in: its topics and frame ids follow it and its
simulated clock is <namespace>/clock, so several robots (one launch each, each with its own
namespace) share one ROS domain. The reader starts as a lifecycle node (launch_ros
LifecycleNode) that configures and activates itself (its ``autostart``).
"""


from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from rfid_bringup.launch_nodes import launch_action
from rfid_bringup.system import sim_system
from rfid_localizer.estimators import DEFAULT_METHOD

ARGS = {'target_x': '1.2', 'target_y': '-1.5', 'alpha': '0.5', 'mode': 'active',
        'method': DEFAULT_METHOD, 'real_time_factor': '1.0', 'reader': 'default', 'record': '',
        'namespace': ''}


def _nodes(context):
    value = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
    specs = sim_system(float(value['target_x']), float(value['target_y']),
                       float(value['alpha']), value['mode'], value['method'],
                       float(value['real_time_factor']), record=value['record'] or None,
                       namespace=value['namespace'], reader=value['reader'])
    return [launch_action(s) for s in specs]


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(k, default_value=v) for k, v in ARGS.items()]
                             + [OpaqueFunction(function=_nodes)])
