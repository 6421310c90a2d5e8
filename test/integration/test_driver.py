"""The driver in-process: one StiffFlopDriver on the test's executor (fixture `ros`), probes beside it."""

import math
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Path
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from flop_ros.model import ConfigError
from flop_ros.nodes.common import ModelConfig
from flop_ros.nodes.driver import StiffFlopDriver
from flop_ros.testing import wait_for
from msg_bridges import (
    applied_pressure_stamp,
    find_status,
    pressure_msg,
    stamp_ns,
    status_values,
    time_msg,
    wrench_msg,
)

FAST = {'publish_clock': True, 'realtime_factor': 0.0}


def start_driver(ros, name='stiff_flop_driver', **params):
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(StiffFlopDriver(name, context=ros.context, parameter_overrides=overrides))


def activate_when_heard(ros, driver, collectors):
    """Configure the (autostart: false) driver, wait until every collector is matched, then activate it."""
    def change(transition):
        request = ChangeState.Request(transition=Transition(id=transition))
        assert ros.call(ChangeState, f'{driver.get_name()}/change_state', request).success

    change(Transition.TRANSITION_CONFIGURE)
    publishers = [driver.pub_pose, driver.pub_state, driver.pub_pressure, driver.pub_wrench, driver.pub_backbone,
                  driver.pub_markers, driver.pub_clock]
    wait_for(lambda: all(c.subscription.get_publisher_count() > 0 for c in collectors)
             and all(p.get_subscription_count() > 0 for p in publishers if p is not None), what='collectors matched')
    change(Transition.TRANSITION_ACTIVATE)


def tip_x(msg):
    return msg.pose.position.x


def diagnostics_of(ros, driver, timeout=5.0):
    """The driver's next diagnostics values (published at 1 Hz; forced here so tests need not wait)."""
    diag = ros.collect(DiagnosticArray, 'diagnostics')
    driver.diagnostics_callback()
    msg = diag.wait_count(1, timeout)[-1]
    return status_values(find_status(msg, 'stiff_flop_driver'))


def test_sim_time_outputs_come_every_control_period_with_exact_stamps(ros):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    states = ros.collect(JointState, 'state', depth=1000)
    clock = ros.collect(Clock, '/clock', depth=1000)
    backbone = ros.collect(Path, 'backbone', depth=1000)
    markers = ros.collect(MarkerArray, 'markers', depth=1000)
    applied = ros.collect(Float64MultiArray, 'applied_pressure', depth=1000)
    wrench = ros.collect(WrenchStamped, 'applied_wrench', depth=1000)
    driver = start_driver(ros, autostart=False, **FAST)  # as fast as it computes: no period is ever dropped
    activate_when_heard(ros, driver, [poses, states, clock, backbone, markers, applied, wrench])
    backbone.wait_until(lambda m: stamp_ns(m.header.stamp) >= 10**9, what='one second of sim time')
    poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= 10**9)
    clock.wait_until(lambda m: stamp_ns(m.clock) >= 10**9)
    stamps = np.array([stamp_ns(m.header.stamp) for m in poses.messages])
    assert np.all(stamps % 4_000_000 == 0) and np.all(np.diff(stamps) > 0), 'tip_pose at 4 ms of sim time (250 Hz)'
    assert stamps[0] == 4_000_000 and np.sum(stamps <= 10**9) >= 248, 'every period from the first (transport: a few)'
    assert len(states) > 200 and len(applied) > 200 and len(wrench) > 200
    applied_stamps = [applied_pressure_stamp(m) for m in applied.messages]
    assert applied_stamps[0] == stamps[0] and np.all(np.diff(applied_stamps) == 4_000_000), \
        'applied_pressure carries the stamp of its period, as tip_pose does'
    state = states.latest
    assert state.name == driver.model_config.state_names() and len(state.position) == len(state.velocity) == 12
    assert state.header.frame_id == 'flop_base' and poses.latest.header.frame_id == 'flop_base'
    clock_stamps = {stamp_ns(m.clock) for m in clock.messages}
    assert {t for t in stamps if t <= 10**9} <= clock_stamps, '/clock carries every period'
    visual_stamps = np.array([stamp_ns(m.header.stamp) for m in backbone.messages]) * 1e-9
    assert 28 <= np.sum(visual_stamps < 1.0) <= 30, 'backbone at 30 Hz of sim time'
    assert len(backbone.latest.poses) == 21 and len(markers.latest.markers) == 2
    assert math.isclose(backbone.latest.poses[-1].pose.position.z, 0.044, abs_tol=0.001)


