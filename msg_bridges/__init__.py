"""Pure conversions between model values (numpy) and common_interfaces messages, with validation.

This package is the only place that knows message field layouts; it imports message types but not rclpy.
"""

from msg_bridges.conversions import BridgeError, path_from_points, pose_from_tip, pressures_from_msg

__all__ = ['BridgeError', 'path_from_points', 'pose_from_tip', 'pressures_from_msg']
