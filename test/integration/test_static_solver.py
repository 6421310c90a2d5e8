import json

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from flop_ros.model import ContactPlane
from flop_ros.nodes.common import ModelConfig
from flop_ros.nodes.static_solver import StaticSolverNode

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
NAME = 'flop_static_solver'
#: [s] a first solve of a method compiles its kernels when the numba cache is cold (tens of seconds)
CALL_TIMEOUT = 120.0


def solve(ros, **params):
    if params:
        assert all(r.successful for r in ros.set_parameters(NAME, params)), params
    response = ros.call(Trigger, f'{NAME}/solve', Trigger.Request(), timeout=CALL_TIMEOUT)
    return response.success, json.loads(response.message)


def test_a_solve_over_the_service_equals_the_python_api(ros):
    ros.add(StaticSolverNode(context=ros.context))
    pressures, force = [80e3, 20e3, 0.0], [0.3, -0.2, 0.0]
    robot = ModelConfig.from_mapping({}).manipulator()
    eq = robot.solve_static(pressures, tip_force=force, method='ritz_galerkin')
    ok, answer = solve(ros, pressures=pressures, tip_force=force, method='ritz_galerkin')
    assert ok and answer['converged'] and answer['method'] == 'ritz_galerkin'
    np.testing.assert_allclose(answer['tip_position'], eq.tip_position, atol=1e-9)
    np.testing.assert_allclose(answer['tip_orientation'], eq.tip_orientation, atol=1e-9)
    np.testing.assert_allclose(answer['q'], eq.q, atol=1e-9)
    assert answer['iterations'] >= 0 and answer['solve_time_ms'] > 0.0 and 'error' not in answer

    # the default method answers for the suite's model form: the rest state the driver settles to
    ok, rest = solve(ros, method='dynamics')
    expected = ModelConfig.from_mapping({}).dynamics().equilibrium(pressures, tip_force=force)
    assert ok and rest['method'] == 'dynamics'
    np.testing.assert_allclose(rest['tip_position'], expected.tip_position, atol=1e-9)
    assert len(rest['q']) == len(expected.q)
    # both forms agree on the tip well within 0.1 mm
    np.testing.assert_allclose(rest['tip_position'], answer['tip_position'], atol=1e-4)


def test_the_converged_answer_is_latched_on_the_equilibrium_topics(ros):
    ros.add(StaticSolverNode(context=ros.context))
    ok, answer = solve(ros, pressures=[100e3, 0.0, 0.0], method='ritz')
    assert ok
    late = ros.collect(PoseStamped, f'{NAME}/equilibrium/tip_pose', qos=LATCHED)  # subscribes after the solve
    pose = late.wait_until(lambda m: abs(m.pose.position.x - answer['tip_position'][0]) < 1e-12,
                           what='the latched equilibrium of the last solve')
    assert pose.header.frame_id == 'flop_base' and pose.pose.position.x < -0.004  # input 1 bends toward -x


def test_an_infeasible_request_answers_failure_and_the_node_stays_up(ros):
    ros.add(StaticSolverNode(context=ros.context))
    # a 50 N lateral load would coil the module tighter than the model resolves: no answer, and says so
    ok, answer = solve(ros, tip_force=[50.0, 0.0, 0.0], method='ritz_galerkin')
    assert not ok and not answer['converged'] and answer['error']
    ok, answer = solve(ros, tip_force=[0.0, 0.0, 0.0])
    assert ok and answer['converged']


def test_bad_parameters_are_refused_with_a_reason_and_change_nothing(ros):
    ros.add(StaticSolverNode(context=ros.context))
    results = ros.set_parameters(NAME, {'pressures': [1e5, 0.0]})
    assert not results[0].successful and '3 entries' in results[0].reason
    results = ros.set_parameters(NAME, {'pressures': [-1e3, 0.0, 0.0]})
    assert not results[0].successful and 'pressures' in results[0].reason
    results = ros.set_parameters(NAME, {'method': 'magic'})
    assert not results[0].successful and 'one of' in results[0].reason
    ok, answer = solve(ros)
    assert ok and answer['method'] == 'dynamics'


def test_a_nearby_request_is_warm_started_from_the_last_answer(ros):
    ros.add(StaticSolverNode(context=ros.context))
    ok, first = solve(ros, pressures=[60e3, 0.0, 0.0], tip_force=[0.2, 0.0, 0.0])
    ok_near, near = solve(ros, pressures=[61e3, 0.0, 0.0])
    assert ok and ok_near
    cold = ModelConfig.from_mapping({}).dynamics().equilibrium([61e3, 0.0, 0.0], tip_force=[0.2, 0.0, 0.0])
    assert near['iterations'] < cold.iterations


def test_a_solve_on_the_contact_plane_equals_the_python_api(ros):
    ros.add(StaticSolverNode(context=ros.context))
    config = ModelConfig.from_mapping({})
    robot = config.manipulator()
    free = robot.solve_static([60e3, 0.0, 0.0], method='ritz_galerkin').require_converged().tip_position
    # a plane 1 mm inside the free tip, facing the base (+z hangs away from it)
    plane = {'contact_enabled': True, 'contact_point': [0.0, 0.0, float(free[2]) - 1e-3],
             'contact_normal': [0.0, 0.0, -1.0], 'contact_stiffness': 2000.0}
    ok, answer = solve(ros, pressures=[60e3, 0.0, 0.0], method='ritz_galerkin', **plane)
    contact = ContactPlane(point=tuple(plane['contact_point']), normal=(0.0, 0.0, -1.0), stiffness=2000.0)
    expected = robot.solve_static([60e3, 0.0, 0.0], method='ritz_galerkin', contact=contact).require_converged()
    assert ok and answer['converged']
    np.testing.assert_allclose(answer['contact_force'], expected.extras['contact_force'], atol=1e-6)
    np.testing.assert_allclose(answer['tip_position'], expected.tip_position, atol=1e-8)
    assert answer['contact_force'][2] < -0.1  # the plane pushes the tip back toward the base
    # the default method (the driver's rest state) on the same plane: f_n = k times the penetration
    ok, rest = solve(ros, method='dynamics')
    depth = rest['tip_position'][2] - plane['contact_point'][2]  # penetration along -normal = +z
    assert ok and depth > 0.0 and rest['contact_force'][2] == pytest.approx(-2000.0 * depth, rel=1e-4)
    # a zero normal is no plane: refused with a reason
    refused = ros.set_parameters(NAME, {'contact_normal': [0.0, 0.0, 0.0]})
    assert not refused[0].successful and 'normal' in refused[0].reason