def test_real_time_follows_the_wall_clock(ros):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    driver = start_driver(ros)
    wall_minus_monotonic = time.time() - time.monotonic()
    poses.wait_count(300)  # 1.2 s at 250 Hz
    stamps = np.array([stamp_ns(m.header.stamp) for m in poses.messages]) * 1e-9
    received = np.array(poses.times) + wall_minus_monotonic  # receive times on the system clock
    assert np.all(np.diff(stamps) > 0)
    # receive time - stamp: the delivery latency, medians of the first and last 100 (robust to a stall)
    early, late = np.median(received[:100] - stamps[:100]), np.median(received[-100:] - stamps[-100:])
    assert -0.001 <= early < 0.05, f'stamps follow the system clock ({early * 1e3:.1f} ms behind it)'
    # a stall beyond MAX_CATCH_UP is not caught up, but the stamps stay on the system clock (with a gap)
    assert abs(late - early) < 0.02, f'the stamps drifted {(late - early) * 1e3:.1f} ms against the wall'
    if not driver.health.counts.get('dropped_steps', 0):
        gaps = np.diff([stamp_ns(m.header.stamp) for m in poses.messages])
        assert np.all(gaps == 4_000_000), 'every period is published (a late tick is followed at once by the next)'
    values = diagnostics_of(ros, driver)
    assert values['realtime_scheduling'].startswith(('SCHED_FIFO 50', 'normal (SCHED_FIFO 50 refused'))


def test_lifecycle_transitions_gate_the_outputs(ros):
    poses = ros.collect(PoseStamped, 'tip_pose')
    driver = start_driver(ros, autostart=False, **FAST)
    name = driver.get_name()

    def state():
        return ros.call(GetState, f'{name}/get_state', GetState.Request()).current_state.label

    def change(transition):
        return ros.call(ChangeState, f'{name}/change_state',
                        ChangeState.Request(transition=Transition(id=transition))).success

    assert state() == 'unconfigured'
    assert change(Transition.TRANSITION_CONFIGURE) and state() == 'inactive'
    assert len(poses) == 0
    assert change(Transition.TRANSITION_ACTIVATE) and state() == 'active'
    poses.wait_count(5)
    assert change(Transition.TRANSITION_DEACTIVATE)
    k = driver.k
    assert state() == 'inactive' and driver.k == k, 'inactive: time stops'
    assert all(stamp_ns(m.header.stamp) <= k * 1_000_000 for m in poses.messages), 'nothing new is published'
    assert change(Transition.TRANSITION_ACTIVATE)
    poses.wait_until(lambda m: stamp_ns(m.header.stamp) > k * 1_000_000)
    new = [stamp_ns(m.header.stamp) for m in poses.messages if stamp_ns(m.header.stamp) > k * 1_000_000]
    assert new[0] == (k + 4) * 1_000_000, 'time resumes where it stopped'
    assert change(Transition.TRANSITION_DEACTIVATE) and change(Transition.TRANSITION_CLEANUP)
    assert state() == 'unconfigured'


