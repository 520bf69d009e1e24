"""QoS profiles shared by the nodes."""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)


def liveliness_qos(lease: float, depth: int = 10, manual: bool = False) -> QoSProfile:
    """Reliable, volatile, AUTOMATIC liveliness with ``lease`` s of wall clock (0: none).

    ``manual`` offers MANUAL_BY_TOPIC instead (for writers): the writer is alive only while
    the node itself publishes or calls ``publisher.assert_liveliness()``, so a process whose
    Python is hung loses its liveliness, where AUTOMATIC is asserted by DDS threads that go on
    regardless. Readers requesting AUTOMATIC match such writers.

    A writer offering lease L matches readers requesting L or longer; a reader requesting a
    finite lease hears no writer that offers none. A reader learns that a writer is gone
    after the lease it *requested*.
    """
    if lease <= 0.0:
        return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      liveliness=(LivelinessPolicy.MANUAL_BY_TOPIC if manual
                                  else LivelinessPolicy.AUTOMATIC),
                      liveliness_lease_duration=Duration(seconds=lease))


def odom_qos(depth: int = 10) -> QoSProfile:
    """For subscribing to odometry: BEST_EFFORT, VOLATILE, keep last ``depth``.

    Many bases publish odometry as sensor data (best effort); a RELIABLE subscription hears
    none of them, while a BEST_EFFORT one hears reliable and best-effort publishers alike.
    Odometry is a stream where only the newest pose matters, so losing one is harmless.
    """
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
