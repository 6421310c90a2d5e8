"""The Path and WrenchStamped CDR readers (the viewers' raw subscriptions) against rclpy's serialization."""

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from msg_bridges import BridgeError, path_from_points, time_msg, wrench_msg
from msg_bridges.cdr_views import points_from_path_cdr, wrench_from_cdr


@pytest.mark.parametrize('frame', ['flop_base', 'b', 'a_longer_frame_name_x'])  # string lengths move the alignment
@pytest.mark.parametrize('n', [2, 3, 21])
def test_a_serialized_path_reads_back_its_stamp_and_points(frame, n):
    points = np.random.default_rng(n).normal(0.0, 0.05, (n, 3))
    header = Header(stamp=time_msg(12_345_678_901), frame_id=frame)
    stamp, decoded = points_from_path_cdr(serialize_message(path_from_points(points, header)), frame)
    assert stamp == 12_345_678_901
    np.testing.assert_array_equal(decoded, points)


@pytest.mark.parametrize(('points', 'frame', 'match'), [
    (np.zeros((3, 3)), 'world', "in frame 'world'"),
    (np.zeros((1, 3)), 'flop_base', 'has 1 poses'),
    (np.array([[0.0, 0.0, 0.0], [0.0, math.nan, 0.0]]), 'flop_base', 'non-finite'),
])
def test_a_bad_serialized_path_is_rejected(points, frame, match):
    data = serialize_message(path_from_points(points, Header(frame_id=frame)))
    with pytest.raises(BridgeError, match=match):
        points_from_path_cdr(data, 'flop_base')


def test_a_truncated_path_is_rejected():
    data = serialize_message(path_from_points(np.zeros((5, 3)), Header(frame_id='flop_base')))
    with pytest.raises(BridgeError, match='truncated'):
        points_from_path_cdr(data[:-30], 'flop_base')


def test_a_serialized_wrench_reads_back_as_sent():
    msg = wrench_msg(np.array([0.1, -0.2, 0.3]), np.array([0.01, 0.0, -0.02]),
                     Header(stamp=time_msg(7_000_000_123), frame_id='flop_base'))
    stamp, force, torque = wrench_from_cdr(serialize_message(msg), 'flop_base')
    assert stamp == 7_000_000_123
    np.testing.assert_array_equal(force, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(torque, [0.01, 0.0, -0.02])


@pytest.mark.parametrize(('force', 'frame', 'match'), [
    ((0.0, 0.0, 1.0), 'world', "in frame 'world'"),
    ((math.inf, 0.0, 0.0), 'flop_base', 'force has non-finite'),
    ((3.0, 4.0, 0.0), 'flop_base', 'exceeds 4 N'),
])
def test_a_bad_serialized_wrench_is_rejected(force, frame, match):
    data = serialize_message(wrench_msg(np.array(force), np.zeros(3), Header(frame_id=frame)))
    with pytest.raises(BridgeError, match=match):
        wrench_from_cdr(data, 'flop_base', force_max=4.0)
