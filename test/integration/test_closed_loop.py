"""The closed loop through topics with the real console scripts: driver, controller and observer processes.

Lockstep: the circle is sent ahead as stamped setpoints, then the controller is switched on; the driver
advances one period per tagged answer, so the run is deterministic (bit-identical twice) and faster
than real time. Real time: the same circle stamped in wall time. The observer reads a lateral tip load.
"""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model.control import CircleReference
from flop_ros.testing import wait_for
from msg_bridges import find_status, point_msg, pressure_msg, stamp_ns, status_values, time_msg, wrench_msg

RATE_HZ = 250.0
PERIOD_NS = int(round(1e9 / RATE_HZ))
DURATION = 3.0
CIRCLE = CircleReference(center=(0.0, 0.0, 0.0), radius=5e-3, period=3.0, ramp=1.0)
LOCKSTEP_DRIVER = {'lockstep': True, 'publish_clock': True, 'realtime_factor': 0.0,
                   'lockstep_timeout': 0.3, 'rate_hz': RATE_HZ}
LOCKSTEP_CONTROLLER = {'lockstep': True, 'use_sim_time': True, 'mode': 'off',
                       'diagnostics_period': 0.2}
DEPTH = 2000

pytestmark = pytest.mark.timeout(180)


def controller_values(diagnostics) -> dict[str, str]:
    """The controller's latest diagnostics values ({} before the first)."""
    for msg in diagnostics.messages[::-1]:
        status = find_status(msg, 'flop_controller')
        if status is not None:
            return status_values(status)
    return {}


def circle_rms(poses, t0_ns: int, start: float, end: float, lag: float = 0.0) -> float:
    """RMS [m] of the tip's lateral distance to the circle delayed by lag [s] over [start, end] s after t0_ns."""
    errors = []
    for msg in poses:
        t = (stamp_ns(msg.header.stamp) - t0_ns) * 1e-9
        if start <= t <= end:
            ref = CIRCLE(t - lag)[0]
            p = msg.pose.position
            errors.append(np.hypot(p.x - ref[0], p.y - ref[1]))
    assert len(errors) > 0.2 * (end - start) * RATE_HZ, 'too few tip poses in the window'  # a loaded machine drops some
    return float(np.sqrt(np.mean(np.square(errors))))


def circle_following(poses, t0_ns: int, start: float, end: float) -> tuple[float, float, float]:
    """How the tip goes round the circle's centre over [start, end] s after t0_ns: its mean radius [m],
    its 95th-percentile radius [m], and the angle it turns through over the angle the setpoint turns through."""
    t, xy = [], []
    for msg in poses:
        ts = (stamp_ns(msg.header.stamp) - t0_ns) * 1e-9
        if start <= ts <= end:
            t.append(ts)
            xy.append((msg.pose.position.x - CIRCLE.center[0], msg.pose.position.y - CIRCLE.center[1]))
    radius = np.hypot(*np.array(xy).T)
    turned = np.unwrap(np.arctan2(*np.array(xy)[:, ::-1].T))
    expected = 2.0 * np.pi * (t[-1] - t[0]) / CIRCLE.period
    return float(np.mean(radius)), float(np.percentile(radius, 95)), float((turned[-1] - turned[0]) / expected)


def send_circle(publisher, t0_ns: int) -> int:
    """The circle as setpoints stamped t0 + k period, k >= 1, for the whole run; returns how many.

    (The first tick holds the rest equilibrium, the circle's centre.)
    """
    n = int(DURATION * RATE_HZ)
    for k in range(1, n + 1):
        t_ns = t0_ns + k * PERIOD_NS
        publisher.publish(point_msg(CIRCLE((t_ns - t0_ns) * 1e-9)[0], Header(stamp=time_msg(t_ns),
                                                                              frame_id='flop_base')))
    return n


