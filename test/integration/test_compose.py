"""Driver and controller composed in one process on one executor: the lockstep loop closes without DDS hops."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter

from flop_ros.model import ConfigError
from flop_ros.nodes.compose import build
from flop_ros.testing import wait_for
from msg_bridges import stamp_ns


def test_composed_lockstep_loop_advances_one_period_per_answer(ros):
    driver, controller = build(['stiff_flop_driver', 'flop_controller'], context=ros.context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('publish_clock', value=True),
        Parameter('realtime_factor', value=0.0), Parameter('use_sim_time', value=True)])
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    ros.add(driver)
    ros.add(controller)
    wait_for(lambda: controller.stats['ticks'] >= 200, timeout=30.0, what='200 answered periods')
    assert controller.stats['law_failures'] == 0 and controller.health.values('rejected_states') == {
        'rejected_states': 0}
    stamps = sorted({stamp_ns(m.header.stamp) for m in poses.messages})
    assert stamps[-1] >= 150 * 4_000_000  # every answer advanced the driver one 4 ms period
    assert driver.missed_periods == 0


def test_unknown_node_names_are_refused_with_the_known_ones(ros):
    with pytest.raises(ConfigError, match='flop_controller'):
        build(['flop_teleporter'], context=ros.context)
