"""flop_bringup with real console scripts (the static solver and the scenario start fast)."""

import json
import os
import pathlib
import signal

import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from test.integration.ros_helpers import wait_for

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
SOLVER = {'executable': 'flop_static_solver'}


def children(pid):
    """Pids whose parent is pid (Linux /proc)."""
    out = []
    for entry in pathlib.Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
            except OSError:
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def alive(pid):
    try:
        state = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


@pytest.fixture
def bringup(launcher, tmp_path):
    def start(nodes, *args, **top):
        path = tmp_path / f'bringup_{len(launcher.processes)}.yaml'
        path.write_text(yaml.safe_dump({'name': 'test', **top, 'nodes': nodes}))
        return launcher.start('flop_bringup', extra_args=[str(path), *args])
    return start


def test_a_killed_node_ends_the_run_non_zero_and_stops_the_others(bringup, ros):
    run = bringup([{**SOLVER, 'name': 'solver_a'}, {**SOLVER, 'name': 'solver_b'}])
    wait_for(lambda: len(children(run.popen.pid)) == 2, what='two node processes')
    ros.call(Trigger, 'solver_b/solve', Trigger.Request(), timeout=20.0)  # both are up
    victim, other = children(run.popen.pid)
    os.kill(victim, signal.SIGKILL)
    wait_for(lambda: not run.running(), timeout=15.0, what='bringup to end')
    assert run.popen.returncode == 1
    assert 'was killed by SIGKILL: stopping the run' in run.output()
    assert not alive(other)


def test_sigint_stops_every_node_cleanly(bringup, ros):
    run = bringup([SOLVER, {'executable': 'flop_scenario', 'parameters': {'file': 'circle_load_step'}}])
    ros.call(Trigger, 'flop_static_solver/solve', Trigger.Request(), timeout=20.0)
    wait_for(lambda: 'playing circle_load_step' in run.output(), what='the scenario playing')
    nodes = children(run.popen.pid)
    run.popen.send_signal(signal.SIGINT)
    wait_for(lambda: not run.running(), timeout=15.0, what='bringup to end')
    assert run.popen.returncode == 0, run.output()
    assert 'still running' not in run.output() and not any(alive(p) for p in nodes)
    assert '[flop_static_solver]' in run.output()  # node output is forwarded with its prefix


def test_the_end_of_the_scenario_ends_the_run_with_exit_code_zero(bringup, tmp_path):
    scenario = tmp_path / 'short.yaml'
    scenario.write_text(yaml.safe_dump({'duration': 0.5, 'profiles': {
        'tip_setpoint': [{'type': 'step', 'start': 0.0, 'value': [0.0, 0.0, 0.044]}]}}))
    run = bringup([SOLVER, {'executable': 'flop_scenario', 'parameters': {'file': str(scenario)}}])
    wait_for(lambda: not run.running(), timeout=30.0, what='bringup to end with the scenario')
    assert run.popen.returncode == 0, run.output()
    assert 'flop_scenario finished: stopping the run' in run.output()


def test_one_process_mode_runs_every_node_on_one_executor_until_the_scenario_ends(bringup, tmp_path):
    scenario = tmp_path / 'short.yaml'
    scenario.write_text(yaml.safe_dump({'duration': 0.5, 'profiles': {
        'tip_setpoint': [{'type': 'step', 'start': 0.0, 'value': [0.0, 0.0, 0.044]}]}}))
    run = bringup([SOLVER, {'executable': 'flop_scenario', 'parameters': {'file': str(scenario)}}], '--one-process')
    wait_for(lambda: not run.running(), timeout=30.0, what='the one-process run to end with the scenario')
    assert run.popen.returncode == 0, run.output()
    assert children(run.popen.pid) == []
    assert '2 node(s) in one process' in run.output()
    assert 'ready: /flop_static_solver/solve' in run.output()


def test_two_suites_in_two_namespaces_do_not_interfere(bringup, ros):
    arm1 = bringup([SOLVER], '--namespace', 'arm1')
    arm2 = bringup([SOLVER], '--namespace', '/arm2')
    poses = {ns: ros.collect(PoseStamped, f'/{ns}/flop_static_solver/equilibrium/tip_pose', qos=LATCHED)
             for ns in ('arm1', 'arm2')}
    assert all(r.successful for r in ros.set_parameters('/arm1/flop_static_solver', {'pressures': [1e5, 0.0, 0.0]},
                                                        timeout=20.0))
    answer = json.loads(ros.call(Trigger, '/arm1/flop_static_solver/solve', Trigger.Request(), timeout=20.0).message)
    poses['arm1'].wait_until(lambda m: abs(m.pose.position.x - answer['tip_position'][0]) < 1e-12,
                             what='arm1 answering its own request')
    rest = poses['arm2'].wait_count(1, timeout=20.0)[-1]
    assert abs(rest.pose.position.x) < 1e-9  # arm2 still holds its own (unpressurised) answer
    assert len(poses['arm2']) == 1
    assert arm1.running() and arm2.running()
