import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model import ConfigError
from flop_ros.nodes.scenario import ScenarioNode
from flop_ros.scenarios import load_scenario
from flop_ros.testing import wait_for
from msg_bridges import lockstep_stamp, stamp_ns, time_msg

SCENARIO = {
    'duration': 1.0, 'rate_hz': 20.0,
    'profiles': {
        'tip_setpoint': [{'type': 'ramp', 'start': 0.0, 'duration': 1.0, 'from': [0.0, 0.0, 0.04],
                          'to': [0.004, 0.0, 0.04]}],
        'external_wrench': [{'type': 'step', 'start': 0.5, 'value': [0.2, 0.0, 0.0, 0.0, 0.0, 0.0]}],
        'pressure_command': [{'type': 'ramp', 'start': 0.0, 'duration': 1.0, 'from': [0.0, 0.0, 0.0],
                              'to': [1e5, 0.0, 0.0]}],
    },
}
T0 = 100 * 10**9  # the run starts at ROS time 100 s


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / 'ramp.yaml'
    path.write_text(yaml.safe_dump(SCENARIO))
    return path


def start(ros, path, **params):
    overrides = [Parameter('file', value=str(path)), Parameter('use_sim_time', value=True)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(ScenarioNode(context=ros.context, parameter_overrides=overrides))


def run_clock(ros, node, seconds):
    """Publish /clock from T0 in 10 ms steps, each once the node has followed, until it ends or `seconds` pass."""
    clock = ros.node('clock_source').create_publisher(Clock, '/clock', 10)
    for k in range(round(seconds * 100) + 1):
        t_ns = T0 + k * 10**7
        clock.publish(Clock(clock=time_msg(t_ns)))
        wait_for(lambda t_ns=t_ns: node.get_clock().now().nanoseconds >= t_ns, what=f'the node at {t_ns} ns')
        if node.exit_code() is not None:
            break


def test_it_plays_the_file_on_sim_time_and_ends_with_exit_code_zero(ros, scenario_file):
    node = start(ros, scenario_file)
    setpoints = ros.collect(PointStamped, 'tip_setpoint')
    loads = ros.collect(WrenchStamped, 'external_wrench')
    expected = load_scenario(scenario_file)
    run_clock(ros, node, 1.2)
    assert node.exit_code() == 0
    start_ns = stamp_ns(setpoints.wait_count(1)[0].header.stamp)
    wait_for(lambda: stamp_ns(setpoints.latest.header.stamp) - start_ns >= 10**9, what='the last setpoint')
    assert len(setpoints) >= 15  # 20 Hz for 1 s, sampled on the sim clock
    for msg in setpoints.messages:
        t = (stamp_ns(msg.header.stamp) - start_ns) / 1e9
        np.testing.assert_allclose([msg.point.x, msg.point.y, msg.point.z], expected.sample(t)['tip_setpoint'])
        assert msg.header.frame_id == 'flop_base'
    # the load is silent until its first segment starts at 0.5 s
    first_load = (stamp_ns(loads.messages[0].header.stamp) - start_ns) / 1e9
    assert 0.5 <= first_load < 0.6 and loads.messages[0].wrench.force.x == 0.2


def test_lookahead_sends_setpoints_ahead_stamped_with_their_time_but_not_the_load(ros, scenario_file):
    node = start(ros, scenario_file, lookahead=0.2)
    setpoints = ros.collect(PointStamped, 'tip_setpoint')
    loads = ros.collect(WrenchStamped, 'external_wrench')
    run_clock(ros, node, 0.7)
    expected = load_scenario(scenario_file)
    first = setpoints.wait_count(1)[0]
    start_ns = stamp_ns(first.header.stamp) - 200_000_000  # the first tick, 0.2 s before the first stamp
    for msg in setpoints.messages:
        t = (stamp_ns(msg.header.stamp) - start_ns) / 1e9
        np.testing.assert_allclose([msg.point.x, msg.point.y, msg.point.z], expected.sample(t)['tip_setpoint'])
    load = loads.wait_count(1)[0]
    assert 0.5 <= (stamp_ns(load.header.stamp) - start_ns) / 1e9 < 0.6  # the load is applied on arrival: not ahead


def test_a_fixed_start_time_makes_scenario_time_ros_time_minus_it(ros, scenario_file):
    start_s = 100.255  # between two 10 ms clock steps: the first sample is the first tick after it
    node = start(ros, scenario_file, start_time=start_s)
    setpoints = ros.collect(PointStamped, 'tip_setpoint')
    run_clock(ros, node, 0.6)
    expected = load_scenario(scenario_file)
    assert stamp_ns(setpoints.wait_count(3)[0].header.stamp) >= start_s * 1e9
    for msg in setpoints.messages:
        t = stamp_ns(msg.header.stamp) / 1e9 - start_s
        np.testing.assert_allclose([msg.point.x, msg.point.y, msg.point.z], expected.sample(t)['tip_setpoint'],
                                   atol=1e-12)


def test_in_lockstep_every_state_gets_one_tagged_pressure_command(ros, scenario_file):
    start(ros, scenario_file, lockstep=True)
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    states = ros.node('state_source').create_publisher(JointState, 'state', 10)
    wait_for(lambda: states.get_subscription_count() > 0, what='the scenario subscribing to state')
    stamps = [T0 + k * 4 * 10**6 for k in range(20)]  # 250 Hz periods
    for t_ns in stamps:
        states.publish(JointState(header=Header(stamp=time_msg(t_ns), frame_id='flop_base')))
        commands.wait_until(lambda m, t_ns=t_ns: lockstep_stamp(m) == t_ns, what=f'the answer to {t_ns}')
    assert [lockstep_stamp(m) for m in commands.messages] == stamps
    expected = load_scenario(scenario_file)
    for t_ns, msg in zip(stamps, commands.messages, strict=True):
        np.testing.assert_allclose(msg.data, expected.sample((t_ns - T0) / 1e9)['pressure_command'])


def test_a_scenario_for_another_arm_is_refused(ros, tmp_path):
    path = tmp_path / 'two.yaml'
    path.write_text(yaml.safe_dump({**SCENARIO, 'n_modules': 2, 'profiles': {
        'pressure_command': [{'type': 'step', 'start': 0.0, 'value': [0.0] * 6}]}}))
    with pytest.raises(ConfigError, match='n_modules = 2'):
        ScenarioNode(context=ros.context, parameter_overrides=[Parameter('file', value=str(path))])
