"""A user's controller for the emulated STIFF-FLOP arm: hold the tip at a lateral target (x, y) in flop_base.

Plain rclpy, no flop_ros import: it reads `tip_pose` (geometry_msgs/PoseStamped) and answers every pose
with one `pressure_command` (std_msgs/Float64MultiArray, three chamber pressures [Pa]). The law is an
integral one: z += gain * (target - tip) * dt, p_i = common_pressure - u_i . z, with u_i the
direction of chamber i (0, +120, -120 degrees from x); pressurising chamber i pushes the tip toward
-u_i, so z is where the tip is pushed. dt comes from the poses' stamps, so in lockstep sim time the
run depends on nothing but its inputs. Pressures are clipped to [0, pressure_max].

Run it against the arm:  stiff_flop_driver &  python tip_hold_controller.py --ros-args -p target_x:=0.003
Its test, test_tip_hold_controller.py, uses only the flop_ros pytest plugin.
"""

from __future__ import annotations

import math
from typing import Any

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

DIRECTIONS = [(math.cos(a), math.sin(a)) for a in (0.0, 2 * math.pi / 3, -2 * math.pi / 3)]


class TipHoldController(Node):
    """Integral control of the tip's x, y with three chambers of one module."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('tip_hold_controller', **kwargs)
        self.target = (self.declare_parameter('target_x', 0.0).value, self.declare_parameter('target_y', 0.0).value)
        self.gain = self.declare_parameter('gain', 4.0e7).value  # [Pa / (m s)]
        self.common = self.declare_parameter('common_pressure', 50.0e3).value  # [Pa]
        self.pressure_max = self.declare_parameter('pressure_max', 150.0e3).value  # [Pa]
        self.z = [0.0, 0.0]
        self.last_ns: int | None = None
        self.publisher = self.create_publisher(Float64MultiArray, 'pressure_command', 10)
        self.create_subscription(PoseStamped, 'tip_pose', self.pose_callback, 10)

    def pose_callback(self, msg: PoseStamped) -> None:
        """Integrate the error since the last pose and publish the pressures."""
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        dt = 0.0 if self.last_ns is None else (t_ns - self.last_ns) * 1e-9
        self.last_ns = t_ns
        error = (self.target[0] - msg.pose.position.x, self.target[1] - msg.pose.position.y)
        self.z = [self.z[0] + self.gain * error[0] * dt, self.z[1] + self.gain * error[1] * dt]
        pressures = [min(max(self.common - (ux * self.z[0] + uy * self.z[1]), 0.0), self.pressure_max)
                     for ux, uy in DIRECTIONS]
        self.publisher.publish(Float64MultiArray(data=pressures))


def main() -> None:
    """Spin the controller until Ctrl-C."""
    rclpy.init()
    node = TipHoldController()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
