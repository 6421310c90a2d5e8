"""flop_bringup with real console scripts."""

import os
import pathlib
import signal

import pytest
import yaml
from geometry_msgs.msg import PointStamped

from flop_ros.testing import wait_for

#: scenario players: they start in about a second and need no compiled model (a cold numba cache would
#: make a model node's start-up take minutes)
LONG = {'executable': 'flop_scenario', 'parameters': {'file': 'circle_load_step'}}


def scenario_file(tmp_path, name, duration, z):
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump({'duration': duration, 'profiles': {
        'tip_setpoint': [{'type': 'step', 'start': 0.0, 'value': [0.0, 0.0, z]}]}}))
    return path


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


def playing(run, n):
    return run.output().count('playing circle_load_step') >= n


def test_a_killed_node_ends_the_run_non_zero_and_stops_the_others(bringup):
    run = bringup([{**LONG, 'name': 'player_a'}, {**LONG, 'name': 'player_b'}])
    wait_for(lambda: playing(run, 2), timeout=60.0, what='both nodes playing')
    victim, other = children(run.popen.pid)
    os.kill(victim, signal.SIGKILL)
    wait_for(lambda: not run.running(), timeout=15.0, what='bringup to end')
    assert run.popen.returncode == 1
    assert 'was killed by SIGKILL: stopping the run' in run.output()
    assert not alive(other)


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM])
def test_sigint_or_sigterm_stops_every_node_cleanly(bringup, stop):
    run = bringup([{**LONG, 'name': 'player_a'}, {**LONG, 'name': 'player_b'}])
    wait_for(lambda: playing(run, 2), timeout=60.0, what='both nodes playing')
    nodes = children(run.popen.pid)
    run.popen.send_signal(stop)
    wait_for(lambda: not run.running(), timeout=15.0, what='bringup to end')
    assert run.popen.returncode == 0, run.output()
    assert 'still running' not in run.output() and not any(alive(p) for p in nodes)
    assert '[player_a] [INFO]' in run.output()  # node output is forwarded with its prefix


def test_the_end_of_the_scenario_ends_the_run_with_exit_code_zero(bringup, tmp_path):
    run = bringup([LONG, {'executable': 'flop_scenario', 'name': 'short',
                          'parameters': {'file': str(scenario_file(tmp_path, 'short', 0.5, 0.044))}}])
    wait_for(lambda: not run.running(), timeout=60.0, what='bringup to end with the scenario')
    assert run.popen.returncode == 0, run.output()
    assert 'short finished: stopping the run' in run.output()


def test_one_process_mode_runs_every_node_on_one_executor_until_the_scenario_ends(bringup, tmp_path):
    run = bringup([LONG, {'executable': 'flop_scenario', 'name': 'short',
                          'parameters': {'file': str(scenario_file(tmp_path, 'short', 0.5, 0.044))}}],
                  '--one-process')
    wait_for(lambda: not run.running(), timeout=60.0, what='the one-process run to end with the scenario')
    assert run.popen.returncode == 0, run.output()
    assert children(run.popen.pid) == []
    assert '2 node(s) in one process' in run.output() and playing(run, 1)


def test_two_suites_in_two_namespaces_do_not_interfere(bringup, ros, tmp_path):
    setpoints = {ns: ros.collect(PointStamped, f'/{ns}/tip_setpoint') for ns in ('arm1', 'arm2')}
    runs = []
    for ns, z, flag in (('arm1', 0.041, 'arm1'), ('arm2', 0.042, '/arm2')):  # with or without the leading slash
        player = {'executable': 'flop_scenario', 'parameters': {'file': str(scenario_file(tmp_path, ns, 60.0, z))}}
        runs.append(bringup([player], '--namespace', flag))
    for ns, z in (('arm1', 0.041), ('arm2', 0.042)):
        setpoints[ns].wait_count(3, timeout=60.0)
        assert {m.point.z for m in setpoints[ns].messages} == {z}, ns
    assert all(run.running() for run in runs)
