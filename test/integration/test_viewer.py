"""flop_viewer in-process: topics reach the cockpit, the page's controls publish, bad page input is refused.

The controls are driven through the node's Actions methods: the very calls the panel's widgets and the
3D handle make (test_viewer_browser.py drives the page itself).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger

from flop_ros.nodes.driver import StiffFlopDriver
from flop_ros.nodes.viewer import ViewerNode
from flop_ros.testing import wait_for
from msg_bridges import path_from_points, pose_from_tip, pressure_msg, time_msg, wrench_msg

UNIT = np.array([0.0, 0.0, 0.0, 1.0])
BACKBONE = np.stack([np.zeros(21), np.zeros(21), np.linspace(0.0, 0.045, 21)], axis=1)


def viewer(ros, namespace: str = '', **params) -> ViewerNode:
    overrides = [Parameter('port', value=0), *(Parameter(k, value=v) for k, v in params.items())]
    return ros.add(ViewerNode(context=ros.context, namespace=namespace, parameter_overrides=overrides))


def publish_arm(ros, node: Node, prefix: str = '') -> None:
    """One message of every driver output, as the driver sends them."""
    header = Header(stamp=time_msg(3_000_000_000), frame_id='flop_base')
    pubs = {name: node.create_publisher(kind, f'{prefix}{name}', 10) for name, kind in
            (('tip_pose', PoseStamped), ('backbone', Path), ('applied_pressure', Float64MultiArray),
             ('applied_wrench', WrenchStamped))}
    wait_for(lambda: all(p.get_subscription_count() for p in pubs.values()), what='the viewer subscribing')
    pubs['tip_pose'].publish(pose_from_tip(BACKBONE[-1], UNIT, header))
    pubs['backbone'].publish(path_from_points(BACKBONE, header))
    pubs['applied_pressure'].publish(pressure_msg([50e3, 0.0, 0.0]))
    pubs['applied_wrench'].publish(wrench_msg(np.array([0.2, 0.0, 0.0]), np.zeros(3), header))


def test_the_driver_outputs_reach_the_scene(ros):
    view = viewer(ros)
    publish_arm(ros, ros.node('fake_driver'))
    wait_for(lambda: view.telemetry.snapshot().backbone is not None and view.telemetry.snapshot().pressures
             is not None and view.telemetry.snapshot().applied_force is not None, what='the arm in the telemetry')
    snap = view.telemetry.snapshot()
    np.testing.assert_array_equal(snap.backbone, BACKBONE)
    np.testing.assert_array_equal(snap.tip, BACKBONE[-1])
    np.testing.assert_array_equal(snap.pressures, [50e3, 0.0, 0.0])
    assert snap.t == 3.0
    wait_for(lambda: view.cockpit.frames > 0 and len(view.cockpit._tube_handles) == 1, what='a rendered frame')
    assert view.url.startswith('http://127.0.0.1:') and not view.url.endswith(':0')


def test_the_page_controls_publish_what_they_show(ros):
    view = viewer(ros)
    setpoints = ros.collect(PointStamped, 'tip_setpoint')
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    loads = ros.collect(WrenchStamped, 'external_wrench')
    wait_for(lambda: view.pub_setpoint.get_subscription_count() and view.pub_pressure.get_subscription_count()
             and view.pub_wrench.get_subscription_count(), what='the collectors')
    assert view.set_setpoint(np.array([-0.004, 0.002, 0.044])) is None
    assert view.send_pressures(np.array([100e3, 0.0, 20e3])) is None
    assert view.send_wrench(np.array([0.0, 0.5, 0.0])) is None
    point = setpoints.wait_count(1)[0]
    assert point.header.frame_id == 'flop_base'
    assert (point.point.x, point.point.y, point.point.z) == (-0.004, 0.002, 0.044)
    assert list(commands.wait_count(1)[0].data) == [100e3, 0.0, 20e3]
    load = loads.wait_count(1)[0]
    assert (load.wrench.force.x, load.wrench.force.y, load.wrench.force.z) == (0.0, 0.5, 0.0)


@pytest.mark.parametrize(('action', 'value', 'match'), [
    ('set_setpoint', [math.nan, 0.0, 0.04], 'non-finite'),
    ('set_setpoint', [0.0, 0.0, 3.0], 'farther than 0.5 m'),
    ('set_setpoint', [0.0, 0.04], 'expected 3'),
    ('send_pressures', [200e3, 0.0, 0.0], r'outside \[0, 150000\] Pa'),
    ('send_pressures', [-1.0, 0.0, 0.0], r'outside \[0, 150000\]'),
    ('send_pressures', [10e3, 0.0], 'expected 3'),
    ('send_pressures', [math.inf, 0.0, 0.0], 'non-finite'),
    ('send_wrench', [1.5, 0.0, 0.0], 'exceeds 1 N'),
    ('send_wrench', [0.0, math.nan, 0.0], 'non-finite'),
    ('set_mode', 'fast', "mode must be one of"),
])
def test_bad_page_input_is_refused_with_a_reason_and_not_published(ros, action, value, match):
    view = viewer(ros)
    topic, kind, good, sent = {
        'set_setpoint': ('tip_setpoint', PointStamped, [0.0, 0.0, 0.045], lambda m: m.point.z),
        'send_pressures': ('pressure_command', Float64MultiArray, [1e3, 2e3, 3e3], lambda m: m.data[2]),
        'send_wrench': ('external_wrench', WrenchStamped, [0.0, 0.0, 0.045], lambda m: m.wrench.force.z),
        'set_mode': ('tip_setpoint', PointStamped, None, None)}[action]
    collector = ros.collect(kind, topic)
    wait_for(lambda: ros.context.ok() and collector.subscription.get_publisher_count(), what='the viewer publishing')
    reason = getattr(view, action)(np.array(value) if action != 'set_mode' else value)
    assert reason is not None and re.search(match, reason), reason
    assert view.health.counts['refused_page_inputs'] == 1
    if good is not None:  # a good one still goes out, and is the first that arrives
        assert getattr(view, action)(np.array(good)) is None
        assert sent(collector.wait_count(1)[0]) == good[2]


def test_the_mode_and_the_driver_services_are_called_on_the_named_nodes(ros):
    view = viewer(ros)
    assert 'not available' in view.set_mode('off')  # no controller yet: refused, nothing hangs
    assert 'not available' in view.reset()
    controller = ros.node('flop_controller')
    controller.declare_parameter('mode', 'position')
    calls = []
    driver = ros.node('stiff_flop_driver')
    driver.create_service(Trigger, '~/reset', lambda _, r: (calls.append('reset'), setattr(r, 'success', True))[1] or r)
    driver.create_service(SetBool, '~/pause', lambda q, r: (calls.append(f'pause {q.data}'),
                                                            setattr(r, 'success', True))[1] or r)
    wait_for(lambda: view.param_client.service_is_ready() and view.reset_client.service_is_ready()
             and view.pause_client.service_is_ready(), what='the services')
    assert view.set_mode('off') is None
    wait_for(lambda: controller.get_parameter('mode').value == 'off', what="the controller's mode set to off")
    assert view.reset() is None and view.pause(True) is None
    wait_for(lambda: calls == ['reset', 'pause True'] or calls == ['pause True', 'reset'], what='the driver calls')
    wait_for(lambda: 'ok' in view.cockpit._status_text, what='the answer shown in the panel')


def test_a_viewer_in_a_namespace_sees_its_arm_only(ros):
    view = viewer(ros, namespace='/arm1')
    other = viewer(ros)  # a second cockpit (another port) on the root namespace
    publish_arm(ros, ros.node('fake_driver_arm1'), prefix='/arm1/')
    wait_for(lambda: view.telemetry.snapshot().backbone is not None, what='the arm1 backbone')
    assert other.telemetry.snapshot().backbone is None
    assert view.url != other.url
    setpoints = ros.collect(PointStamped, '/arm1/tip_setpoint')
    wait_for(lambda: view.pub_setpoint.get_subscription_count(), what='the collector')
    assert view.set_setpoint(np.array([0.0, 0.0, 0.04])) is None
    assert setpoints.wait_count(1)[0].point.z == 0.04


def test_the_drivers_contact_plane_reaches_the_scene_and_leaves_it(ros):
    view = viewer(ros, rate_hz=30.0)
    driver = ros.add(StiffFlopDriver(context=ros.context, parameter_overrides=[
        Parameter('publish_clock', value=True), Parameter('realtime_factor', value=0.0)]))
    wait_for(lambda: driver.pub_markers.get_subscription_count() > 0, what='the viewer on markers')
    assert all(r.successful for r in ros.set_parameters('stiff_flop_driver', {
        'contact_enabled': True, 'contact_point': [0.0, 0.0, 0.05], 'contact_normal': [0.0, 0.0, -1.0]}))
    wait_for(lambda: view.telemetry.snapshot().contact_plane is not None, what='the plane in the telemetry')
    np.testing.assert_allclose(view.telemetry.snapshot().contact_plane, [0.0, 0.0, 0.05, 0.0, 0.0, -1.0], atol=1e-12)
    wait_for(lambda: view.cockpit._plane.visible, what='the plane drawn')
    np.testing.assert_allclose(view.cockpit._plane.position, [0.0, 0.0, 0.05 + 0.0005], atol=1e-9)  # face on it
    assert ros.set_parameters('stiff_flop_driver', {'contact_enabled': False})[0].successful
    wait_for(lambda: view.telemetry.snapshot().contact_plane is None and not view.cockpit._plane.visible,
             what='the plane gone')
