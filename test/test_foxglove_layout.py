"""The shipped Foxglove layout names only suite topics, and message paths that exist in their types."""

import json
import re
from pathlib import Path

import pytest

from flop_ros.nodes.bag_topics import message_class

LAYOUT = Path(__file__).resolve().parents[1] / 'config' / 'foxglove_layout.json'
SUITE_TOPICS = {  # DESIGN.md section 4
    '/tip_pose': 'geometry_msgs/msg/PoseStamped', '/backbone': 'nav_msgs/msg/Path',
    '/markers': 'visualization_msgs/msg/MarkerArray', '/tip_setpoint': 'geometry_msgs/msg/PointStamped',
    '/applied_pressure': 'std_msgs/msg/Float64MultiArray', '/applied_wrench': 'geometry_msgs/msg/WrenchStamped',
    '/estimated_wrench': 'geometry_msgs/msg/WrenchStamped', '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/flop_static_solver/equilibrium/backbone': 'nav_msgs/msg/Path'}
LAYOUT_DATA = json.loads(LAYOUT.read_text())
PLOT_PATHS = [p['value'] for key, config in LAYOUT_DATA['configById'].items() if key.startswith('Plot!')
              for p in config['paths']]


def panels(tree: object) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    assert isinstance(tree, dict)
    return panels(tree['first']) + panels(tree['second'])


def test_every_panel_in_the_tree_is_configured_and_the_3d_panel_shows_the_arm():
    assert sorted(panels(LAYOUT_DATA['layout'])) == sorted(LAYOUT_DATA['configById'])
    scene = LAYOUT_DATA['configById']['3D!arm']
    assert set(scene['topics']) <= set(SUITE_TOPICS) and {'/backbone', '/markers'} <= set(scene['topics'])
    assert scene['publish']['pointTopic'] == '/tip_setpoint'


@pytest.mark.parametrize('path', PLOT_PATHS)
def test_a_plot_path_names_a_field_of_its_topic(path):
    topic, _, fields = path.partition('.')
    assert topic in SUITE_TOPICS, topic
    value = message_class(SUITE_TOPICS[topic])()
    for name, index in re.findall(r'(\w+)(?:\[(\d+)\])?', fields):
        assert hasattr(value, name), f'{path}: no field {name}'
        value = getattr(value, name)
        if index:
            value = 0.0  # an element of a float64[] (the index is checked by Foxglove at run time)
