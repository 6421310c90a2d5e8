"""`tip_pose` (geometry_msgs/PoseStamped) and `backbone` (nav_msgs/Path), positions [m] in `flop_base`."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import Path
from std_msgs.msg import Header

from msg_bridges.validation import Array, BridgeError, check_frame, finite_values


def pose_from_tip(position: Array, quaternion: Array, header: Header) -> PoseStamped:
    """A new PoseStamped of a tip position [m] and quaternion (x, y, z, w)."""
    msg = PoseStamped(header=header, pose=Pose(position=Point(), orientation=Quaternion()))
    fill_pose(msg, position, quaternion)
    return msg


def fill_pose(msg: PoseStamped, position: Array, quaternion: Array) -> None:
    """Overwrite the pose of a pre-allocated PoseStamped: position [m], quaternion (x, y, z, w)."""
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = float(position[0]), float(position[1]), float(position[2])
    o.x, o.y, o.z, o.w = float(quaternion[0]), float(quaternion[1]), float(quaternion[2]), float(quaternion[3])


def tip_from_pose(msg: PoseStamped, base_frame: str) -> tuple[Array, Array]:
    """Position [m] and unit quaternion (x, y, z, w) of a measured tip pose.

    Raises:
        BridgeError: a frame other than base_frame, a non-finite entry, or a quaternion far from unit length.
    """
    check_frame(msg.header.frame_id, base_frame, 'tip pose')
    p, o = msg.pose.position, msg.pose.orientation
    position = finite_values((p.x, p.y, p.z), 'tip pose position')
    quaternion = finite_values((o.x, o.y, o.z, o.w), 'tip pose orientation')
    norm = float(np.linalg.norm(quaternion))
    if abs(norm - 1.0) > 1e-3:
        text = f'tip pose orientation is not a unit quaternion (norm {norm:.6g})'
        raise BridgeError(text)
    return position, quaternion / norm


def path_from_points(points: Array, header: Header) -> Path:
    """nav_msgs/Path of backbone points [m], shape (n, 3); orientations are left as identity."""
    poses = [PoseStamped(header=header, pose=Pose(position=Point(x=float(x), y=float(y), z=float(z))))
             for x, y, z in np.asarray(points, dtype=np.float64).tolist()]
    return Path(header=header, poses=poses)


def fill_path(msg: Path, points: Array) -> None:
    """Overwrite the positions of a pre-allocated Path (from path_from_points) with as many points [m], shape (n, 3)."""
    if len(msg.poses) != len(points):
        text = f'path has {len(msg.poses)} poses, got {len(points)} points'
        raise BridgeError(text)
    for pose, (x, y, z) in zip(msg.poses, np.asarray(points, dtype=np.float64).tolist(), strict=True):
        p = pose.pose.position
        p.x, p.y, p.z = x, y, z


def points_from_path(msg: Path) -> Array:
    """Backbone points [m] of a Path, shape (n, 3)."""
    return np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in msg.poses],
                    dtype=np.float64).reshape(-1, 3)
