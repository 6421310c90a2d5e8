"""flop_ros.testing as the plugin serves it: nodes built in process in each time mode, the lockstep relay."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from flop_ros.model import ConfigError
from flop_ros.testing import LOCKSTEP_COMMANDS, TIME_PARAMS


@pytest.mark.parametrize('time', sorted(TIME_PARAMS))
def test_nodes_are_built_in_the_time_mode_with_the_keyword_parameters(flop_nodes, time):
    nodes = flop_nodes('stiff_flop_driver', 'flop_controller', time=time, rate_hz=100.0, autostart=False,
                       node_params={'flop_controller': {'mode': 'position'}})
    driver, controller = nodes['stiff_flop_driver'], nodes['flop_controller']
    assert driver.get_parameter('rate_hz').value == 100.0 == controller.get_parameter('rate_hz').value
    assert driver.get_parameter('lockstep').value is (time == 'lockstep')
    assert driver.get_parameter('publish_clock').value is (time != 'real')
    assert controller.get_parameter('use_sim_time').value is (time != 'real')
    assert controller.get_parameter('mode').value == 'position'
    assert not driver.has_parameter('mode')  # node_params went to the controller only


def test_bad_names_and_time_modes_are_refused(flop_nodes):
    with pytest.raises(ConfigError, match='known nodes'):
        flop_nodes('flop_teleporter')
    with pytest.raises(ConfigError, match='node_params'):
        flop_nodes('stiff_flop_driver', node_params={'flop_controller': {}})
    with pytest.raises(ConfigError, match="unknown time mode 'warp'"):
        flop_nodes('stiff_flop_driver', time='warp')


def test_the_relay_forwards_one_tagged_command_per_period(ros, lockstep_driver):
    relay = lockstep_driver(rate_hz=100.0)
    forwarded = ros.collect(Float64MultiArray, LOCKSTEP_COMMANDS, depth=1000)
    node = ros.node('answers_twice')
    publisher = node.create_publisher(Float64MultiArray, 'pressure_command', 10)

    def answer(_: JointState) -> None:
        for _ in range(2):  # the second answer of a period must not reach the driver
            publisher.publish(Float64MultiArray(data=[1000.0, 0.0, 0.0]))
    node.create_subscription(JointState, 'state', answer, 10)
    relay.wait_periods(50)
    labels = [m.layout.dim[0].label for m in forwarded.wait_count(50)]
    assert len(set(labels)) == len(labels)  # one command per period, each tagged with its own stamp
    assert labels[:3] == ['lockstep:0', 'lockstep:10000000', 'lockstep:20000000']
    assert relay.dropped >= relay.answered - 1
    assert relay.driver.missed_periods == 0


def test_the_suite_controller_drives_a_lockstep_driver_within_bounds(ros, flop_nodes):
    nodes = flop_nodes('stiff_flop_driver', 'flop_controller', time='lockstep')
    commands = ros.collect(Float64MultiArray, 'pressure_command', depth=1000)
    messages = commands.wait_count(100, timeout=30.0)
    assert all(0.0 <= p <= 150e3 for msg in messages for p in msg.data)
    assert nodes['stiff_flop_driver'].missed_periods == 0


def test_the_driver_process_publishes_in_its_namespace(ros, launcher):
    poses = ros.collect(PoseStamped, '/plugin_ns/tip_pose')
    driver = launcher.start('stiff_flop_driver', {'rate_hz': 100.0}, namespace='/plugin_ns')
    poses.wait_count(10, timeout=20.0)
    assert driver.stop() == 0, driver.output()
