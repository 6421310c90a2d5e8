import pathlib

import pytest
import yaml

from flop_ros.bringup import BringupError, load_bringup, parse_bringup, write_parameters

BRINGUP = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'bringup'


def parse(data, **kwargs):
    return parse_bringup(data, str(BRINGUP / 'test.yaml'), **kwargs)


def test_nodes_get_shared_files_then_their_own_parameters_name_namespace_and_remaps(tmp_path):
    bringup = parse({'namespace': 'arm1', 'parameters': {'use_sim_time': True, 'n_modules': 2}, 'nodes': [
        {'executable': 'stiff_flop_driver', 'parameters': {'use_sim_time': False, 'rate_hz': 500.0}},
        {'executable': 'flop_controller', 'name': 'ctrl', 'namespace': '/arm2', 'remaps': {'tip_pose': '/mocap'}},
        {'executable': 'flop_scenario'}]})
    driver, ctrl, scenario = bringup.nodes
    assert driver.parameters == {'use_sim_time': False, 'n_modules': 2, 'rate_hz': 500.0}
    assert driver.params_files[0].name == 'stiff_flop.yaml' and driver.namespace == '/arm1'
    args = ctrl.ros_args(tmp_path / 'ctrl.yaml')
    assert args[:5] == ['--ros-args', '--params-file', str(ctrl.params_files[0]), '--params-file',
                        str(tmp_path / 'ctrl.yaml')]
    assert ' '.join(args).endswith('-r __node:=ctrl -r __ns:=/arm2 -r tip_pose:=/mocap')
    assert (ctrl.label, driver.on_exit, scenario.on_exit) == ('ctrl', 'fail', 'stop')
    # the generated file has a wildcard section (any name) and the node's own (beats other files' sections)
    written = yaml.safe_load(write_parameters(ctrl, tmp_path).read_text())
    assert written == {'/**': {'ros__parameters': ctrl.parameters}, '/arm2/ctrl': {'ros__parameters': ctrl.parameters}}


def test_command_line_namespace_and_record_override_the_file():
    bringup = parse({'namespace': '/a', 'nodes': [{'executable': 'flop_static_solver'}]}, namespace='/b',
                    record='bags/run1')
    recorder, solver = bringup.nodes
    assert solver.namespace == '/b' and recorder.namespace == '/b'
    assert recorder.executable == 'flop_recorder'
    assert recorder.parameters == {'use_sim_time': False, 'output': 'bags/run1'}  # log times on the wall clock
    topics = parse({'record': {'topics': ['tip_pose']}, 'nodes': [{'executable': 'flop_observer'}]}).nodes[0]
    assert topics.parameters['topics'] == ['tip_pose'] and topics.parameters['output'].startswith('bags/test_')


@pytest.mark.parametrize(('data', 'key'), [
    ({'nodes': []}, '`nodes`'),
    ({'nodes': [{'name': 'x'}]}, '`nodes[0].executable`'),
    ({'nodes': [{'executable': 'a', 'parms': {}}]}, 'unknown key'),
    ({'nodes': [{'executable': 'a'}, {'executable': 'a'}]}, '`nodes[1].name`'),
    ({'nodes': [{'executable': 'a', 'on_exit': 'ignore'}]}, '`nodes[0].on_exit`'),
    ({'nodes': [{'executable': 'a', 'namespace': '/1bad'}]}, '`nodes[0].namespace`'),
    ({'params_files': ['no_such_params.yaml'], 'nodes': [{'executable': 'a'}]}, '`params_files[0]`'),
    ({'record': 'yes', 'nodes': [{'executable': 'a'}]}, '`record`'),
])
def test_malformed_bringup_files_are_refused_naming_file_and_key(data, key):
    with pytest.raises(BringupError, match='test.yaml') as err:
        parse(data)
    assert key in str(err.value)


@pytest.mark.parametrize('path', sorted(BRINGUP.glob('*.yaml')), ids=lambda p: p.stem)
def test_shipped_bringup_files_load_by_name(path):
    bringup = load_bringup(path.stem)
    assert bringup.name == path.stem and bringup.description
    assert any(n.executable == 'flop_scenario' for n in bringup.nodes)


def test_an_unknown_bringup_name_says_where_it_looked():
    with pytest.raises(BringupError, match='config/bringup/nothing.yaml'):
        load_bringup('nothing')
