import math

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from std_msgs.msg import Header

from msg_bridges import (
    BridgeError,
    backbone_markers,
    contact_plane_from_markers,
    contact_plane_marker,
    fill_backbone_markers,
    fill_path,
    fill_pose,
    fill_wrench,
    path_from_points,
    point_from_msg,
    point_msg,
    points_from_path,
    pose_from_tip,
    tip_from_pose,
    wrench_from_msg,
    wrench_msg,
)

BASE = Header(frame_id='flop_base')


def test_pose_round_trips_and_a_preallocated_pose_is_overwritten():
    pose = pose_from_tip(np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.0, 0.0, 1.0]), BASE)
    assert pose.header.frame_id == 'flop_base'
    fill_pose(pose, np.array([0.01, 0.02, 0.04]), np.array([0.0, math.sin(0.1), 0.0, math.cos(0.1)]))
    position, quaternion = tip_from_pose(pose, 'flop_base')
    np.testing.assert_allclose(position, [0.01, 0.02, 0.04])
    np.testing.assert_allclose(quaternion, [0.0, math.sin(0.1), 0.0, math.cos(0.1)])


@pytest.mark.parametrize(('frame', 'position', 'quaternion', 'match'), [
    ('world', (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), "frame 'world'"),
    ('flop_base', (0.0, math.nan, 0.0), (0.0, 0.0, 0.0, 1.0), 'non-finite'),
    ('flop_base', (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0), 'unit quaternion'),
])
def test_bad_poses_are_rejected(frame, position, quaternion, match):
    pose = pose_from_tip(np.array(position), np.array(quaternion), Header(frame_id=frame))
    with pytest.raises(BridgeError, match=match):
        tip_from_pose(pose, 'flop_base')


def test_path_round_trips_points():
    points = np.array([[0.0, 0.0, 0.0], [0.001, 0.0, 0.022], [0.003, 0.0, 0.044]])
    path = path_from_points(points, BASE)
    assert len(path.poses) == 3
    assert path.poses[0].header.frame_id == 'flop_base'
    np.testing.assert_array_equal(points_from_path(path), points)
    fill_path(path, points[::-1])
    np.testing.assert_array_equal(points_from_path(path), points[::-1])
    with pytest.raises(BridgeError, match='3 poses, got 2'):
        fill_path(path, points[:2])


def test_wrench_round_trips_and_an_empty_frame_reads_as_the_base_frame():
    msg = wrench_msg(np.array([0.5, 0.0, -0.1]), np.array([0.0, 0.01, 0.0]), Header(frame_id=''))
    force, torque = wrench_from_msg(msg, 'flop_base')
    np.testing.assert_array_equal(force, [0.5, 0.0, -0.1])
    np.testing.assert_array_equal(torque, [0.0, 0.01, 0.0])
    fill_wrench(msg, np.zeros(3), np.array([0.0, 0.0, 0.02]))
    assert wrench_from_msg(msg, 'flop_base')[1][2] == 0.02


@pytest.mark.parametrize(('force', 'torque', 'frame', 'match'), [
    ((math.inf, 0.0, 0.0), (0.0, 0.0, 0.0), 'flop_base', 'non-finite'),
    ((0.0, 0.0, 0.0), (math.nan, 0.0, 0.0), 'flop_base', 'non-finite'),
    ((3.0, 4.0, 0.0), (0.0, 0.0, 0.0), 'flop_base', 'exceeds 4 N'),
    ((0.0, 0.0, 0.0), (0.0, 0.3, 0.0), 'flop_base', 'exceeds 0.2 N m'),
    ((0.1, 0.0, 0.0), (0.0, 0.0, 0.0), 'tool0', "frame 'tool0'"),
])
def test_bad_wrenches_are_rejected(force, torque, frame, match):
    msg = wrench_msg(np.array(force), np.array(torque), Header(frame_id=frame))
    with pytest.raises(BridgeError, match=match):
        wrench_from_msg(msg, 'flop_base', force_max=4.0, torque_max=0.2)


def test_setpoint_becomes_an_array_and_bad_ones_are_rejected():
    np.testing.assert_array_equal(point_from_msg(point_msg(np.array([0.01, 0.0, 0.045]), BASE), 'flop_base'),
                                  [0.01, 0.0, 0.045])
    with pytest.raises(BridgeError, match='non-finite'):
        point_from_msg(point_msg(np.array([0.01, math.nan, 0.045]), BASE), 'flop_base')
    with pytest.raises(BridgeError, match="frame 'map'"):
        point_from_msg(PointStamped(header=Header(frame_id='map')), 'flop_base')


def test_markers_draw_the_backbone_and_the_tip():
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.001, 0.02], [0.0, 0.003, 0.044]])
    markers = backbone_markers(points, BASE, namespace='arm1')
    strip, tip = markers.markers
    assert [(p.x, p.y, p.z) for p in strip.points] == [tuple(p) for p in points.tolist()]
    assert (tip.pose.position.y, tip.pose.position.z) == (0.003, 0.044)
    assert {strip.ns, tip.ns} == {'arm1'}
    assert strip.id != tip.id
    fill_backbone_markers(markers, points * 2.0)
    assert (strip.points[1].y, tip.pose.position.z) == (0.002, 0.088)
    with pytest.raises(BridgeError, match='3 points, got 1'):
        fill_backbone_markers(markers, points[:1])


@pytest.mark.parametrize('normal', [(0.0, 0.0, -1.0), (0.0, 0.0, 1.0), (0.6, 0.0, 0.8), (0.0, -0.6, -0.8)])
def test_a_contact_plane_marker_reads_back_as_its_plane(normal):
    header = Header(frame_id='flop_base')
    msg = contact_plane_marker(np.array([0.01, -0.02, 0.05]), np.array(normal), header)
    found, plane = contact_plane_from_markers(msg)
    assert found
    np.testing.assert_allclose(plane, [0.01, -0.02, 0.05, *normal], atol=1e-12)
    assert contact_plane_from_markers(contact_plane_marker(None, None, header)) == (True, None)
    assert contact_plane_from_markers(backbone_markers(np.zeros((3, 3)), header)) == (False, None)
