"""flop_controller in process: a fake `state` publisher (no driver), lockstep answers, bounds, bad input, modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.nodes.control_loop import ControlLoop
from flop_ros.nodes.controller import LAW_PARAMS, NODE_PARAMS, ControllerNode, settings_from
from flop_ros.testing import wait_for
from msg_bridges import joint_state, lockstep_stamp, point_msg, pose_from_tip, time_msg, wrench_msg

PERIOD_NS = 4_000_000


class FakeArm:
    """Publishes `state` of the controller's model at rest in the common-mode equilibrium, stamp by stamp."""

    def __init__(self, ros, controller: ControllerNode) -> None:
        self.node = ros.node('fake_arm')
        self.pub = self.node.create_publisher(JointState, 'state', 10)
        self.names = controller.model.state_names()
        eq = controller.model.dynamics().equilibrium(np.full(3, 75e3))
        self.q, self.v = eq.q, np.zeros_like(eq.q)
        self.k = 0

    def publish(self, names: list[str] | None = None, q: np.ndarray | None = None) -> int:
        """One state (the next period's stamp); returns the stamp [ns]."""
        self.k += 1
        t_ns = self.k * PERIOD_NS
        header = Header(stamp=time_msg(t_ns), frame_id='flop_base')
        self.pub.publish(joint_state(names or self.names, self.q if q is None else q, self.v, header))
        return t_ns


@pytest.fixture
def lockstep(ros):
    controller = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('diagnostics_period', value=0.1)]))
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    arm = FakeArm(ros, controller)
    setpoints = ros.node('setpoints').create_publisher(PointStamped, 'tip_setpoint', 10)
    wait_for(lambda: arm.pub.get_subscription_count() and controller.pub.get_subscription_count()
             and setpoints.get_subscription_count(), what='discovery')
    return controller, commands, arm, setpoints


def answer(commands, arm, **kwargs) -> Float64MultiArray:
    t_ns = arm.publish(**kwargs)
    return commands.wait_until(lambda m: lockstep_stamp(m) == t_ns, what=f'the answer to {t_ns}')


def test_lockstep_answers_every_state_once_with_its_stamp(ros, lockstep):
    controller, commands, arm, setpoints = lockstep
    stamps = [lockstep_stamp(answer(commands, arm)) for _ in range(20)]
    assert stamps == [k * PERIOD_NS for k in range(1, 21)]
    assert [lockstep_stamp(m) for m in commands.messages] == stamps  # one answer per state, none more
    p = np.array([m.data for m in commands.messages])
    assert np.all((p >= 0.0) & (p <= 150e3))
    assert np.allclose(p.mean(axis=1), 75e3, atol=1e3)  # the common mode holds the height


def test_unreachable_setpoint_saturates_within_bounds_and_is_reported(ros, lockstep):
    controller, commands, arm, setpoints = lockstep
    setpoints.publish(point_msg(np.array([0.05, 0.0, 0.01]), Header(frame_id='flop_base')))
    wait_for(lambda: controller.loop.setpoint is not None, what='the setpoint')
    msgs = [answer(commands, arm) for _ in range(5)]
    p = np.array([m.data for m in msgs])
    assert np.all((p >= 0.0) & (p <= 150e3))
    values = controller.diagnostics_values()
    # the PID acts on at most error_limit (1 mm) of the 50 mm error: the tick reads infeasible, the error in full
    assert not values['feasible'] and values['infeasible_ticks'] >= 5
    assert values['tracking_error_mm'] > 45.0
    assert controller.set_parameters([Parameter('error_limit', value=0.0)])[0].successful  # the whole demand
    msgs = [answer(commands, arm) for _ in range(3)]
    p = np.array([m.data for m in msgs])
    assert np.all((p >= 0.0) & (p <= 150e3)) and np.any(np.isclose(p, 150e3) | np.isclose(p, 0.0))
    values = controller.diagnostics_values()
    assert values['saturated'] and not values['feasible']
    assert values['z_commanded'] is False and math.isclose(values['setpoint_z_offset_mm'],
                                                           10.0 - arm.q[5] * 1e3, rel_tol=1e-9)


