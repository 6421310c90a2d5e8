"""The CDR readers (raw subscriptions) against rclpy's own serialization, and their errors."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension

from msg_bridges import BridgeError, pose_from_tip, pressure_msg, time_msg, tip_from_pose
from msg_bridges.cdr import pressures_from_cdr, tip_from_pose_cdr

UNIT = np.array([0.0, 0.0, 0.0, 1.0])
FINITE = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(frame=st.text(st.characters(exclude_characters='\x00'), max_size=12),  # a C string: no NUL
       stamp=st.integers(0, 2**31 * 10**9 - 1), tip=st.tuples(FINITE, FINITE, FINITE),
       angle=st.floats(-math.pi, math.pi))
def test_a_serialized_tip_pose_reads_as_the_message_does(frame, stamp, tip, angle):
    quaternion = np.array([0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2)])
    msg = pose_from_tip(np.array(tip), quaternion, Header(stamp=time_msg(stamp), frame_id=frame))
    t_ns, position = tip_from_pose_cdr(serialize_message(msg), frame or 'flop_base')
    assert t_ns == stamp
    np.testing.assert_array_equal(position, tip_from_pose(msg, frame or 'flop_base')[0])


@pytest.mark.parametrize(('tip', 'quaternion', 'frame', 'match'), [
    ((0.0, 0.0, 0.04), UNIT, 'world', "in frame 'world'"),
    ((math.nan, 0.0, 0.04), UNIT, 'flop_base', 'position has non-finite'),
    ((0.0, 0.0, 0.04), np.array([0.0, 0.0, math.inf, 1.0]), 'flop_base', 'orientation has non-finite'),
    ((0.0, 0.0, 0.04), np.array([0.0, 0.0, 0.0, 2.0]), 'flop_base', 'not a unit quaternion'),
])
def test_a_bad_serialized_tip_pose_is_rejected_as_the_message_is(tip, quaternion, frame, match):
    msg = pose_from_tip(np.array(tip), quaternion, Header(frame_id=frame))
    with pytest.raises(BridgeError, match=match):
        tip_from_pose(msg, 'flop_base')
    with pytest.raises(BridgeError, match=match):
        tip_from_pose_cdr(serialize_message(msg), 'flop_base')


@settings(max_examples=40, deadline=None)
@given(values=st.lists(FINITE, min_size=0, max_size=9), tag=st.one_of(st.none(), st.integers(0, 2**62)),
       extra=st.lists(st.text('ab_ 0', max_size=9), max_size=2), offset=st.integers(0, 2**32 - 1))
def test_a_serialized_pressure_reads_with_its_period_stamp(values, tag, extra, offset):
    msg = pressure_msg(values, lockstep_ns=tag)
    msg.layout.dim = list(msg.layout.dim) + [MultiArrayDimension(label=label, size=1, stride=1) for label in extra]
    msg.layout.data_offset = offset
    t_ns, read = pressures_from_cdr(serialize_message(msg), 'applied pressure', len(values))
    assert t_ns == tag
    np.testing.assert_array_equal(read, values)


@pytest.mark.parametrize(('data', 'label', 'match'), [
    ([1.0, 2.0], '', 'has 2 entries, expected 3'),
    ([1.0, math.nan, 2.0], '', 'non-finite'),
    ([1.0, 2.0, 3.0], 'lockstep:soon', 'does not end in integer nanoseconds'),
])
def test_a_bad_serialized_pressure_is_rejected_with_the_reason(data, label, match):
    msg = Float64MultiArray(data=data)
    if label:
        msg.layout.dim = [MultiArrayDimension(label=label, size=3, stride=3)]
    with pytest.raises(BridgeError, match=match):
        pressures_from_cdr(serialize_message(msg), 'applied pressure', 3)


def test_pressures_outside_the_range_are_rejected_when_it_is_given():
    for bad in ([-1.0, 0.0, 0.0], [0.0, 150001.0, 0.0]):
        data = serialize_message(pressure_msg(bad, lockstep_ns=4_000_000))
        assert pressures_from_cdr(data, 'applied pressure', 3)[1].tolist() == bad, 'no range: accepted'
        with pytest.raises(BridgeError, match=r'applied pressure outside \[0, 150000\] Pa'):
            pressures_from_cdr(data, 'applied pressure', 3, 150000.0)
    edge = serialize_message(pressure_msg([0.0, 150000.0, 1.0]))
    assert pressures_from_cdr(edge, 'applied pressure', 3, 150000.0)[1].tolist() == [0.0, 150000.0, 1.0]


def test_truncated_or_foreign_bytes_are_rejected():
    data = serialize_message(pressure_msg([1.0, 2.0, 3.0], lockstep_ns=4_000_000))
    for cut in (0, 3, 8, 20, len(data) - 1):
        with pytest.raises(BridgeError, match='truncated|encapsulation'):
            pressures_from_cdr(data[:cut], 'applied pressure', 3)
    with pytest.raises(BridgeError, match='not little-endian CDR'):
        pressures_from_cdr(b'\x00\x00' + data[2:], 'applied pressure', 3)
    pose = serialize_message(pose_from_tip(np.zeros(3), UNIT, Header(frame_id='flop_base')))
    with pytest.raises(BridgeError, match='truncated'):
        tip_from_pose_cdr(pose[:-8], 'flop_base')
