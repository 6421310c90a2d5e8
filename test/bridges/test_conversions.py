import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, Header

from msg_bridges import BridgeError, path_from_points, pose_from_tip, pressures_from_msg


def test_pressures_pass_through_when_valid():
    out = pressures_from_msg(Float64MultiArray(data=[0.0, 5e4, 1.5e5]), 3, 1.5e5)
    np.testing.assert_array_equal(out, [0.0, 5e4, 1.5e5])


@pytest.mark.parametrize(('data', 'match'), [
    ([1.0, 2.0], 'expected 3'),
    ([1.0, float('nan'), 2.0], 'non-finite'),
    ([1.0, float('inf'), 2.0], 'non-finite'),
    ([-1.0, 0.0, 0.0], 'outside'),
    ([0.0, 0.0, 2e5], 'outside'),
])
def test_bad_pressure_commands_are_rejected_with_reason(data, match):
    with pytest.raises(BridgeError, match=match):
        pressures_from_msg(Float64MultiArray(data=data), 3, 1.5e5)


def test_pose_and_path_carry_values_and_frame():
    header = Header(frame_id='flop_base')
    pose = pose_from_tip(np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.0, 0.0, 1.0]), header)
    assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (0.1, -0.2, 0.3)
    assert pose.header.frame_id == 'flop_base'
    path = path_from_points(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.044]]), header)
    assert len(path.poses) == 2
    assert path.poses[1].pose.position.z == 0.044
