"""The real `stiff_flop_driver` console script in its own process, driven and observed over topics.

Sim time at 4x real time keeps these short; the settled tip is the mean over one second of sim time
(the first axial mode is lightly damped, DESIGN.md section 3) and is compared with the static
solver's Python API answer for the same inputs.
"""

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model import ContactPlane
from flop_ros.model.contact import static_contact
from flop_ros.nodes.common import ModelConfig
from flop_ros.testing import wait_for
from msg_bridges import pressure_msg, stamp_ns, wrench_msg

SIM_FAST = {'publish_clock': True, 'realtime_factor': 4.0}
SETTLE = (3.0, 4.0)  # [s] after the input: the window whose mean tip is the settled tip
STATIC_TOLERANCE = 1e-4  # [m], the suite's promise for tip loads up to 1 N


def tip(msg):
    return np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])


def settled_tip(poses, t_input_ns):
    """Mean tip over the SETTLE window after t_input_ns, waiting until it has passed."""
    lo, hi = (t_input_ns + int(s * 1e9) for s in SETTLE)
    poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= hi, 30.0, 'the end of the settling window')
    window = [tip(m) for m in poses.messages if lo <= stamp_ns(m.header.stamp) < hi]
    assert len(window) > 100, f'only {len(window)} poses in the settling window'
    return np.mean(window, axis=0)


def wait_for_driver(ros, launcher, namespace='', params=SIM_FAST):
    driver = launcher.start('stiff_flop_driver', params, namespace=namespace or None)
    poses = ros.collect(PoseStamped, f'{namespace}/tip_pose' if namespace else 'tip_pose', depth=2000)
    poses.wait_count(1, 60.0)  # a cold numba cache compiles for a while
    return driver, poses


def test_a_pressure_step_on_input_1_settles_toward_minus_x_at_the_static_answer(ros, launcher):
    driver, poses = wait_for_driver(ros, launcher)
    rest = tip(poses.latest)
    commands = ros.node('commander').create_publisher(Float64MultiArray, 'pressure_command', 10)
    wait_for(lambda: commands.get_subscription_count() > 0, what='the driver subscribing')
    pressures = np.array([1e5, 0.0, 0.0])
    t_input = stamp_ns(poses.latest.header.stamp)
    commands.publish(pressure_msg(pressures))
    settled = settled_tip(poses, t_input)
    static = ModelConfig.from_mapping({}).manipulator().solve_static(pressures)
    assert settled[0] < rest[0] - 0.005, 'input 1 bends the tip toward -x'
    assert np.linalg.norm(settled - static.tip_position) < STATIC_TOLERANCE, (settled, static.tip_position)
    assert driver.stop() == 0


def test_a_tip_load_settles_at_the_static_answer_for_that_load(ros, launcher):
    driver, poses = wait_for_driver(ros, launcher)
    wrenches = ros.node('loader').create_publisher(WrenchStamped, 'external_wrench', 10)
    wait_for(lambda: wrenches.get_subscription_count() > 0, what='the driver subscribing')
    force = np.array([0.0, 0.8, 0.0])
    t_input = stamp_ns(poses.latest.header.stamp)
    wrenches.publish(wrench_msg(force, np.zeros(3), Header(frame_id='flop_base')))
    settled = settled_tip(poses, t_input)
    static = ModelConfig.from_mapping({}).manipulator().solve_static(np.zeros(3), tip_force=force)
    assert settled[1] > 0.003, 'a +y load bends the tip toward +y'
    assert np.linalg.norm(settled - static.tip_position) < STATIC_TOLERANCE, (settled, static.tip_position)
    assert driver.stop() == 0


def test_two_drivers_in_two_namespaces_do_not_interfere(ros, launcher):
    # real time: /clock is global, so two suites in sim time need `-r /clock:=...` for one of them
    arm1, poses1 = wait_for_driver(ros, launcher, '/arm1', params={})
    arm2, poses2 = wait_for_driver(ros, launcher, '/arm2', params={})
    rest1, rest2 = tip(poses1.latest), tip(poses2.latest)
    commands = ros.node('commander').create_publisher(Float64MultiArray, '/arm1/pressure_command', 10)
    wait_for(lambda: commands.get_subscription_count() == 1, what='arm1 alone subscribing')
    t1, t2 = stamp_ns(poses1.latest.header.stamp), stamp_ns(poses2.latest.header.stamp)
    commands.publish(pressure_msg([1e5, 0.0, 0.0]))
    poses1.wait_until(lambda m: stamp_ns(m.header.stamp) > t1 + 5 * 10**8, 30.0)
    poses2.wait_until(lambda m: stamp_ns(m.header.stamp) > t2 + 5 * 10**8, 30.0)
    assert tip(poses1.latest)[0] < rest1[0] - 0.003
    assert np.abs(tip(poses2.latest) - rest2).max() < 1e-6
    assert (arm1.stop(), arm2.stop()) == (0, 0)


def test_a_bad_start_parameter_ends_the_process_with_code_2_and_the_reason(launcher):
    driver = launcher.start('stiff_flop_driver', {'rate_hz': 300.0})
    wait_for(lambda: not driver.running(), 60.0, 'the driver refusing its parameters')
    assert driver.stop() == 2
    assert 'must divide 1/dt' in driver.output()


def test_the_contact_plane_through_the_process_presses_where_the_static_solver_says(ros, launcher):
    # the driver process with its contact environment on, at rest under 60 kPa: the tip rests on a 300 N/m
    # plane 1.9 mm below the free rest tip, with the force the static solve on the same plane gives
    plane = {'contact_enabled': True, 'contact_point': [0.0, 0.0, 0.046], 'contact_normal': [0.0, 0.0, -1.0],
             'contact_stiffness': 300.0}
    driver, poses = wait_for_driver(ros, launcher, params={**SIM_FAST, **plane, 'initial_pressure': 60000.0})
    contact = ros.collect(WrenchStamped, 'contact_wrench', depth=2000)
    applied = ros.collect(WrenchStamped, 'applied_wrench', depth=2000)
    t0 = stamp_ns(contact.wait_count(1, 30.0)[0].header.stamp)
    settled = contact.wait_until(lambda m: stamp_ns(m.header.stamp) >= t0 + 2_000_000_000, 30.0, 'two seconds')
    dynamics = ModelConfig.from_mapping({}).dynamics()  # the driver's form: its rest state on the same plane

    def rest(force):
        eq = dynamics.equilibrium([60e3] * 3, force)
        return eq.tip_position, eq.converged

    f_n, _, converged = static_contact(rest, ContactPlane(point=(0.0, 0.0, 0.046), normal=(0.0, 0.0, -1.0),
                                                          stiffness=300.0), (0.0, 0.0, 0.0))
    assert converged and f_n > 0.1
    assert settled.wrench.force.z == pytest.approx(-f_n, rel=0.02)
    assert abs(settled.wrench.force.x) < 1e-6 and abs(settled.wrench.force.y) < 1e-6
    assert applied.latest.wrench.force.z == pytest.approx(settled.wrench.force.z, rel=0.05)
    assert poses.latest.pose.position.z > 0.046  # pressed into the plane
    assert driver.stop() == 0