def test_bad_input_is_rejected_counted_and_the_node_keeps_answering(ros, lockstep):
    controller, commands, arm, setpoints = lockstep
    good = np.array([0.002, 0.0, 0.04])
    setpoints.publish(point_msg(good, Header(frame_id='flop_base')))
    setpoints.publish(point_msg(np.array([math.nan, 0.0, 0.04]), Header(frame_id='flop_base')))
    setpoints.publish(point_msg(good, Header(frame_id='camera')))
    wrenches = ros.node('wrenches').create_publisher(WrenchStamped, 'wrench_setpoint', 10)
    wait_for(lambda: wrenches.get_subscription_count(), what='the wrench subscriber')
    wrenches.publish(wrench_msg(np.array([math.inf, 0.0, 0.0]), np.zeros(3), Header(frame_id='flop_base')))
    arm.publish(names=[n.upper() for n in arm.names])
    arm.publish(q=np.full_like(arm.q, math.nan))
    wait_for(lambda: controller.health.values('rejected_setpoints', 'rejected_states',
                                              'rejected_wrench_setpoints') == {
        'rejected_setpoints': 2, 'rejected_states': 2, 'rejected_wrench_setpoints': 1}, what='the rejections')
    assert np.array_equal(controller.loop.setpoint, good)
    assert np.all(np.isfinite(answer(commands, arm).data))
    diagnostics = ros.collect(DiagnosticArray, 'diagnostics')
    status = diagnostics.wait_until(lambda m: any(kv.key == 'rejected_states' and kv.value == '2'
                                                  for kv in m.status[0].values)).status[0]
    assert status.name.endswith('flop_controller: control')


def test_mode_switches_at_run_time_and_bad_modes_are_refused(ros, lockstep):
    controller, commands, arm, setpoints = lockstep
    answer(commands, arm)
    assert not controller.set_parameters([Parameter('mode', value='fast')])[0].successful
    assert not controller.set_parameters([Parameter('configuration_node', value='m7_mid')])[0].successful
    assert controller.set_parameters([Parameter('mode', value='off')])[0].successful
    n = len(commands)
    t_off = arm.publish()
    wait_for(lambda: controller._last_t_ns == t_off, what='the state sent while off')
    assert controller.set_parameters([Parameter('mode', value='force')])[0].successful
    estimates = arm.node.create_publisher(WrenchStamped, 'estimated_wrench', 10)
    wait_for(lambda: estimates.get_subscription_count() > 0, what='the controller subscribing estimated_wrench')
    t_force = arm.publish()
    with pytest.raises(AssertionError):  # lockstep force mode waits for the observer's estimate of the period
        commands.wait_until(lambda m: lockstep_stamp(m) == t_force, timeout=0.3)
    estimates.publish(wrench_msg([0.05, 0.0, 0.0], [0.0, 0.0, 0.0], Header(stamp=time_msg(t_force),
                                                                             frame_id='flop_base')))
    msg = commands.wait_until(lambda m: lockstep_stamp(m) == t_force, what='the answer once its estimate came')
    assert len(commands) == n + 1  # the state sent while off got no answer
    assert controller.loop.settings.mode == 'force' and np.all(np.isfinite(msg.data))
    assert np.allclose(controller.loop.measured_force, [0.05, 0.0, 0.0])
    # a new mode holds its point (the tip) where it is until a setpoint arrives
    assert np.allclose(controller.loop.setpoint, arm.q[3:6])
    assert controller.set_parameters([Parameter('mode', value='position')])[0].successful
    assert np.all(np.isfinite(answer(commands, arm).data)), 'position mode answers without an estimate'


@pytest.mark.parametrize('shear', [True, False], ids=['sheared (default)', 'positions-only'])
def test_configuration_mode_holds_the_mid_node_on_either_form(ros, shear):
    controller = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('shear', value=shear), Parameter('lockstep', value=True), Parameter('mode', value='position')]))
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    arm = FakeArm(ros, controller)
    wait_for(lambda: arm.pub.get_subscription_count() and controller.pub.get_subscription_count(), what='discovery')
    answer(commands, arm)
    assert controller.set_parameters([Parameter('mode', value='configuration')])[0].successful
    held = answer(commands, arm).data
    assert np.all(np.isfinite(held)) and all(0.0 <= p <= 150e3 for p in held)
    assert np.allclose(controller.loop.setpoint, arm.q[0:3])  # m0_mid, held where it is
    # the arm rests at the common-mode equilibrium with m0_mid on its setpoint: the command stays near it
    assert np.allclose(held, 75e3, atol=5e3), held


