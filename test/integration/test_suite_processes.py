"""The console scripts in processes of their own, driven over topics, services and parameter services.

What the in-process tests show, shown again through the real executables: a solve over the static
solver's service, bad commands, lifecycle transitions and faults of the driver, and two full suites
(driver and controller) in two namespaces. The driver runs in sim time at 4x real time (or in
lockstep) to keep these short.
"""

import json
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import Trigger

from flop_ros.nodes.common import ModelConfig
from flop_ros.testing import wait_for
from msg_bridges import applied_pressure_stamp, find_status, point_msg, pressure_msg, stamp_ns, status_values

SIM_FAST = {'publish_clock': True, 'realtime_factor': 4.0}
START = 60.0  # [s] a cold numba cache compiles for a while before the first output
DRIVER = 'stiff_flop_driver'
#: [ns of sim time] after the last received stamp: past what was in flight (this process's Python
#: subscriber may lag the 4x sim-time stream by tens of milliseconds)
AFTER = 10**9


def tip(msg):
    return np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])


def latest_values(diagnostics, prefix):
    """The values of the newest status named prefix..., or {}."""
    for msg in diagnostics.messages[::-1]:
        status = find_status(msg, prefix)
        if status is not None:
            return status_values(status)
    return {}


def test_a_solve_over_the_console_scripts_service_equals_the_python_api(ros, launcher):
    pressures, force = [80e3, 20e3, 0.0], [0.3, -0.2, 0.0]
    solver = launcher.start('flop_static_solver', {'pressures': pressures, 'tip_force': force,
                                                   'method': 'ritz_galerkin'})
    response = ros.call(Trigger, 'flop_static_solver/solve', Trigger.Request(), timeout=START)
    answer = json.loads(response.message)
    eq = ModelConfig.from_mapping({}).manipulator().solve_static(pressures, tip_force=force, method='ritz_galerkin')
    assert response.success and answer['converged'] and answer['method'] == 'ritz_galerkin'
    np.testing.assert_allclose(answer['tip_position'], eq.tip_position, atol=1e-9)
    np.testing.assert_allclose(answer['q'], eq.q, atol=1e-9)
    assert all(r.successful for r in ros.set_parameters('flop_static_solver', {'tip_force': [50.0, 0.0, 0.0]}))
    refused = ros.call(Trigger, 'flop_static_solver/solve', Trigger.Request())
    assert not refused.success and 'error' in json.loads(refused.message), 'an infeasible load: success=false'
    assert all(r.successful for r in ros.set_parameters('flop_static_solver', {'tip_force': force}))
    again = ros.call(Trigger, 'flop_static_solver/solve', Trigger.Request())
    assert again.success and json.loads(again.message)['tip_position'] == answer['tip_position'], 'still healthy'
    assert solver.running()
    assert solver.stop() == 0


def test_the_driver_process_rejects_bad_commands_counts_them_and_keeps_running(ros, launcher):
    driver = launcher.start(DRIVER, SIM_FAST)
    poses = ros.collect(PoseStamped, 'tip_pose', depth=2000)
    diagnostics = ros.collect(DiagnosticArray, 'diagnostics', depth=100)
    poses.wait_count(1, START)
    commands = ros.node('commander').create_publisher(Float64MultiArray, 'pressure_command', 10)
    wait_for(lambda: commands.get_subscription_count() > 0, what='the driver subscribing')
    rest = tip(poses.latest)
    for bad in ([math.nan, 0.0, 0.0], [1e4, 0.0], [2e5, 0.0, 0.0], [-1.0, 0.0, 0.0]):  # NaN, length, range
        commands.publish(pressure_msg(bad))
    t_good = stamp_ns(poses.latest.header.stamp)
    commands.publish(pressure_msg([1e5, 0.0, 0.0]))
    wait_for(lambda: latest_values(diagnostics, DRIVER).get('rejected_commands') == '4', 10.0,
             'diagnostics counting the four bad commands')
    wait_for(lambda: sum(find_status(m, DRIVER) is not None for m in diagnostics.messages) >= 4, 10.0,
             'four diagnostics')
    moved = poses.wait_until(lambda m: stamp_ns(m.header.stamp) > t_good + 10**9, 30.0)
    assert tip(moved)[0] < rest[0] - 0.005, 'the good command after them still applies'
    arrivals = [t for t, m in zip(diagnostics.times, diagnostics.messages, strict=False)
                if find_status(m, DRIVER) is not None]
    assert 0.7 < np.median(np.diff(arrivals)) < 1.3, 'diagnostics at 1 Hz of wall time'
    assert driver.running()
    assert driver.stop() == 0


