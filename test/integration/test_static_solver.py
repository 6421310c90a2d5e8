import json

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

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
    # an axial pull beyond E a / 4 has no softened equilibrium stretch
    ok, answer = solve(ros, tip_force=[0.0, 0.0, 200.0], method='ritz_galerkin')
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
