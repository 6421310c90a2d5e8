"""`markers` (visualization_msgs/MarkerArray): the backbone as a line strip and the tip as a sphere."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from msg_bridges.validation import Array, BridgeError

BACKBONE_ID = 0
TIP_ID = 1


def backbone_markers(points: Array, header: Header, namespace: str = 'stiff_flop',
                     radius: float = 0.0125) -> MarkerArray:
    """Markers of backbone points [m], shape (n, 3): a LINE_STRIP of width 2 radius and a SPHERE at the last point.

    Args:
        points: backbone points in the header's frame [m].
        header: stamp and frame of both markers.
        namespace: marker namespace (two arms in one viewer use two namespaces).
        radius: body radius drawn [m].
    """
    pts = np.asarray(points, dtype=np.float64).tolist()
    identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    strip = Marker(header=header, ns=namespace, id=BACKBONE_ID, type=Marker.LINE_STRIP, action=Marker.ADD,
                   pose=Pose(orientation=identity), scale=Vector3(x=2.0 * radius, y=0.0, z=0.0),
                   color=ColorRGBA(r=0.9, g=0.5, b=0.1, a=0.8),
                   points=[Point(x=x, y=y, z=z) for x, y, z in pts])
    tip_x, tip_y, tip_z = pts[-1]
    tip = Marker(header=header, ns=namespace, id=TIP_ID, type=Marker.SPHERE, action=Marker.ADD,
                 pose=Pose(position=Point(x=tip_x, y=tip_y, z=tip_z), orientation=identity),
                 scale=Vector3(x=radius, y=radius, z=radius), color=ColorRGBA(r=0.1, g=0.4, b=0.9, a=1.0))
    return MarkerArray(markers=[strip, tip])


def fill_backbone_markers(msg: MarkerArray, points: Array) -> None:
    """Overwrite the line strip and tip sphere of pre-allocated markers (from backbone_markers), same point count."""
    strip, tip = msg.markers
    if len(strip.points) != len(points):
        text = f'markers have {len(strip.points)} points, got {len(points)}'
        raise BridgeError(text)
    pts = np.asarray(points, dtype=np.float64).tolist()
    for point, (x, y, z) in zip(strip.points, pts, strict=True):
        point.x, point.y, point.z = x, y, z
    position = tip.pose.position
    position.x, position.y, position.z = pts[-1]


CONTACT_ID = 0
CONTACT_NAMESPACE_SUFFIX = '/contact'
#: side and thickness of the drawn contact plane [m]
PLANE_SIZE = 0.08
PLANE_THICKNESS = 0.001


def contact_plane_marker(point: Array | None, normal: Array | None, header: Header,
                         namespace: str = 'stiff_flop') -> MarkerArray:
    """The contact plane as a thin CUBE through `point` [m] with its z axis along `normal`; DELETE when point is None.

    Its namespace is `namespace` + '/contact', so it sits beside the backbone markers in one viewer.
    """
    ns = namespace + CONTACT_NAMESPACE_SUFFIX
    if point is None or normal is None:
        return MarkerArray(markers=[Marker(header=header, ns=ns, id=CONTACT_ID, action=Marker.DELETE)])
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    # shortest arc e_z -> n as a quaternion (x, y, z, w); a normal along -z turns about x
    w = 1.0 + n[2]
    if w < 1e-9:
        quat = Quaternion(x=1.0, y=0.0, z=0.0, w=0.0)
    else:
        q = np.array([-n[1], n[0], 0.0, w])
        q /= np.linalg.norm(q)
        quat = Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))
    px, py, pz = (float(c) for c in point)
    # the slab's face lies on the plane: its centre half a thickness inside the obstacle
    centre = Point(x=px - n[0] * PLANE_THICKNESS / 2, y=py - n[1] * PLANE_THICKNESS / 2,
                   z=pz - n[2] * PLANE_THICKNESS / 2)
    marker = Marker(header=header, ns=ns, id=CONTACT_ID, type=Marker.CUBE, action=Marker.ADD,
                    pose=Pose(position=centre, orientation=quat),
                    scale=Vector3(x=PLANE_SIZE, y=PLANE_SIZE, z=PLANE_THICKNESS),
                    color=ColorRGBA(r=0.5, g=0.5, b=0.5, a=0.6))
    return MarkerArray(markers=[marker])


def contact_plane_from_markers(msg: MarkerArray) -> tuple[bool, Array | None]:
    """The contact plane a `markers` message carries: (found, [point (3), normal (3)] or None when deleted).

    found is False when the message holds no contact marker (namespace ending in '/contact'); the inverse
    of `contact_plane_marker`.
    """
    for marker in msg.markers:
        if not marker.ns.endswith(CONTACT_NAMESPACE_SUFFIX):
            continue
        if marker.action != Marker.ADD:
            return True, None
        q = marker.pose.orientation
        x, y, z, w = q.x, q.y, q.z, q.w
        normal = np.array([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)])  # R e_z
        c = marker.pose.position
        point = np.array([c.x, c.y, c.z]) + normal * (marker.scale.z / 2)
        return True, np.concatenate([point, normal])
    return False, None
