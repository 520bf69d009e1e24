"""What the closed-loop tests record beside the nodes (the reads, the base's motion) and the
checks they make on it: one copy for the serial and the LLRP loops."""

from __future__ import annotations

from nav_msgs.msg import Odometry
from rclpy.node import Node

from rfid_interfaces.msg import RfidRead
from rfid_reader_driver.reader_core import Settings

# What the reader calls still (its still_speed, m/s and rad/s, as the tests' reader runs):
# the promise checked is its own. A simulated base creeping at 3e-4 rad/s after a window
# stood still for the reader and moved for a stricter test, now and then.
STILL_SPEED = Settings().still_speed


def stamp_ns(msg) -> int:
    """A message's header stamp in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def record_reads_and_motion(node: Node, reads: list[RfidRead],
                            motion: list[tuple[int, bool]]) -> None:
    """Append ``node``'s reads to ``reads`` and each odometry sample's (stamp ns, moving) to
    ``motion``: moving beyond the reader's :data:`STILL_SPEED`."""
    def on_odom(msg: Odometry) -> None:
        t = msg.twist.twist
        motion.append((stamp_ns(msg), abs(t.linear.x) > STILL_SPEED
                       or abs(t.angular.z) > STILL_SPEED))

    node.create_subscription(RfidRead, 'rfid/reads', reads.append, 100)
    node.create_subscription(Odometry, 'odom', on_odom, 50)


def complete_scans(reads: list[RfidRead], size: int) -> list[list[RfidRead]]:
    """The scans of which every one of ``size`` reads arrived OK, each in index order."""
    scans: dict[int, dict[int, RfidRead]] = {}
    for r in reads:
        scans.setdefault(r.scan_id, {})[r.index] = r
    return [[s[i] for i in range(size)] for s in scans.values()
            if len(s) == size and all(r.status == RfidRead.STATUS_OK for r in s.values())]


def assert_still_during(scans: list[list[RfidRead]], motion: list[tuple[int, bool]]) -> None:
    """No odometry sample between a scan's first and last read says the base moved."""
    for scan in scans:
        first, last = stamp_ns(scan[0]), stamp_ns(scan[-1])
        assert not any(moving for stamp, moving in motion
                       if first <= stamp <= last), f'scan {scan[0].scan_id} moved'