def test_the_real_time_thread_follows_lifecycle_pause_and_reset(ros):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    before = threading.active_count()
    driver = start_driver(ros)  # real time: its own stepping thread
    name = driver.get_name()

    def change(transition):
        return ros.call(ChangeState, f'{name}/change_state',
                        ChangeState.Request(transition=Transition(id=transition))).success

    def advancing():
        k = driver.k
        wait_for(lambda: driver.k >= k + 40, what='the driver stepping in real time')

    def frozen():
        k = driver.k
        time.sleep(0.05)  # 12 periods: nothing may happen meanwhile
        return driver.k == k

    poses.wait_count(5)
    assert threading.active_count() == before + 1, 'one real-time thread'
    assert change(Transition.TRANSITION_DEACTIVATE)
    assert frozen() and threading.active_count() == before, 'inactive: the thread is stopped and joined'
    assert change(Transition.TRANSITION_ACTIVATE)
    advancing()
    assert ros.call(SetBool, f'{name}/pause', SetBool.Request(data=True)).success
    assert frozen()
    assert ros.call(SetBool, f'{name}/pause', SetBool.Request(data=False)).success
    advancing()
    assert ros.call(Trigger, f'{name}/reset', Trigger.Request()).success
    advancing()
    assert threading.active_count() == before + 1
    gaps = np.diff([stamp_ns(m.header.stamp) for m in poses.messages])
    assert np.all(gaps > 0), 'stamps only move forward'
    ros.remove(driver)  # off the executor, then destroy_node
    assert threading.active_count() == before, 'destroy_node joins the thread'


def test_pause_stops_time_and_reset_returns_to_rest(ros):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    driver = start_driver(ros, **FAST)
    commands = ros.node('commander').create_publisher(Float64MultiArray, 'pressure_command', 10)
    rest_x = poses.wait_count(1)[0].pose.position.x
    wait_for(lambda: commands.get_subscription_count() > 0, what='driver subscribed')
    commands.publish(pressure_msg([1e5, 0.0, 0.0]))
    poses.wait_until(lambda m: tip_x(m) < rest_x - 0.002, what='tip moving toward -x')
    assert ros.call(SetBool, 'stiff_flop_driver/pause', SetBool.Request(data=True)).success
    k = driver.k
    assert diagnostics_of(ros, driver)['status'] == 'paused'
    assert driver.k == k and all(stamp_ns(m.header.stamp) <= k * 1_000_000 for m in poses.messages)
    assert ros.call(SetBool, 'stiff_flop_driver/pause', SetBool.Request(data=False)).success
    poses.wait_count(3)
    response = ros.call(Trigger, 'stiff_flop_driver/reset', Trigger.Request())
    assert response.success and 'rest' in response.message
    assert np.all(driver.applied == 0.0) and np.all(driver.command == 0.0)
    k_reset = driver.k
    later = poses.wait_until(lambda m: stamp_ns(m.header.stamp) > k_reset * 1_000_000 + 4_000_000)
    assert abs(tip_x(later) - rest_x) < 1e-5


def test_initial_pressure_starts_the_arm_at_rest_under_it_and_reset_returns_there(ros):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    driver = start_driver(ros, initial_pressure=75000.0, **FAST)
    static = ModelConfig.from_mapping({}).manipulator().solve_static(np.full(3, 75000.0))
    first = poses.wait_count(1)[0]
    position = np.array([first.pose.position.x, first.pose.position.y, first.pose.position.z])
    assert np.linalg.norm(position - static.tip_position) < 1e-4, 'at rest under 75 kPa (the static answer) at once'
    assert np.all(driver.applied == 75000.0) and np.all(driver.command == 75000.0)
    later = poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= 200_000_000, what='0.2 s of sim time')
    assert abs(later.pose.position.z - first.pose.position.z) < 1e-6, 'no step, so nothing rings'
    commands = ros.node('commander').create_publisher(Float64MultiArray, 'pressure_command', 10)
    wait_for(lambda: commands.get_subscription_count() > 0, what='driver subscribed')
    commands.publish(pressure_msg([1e5, 0.0, 0.0]))
    wait_for(lambda: driver.applied[1] < 1000.0, what='the command applied')
    assert ros.call(Trigger, 'stiff_flop_driver/reset', Trigger.Request()).success
    assert np.all(driver.applied == 75000.0) and np.all(driver.command == 75000.0)
    with pytest.raises(ConfigError, match='initial_pressure'):
        StiffFlopDriver('refused', context=ros.context, parameter_overrides=[
            Parameter('initial_pressure', value=2e5), Parameter('autostart', value=False)])


