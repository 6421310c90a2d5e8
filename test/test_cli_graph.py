"""The pure parts of flop_ros.cli_graph: ros2cli's hz report, names, message types and fields from YAML."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from flop_ros.cli_graph import CommandError, fill, hz_report, import_type, is_hidden, parse_values


def test_hz_report_is_ros2clis():
    # ros2 topic hz: rate = 1 / mean interval, population std dev, window = number of intervals
    assert hz_report([0.02, 0.02, 0.03, 0.01]) == ('average rate: 50.000\n\tmin: 0.010s max: 0.030s '
                                                   'std dev: 0.00707s window: 4')


@pytest.mark.parametrize('name, hidden', [('/_flop_cli_1', True), ('/arm1/_relay/x', True), ('/arm1/tip_pose', False),
                                          ('/rosout', False)])
def test_hidden_names_have_a_token_starting_with_underscore(name, hidden):
    assert is_hidden(name) is hidden


def test_types_are_imported_in_both_spellings_and_unknown_ones_refused():
    assert import_type('geometry_msgs/msg/PoseStamped', 'msg') is PoseStamped
    assert import_type('std_srvs/SetBool', 'srv') is SetBool
    for bad in ('geometry_msgs/msg/Nope', 'nope_msgs/msg/X', 'std_srvs/srv/SetBool', 'PoseStamped'):
        with pytest.raises(CommandError, match='unknown message type'):
            import_type(bad, 'msg')


def test_fields_are_filled_from_yaml_nested_and_ints_as_floats():
    msg = PoseStamped()
    fill(msg, parse_values('{header: {frame_id: flop_base}, pose: {position: {x: 1, y: 0.5}}}'))
    assert (msg.header.frame_id, msg.pose.position.x, msg.pose.position.y) == ('flop_base', 1.0, 0.5)
    with pytest.raises(CommandError, match="no field 'pose.positon'"):
        fill(msg, {'pose': {'positon': {}}})
    with pytest.raises(CommandError, match='bad value for header.frame_id'):
        fill(msg, {'header': {'frame_id': 3}})
    with pytest.raises(CommandError, match='bad value for data'):
        fill(Float64MultiArray(), {'data': ['a']})
    with pytest.raises(CommandError, match='must be a mapping'):
        fill(msg, [1, 2])
    with pytest.raises(CommandError, match='not YAML'):
        parse_values('{data: [1, 2')
