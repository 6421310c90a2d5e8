"""Pure conversions between model values (numpy) and common_interfaces messages, with validation.

This package is the only place that knows message field layouts; it imports message types but not rclpy.
Readers raise BridgeError (a ValueError) with the reason; `fill_*` functions overwrite pre-allocated
messages for the nodes' fast paths.
"""

from msg_bridges.diagnostics import diagnostic_array, diagnostic_status, find_status, status_values
from msg_bridges.markers import (
    backbone_markers,
    contact_plane_from_markers,
    contact_plane_marker,
    fill_backbone_markers,
)
from msg_bridges.point import point_from_msg, point_msg
from msg_bridges.pose import fill_path, fill_pose, path_from_points, points_from_path, pose_from_tip, tip_from_pose
from msg_bridges.pressure import (
    applied_pressure_stamp,
    fill_pressure_msg,
    lockstep_label,
    lockstep_stamp,
    pressure_msg,
    pressures_from_msg,
    set_lockstep_tag,
)
from msg_bridges.state import StateReader, fill_joint_state, joint_state
from msg_bridges.timing import set_stamp, stamp_ns, time_msg
from msg_bridges.validation import BridgeError, check_frame, finite_values
from msg_bridges.wrench import fill_wrench, wrench_from_msg, wrench_msg

__all__ = [
    'BridgeError', 'StateReader', 'applied_pressure_stamp', 'backbone_markers', 'check_frame',
    'contact_plane_from_markers', 'contact_plane_marker', 'diagnostic_array', 'diagnostic_status',
    'fill_backbone_markers', 'fill_joint_state', 'fill_path', 'fill_pose', 'fill_pressure_msg', 'fill_wrench',
    'find_status', 'finite_values', 'joint_state', 'lockstep_label', 'lockstep_stamp', 'path_from_points',
    'point_from_msg', 'point_msg', 'points_from_path', 'pose_from_tip', 'pressure_msg', 'pressures_from_msg',
    'set_lockstep_tag', 'set_stamp', 'stamp_ns', 'status_values', 'time_msg', 'tip_from_pose', 'wrench_from_msg',
    'wrench_msg',
]