def test_bad_commands_and_wrenches_are_rejected_counted_and_harmless(ros):
    poses = ros.collect(PoseStamped, 'tip_pose')
    driver = start_driver(ros, **FAST)
    helper = ros.node('bad_inputs')
    commands = helper.create_publisher(Float64MultiArray, 'pressure_command', 10)
    wrenches = helper.create_publisher(WrenchStamped, 'external_wrench', 10)
    wait_for(lambda: commands.get_subscription_count() > 0 and wrenches.get_subscription_count() > 0)
    before = driver.command.copy()
    for data in ([math.nan, 0.0, 0.0], [1e4, 1e4], [0.0, -5.0, 0.0], [0.0, 0.0, 2e5], [math.inf, 0.0, 0.0]):
        msg = Float64MultiArray()
        msg.data = data
        commands.publish(msg)
    wrenches.publish(wrench_msg(np.array([0.1, 0.0, 0.0]), np.zeros(3), Header(frame_id='world')))
    wrenches.publish(wrench_msg(np.array([50.0, 0.0, 0.0]), np.zeros(3), Header(frame_id='flop_base')))
    wait_for(lambda: driver.health.counts.get('rejected_commands', 0) == 5
             and driver.health.counts.get('rejected_wrenches', 0) == 2, what='7 rejections')
    values = diagnostics_of(ros, driver)
    assert (values['rejected_commands'], values['rejected_wrenches'], values['status']) == ('5', '2', 'running')
    assert float(values['pressure_max']) == 150000.0, 'the bound commands were checked against'
    assert np.array_equal(driver.command, before) and not np.any(driver.force)
    n = len(poses)
    poses.wait_count(n + 5)  # still publishing


def test_faults_take_effect(ros):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    driver = start_driver(ros, **FAST, actuator_time_constant=0.0)
    commands = ros.node('commander').create_publisher(Float64MultiArray, 'pressure_command', 10)
    wait_for(lambda: commands.get_subscription_count() > 0)

    def settle_applied(expected):
        wait_for(lambda: np.allclose(driver.applied, expected), what=f'applied pressure {expected}')

    def set_parameters(**values):
        assert all(r.successful for r in ros.set_parameters('stiff_flop_driver', values))

    set_parameters(fault_stuck_input=0, fault_leak_input=1, fault_leak_fraction=0.25)
    commands.publish(pressure_msg([5e4, 4e4, 3e4]))
    settle_applied([0.0, 3e4, 3e4])  # input 0 stuck at 0, input 1 loses a quarter
    assert 'stuck input 0' in diagnostics_of(ros, driver)['faults']
    set_parameters(fault_stuck_input=-1, fault_leak_input=-1)
    settle_applied([5e4, 4e4, 3e4])

    set_parameters(fault_freeze_output=True)
    wait_for(lambda: driver._frozen is not None, what='output frozen')
    frozen_x, frozen_k = driver._frozen[0][0], driver.k
    commands.publish(pressure_msg([1e5, 0.0, 0.0]))
    wait_for(lambda: driver.dyn.tip_position[0] < frozen_x - 0.001, what='the model moving')
    latest = poses.wait_until(lambda m: stamp_ns(m.header.stamp) > frozen_k * 1_000_000 + 10**8)
    assert tip_x(latest) == frozen_x, 'frozen output repeats its values, stamps go on'
    set_parameters(fault_freeze_output=False, fault_drop_rate=1.0)
    wait_for(lambda: driver.health.counts.get('dropped_outputs', 0) > 10, what='dropped outputs')
    k = driver.k  # every period from here on is dropped
    wait_for(lambda: driver.k > k + 100)
    assert all(stamp_ns(m.header.stamp) <= k * 1_000_000 for m in poses.messages), 'a drop rate of 1 publishes nothing'


