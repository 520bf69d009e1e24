"""MarkerArray messages of what the localizer believes: the grid cells and the estimate.

Everything is drawn in the base frame (x forward, y left): each cell's nominal point and,
optionally, its outline (the ring sector it spans), and the estimate as a flat ellipse whose
axes are two standard deviations along the range and across it.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from rfid_localizer.codebook import Cell
from rfid_localizer.estimators import Estimate

CELLS_NS = 'rfid_cells'
ESTIMATE_NS = 'rfid_estimate'
MIN_SCALE = 0.02  # m: a marker of zero size is invisible (and some viewers reject it)
ARC_STEP = math.radians(5.0)


def _marker(ns: str, marker_id: int, kind: int, frame_id: str, stamp=None) -> Marker:
    m = Marker()
    m.header.frame_id = frame_id
    if stamp is not None:
        m.header.stamp = stamp
    m.ns = ns
    m.id = marker_id
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.frame_locked = True
    return m


def _delete(ns: str, marker_id: int, frame_id: str) -> Marker:
    m = _marker(ns, marker_id, Marker.SPHERE, frame_id)
    m.action = Marker.DELETE
    return m


def _arc(r: float, b0: float, b1: float) -> list[Point]:
    n = max(1, int(math.ceil(abs(b1 - b0) / ARC_STEP)))
    return [Point(x=r * math.cos(b0 + (b1 - b0) * k / n), y=r * math.sin(b0 + (b1 - b0) * k / n))
            for k in range(n + 1)]


def _outline(cell: Cell) -> list[Point]:
    # line-list pairs around the ring sector [r0, r1] x [b0, b1]
    (r0, r1), (b0, b1) = cell.range_extent, cell.bearing_extent
    points: list[Point] = []
    for r in (r0, r1):
        if r > 1e-6:
            arc = _arc(r, b0, b1)
            for a, b in zip(arc[:-1], arc[1:], strict=True):
                points += [a, b]
    for b in (b0, b1):
        points += [Point(x=r0 * math.cos(b), y=r0 * math.sin(b)),
                   Point(x=r1 * math.cos(b), y=r1 * math.sin(b))]
    return points


def cell_markers(cells: Sequence[Cell], frame_id: str, outlines: bool = True) -> MarkerArray:
    """The cells' nominal points (id 0) and, if ``outlines``, their outlines (id 1; deleted
    otherwise), so that a new grid replaces the old one."""
    points = _marker(CELLS_NS, 0, Marker.SPHERE_LIST, frame_id)
    points.scale.x = points.scale.y = points.scale.z = 0.06
    points.color = ColorRGBA(r=0.2, g=0.5, b=1.0, a=0.9)
    points.points = [Point(x=c.x, y=c.y) for c in cells]
    if not outlines:
        return MarkerArray(markers=[points, _delete(CELLS_NS, 1, frame_id)])
    lines = _marker(CELLS_NS, 1, Marker.LINE_LIST, frame_id)
    lines.scale.x = 0.01
    lines.color = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.6)
    lines.points = [p for c in cells for p in _outline(c)]
    return MarkerArray(markers=[points, lines])


def estimate_markers(e: Estimate, frame_id: str, stamp) -> MarkerArray:
    """The estimate (id 1, a sphere) and its uncertainty (id 0, a flat cylinder of two
    stddevs along and across the range); both deleted when the tag was not found."""
    if not e.found:
        return MarkerArray(markers=[_delete(ESTIMATE_NS, 0, frame_id),
                                    _delete(ESTIMATE_NS, 1, frame_id)])
    ellipse = _marker(ESTIMATE_NS, 0, Marker.CYLINDER, frame_id, stamp)
    ellipse.pose.position.x, ellipse.pose.position.y = float(e.x), float(e.y)
    ellipse.pose.orientation.z = math.sin(0.5 * e.bearing)
    ellipse.pose.orientation.w = math.cos(0.5 * e.bearing)
    ellipse.scale.x = max(2.0 * float(e.range_stddev), MIN_SCALE)
    ellipse.scale.y = max(2.0 * float(e.range * e.bearing_stddev), MIN_SCALE)
    ellipse.scale.z = 0.01
    ellipse.color = ColorRGBA(r=1.0, g=0.5, b=0.0, a=0.4)
    point = _marker(ESTIMATE_NS, 1, Marker.SPHERE, frame_id, stamp)
    point.pose.position.x, point.pose.position.y = float(e.x), float(e.y)
    point.scale.x = point.scale.y = point.scale.z = 0.08
    point.color = ColorRGBA(r=1.0, g=0.2, b=0.0, a=1.0)
    return MarkerArray(markers=[ellipse, point])
