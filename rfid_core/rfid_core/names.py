"""Names under a ROS namespace: frame ids and /diagnostics status names (ROS-free).

Several robots share one ROS graph when each runs under its own namespace (``/robot1``). Topic
names are relative, so they follow the namespace by themselves; frame ids and the names of
/diagnostics statuses are plain strings and follow it through these rules:

- a frame id is relative unless it starts with ``/``: ``base_link`` in ``/robot1`` is
  ``robot1/base_link`` (tf2 frame ids carry no leading slash); ``/world`` is ``world`` in
  any namespace (a frame the robots share). In the root namespace nothing changes.
- a status is named ``<node's fully qualified name without the leading slash>: <name>``
  (``robot1/rfid_localizer: localizer``; ``rfid_localizer: localizer`` in the root).
- a watcher sees a status of its own namespace by its relative name (``rfid_localizer:
  localizer``) and any other by its absolute name (``/robot2/rfid_localizer: localizer``), so
  a list of watched names written for one robot watches that robot's nodes only.
"""

from __future__ import annotations

import re

_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')

# Topics the robots share whatever their namespace: one /diagnostics for every node, one tf
# tree whose frames carry each robot's prefix. (/clock is shared too, unless each simulated
# robot runs its own: rfid_bringup.system.clock_remapping.)
SHARED_TOPICS = ('/diagnostics', '/tf', '/tf_static')
# Topics rclpy itself keeps in the root namespace.
ROS_TOPICS = ('/rosout', '/parameter_events')
# How the reason of every turn the reader sends on cmd_motion begins (pointing: base): tools
# that show the planner's windows leave these MOVEs out.
READER_TURN_REASON = 'reader turn'


# The longest namespace: the nodes' longest names under it (an action's
# ``/approach_tag/_action/get_result`` service, ~40 characters with DDS's prefix) must stay
# within the 255 characters of a DDS topic name.
MAX_NAMESPACE = 100


def normalize_namespace(text: str) -> str:
    """``robot1``, ``/robot1/`` -> ``/robot1``; ``''`` or ``/`` -> ``''`` (the root);
    ValueError naming what is wrong otherwise (a token must be a ROS name token, the whole at
    most MAX_NAMESPACE characters)."""
    tokens = text.strip().strip('/').split('/') if text.strip('/ ') else []
    shown = text if len(text) <= 40 else text[:40] + '...'
    for token in tokens:
        if not _TOKEN.fullmatch(token):
            raise ValueError(f'namespace {shown!r}: {token[:40]!r} is not a ROS name token '
                             '(letters, digits, underscores; not starting with a digit)')
    ns = ''.join('/' + t for t in tokens)
    if len(ns) > MAX_NAMESPACE:
        raise ValueError(f'namespace {shown!r}: {len(ns)} characters, at most '
                         f'{MAX_NAMESPACE}')
    return ns


def frame_prefix(namespace: str) -> str:
    """The prefix relative frame ids get in ``namespace``: ``/robot1`` -> ``robot1/``,
    the root -> ``''``."""
    ns = namespace.strip('/')
    return f'{ns}/' if ns else ''


def resolve_frame(frame_id: str, namespace: str) -> str:
    """``frame_id`` as stamped by a node in ``namespace`` (see the module's rules)."""
    if frame_id.startswith('/'):
        return frame_id.lstrip('/')
    return frame_prefix(namespace) + frame_id


def status_name(node_fqn: str, name: str) -> str:
    """The /diagnostics status name of ``name`` reported by the node ``node_fqn``."""
    return f'{node_fqn.lstrip("/")}: {name}'


def relative_status_name(status: str, namespace: str) -> str:
    """A status name as a watcher in ``namespace`` refers to it: relative for its own
    namespace's nodes, absolute (``/...``) for the others'."""
    prefix = frame_prefix(namespace)
    if status.startswith(prefix):
        return status[len(prefix):]
    return '/' + status


class OdomFrame:
    """The one odometry frame a node follows: the configured one, or the first it sees.
    Odometry of a second source (an EKF beside the wheel odometry, another base on the same
    topic) is never mixed in: its poses are in another frame and would jump the robot."""

    def __init__(self, configured: str = '') -> None:
        self.frame = configured

    def refuse(self, frame: str) -> str | None:
        """Why odometry in ``frame`` is refused, or None when it is the one followed."""
        if not self.frame:
            self.frame = frame
            return None
        if frame != self.frame:
            return f'odometry in frame {frame[:80]!r} refused: following {self.frame!r}'
        return None