def lockstep_circle(ros, launcher) -> list[tuple[int, float, float, float]]:
    """One lockstep circle run from a fresh driver and controller: (stamp, x, y, z) of every tip pose."""
    driver = launcher.start('stiff_flop_driver', LOCKSTEP_DRIVER)
    controller = launcher.start('flop_controller', LOCKSTEP_CONTROLLER)
    poses = ros.collect(PoseStamped, 'tip_pose', depth=DEPTH)
    diagnostics = ros.collect(DiagnosticArray, 'diagnostics')
    setpoints = ros.node(f'circle_{len(launcher.processes)}').create_publisher(PointStamped, 'tip_setpoint', DEPTH)
    wait_for(lambda: setpoints.get_subscription_count() and controller_values(diagnostics), timeout=30.0,
             what='the controller')
    wait_for(lambda: len(poses), timeout=30.0, what='the driver (period 0)')
    n = send_circle(setpoints, 0)
    wait_for(lambda: controller_values(diagnostics).get('queued_setpoints') == str(n), what='the queued circle',
             timeout=20.0)
    assert ros.set_parameters('flop_controller', {'mode': 'position'})[0].successful
    end_ns = int(DURATION * 1e9)
    poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= end_ns, timeout=90.0, what='the end of the circle')
    values = controller_values(diagnostics)
    assert driver.running() and controller.running()
    assert [driver.stop(), controller.stop()] == [0, 0]
    assert values['rejected_states'] == '0' and values['law_failures'] == '0'
    run = {}
    for msg in poses.messages:  # period 0 is repeated until the controller answers it; one sample per stamp
        p = msg.pose.position
        run[stamp_ns(msg.header.stamp)] = (p.x, p.y, p.z)
    return [(t, *run[t]) for t in sorted(run) if t <= end_ns]


def test_lockstep_circle_tracks_within_0_3_mm_and_is_bit_identical_twice(ros, launcher):
    first = lockstep_circle(ros, launcher)
    second = lockstep_circle(ros, launcher)
    assert len(first) == int(DURATION * RATE_HZ) + 1
    assert first == second  # bit-identical: every stamp and coordinate
    stamps = np.array([s[0] for s in first])
    assert np.all(np.diff(stamps) == PERIOD_NS)  # no missed or repeated period
    xy = np.array([s[1:3] for s in first])
    ref = np.array([CIRCLE(t * 1e-9)[0][:2] for t in stamps])
    window = stamps * 1e-9 >= 1.5
    rms = float(np.sqrt(np.mean(np.sum((xy - ref)[window] ** 2, axis=1))))
    assert rms <= 0.3e-3, f'lockstep circle RMS {rms * 1e3:.3f} mm'


def test_real_time_circle_tracks(ros, launcher):
    """Real time with the controller's defaults (the lockstep gains: the law inverts the actuator lag and
    predicts the state across a period of delay). On a loaded machine the driver's and the controller's
    late ticks add delay beyond that, and a bare point setpoint brings no velocity feed-forward, so the
    tip lags the circle. How far the tip is from the undelayed
    circle depends on the machine's load (1.9-2.0 mm RMS on a quiet machine, more on a loaded one; the
    precise figure is the lockstep test's), so the test asserts what tracking means whatever the load:
    the tip goes round the centre on the circle's radius (mean within 30 %, never beyond twice the
    radius) and turns through the setpoint's angle (within 25 %). A tip left at the centre, a loop gone
    unstable or one that does not follow fails each of these."""
    driver = launcher.start('stiff_flop_driver', {'rate_hz': RATE_HZ})
    controller = launcher.start('flop_controller', {'rate_hz': RATE_HZ, 'diagnostics_period': 0.2})
    poses = ros.collect(PoseStamped, 'tip_pose', depth=DEPTH)
    diagnostics = ros.collect(DiagnosticArray, 'diagnostics')
    helper = ros.node('circle_rt')
    setpoints = helper.create_publisher(PointStamped, 'tip_setpoint', DEPTH)
    wait_for(lambda: setpoints.get_subscription_count() and controller_values(diagnostics)
             and int(controller_values(diagnostics).get('commands', '0')) > 0, timeout=30.0,
             what='the loop running')
    t0_ns = helper.get_clock().now().nanoseconds + 1_000_000_000  # the circle is delivered before it starts
    send_circle(setpoints, t0_ns)
    poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= t0_ns + int(DURATION * 1e9), timeout=30.0,
                     what='the end of the circle')
    values = controller_values(diagnostics)
    rms = circle_rms(poses.messages, t0_ns, 1.5, DURATION)
    radius, radius_p95, turned = circle_following(poses.messages, t0_ns, 1.5, DURATION)
    assert driver.running() and controller.running()
    assert launcher.stop_all() == [0, 0]
    assert values['rejected_states'] == '0' and values['rejected_setpoints'] == '0'
    figures = (f'RMS {rms * 1e3:.3f} mm against the undelayed circle; mean radius {radius * 1e3:.2f} mm '
               f'(p95 {radius_p95 * 1e3:.2f} mm) for {CIRCLE.radius * 1e3:.0f} mm; '
               f'turned {turned:.2f} of the setpoint; controller: {values["commands"]} commands, '
               f'{values["missed_periods"]} missed periods, {values["stale_states"]} stale states')
    print(f'real-time circle: {figures}')
    assert abs(radius / CIRCLE.radius - 1.0) <= 0.3 and radius_p95 <= 2.0 * CIRCLE.radius, figures
    assert abs(turned - 1.0) <= 0.25, figures


