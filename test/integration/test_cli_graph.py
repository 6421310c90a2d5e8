"""`flop topic|node|param|service|lifecycle|bag` against a running driver process, output as ros2cli prints it.

One real-time driver at 50 Hz in the namespace /cli_ns serves the module; the commands run in this
process (`main(argv)`, output captured), except `bag record` and `bag play`, which run as processes.
"""

from __future__ import annotations

import os
import re
import subprocess

import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray

from flop_ros.cli import main, parser
from flop_ros.testing import BIN, Launcher, RosSession, claim_domain, wait_for

NS = '/cli_ns'
DRIVER = f'{NS}/stiff_flop_driver'


@pytest.fixture(scope='module')
def driver(ros_environment, warm_model, tmp_path_factory):
    launch = Launcher(tmp_path_factory.mktemp('cli_graph'))
    proc = launch.start('stiff_flop_driver', {'rate_hz': 50.0, 'visual_rate_hz': 5.0}, namespace=NS)
    session = RosSession()
    try:
        session.collect(PoseStamped, f'{NS}/tip_pose').wait_count(1, timeout=30.0)  # it is up and publishing
    finally:
        session.close()
    yield proc
    assert launch.stop_all() == [0], proc.output()


def flop(capsys, *argv):
    """Run `flop argv` in this process: (exit code, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_topic_list_info_and_echo(driver, capsys):
    code, out, _ = flop(capsys, 'topic', 'list', '-t')
    assert code == 0 and f'{NS}/tip_pose [geometry_msgs/msg/PoseStamped]' in out.splitlines()
    code, out, _ = flop(capsys, 'topic', 'info', 'tip_pose', '-n', NS)
    assert code == 0
    assert re.fullmatch(r'Type: geometry_msgs/msg/PoseStamped\nPublisher count: 1\nSubscription count: \d+\n', out)
    code, out, _ = flop(capsys, 'topic', 'echo', 'tip_pose', '--once', '-n', NS)
    assert code == 0 and out.endswith('---\n')
    assert yaml.safe_load(out.split('---')[0])['header']['frame_id'] == 'flop_base'


def test_topic_hz_prints_ros2cli_report(driver, capsys):
    code, out, _ = flop(capsys, 'topic', 'hz', 'tip_pose', '--count', '2', '--ros-args', '-r', f'__ns:={NS}')
    assert code == 0
    reports = re.findall(r'average rate: (\d+\.\d{3})\n\tmin: \d+\.\d{3}s max: \d+\.\d{3}s '
                         r'std dev: \d+\.\d{5}s window: (\d+)\n', out)
    assert len(reports) == 2, out
    assert 40.0 < float(reports[-1][0]) < 60.0 and int(reports[-1][1]) > int(reports[0][1])


def test_topic_pub_publishes_the_yaml_fields(driver, ros, capsys):
    commands = ros.collect(Float64MultiArray, f'{NS}/pressure_command')
    code, out, _ = flop(capsys, 'topic', 'pub', 'pressure_command', 'std_msgs/msg/Float64MultiArray',
                        '{data: [1000, 0.0, 0.0]}', '--once', '-w', '2', '-n', NS)  # the driver and the collector
    assert code == 0 and out.startswith('publisher: beginning loop\npublishing #1: std_msgs.msg.Float64MultiArray(')
    assert list(commands.wait_count(1)[0].data) == [1000.0, 0.0, 0.0]


def test_node_list_and_info(driver, capsys):
    code, out, _ = flop(capsys, 'node', 'list')
    assert code == 0 and DRIVER in out.splitlines() and '_flop_cli' not in out
    code, out, _ = flop(capsys, 'topic', 'list', '-c')
    assert code == 0 and int(out) >= 10  # the driver's nine topics, /parameter_events, /rosout
    code, out, _ = flop(capsys, 'node', 'info', 'stiff_flop_driver', '-n', NS)
    lines = out.splitlines()
    assert code == 0 and lines[0] == DRIVER and lines[1] == '  Subscribers:'
    assert f'    {NS}/pressure_command: std_msgs/msg/Float64MultiArray' in lines
    assert f'    {DRIVER}/reset: std_srvs/srv/Trigger' in lines[lines.index('  Service Servers:'):]
    assert lines[-2:] == ['  Action Clients:', '']


def test_param_verbs(driver, capsys):
    code, out, _ = flop(capsys, 'param', 'list', 'stiff_flop_driver', '-n', NS, '--param-type')
    assert code == 0 and '  rate_hz (type: double)' in out.splitlines()
    assert flop(capsys, 'param', 'get', DRIVER, 'rate_hz')[1] == 'Double value is: 50.0\n'
    assert flop(capsys, 'param', 'set', DRIVER, 'noise_std', '0') == (0, 'Set parameter successful\n', '')
    assert flop(capsys, 'param', 'get', DRIVER, 'noise_std', '--hide-type')[1] == '0.0\n'
    code, _, err = flop(capsys, 'param', 'set', DRIVER, 'rate_hz', '10')
    assert code == 1 and err.startswith('Setting parameter failed: ') and 'read-only' in err
    code, out, _ = flop(capsys, 'param', 'describe', DRIVER, 'rate_hz')
    assert out.startswith('Parameter name: rate_hz\n  Type: double\n  Description: ')
    assert '  Constraints:\n    Read only: true\n    Min value: 1.0\n    Max value: 2000.0\n' in out
    code, out, _ = flop(capsys, 'param', 'dump', DRIVER)
    dumped = yaml.safe_load(out)[DRIVER]['ros__parameters']
    assert dumped['rate_hz'] == 50.0 and dumped['base_frame'] == 'flop_base' and dumped['autostart'] is True


def test_service_list_and_call(driver, capsys):
    code, out, _ = flop(capsys, 'service', 'list', '-t')
    assert code == 0 and f'{DRIVER}/pause [std_srvs/srv/SetBool]' in out.splitlines()
    code, out, _ = flop(capsys, 'service', 'call', 'stiff_flop_driver/pause', 'std_srvs/srv/SetBool', '{data: true}',
                        '-n', NS)
    assert code == 0 and out == ('requester: making request: std_srvs.srv.SetBool_Request(data=True)\n\n'
                                 "response:\nstd_srvs.srv.SetBool_Response(success=True, message='paused')\n\n")
    code, out, _ = flop(capsys, 'service', 'call', f'{DRIVER}/pause', 'std_srvs/SetBool', '{data: false}')
    assert code == 0 and 'success=True' in out
    code, out, _ = flop(capsys, 'service', 'call', f'{DRIVER}/reset', 'std_srvs/srv/Trigger')
    assert code == 0 and 'std_srvs.srv.Trigger_Response(success=True' in out


def test_lifecycle_get_and_set(driver, capsys):
    assert flop(capsys, 'lifecycle', 'get', DRIVER)[1] == 'active [3]\n'
    assert flop(capsys, 'lifecycle', 'set', DRIVER, 'deactivate')[1] == 'Transitioning successful\n'
    assert flop(capsys, 'lifecycle', 'get', DRIVER)[1] == 'inactive [2]\n'
    code, _, err = flop(capsys, 'lifecycle', 'set', DRIVER, 'fly')
    assert code == 1 and err == ('flop lifecycle set: Unknown transition requested, available ones are: '
                                 'cleanup [2], activate [3], shutdown [6]\n')
    assert flop(capsys, 'lifecycle', 'set', DRIVER, '3')[1] == 'Transitioning successful\n'  # by id: activate
    assert flop(capsys, 'lifecycle', 'get', DRIVER)[1] == 'active [3]\n'


def test_errors_are_one_line(driver, capsys):
    code, _, err = flop(capsys, 'param', 'get', 'nobody', 'x', '--timeout', '0.5')
    assert code == 1 and err.startswith('flop param get: Node not found: /nobody (nodes: ') and err.count('\n') == 1
    code, _, err = flop(capsys, 'topic', 'info', 'no_such_topic', '--timeout', '0.5')
    assert (code, err) == (1, "flop topic info: Unknown topic '/no_such_topic'\n")
    code, _, err = flop(capsys, 'service', 'call', 'x', 'std_srvs/srv/Nope')
    assert code == 1 and err.count('\n') == 1 and 'unknown service type' in err


def test_bag_record_info_and_play(driver, launcher, ros, tmp_path, capsys):
    out_dir = tmp_path / 'rec'
    recorder = launcher.start('flop', extra_args=['bag', 'record', '-o', str(out_dir), 'tip_pose', '-n', NS])
    probe = ros.collect(PoseStamped, f'{NS}/tip_pose')
    graph = ros.node('graph_probe')
    wait_for(lambda: graph.count_subscribers(f'{NS}/tip_pose') >= 2, timeout=20.0, what='the recorder subscribed')
    probe.clear()
    wait_for(lambda: len(probe) >= 100, timeout=20.0, what='2 s of tip poses while recording')
    assert recorder.stop() == 0, recorder.output()
    code, out, _ = flop(capsys, 'bag', 'info', str(out_dir))
    count = int(re.search(rf'Topic: {NS}/tip_pose\s+\| Type: geometry_msgs/msg/PoseStamped \| Count: (\d+)', out)[1])
    assert code == 0 and count >= 50
    replayed = ros.collect(PoseStamped, '/replayed/tip_pose', depth=count + 10)
    player = launcher.start('flop', extra_args=['bag', 'play', str(out_dir), '--rate', '4.0', '--ros-args', '-r',
                                                f'{NS}/tip_pose:=/replayed/tip_pose'])
    assert player.popen.wait(timeout=30.0) == 0, player.output()
    assert len(replayed.wait_count(count)) == count


@pytest.mark.parametrize('argv', [['topic', v] for v in ('list', 'info', 'echo', 'hz', 'pub')] +
                         [['node', 'list'], ['node', 'info']] +
                         [['param', v] for v in ('list', 'get', 'set', 'describe', 'dump')] +
                         [['service', 'list'], ['service', 'call'], ['lifecycle', 'get'], ['lifecycle', 'set']] +
                         [['bag', v] for v in ('info', 'play', 'record')])
def test_every_command_has_help(argv, capsys):
    with pytest.raises(SystemExit) as exited:
        parser().parse_args([*argv, '--help'])
    assert exited.value.code == 0 and capsys.readouterr().out.startswith(f'usage: flop {" ".join(argv)}')


def test_the_commands_work_on_the_environments_domain_only(driver):
    domain = claim_domain()  # a free domain: nobody there (held by this process, so the next claim differs)
    if str(domain) == os.environ['ROS_DOMAIN_ID']:  # FLOP_TEST_ROS_DOMAIN_ID forced the session's, unlocked
        domain = claim_domain()
    other = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    here = subprocess.run([str(BIN / 'flop'), 'node', 'list'], capture_output=True, text=True, timeout=60)
    assert here.returncode == 0 and DRIVER in here.stdout.splitlines()
    there = subprocess.run([str(BIN / 'flop'), 'node', 'list', '--timeout', '1'], capture_output=True, text=True,
                           timeout=60, env=other)
    assert (there.returncode, there.stdout) == (2, '')
    assert there.stderr.startswith('flop node list: no node in the graph')
