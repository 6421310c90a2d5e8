"""Testing a user's controller against the emulated arm with the flop_ros pytest plugin alone.

`lockstep_driver` builds the arm in this process, in lockstep: it advances one control period per
command, and the relay feeds it the controller's answer to each period, so the run is deterministic
and faster than real time. `ros` is the private ROS session (a context, a spinning executor) both live on.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from tip_hold_controller import TipHoldController

TARGET = (-2.0e-3, 1.5e-3)  # [m]
PERIODS = 300  # 3 s at 100 Hz


def start_loop(ros, lockstep_driver, namespace=''):
    relay = lockstep_driver(rate_hz=100.0, namespace=namespace)
    poses = ros.collect(PoseStamped, f'{namespace}/tip_pose', depth=PERIODS + 50)
    overrides = [Parameter('target_x', value=TARGET[0]), Parameter('target_y', value=TARGET[1]),
                 Parameter('use_sim_time', value=True)]
    ros.add(TipHoldController(context=ros.context, namespace=namespace or None, parameter_overrides=overrides))
    return relay, poses


def test_the_controller_brings_the_tip_to_its_target(ros, lockstep_driver):
    relay, poses = start_loop(ros, lockstep_driver)
    relay.wait_periods(PERIODS, timeout=60.0)
    start = poses.messages[0].pose.position
    assert math.hypot(start.x - TARGET[0], start.y - TARGET[1]) > 2e-3  # it starts hanging straight
    end = poses.wait_until(lambda m: m.header.stamp.sec >= 2, what='the pose after 2 s').pose.position
    assert math.hypot(end.x - TARGET[0], end.y - TARGET[1]) < 0.2e-3
    assert relay.driver.missed_periods == 0  # every period was answered by the controller


def test_two_lockstep_runs_are_identical(ros, lockstep_driver):
    runs = [start_loop(ros, lockstep_driver, namespace) for namespace in ('/first', '/second')]
    for relay, _ in runs:
        relay.wait_periods(100, timeout=60.0)
    tracks = [{(m.header.stamp.sec, m.header.stamp.nanosec): (m.pose.position.x, m.pose.position.y)
               for m in poses.messages} for _, poses in runs]
    common = sorted(set(tracks[0]) & set(tracks[1]))
    assert len(common) >= 90
    assert [tracks[0][k] for k in common] == [tracks[1][k] for k in common]
