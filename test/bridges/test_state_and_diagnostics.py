import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from msg_bridges import (
    BridgeError,
    StateReader,
    diagnostic_array,
    diagnostic_status,
    fill_joint_state,
    find_status,
    joint_state,
    set_stamp,
    stamp_ns,
    status_values,
    time_msg,
)

NAMES = ['m0_mid_x', 'm0_mid_y', 'm0_mid_z', 'm0_tip_x', 'm0_tip_y', 'm0_tip_z', 'base_slope_x']


def test_state_is_read_back_by_name_in_the_readers_order():
    q = np.arange(7.0)
    msg = joint_state(NAMES, q, -q, Header(frame_id='flop_base'))
    reader = StateReader(['m0_tip_x', 'm0_tip_y', 'm0_tip_z'])
    position, velocity = reader.read(msg)
    np.testing.assert_array_equal(position, [3.0, 4.0, 5.0])
    np.testing.assert_array_equal(velocity, [-3.0, -4.0, -5.0])
    fill_joint_state(msg, q + 10.0, q)
    np.testing.assert_array_equal(reader.read(msg)[0], [13.0, 14.0, 15.0])


def test_a_serialized_state_reads_back_with_rosbags():
    q = np.linspace(-0.01, 0.05, 7)
    msg = joint_state(NAMES, q, 2.0 * q, Header(frame_id='flop_base'))
    set_stamp(msg.header.stamp, 12_345_678_901)
    fill_joint_state(msg, q + 1.0, q)  # a refilled pre-allocated state as the driver publishes it
    state = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(serialize_message(msg), 'sensor_msgs/msg/JointState')
    assert state.name == NAMES and state.header.frame_id == 'flop_base'
    assert (state.header.stamp.sec, state.header.stamp.nanosec) == (12, 345_678_901)
    np.testing.assert_array_equal(state.position, q + 1.0)
    np.testing.assert_array_equal(state.velocity, q)
    np.testing.assert_array_equal(state.effort, np.zeros(7))


def test_state_reader_follows_a_change_of_names():
    reader = StateReader(['m0_tip_z'])
    assert reader.read(joint_state(NAMES, np.arange(7.0), np.zeros(7), Header()))[0][0] == 5.0
    shorter = NAMES[3:6]
    assert reader.read(joint_state(shorter, np.array([1.0, 2.0, 3.0]), np.zeros(3), Header()))[0][0] == 3.0


def test_state_without_velocity_reads_zero_rates():
    msg = JointState(name=NAMES[:3], position=[1.0, 2.0, 3.0])
    np.testing.assert_array_equal(StateReader(NAMES[:3]).read(msg)[1], np.zeros(3))


@pytest.mark.parametrize(('names', 'position', 'velocity', 'match'), [
    (NAMES[:3], [1.0, 2.0], [], 'state position has 2 entries, expected 3'),
    (NAMES[:3], [1.0, math.nan, 2.0], [], 'non-finite'),
    (NAMES[:3], [1.0, 2.0, 3.0], [0.0], 'state velocity has 1 entries'),
    (['a', 'b', 'c'], [1.0, 2.0, 3.0], [], 'lacks entries'),
])
def test_malformed_states_are_rejected(names, position, velocity, match):
    msg = JointState(name=names, position=position, velocity=velocity)
    with pytest.raises(BridgeError, match=match):
        StateReader(NAMES[:3]).read(msg)


def test_stamps_are_exact_integer_nanoseconds():
    t_ns = 1_234_567_890_123
    assert stamp_ns(time_msg(t_ns)) == t_ns
    header = Header()
    set_stamp(header.stamp, t_ns + 1)
    assert (header.stamp.sec, header.stamp.nanosec) == (1234, 567_890_124)


def test_diagnostics_carry_level_message_and_values():
    status = diagnostic_status('driver: dynamics', DiagnosticStatus.WARN, 'lagging',
                               {'steps': 10, 'sim_time': 0.0123456789, 'paused': False})
    assert status.level == DiagnosticStatus.WARN
    assert status_values(status) == {'steps': '10', 'sim_time': '0.0123457', 'paused': 'false'}
    array = diagnostic_array(Header(), [status])
    assert find_status(array, 'driver') is status
    assert find_status(array, 'controller') is None
