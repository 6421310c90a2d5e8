"""The `flop` command-line tool as a user runs it (a process) against nodes in this test's executor."""

import json
import subprocess
import threading

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from std_msgs.msg import Float64MultiArray

from flop_ros.nodes.common import ModelConfig
from flop_ros.nodes.static_solver import StaticSolverNode
from flop_ros.testing import BIN


def flop(*args, timeout=60.0):
    return subprocess.run([str(BIN / 'flop'), *args], capture_output=True, text=True, timeout=timeout, check=False)


def test_solve_sets_the_parameters_and_prints_the_solvers_json(ros):
    ros.add(StaticSolverNode(context=ros.context))
    # the Python API's answer first: it also compiles the method's kernels for the node in this process
    eq = ModelConfig.from_mapping({}).manipulator().solve_static([1e5, 0.0, 0.0], tip_force=(0.2, 0.0, 0.0),
                                                                 method='ritz')
    done = flop('solve', '--pressures', '100', '0', '0', '--kpa', '--force', '0.2', '0', '0', '--method', 'ritz')
    assert done.returncode == 0, done.stderr
    answer = json.loads(done.stdout)
    np.testing.assert_allclose(answer['tip_position'], eq.tip_position, atol=1e-9)
    refused = flop('solve', '--pressures', '1', '2')
    assert refused.returncode == 1 and '3 entries' in refused.stderr
    failed = flop('solve', '--force', '50', '0', '0')  # a 50 N lateral load: no answer, and it says so
    assert failed.returncode == 1 and json.loads(failed.stdout)['converged'] is False


def test_publish_once_and_at_a_rate(ros):
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    loads = ros.collect(WrenchStamped, 'external_wrench')
    done = flop('pressure', '100', '0', '0', '--kpa')
    assert done.returncode == 0, done.stderr
    assert list(commands.wait_count(1)[0].data) == [1e5, 0.0, 0.0]
    done = flop('wrench', '0.2', '0', '0', '--rate', '50', '--count', '3')
    assert done.returncode == 0 and 'published 3 message(s) on /external_wrench' in done.stdout
    msgs = loads.wait_count(3)
    assert [m.wrench.force.x for m in msgs] == [0.2] * 3 and msgs[0].header.frame_id == 'flop_base'


def test_echo_prints_the_requested_number_of_messages(ros):
    node = ros.node('pose_source')
    publisher = node.create_publisher(PoseStamped, 'tip_pose', 10)
    stop = threading.Event()

    def publish():
        while not stop.wait(0.02):
            publisher.publish(PoseStamped())
    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        done = flop('echo', 'tip_pose', '--count', '2')
    finally:
        stop.set()
        thread.join()
    assert done.returncode == 0, done.stderr
    assert done.stdout.count('---') == 2 and 'position: {x: 0.0, y: 0.0, z: 0.0}' in done.stdout


def test_diagnostics_prints_each_nodes_status(ros):
    ros.add(StaticSolverNode(context=ros.context))
    done = flop('diagnostics', '--window', '0.2')
    assert done.returncode == 0, done.stderr
    assert 'flop_static_solver: solve [OK]' in done.stdout and 'solves: 1' in done.stdout
    assert '/flop_static_solver: solve' not in done.stdout, 'status names without the leading slash'


def test_nothing_answering_is_a_clear_error_within_the_timeout():
    done = flop('solve', '--namespace', '/nobody', '--timeout', '1', timeout=30.0)
    assert done.returncode == 2
    assert 'no service /nobody/flop_static_solver/set_parameters_atomically after 1 s' not in done.stderr
    assert 'no service /nobody/flop_static_solver/solve after 1 s' in done.stderr


def test_every_command_prints_its_help():
    for command in ('pressure', 'setpoint', 'wrench', 'echo', 'solve', 'diagnostics'):
        done = flop(command, '--help')
        assert done.returncode == 0 and 'usage: flop' in done.stdout, (command, done.stderr)
