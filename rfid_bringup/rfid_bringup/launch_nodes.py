"""The ``ros2 launch`` action of one node of the system table (both launch files use it).

The reader is a managed (lifecycle) node: it starts as a ``launch_ros`` ``LifecycleNode``, so
launch's lifecycle events (``ChangeState``, ``OnStateTransition``) and a lifecycle manager
can drive it. It configures and activates itself (its ``autostart`` parameter, on by
default), retrying while its port cannot be opened, which launch's one-shot transitions
would not; with ``autostart: false`` in the robot file a lifecycle manager (Nav2's, or
``ros2 lifecycle set``) takes it through its states.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory

from rfid_bringup.system import NodeSpec

# (package, executable) of the managed nodes.
LIFECYCLE_NODES = frozenset({('rfid_reader_driver', 'reader_node')})


def launch_action(spec: NodeSpec):
    """A ``launch_ros`` Node (LifecycleNode for a managed one) with the node's installed YAML
    and the spec's parameters on top."""
    # Imported here: only ``ros2 launch`` has launch_ros; the rest of rfid_bringup runs
    # without it.
    from launch_ros.actions import LifecycleNode, Node

    kind = LifecycleNode if (spec.package, spec.executable) in LIFECYCLE_NODES else Node
    return kind(package=spec.package, executable=spec.executable, name=spec.name,
                namespace=spec.namespace, output='screen',
                parameters=[os.path.join(get_package_share_directory(spec.package), 'config',
                                         spec.config), spec.parameters],
                remappings=list(spec.remappings))