def test_lifecycle_transitions_and_faults_of_the_driver_process(ros, launcher):
    driver = launcher.start(DRIVER, {**SIM_FAST, 'autostart': False, 'actuator_time_constant': 0.0})
    poses = ros.collect(PoseStamped, 'tip_pose', depth=2000)
    applied = ros.collect(Float64MultiArray, 'applied_pressure', depth=2000)

    def state():
        return ros.call(GetState, f'{DRIVER}/get_state', GetState.Request(), timeout=START).current_state.label

    def change(transition):
        request = ChangeState.Request(transition=Transition(id=transition))
        return ros.call(ChangeState, f'{DRIVER}/change_state', request).success

    def set_parameters(**values):
        assert all(r.successful for r in ros.set_parameters(DRIVER, values)), values

    assert state() == 'unconfigured'
    assert change(Transition.TRANSITION_CONFIGURE) and state() == 'inactive'
    assert len(poses) == 0, 'nothing before activation'
    assert change(Transition.TRANSITION_ACTIVATE) and state() == 'active'
    poses.wait_count(10, 30.0)
    commands = ros.node('commander').create_publisher(Float64MultiArray, 'pressure_command', 10)
    wait_for(lambda: commands.get_subscription_count() > 0, what='the driver subscribing')

    set_parameters(fault_stuck_input=0, fault_leak_input=1, fault_leak_fraction=0.25)
    t0 = stamp_ns(poses.latest.header.stamp)
    commands.publish(pressure_msg([5e4, 4e4, 3e4]))
    settled = applied.wait_until(lambda m: applied_pressure_stamp(m) > t0 + AFTER, 30.0)
    np.testing.assert_allclose(settled.data, [0.0, 3e4, 3e4], atol=1.0)  # stuck at 0; a quarter lost
    set_parameters(fault_stuck_input=-1, fault_leak_input=-1, fault_freeze_output=True)
    t_frozen = stamp_ns(poses.latest.header.stamp) + AFTER  # past what was in flight when it was set
    frozen = poses.wait_until(lambda m: stamp_ns(m.header.stamp) > t_frozen, 30.0)
    commands.publish(pressure_msg([1e5, 0.0, 0.0]))
    later = poses.wait_until(lambda m: stamp_ns(m.header.stamp) > stamp_ns(frozen.header.stamp) + 10**9, 30.0)
    assert np.array_equal(tip(later), tip(frozen)), 'frozen output repeats its values while stamps go on'
    set_parameters(fault_freeze_output=False)
    t1 = stamp_ns(poses.latest.header.stamp)
    thawed = poses.wait_until(lambda m: stamp_ns(m.header.stamp) > t1 + AFTER, 30.0)
    assert tip(thawed)[0] < tip(frozen)[0] - 0.005, 'the model went on moving meanwhile'

    assert change(Transition.TRANSITION_DEACTIVATE) and state() == 'inactive'
    wait_for(lambda: time.monotonic() - poses.times[-1] > 0.5, 5.0, 'inactive: the stream stopping')
    assert change(Transition.TRANSITION_CLEANUP) and state() == 'unconfigured'
    assert driver.running()
    assert driver.stop() == 0


def test_two_suites_in_two_namespaces_track_their_own_setpoints(ros, launcher):
    lockstep_driver = {'publish_clock': True, 'realtime_factor': 0.0, 'lockstep': True,
                       'initial_pressure': 75000.0}
    processes, poses, setpoints = [], {}, {}
    for ns, clock in (('/arm1', '/arm1/clock'), ('/arm2', '/arm2/clock')):  # /clock is global: one per suite
        remap = {'/clock': clock}
        processes.append(launcher.start(DRIVER, lockstep_driver, namespace=ns, remaps=remap))
        processes.append(launcher.start('flop_controller', {'lockstep': True, 'use_sim_time': True},
                                        namespace=ns, remaps=remap))
        poses[ns] = ros.collect(PoseStamped, f'{ns}/tip_pose', depth=5000)
        setpoints[ns] = ros.node(f'setpoints_{ns[1:]}').create_publisher(PointStamped, f'{ns}/tip_setpoint', 10)
    for ns in poses:
        poses[ns].wait_count(1, START)
        wait_for(lambda ns=ns: setpoints[ns].get_subscription_count() == 1, what=f'{ns} controller alone subscribing')
    rest = tip(poses['/arm1'].latest)
    goals = {'/arm1': rest + np.array([0.002, 0.0, 0.0]), '/arm2': rest + np.array([0.0, -0.002, 0.0])}
    for ns, goal in goals.items():
        setpoints[ns].publish(point_msg(goal, Header(frame_id='flop_base')))  # stamp 0: at once
    for ns, goal in goals.items():
        t0 = stamp_ns(poses[ns].latest.header.stamp)
        reached = poses[ns].wait_until(lambda m, t0=t0: stamp_ns(m.header.stamp) > t0 + 2 * 10**9, 60.0)
        assert np.linalg.norm(tip(reached)[:2] - goal[:2]) < 2e-4, (ns, tip(reached), goal)
    assert [p.stop() for p in processes] == [0, 0, 0, 0]