def test_observer_estimates_a_lateral_tip_load_within_ten_percent(ros, launcher):
    load = np.array([0.2, -0.1, 0.0])
    driver = launcher.start('stiff_flop_driver', {'rate_hz': RATE_HZ})
    observer = launcher.start('flop_observer')
    estimates = ros.collect(WrenchStamped, 'estimated_wrench', depth=DEPTH)
    helper = ros.node('loader')
    wrench = helper.create_publisher(WrenchStamped, 'external_wrench', 10)
    pressures = helper.create_publisher(Float64MultiArray, 'pressure_command', 10)
    wait_for(lambda: wrench.get_subscription_count() and pressures.get_subscription_count() and len(estimates),
             timeout=30.0, what='driver and observer')
    pressures.publish(pressure_msg([50e3, 50e3, 50e3]))
    wrench.publish(wrench_msg(load, np.zeros(3), Header(frame_id='flop_base')))
    first = stamp_ns(estimates.latest.header.stamp)
    last = estimates.wait_until(lambda m: stamp_ns(m.header.stamp) >= first + 3_000_000_000, timeout=60.0,
                                what='3 s of sim time under the load')
    force = np.array([last.wrench.force.x, last.wrench.force.y])
    assert driver.running() and observer.running()
    assert launcher.stop_all() == [0, 0]
    error = np.linalg.norm(force - load[:2]) / np.linalg.norm(load[:2])
    assert error <= 0.1, f'estimate {force} N for {load[:2]} N: lateral error {error:.1%}'


def test_lockstep_load_step_is_rejected_with_the_defaults(ros, launcher):
    """A 0.15 N lateral tip-load step on the held rest setpoint, through the driver and the controller with
    their defaults in lockstep: the tip swings at most 1.2 mm and is back within 0.1 mm within 0.4 s (the
    law's disturbance estimate fed forward; before issue 16: 3.1 mm and 0.7 s)."""
    driver = launcher.start('stiff_flop_driver', LOCKSTEP_DRIVER)
    controller = launcher.start('flop_controller', {**LOCKSTEP_CONTROLLER, 'mode': 'position'})
    poses = ros.collect(PoseStamped, 'tip_pose', depth=DEPTH)
    diagnostics = ros.collect(DiagnosticArray, 'diagnostics')
    wrench = ros.node('load_step').create_publisher(WrenchStamped, 'external_wrench', 10)
    wait_for(lambda: wrench.get_subscription_count() and controller_values(diagnostics) and len(poses),
             timeout=30.0, what='driver and controller')
    step_ns, end_ns = 500_000_000, 1_200_000_000
    wrench.publish(wrench_msg(np.array([0.15, 0.0, 0.0]), np.zeros(3), Header(stamp=time_msg(step_ns),
                                                                              frame_id='flop_base')))
    poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= end_ns, timeout=90.0, what='0.7 s after the step')
    values = controller_values(diagnostics)
    assert driver.running() and controller.running()
    assert launcher.stop_all() == [0, 0]
    run = {stamp_ns(m.header.stamp): (m.pose.position.x, m.pose.position.y) for m in poses.messages}
    rest = np.array(run[min(run)])
    after = sorted(t for t in run if t >= step_ns)
    deviation = np.array([np.linalg.norm(np.array(run[t]) - rest) for t in after])
    outside = np.flatnonzero(deviation > 1e-4)
    settle = 0.0 if outside.size == 0 else (after[outside[-1]] - step_ns) * 1e-9 + PERIOD_NS * 1e-9
    figures = f'peak {deviation.max() * 1e3:.3f} mm, back within 0.1 mm after {settle:.3f} s'
    print(f'lockstep load step: {figures}; disturbance estimate {values.get("disturbance_n")} N')
    assert deviation.max() <= 1.2e-3 and settle <= 0.4, figures
    assert values['law_failures'] == '0' and values['held_ticks'] == '0'