def test_real_time_acts_at_rate_on_the_state_stream_and_ignores_stale_states(ros):
    controller = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('rate_hz', value=100.0), Parameter('state_timeout', value=1.0)]))
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    arm = FakeArm(ros, controller)
    wait_for(lambda: arm.pub.get_subscription_count() and controller.pub.get_subscription_count(), what='discovery')
    now = controller.get_clock().now().nanoseconds

    def state(t_ns: int) -> None:
        arm.pub.publish(joint_state(arm.names, arm.q, arm.v, Header(stamp=time_msg(t_ns), frame_id='flop_base')))
        wait_for(lambda: controller._last_t_ns == t_ns, what=f'the state at {t_ns}')

    state(now - 5_000_000_000)  # 5 s old (a backlog): not acted on
    assert controller.stats['stale_states'] == 1 and controller.stats['commands'] == 0
    for k in range(20):  # a 500 Hz stream over 38 ms: one state per 10 ms period is answered
        state(now + k * 2_000_000)
    assert controller.stats['commands'] == 5 and controller.stats['missed_periods'] == 0
    assert all(lockstep_stamp(m) is None for m in commands.wait_count(5))  # ordinary, untagged commands
    state(now + 60_000_000)  # nothing for the period due at 50 ms: one missed
    assert controller.stats['missed_periods'] == 1 and controller.stats['commands'] == 6


def test_a_bare_off_from_the_command_line_or_a_params_file_is_the_mode_off(ros):
    controller = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('mode', value=False)]))  # what YAML makes of `-p mode:=off` / `mode: off`
    assert controller.loop.settings.mode == 'off' and controller.loop.law is None


def test_the_shipped_params_file_lists_the_defaults_of_declared_parameters():
    from flop_ros.nodes.common import find_config
    from flop_ros.nodes.controller import LAW_PARAMS, NODE_PARAMS
    shipped = yaml.safe_load(find_config('controller.yaml').read_text())['/**/flop_controller']['ros__parameters']
    defaults = {p.name: p.default for p in LAW_PARAMS + NODE_PARAMS}
    assert shipped == {name: defaults[name] for name in shipped}
    assert all(type(value) is type(defaults[name]) for name, value in shipped.items())  # 250.0, not 250


def test_tip_source_tip_pose_acts_on_the_measured_tip_of_the_state_stamp(ros):
    controller = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('tip_source', value='tip_pose'),
        Parameter('diagnostics_period', value=0.1)]))
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    arm = FakeArm(ros, controller)
    tips = arm.node.create_publisher(PoseStamped, 'tip_pose', 10)
    wait_for(lambda: arm.pub.get_subscription_count() and tips.get_subscription_count()
             and controller.pub.get_subscription_count(), what='discovery')
    names = controller.model.state_names()
    tip = [names.index(f'm0_tip_{c}') for c in 'xyz']
    measured = arm.q[tip] + np.array([5e-4, -2e-4, 0.0])  # the tracker sees the tip 0.5 mm off in x

    def tip_pose(t_ns: int, position: np.ndarray) -> PoseStamped:
        header = Header(stamp=time_msg(t_ns), frame_id='flop_base')
        return pose_from_tip(position, np.array([0.0, 0.0, 0.0, 1.0]), header)

    t1 = arm.publish()
    with pytest.raises(AssertionError):  # the state waits for the tip of its stamp
        commands.wait_until(lambda m: lockstep_stamp(m) == t1, timeout=0.3)
    tips.publish(tip_pose(t1, measured))
    first = commands.wait_until(lambda m: lockstep_stamp(m) == t1, what='the answer once the tip arrived')
    t2 = arm.k * PERIOD_NS + PERIOD_NS
    tips.publish(tip_pose(t2, measured))  # this time the tip comes first
    wait_for(lambda: t2 in controller._tips, what='the tip kept for its state')
    assert arm.publish() == t2
    second = commands.wait_until(lambda m: lockstep_stamp(m) == t2, what='the answer to a state whose tip came first')

    def replica(q: np.ndarray) -> list[np.ndarray]:
        values = {p.name: controller.get_parameter(p.name).value for p in LAW_PARAMS + NODE_PARAMS}
        loop = ControlLoop(settings_from(values), controller.model.system())
        return [loop.tick(0.0, q, arm.v).pressures, loop.tick((t2 - t1) * 1e-9, q, arm.v).pressures]

    q_measured = arm.q.copy()
    q_measured[tip] = measured
    expected = replica(q_measured)
    assert np.array_equal(np.array(first.data), expected[0]) and np.array_equal(np.array(second.data), expected[1])
    assert not np.allclose(replica(arm.q)[0], expected[0]), 'the measured tip changed the command'
    bad = tip_pose(t2 + PERIOD_NS, measured)
    bad.pose.position.x = math.nan
    tips.publish(bad)
    wait_for(lambda: controller.health.counts.get('rejected_tips', 0) == 1, what='the NaN tip rejected and counted')
