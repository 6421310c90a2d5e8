"""flop_observer as a console-script process in the closed loop: lockstep estimates and force mode.

Lockstep: driver, controller and observer processes; the loop starts (controller mode 'position')
only once the observer has estimated period 0, then every control period must have exactly one
estimate (consecutive stamps, none missing), and those estimates must be what an observer fed the
same stamped tips and pressures computes, whatever the arrival order: a function of the stamped
inputs, so the same in every run (the driver's lockstep outputs are themselves bit-identical run to
run, test_closed_loop).
"""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.nodes.observer import ObserverNode
from flop_ros.testing import wait_for
from msg_bridges import applied_pressure_stamp, find_status, stamp_ns, status_values, wrench_msg

RATE_HZ = 250.0
PERIOD_NS = int(round(1e9 / RATE_HZ))
DEPTH = 2000  # every collector holds a whole run: a slow test process loses nothing
LOCKSTEP_DRIVER = {'lockstep': True, 'publish_clock': True, 'realtime_factor': 0.0, 'lockstep_timeout': 0.3,
                   'rate_hz': RATE_HZ}
LOCKSTEP_CONTROLLER = {'lockstep': True, 'use_sim_time': True, 'mode': 'off', 'diagnostics_period': 0.2}
OBSERVER = {'use_sim_time': True, 'diagnostics_period': 0.2}

pytestmark = pytest.mark.timeout(120)


def latest_values(diagnostics, name: str) -> dict[str, str]:
    """The latest diagnostics values of the node `name` ({} before the first)."""
    for msg in diagnostics.messages[::-1]:
        status = find_status(msg, name)
        if status is not None:
            return status_values(status)
    return {}


def force(msg: WrenchStamped) -> tuple[float, float, float]:
    f = msg.wrench.force
    return f.x, f.y, f.z


def start_lockstep_loop(ros, launcher, controller: dict, observer: dict = OBSERVER):
    """Driver, controller (mode off) and observer processes, all discovered, the loop not running yet.

    Until the first command the driver re-publishes period 0 every lockstep_timeout without advancing:
    the test's collectors wait for its tip and pressure, the observer's diagnostics say it has
    estimated it, and the estimate collector has found the observer, so nothing after period 0 is missed.
    Returns (tip poses, applied pressures, estimates, diagnostics) collectors.
    """
    launcher.start('stiff_flop_driver', LOCKSTEP_DRIVER)
    launcher.start('flop_controller', controller)
    launcher.start('flop_observer', observer)
    poses = ros.collect(PoseStamped, 'tip_pose', depth=DEPTH)
    pressures = ros.collect(Float64MultiArray, 'applied_pressure', depth=DEPTH)
    estimates = ros.collect(WrenchStamped, 'estimated_wrench', depth=DEPTH)
    diagnostics = ros.collect(DiagnosticArray, 'diagnostics')
    helper = ros.node('graph')
    wait_for(lambda: len(poses) and len(pressures) and latest_values(diagnostics, 'flop_controller')
             and int(latest_values(diagnostics, 'flop_observer').get('estimates', '0')) >= 1
             and helper.count_publishers('estimated_wrench') >= 1, timeout=60.0,
             what='the driver, the controller and the observer (period 0 estimated)')
    return poses, pressures, estimates, diagnostics


def test_lockstep_gives_one_estimate_per_control_period_as_a_function_of_the_stamped_inputs(ros, launcher):
    n = 500  # 2 s of sim time; within the observer's input depth, so a slow observer lags but cannot drop
    poses, pressures, estimates, diagnostics = start_lockstep_loop(ros, launcher, LOCKSTEP_CONTROLLER)
    assert ros.set_parameters('flop_controller', {'mode': 'position'})[0].successful
    end_ns = n * PERIOD_NS
    estimates.wait_until(lambda m: stamp_ns(m.header.stamp) >= end_ns, timeout=60.0, what=f'the estimate of period {n}')
    pressures.wait_until(lambda m: applied_pressure_stamp(m) >= end_ns, what=f'the pressure of period {n}')
    wait_for(lambda: int(latest_values(diagnostics, 'flop_observer').get('estimates', '0')) >= n + 1,
             what="the observer's diagnostics after the run")
    values = latest_values(diagnostics, 'flop_observer')
    assert all(p.running() for p in launcher.processes)
    assert launcher.stop_all() == [0, 0, 0]

    run = [m for m in estimates.messages if 0 < stamp_ns(m.header.stamp) <= end_ns]  # (period 0 came before)
    stamps = [stamp_ns(m.header.stamp) for m in run]
    assert stamps == [k * PERIOD_NS for k in range(1, n + 1)]  # one per period: consecutive, none missing or repeated
    assert values['unpaired_tips'] == '0' and values['tips_without_pressure'] == '0'
    assert values['resets'] == '0' and values['model_failures'] == '0'

    # the same stamped inputs through an observer of our own (in another namespace, fed directly): same estimates
    tips = {stamp_ns(m.header.stamp): m for m in poses.messages}
    applied = {applied_pressure_stamp(m): m for m in pressures.messages}
    assert all(k * PERIOD_NS in tips and k * PERIOD_NS in applied for k in range(n + 1))
    replica = ObserverNode(context=ros.context, namespace='/replica')
    replica.pub.publish = lambda data: None  # only its state matters here
    replayed = []
    try:
        for k in range(n + 1):
            replica._on_pose(serialize_message(tips[k * PERIOD_NS]))
            replica._on_pressure(serialize_message(applied[k * PERIOD_NS]))
            replayed.append(tuple(replica.observer.force))
    finally:
        replica.destroy_node()
    assert [force(m) for m in run] == replayed[1:]  # bit-identical
    assert abs(replayed[-1][0]) < 0.05 and abs(replayed[-1][1]) < 0.05  # no load: a small lateral estimate



