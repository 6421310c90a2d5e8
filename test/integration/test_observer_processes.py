"""flop_observer as a console-script process in the closed loop: lockstep estimates and force mode.

Lockstep: driver, controller and observer processes; the loop starts (controller mode 'position')
only once the observer has estimated period 0, then every control period must have exactly one
estimate (consecutive stamps, none missing), and those estimates must be what an observer fed the
same stamped tips and pressures computes, whatever the arrival order: a function of the stamped
inputs, so the same in every run (the driver's lockstep outputs are themselves bit-identical run to
run, test_closed_loop).
"""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray

from flop_ros.nodes.observer import ObserverNode
from msg_bridges import applied_pressure_stamp, find_status, stamp_ns, status_values
from test.integration.ros_helpers import wait_for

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


def start_lockstep_loop(ros, launcher, controller: dict):
    """Driver, controller (mode off) and observer processes, discovered, with period 0 estimated.

    Returns (tip poses, applied pressures, estimates, diagnostics) collectors; the loop is not running yet.
    """
    launcher.start('stiff_flop_driver', LOCKSTEP_DRIVER)
    launcher.start('flop_controller', controller)
    launcher.start('flop_observer', OBSERVER)
    poses = ros.collect(PoseStamped, 'tip_pose', depth=DEPTH)
    pressures = ros.collect(Float64MultiArray, 'applied_pressure', depth=DEPTH)
    estimates = ros.collect(WrenchStamped, 'estimated_wrench', depth=DEPTH)
    diagnostics = ros.collect(DiagnosticArray, 'diagnostics')
    # until the first command the driver re-publishes period 0 every lockstep_timeout: the observer's
    # estimate of it says the observer is matched, so it misses none of the periods that follow
    estimates.wait_until(lambda m: stamp_ns(m.header.stamp) == 0, timeout=60.0, what="the observer's period 0")
    wait_for(lambda: latest_values(diagnostics, 'flop_controller'), timeout=30.0, what='the controller')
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

    run = [m for m in estimates.messages if stamp_ns(m.header.stamp) <= end_ns]
    stamps = [stamp_ns(m.header.stamp) for m in run]
    assert stamps == [k * PERIOD_NS for k in range(n + 1)]  # one per period: consecutive, none missing or repeated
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
    assert [force(m) for m in run] == replayed  # bit-identical
    assert abs(replayed[-1][0]) < 0.05 and abs(replayed[-1][1]) < 0.05  # no load: a small lateral estimate
