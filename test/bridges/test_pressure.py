import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from msg_bridges import (
    BridgeError,
    applied_pressure_stamp,
    fill_pressure_msg,
    lockstep_label,
    lockstep_stamp,
    pressure_msg,
    pressures_from_msg,
    set_lockstep_tag,
)


def test_pressures_pass_through_when_valid():
    out = pressures_from_msg(Float64MultiArray(data=[0.0, 5e4, 1.5e5]), 3, 1.5e5)
    np.testing.assert_array_equal(out, [0.0, 5e4, 1.5e5])
    assert out.dtype == np.float64


@pytest.mark.parametrize(('data', 'match'), [
    ([1.0, 2.0], 'has 2 entries, expected 3'),
    ([1.0, 2.0, 3.0, 4.0], 'has 4 entries, expected 3'),
    ([1.0, float('nan'), 2.0], 'non-finite'),
    ([1.0, float('inf'), 2.0], 'non-finite'),
    ([-1.0, 0.0, 0.0], 'outside'),
    ([0.0, 0.0, 2e5], 'outside'),
])
def test_bad_pressure_commands_are_rejected_with_reason(data, match):
    with pytest.raises(BridgeError, match=match):
        pressures_from_msg(Float64MultiArray(data=data), 3, 1.5e5)


def test_pressure_message_round_trips_through_a_preallocated_message():
    msg = pressure_msg([0.0, 0.0, 0.0])
    fill_pressure_msg(msg, np.array([1.0, 2.5e4, 3.0]))
    np.testing.assert_array_equal(pressures_from_msg(msg, 3, 1e5), [1.0, 2.5e4, 3.0])


def test_lockstep_tag_round_trips_and_untagged_commands_have_none():
    t_ns = 12 * 10**9 + 345_678_901
    assert lockstep_label(t_ns) == 'lockstep:12345678901'
    tagged = pressure_msg([1.0, 2.0, 3.0], lockstep_ns=t_ns)
    assert lockstep_stamp(tagged) == t_ns
    assert list(tagged.data) == [1.0, 2.0, 3.0]
    assert lockstep_stamp(pressure_msg([1.0, 2.0, 3.0])) is None
    other = Float64MultiArray(data=[0.0] * 3)
    other.layout.dim = [MultiArrayDimension(label='pressures', size=3, stride=3)]
    assert lockstep_stamp(other) is None
    set_lockstep_tag(other, 5)
    assert lockstep_stamp(other) == 5


def test_a_malformed_lockstep_label_is_an_error():
    msg = Float64MultiArray(data=[0.0] * 3)
    msg.layout.dim = [MultiArrayDimension(label='lockstep:soon')]
    with pytest.raises(BridgeError, match='integer nanoseconds'):
        lockstep_stamp(msg)


def test_applied_pressure_carries_its_period_stamp_through_refills():
    msg = pressure_msg([0.0, 0.0, 0.0], lockstep_ns=0)
    fill_pressure_msg(msg, np.array([1.0, 2.0, 3.0]), 10**10 + 4_000_000)
    assert applied_pressure_stamp(msg) == 10**10 + 4_000_000 and list(msg.data) == [1.0, 2.0, 3.0]
    fill_pressure_msg(msg, np.array([4.0, 5.0, 6.0]), 8_000_000)  # a shorter label
    assert applied_pressure_stamp(msg) == 8_000_000
    with pytest.raises(BridgeError, match='without a period stamp'):
        applied_pressure_stamp(pressure_msg([1.0, 2.0, 3.0]))