def test_force_mode_holds_the_tip_against_a_load_with_the_estimate_at_the_setpoint(ros, launcher):
    """Force mode on x in lockstep against a 0.2 N tip load along -x (unopposed it bends the tip 3.2 mm).
    Position mode first holds the tip under the load; the observer's estimate reads the load; then force
    mode takes x over with wrench_setpoint = the load: the controller's model applies the setpoint plus
    the PI on the estimate, and the estimate stays at the setpoint while the arm pushes back.

    Tolerances: the estimate's mean over the last second within 2 % of the setpoint (the PI leaves no
    steady error; the observer's lateral error on a matched model is 0.5-1.3 %), its standard deviation
    under 5 % (the loop does not ring), force.y under 0.01 N. The tip's x is not regulated in force mode
    (the PI on a force error of a few mN lets it creep by tenths of a mm per second): printed, not asserted.
    contact_kd is the node's default, 100 1/s: the model layer's 1000 1/s (tuned for a 1 kHz loop) makes
    kd T = 4 at the 4 ms period, and the loop rings by millimetres. In lockstep the controller answers
    each state with the observer's estimate of the same stamp, so the run is deterministic."""
    load = np.array([-0.2, 0.0, 0.0])
    controller = {**LOCKSTEP_CONTROLLER, 'force_axes': 'x'}
    poses, _, estimates, diagnostics = start_lockstep_loop(ros, launcher, controller)
    helper = ros.node('loader')
    loads = helper.create_publisher(WrenchStamped, 'external_wrench', 10)
    wrench_setpoints = helper.create_publisher(WrenchStamped, 'wrench_setpoint', 10)
    wait_for(lambda: loads.get_subscription_count() and wrench_setpoints.get_subscription_count(),
             what='the driver and the controller subscribing')
    loads.publish(wrench_msg(load, np.zeros(3), Header(frame_id='flop_base')))
    wrench_setpoints.publish(wrench_msg(load, np.zeros(3), Header(frame_id='flop_base')))
    assert ros.set_parameters('flop_controller', {'mode': 'position'})[0].successful
    switch = poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= 1_500_000_000, timeout=30.0,
                              what='1.5 s in position mode under the load')
    wait_for(lambda: int(latest_values(diagnostics, 'flop_controller')['ticks']) >= 1_500_000_000 // PERIOD_NS,
             what="the controller's diagnostics at the switch")
    clipped = int(latest_values(diagnostics, 'flop_controller')['infeasible_ticks'])
    assert ros.set_parameters('flop_controller', {'mode': 'force'})[0].successful
    x_switch = switch.pose.position.x
    end_ns = stamp_ns(switch.header.stamp) + 2_000_000_000
    estimates.wait_until(lambda m: stamp_ns(m.header.stamp) >= end_ns, timeout=30.0, what='2 s of force mode')
    wait_for(lambda: latest_values(diagnostics, 'flop_controller').get('mode') == 'force'
             and int(latest_values(diagnostics, 'flop_controller')['ticks']) >= end_ns // PERIOD_NS,
             what="the controller's diagnostics after the run")
    values = latest_values(diagnostics, 'flop_controller')
    assert all(p.running() for p in launcher.processes)
    assert launcher.stop_all() == [0, 0, 0]

    def last_second(messages, read):
        return np.array([read(m) for m in messages if end_ns - 1e9 <= stamp_ns(m.header.stamp) <= end_ns])
    estimated = last_second(estimates.messages, force)
    tip_x = last_second(poses.messages, lambda m: m.pose.position.x)
    quarter = len(tip_x) // 4
    drift = abs(tip_x[-quarter:].mean() - tip_x[:quarter].mean())
    figures = (f'estimate ({estimated[:, 0].mean():.4f}, {estimated[:, 1].mean():.4f}) N, std '
               f'{estimated[:, 0].std():.4f} N; tip x {1e3 * tip_x.mean():.3f} mm ({1e3 * x_switch:.3f} mm at the '
               f'switch), drifting {1e3 * drift:.3f} mm over the last second; controller {values["ticks"]} ticks, '
               f'{values["infeasible_ticks"]} infeasible')
    print(f'force mode: {figures}')
    assert abs(estimated[:, 0].mean() - load[0]) <= 0.02 * abs(load[0]), figures
    assert estimated[:, 0].std() <= 0.05 * abs(load[0]) and np.abs(estimated[:, 1]).max() <= 0.01, figures
    assert values['mode'] == 'force' and values['law_failures'] == '0' and values['rejected_estimates'] == '0'
    # position mode may clip its error to error_limit (1 mm) while the load lands (counted as infeasible);
    # force mode has no infeasible tick
    assert values['held_ticks'] == '0' and int(values['infeasible_ticks']) == clipped, (clipped, values)
    assert values['rejected_wrench_setpoints'] == '0'