def test_bad_parameters_are_refused_with_a_reason(ros):
    driver = start_driver(ros, **FAST)
    cases = {
        'rate_hz': (500.0, 'read-only'),
        'pressure_max': (-1.0, 'pressure_max'),
        'fault_stuck_input': (3, '[0, 2]'),
        'noise_std': (math.nan, 'noise_std'),
        'fault_drop_rate': (1.5, 'fault_drop_rate'),
    }
    for name, (value, reason) in cases.items():
        result = driver.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and reason in result.reason, (name, result.reason)
    assert driver.set_parameters([Parameter('pressure_max', value=100000)])[0].successful  # int for a double
    assert driver.p['pressure_max'] == 1e5


@pytest.mark.parametrize(('params', 'match'), [
    ({'rate_hz': 300.0}, 'whole number'),
    ({'lockstep': True}, 'publish_clock'),
    ({'realtime_factor': 2.0}, 'publish_clock'),
    ({'rate_hz': 250}, 'decimal point'),
])
def test_bad_start_parameters_stop_the_node_with_a_reason(ros, params, match):
    with pytest.raises(ConfigError, match=match):
        StiffFlopDriver(context=ros.context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_a_model_failure_is_recovered_counted_and_publishing_goes_on(ros, monkeypatch):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    driver = start_driver(ros, **FAST)
    poses.wait_count(3)
    dyn = driver.dyn
    real_step = dyn.step
    broken = {'steps': 2}  # the next two steps fail: one recovery to the period's start, one to a rest state

    def failing_step(*args, **kwargs):
        if broken['steps'] > 0:
            broken['steps'] -= 1
            dyn.status, dyn.message = 'failed', 'at t = ?: injected failure'
            return
        real_step(*args, **kwargs)

    with driver._lock:
        monkeypatch.setattr(dyn, 'step', failing_step)
    wait_for(lambda: broken['steps'] == 0, what='the injected failures')
    n = len(poses)
    poses.wait_count(n + 20)  # publishing never stopped
    assert all(np.isfinite([m.pose.position.x, m.pose.position.y, m.pose.position.z]).all() for m in poses.messages)
    values = diagnostics_of(ros, driver)
    assert values['status'] == 'running'
    assert int(values['model_recoveries']) == 2
    assert 'injected failure' in values['last_recovery'] and 'rest state' in values['last_recovery']
    assert dyn.status == 'running'


def test_bang_bang_commands_at_any_rate_never_stop_the_arm(ros):
    # issue 15: each chamber 0 or pressure_max, switched every 2-50 ms, no actuator lag, a tip load near
    # force_max and torque_max: the driver keeps publishing finite states and never needs to recover
    states = ros.collect(JointState, 'state', depth=5000)
    driver = start_driver(ros, publish_clock=True, lockstep=True, actuator_time_constant=0.0, rate_hz=500.0)
    commands = ros.node('controller').create_publisher(Float64MultiArray, 'pressure_command', 100)
    wrenches = ros.node('load').create_publisher(WrenchStamped, 'external_wrench', 10)
    states.wait_count(1)
    wait_for(lambda: commands.get_subscription_count() > 0 and wrenches.get_subscription_count() > 0)
    wrenches.publish(wrench_msg((0.8, 0.0, 0.5), (0.0, 0.015, 0.0), Header(frame_id='flop_base')))
    rng = np.random.default_rng(7)
    level = rng.choice([0.0, 150e3], 3)
    switch = 0
    for period in range(1500):  # 3 s of sim time at 500 Hz
        if period >= switch:
            level = rng.choice([0.0, 150e3], 3)
            switch = period + int(rng.integers(1, 26))  # 2-50 ms
        commands.publish(pressure_msg(level, lockstep_ns=period * 2_000_000))
        states.wait_until(lambda m, p=period: stamp_ns(m.header.stamp) >= (p + 1) * 2_000_000, timeout=10.0)
    assert all(np.all(np.isfinite(m.position)) and np.all(np.isfinite(m.velocity)) for m in states.messages)
    values = diagnostics_of(ros, driver)
    assert int(values['model_recoveries']) == 0 and values['status'] == 'running'


def test_contact_plane_holds_the_tip_and_reports_its_force(ros):
    contact = ros.collect(WrenchStamped, 'contact_wrench', depth=1000)
    applied = ros.collect(WrenchStamped, 'applied_wrench', depth=1000)
    markers = ros.collect(MarkerArray, 'markers', depth=1000)
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    start_driver(ros, **FAST)
    rest_z = poses.wait_count(1)[-1].pose.position.z
    # a plane 1 mm above the hanging tip, facing the base: the tip is pushed back onto it
    plane_z = rest_z - 1e-3
    results = ros.set_parameters('stiff_flop_driver', {'contact_point': [0.0, 0.0, plane_z],
                                                       'contact_stiffness': 500.0, 'contact_enabled': True})
    assert all(r.successful for r in results)
    contact.wait_count(200)
    last = contact.wait_count(len(contact) + 5)[-1]
    f_z = last.wrench.force.z
    tip_z = poses.wait_count(len(poses) + 1)[-1].pose.position.z
    assert f_z < 0.0  # toward the base
    assert f_z == pytest.approx(-500.0 * (tip_z - plane_z), rel=0.05)  # resting: f_n = k d
    total = applied.wait_count(len(applied) + 1)[-1].wrench.force.z
    assert total == pytest.approx(f_z, rel=0.05)  # applied_wrench: external (none) + contact
    planes = [m for a in markers.messages for m in a.markers if m.ns.endswith('/contact')]
    assert planes and planes[-1].type == planes[-1].CUBE
    assert ros.set_parameters('stiff_flop_driver', {'contact_enabled': False})[0].successful
    poses.wait_until(lambda m: m.pose.position.z > rest_z - 0.05e-3, what='the tip free again')
    deletes = markers.wait_until(lambda a: any(m.ns.endswith('/contact') and m.action == m.DELETE
                                                for m in a.markers), what='the plane deleted')
    assert deletes


def test_lockstep_advances_one_period_per_tagged_command(ros):
    states = ros.collect(JointState, 'state', depth=1000)
    # a timeout no pause of a loaded test thread reaches while it answers; shortened below to make one miss
    driver = start_driver(ros, publish_clock=True, lockstep=True, lockstep_timeout=2.0)
    commands = ros.node('controller').create_publisher(Float64MultiArray, 'pressure_command', 10)
    first = states.wait_count(1)[0]
    assert stamp_ns(first.header.stamp) == 0
    wait_for(lambda: commands.get_subscription_count() > 0)
    for period in range(5):
        commands.publish(pressure_msg([1e4, 0.0, 0.0], lockstep_ns=period * 4_000_000))
        states.wait_until(lambda m, p=period: stamp_ns(m.header.stamp) == (p + 1) * 4_000_000)
    assert driver.k == 20 and driver.missed_periods == 0
    commands.publish(pressure_msg([2e4, 0.0, 0.0], lockstep_ns=0))  # answers an old period: ignored
    wait_for(lambda: driver.health.counts.get('stale_commands', 0) == 1)
    assert driver.k == 20 and driver.command[0] == 1e4
    assert ros.set_parameters('stiff_flop_driver', {'lockstep_timeout': 0.2})[0].successful
    # the timeout counts the missed period, then advances: wait for both
    wait_for(lambda: driver.missed_periods >= 1 and driver.k >= 24, 5.0, 'a missed period after the timeout')
    values = diagnostics_of(ros, driver)
    assert int(values['missed_periods']) >= 1 and values['mode'] == 'lockstep'


def test_the_actuator_lag_is_first_order_with_its_time_constant(ros):
    applied = ros.collect(Float64MultiArray, 'applied_pressure', depth=1000)
    states = ros.collect(JointState, 'state', depth=1000)
    start_driver(ros, publish_clock=True, lockstep=True, lockstep_timeout=2.0, actuator_time_constant=0.02)
    commands = ros.node('controller').create_publisher(Float64MultiArray, 'pressure_command', 10)
    states.wait_count(1)
    wait_for(lambda: commands.get_subscription_count() > 0)
    for period in range(6):  # 1e5 Pa on input 1 from t = 0, answered period by period
        commands.publish(pressure_msg([1e5, 0.0, 0.0], lockstep_ns=period * 4_000_000))
        states.wait_until(lambda m, p=period: stamp_ns(m.header.stamp) == (p + 1) * 4_000_000)
    applied.wait_until(lambda m: applied_pressure_stamp(m) == 24_000_000)
    by_stamp = {applied_pressure_stamp(m): m.data[0] for m in applied.messages}
    for n in range(1, 7):  # the exact discretisation of dp/dt = (p_cmd - p) / tau over n periods of 4 ms
        expected = 1e5 * -math.expm1(-n * 0.004 / 0.02)
        assert math.isclose(by_stamp[n * 4_000_000], expected, rel_tol=1e-9), (n, by_stamp[n * 4_000_000], expected)


def test_sim_time_follows_the_realtime_factor_and_its_run_time_changes(ros):
    clock = ros.collect(Clock, '/clock', depth=5000)
    start_driver(ros, publish_clock=True, realtime_factor=2.0)

    def pace(window=1.0):
        """Sim seconds per wall second over the last `window` wall seconds of /clock."""
        first = len(clock)
        wait_for(lambda: len(clock) > first and clock.times[-1] - clock.times[first] >= window, 10.0, 'a window')
        times, messages = clock.times, clock.messages
        return (stamp_ns(messages[-1].clock) - stamp_ns(messages[first].clock)) * 1e-9 / (times[-1] - times[first])

    clock.wait_count(10)
    assert 1.7 < pace() < 2.3, 'twice the wall clock'
    assert ros.set_parameters('stiff_flop_driver', {'realtime_factor': 0.5})[0].successful
    pace(0.2)  # the change lands
    assert 0.4 < pace() < 0.6, 'half the wall clock after the change'


def test_noise_is_on_the_published_pose_only(ros):
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    states = ros.collect(JointState, 'state', depth=1000)
    driver = start_driver(ros, **FAST, noise_std=1e-3, seed=7)
    poses.wait_count(200)
    states.wait_count(200)
    x = np.array([tip_x(m) for m in poses.messages[-150:]])
    tip_index = driver.model_config.state_names().index('m0_tip_x')
    state_x = np.array([m.position[tip_index] for m in states.messages[-150:]])
    assert 0.7e-3 < np.std(x) < 1.3e-3
    assert np.std(state_x) < 1e-6, 'the arm at rest: state is exact'


def lockstep_run_with_a_load_step(ros, namespace, load_ns, periods=40):
    """Lockstep answered by the test, a load stamped load_ns queued before the start: (applied_wrench stamp and
    force x of each period, final tip, driver)."""
    states = ros.collect(JointState, f'{namespace}/state', depth=1000)
    wrenches = ros.collect(WrenchStamped, f'{namespace}/applied_wrench', depth=1000)
    overrides = [Parameter(k, value=v) for k, v in
                 {'autostart': False, 'publish_clock': True, 'lockstep': True, 'lockstep_timeout': 5.0}.items()]
    driver = ros.add(StiffFlopDriver(context=ros.context, namespace=namespace, parameter_overrides=overrides))
    helper = ros.node('answer', namespace=namespace)
    commands = helper.create_publisher(Float64MultiArray, 'pressure_command', 10)
    loads = helper.create_publisher(WrenchStamped, 'external_wrench', 10)
    service = f'{namespace}/stiff_flop_driver/change_state'
    for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
        if transition == Transition.TRANSITION_ACTIVATE:
            wait_for(lambda: states.subscription.get_publisher_count() > 0
                     and wrenches.subscription.get_publisher_count() > 0 and commands.get_subscription_count() > 0
                     and loads.get_subscription_count() > 0, what='matched')
            loads.publish(wrench_msg(np.array([0.3, 0.0, 0.0]), np.zeros(3), Header(stamp=time_msg(load_ns))))
            wait_for(lambda: len(driver._wrench_queue) == 1, what='the load queued for its period')
        assert ros.call(ChangeState, service, ChangeState.Request(transition=Transition(id=transition))).success
    for period in range(periods):
        commands.publish(pressure_msg([2e4, 0.0, 0.0], lockstep_ns=period * 4_000_000))
        states.wait_until(lambda m, p=period: stamp_ns(m.header.stamp) == (p + 1) * 4_000_000)
    wrenches.wait_until(lambda m: stamp_ns(m.header.stamp) == periods * 4_000_000)
    return [(stamp_ns(m.header.stamp), m.wrench.force.x) for m in wrenches.messages], driver


def test_lockstep_load_step_sent_ahead_lands_on_the_same_period_in_two_runs(ros):
    load_ns = 50_000_000 + 1  # just after the start of period 12 (48 ms): the first period starting after is 13
    first, driver_a = lockstep_run_with_a_load_step(ros, '/run_a', load_ns)
    second, driver_b = lockstep_run_with_a_load_step(ros, '/run_b', load_ns)
    onset = next(t for t, fx in first if fx != 0.0)
    assert onset == 14 * 4_000_000, 'applied over period 13 (52-56 ms): applied_wrench stamped 56 ms shows it'
    assert [fx for _, fx in first] == [0.3 if t >= onset else 0.0 for t, _ in first]
    assert first == second and np.array_equal(driver_a.dyn.q, driver_b.dyn.q), 'bit-identical runs'
    assert not driver_a._wrench_queue and 'late_wrenches' not in driver_a.health.counts


def test_wrenches_apply_at_once_with_stamp_zero_and_far_future_stamps_are_refused(ros):
    driver = start_driver(ros, **FAST)
    loads = ros.node('loads').create_publisher(WrenchStamped, 'external_wrench', 10)
    wait_for(lambda: loads.get_subscription_count() > 0)
    loads.publish(wrench_msg(np.array([0.1, 0.0, 0.0]), np.zeros(3), Header()))
    wait_for(lambda: driver.force[0] == 0.1, what='stamp 0 applied at once')
    loads.publish(wrench_msg(np.array([0.2, 0.0, 0.0]), np.zeros(3), Header(stamp=time_msg(10**12))))
    wait_for(lambda: driver.health.counts.get('rejected_wrenches', 0) == 1, what='1000 s ahead: refused')
    assert driver.force[0] == 0.1 and not driver._wrench_queue


def test_lockstep_on_the_events_executor_resets_its_timeout_and_still_times_out():
    """rclpy 7.1.6's EventsExecutor (FLOP_EXECUTOR=events) with the lockstep pump's timer reset()."""
    import rclpy
    from rclpy.context import Context

    from flop_ros.nodes.common import make_executor

    context = Context()
    rclpy.init(context=context)
    executor = make_executor('events', context=context)
    overrides = [Parameter('publish_clock', value=True), Parameter('lockstep', value=True),
                 Parameter('lockstep_timeout', value=0.25)]
    driver = StiffFlopDriver(context=context, namespace='/events', parameter_overrides=overrides)
    controller = rclpy.create_node('answer', namespace='/events', context=context)
    commands = controller.create_publisher(Float64MultiArray, 'pressure_command', 10)
    answering = [True]

    def on_state(msg):
        if answering[0]:
            commands.publish(pressure_msg([1e4, 0.0, 0.0], lockstep_ns=stamp_ns(msg.header.stamp)))

    controller.create_subscription(JointState, 'state', on_state, 10)

    def spin_until(predicate, timeout):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        return predicate()

    try:
        for node in (driver, controller):
            executor.add_node(node)
        assert spin_until(lambda: driver.lockstep_started, 20.0), 'the loop starts'
        answered_until = time.monotonic() + 1.5  # six timeouts: a reset that did not hold would miss periods
        spin_until(lambda: time.monotonic() > answered_until, 2.0)
        assert driver.missed_periods == 0 and driver.k > 100 * driver.steps_per_period
        answering[0] = False
        assert spin_until(lambda: driver.missed_periods >= 2, 5.0), 'unanswered periods time out'
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in (driver, controller):
            node.destroy_node()
        context.try_shutdown()
