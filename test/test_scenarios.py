import math
import pathlib

import numpy as np
import pytest
import yaml

from flop_ros.scenarios import ScenarioError, load_scenario, parse_scenario

SCENARIOS = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'scenarios'


def scenario(profiles, **top):
    return parse_scenario({'duration': 10.0, **top, 'profiles': profiles}, 'test.yaml')


def test_step_ramp_and_silence_before_the_first_segment():
    s = scenario({'tip_setpoint': [
        {'type': 'step', 'start': 1.0, 'value': [0.0, 0.0, 0.04]},
        {'type': 'ramp', 'start': 2.0, 'duration': 2.0, 'to': [0.004, 0.0, 0.04]}]})
    assert s.sample(0.5) == {}
    np.testing.assert_allclose(s.sample(1.5)['tip_setpoint'], [0.0, 0.0, 0.04])
    np.testing.assert_allclose(s.sample(3.0)['tip_setpoint'], [0.002, 0.0, 0.04])  # ramp from the previous value
    np.testing.assert_allclose(s.sample(9.0)['tip_setpoint'], [0.004, 0.0, 0.04])  # holds its end


def test_circle_runs_counter_clockwise_in_its_plane_and_holds_after_its_duration():
    s = scenario({'tip_setpoint': [{'type': 'circle', 'start': 0.0, 'center': [0.0, 0.0, 0.04], 'radius': 0.003,
                                    'period': 4.0, 'duration': 5.0}]})
    np.testing.assert_allclose(s.sample(0.0)['tip_setpoint'], [0.003, 0.0, 0.04], atol=1e-12)
    np.testing.assert_allclose(s.sample(1.0)['tip_setpoint'], [0.0, 0.003, 0.04], atol=1e-12)
    np.testing.assert_allclose(s.sample(8.0)['tip_setpoint'], s.sample(5.0)['tip_setpoint'])
    cw = scenario({'tip_setpoint': [{'type': 'circle', 'start': 0.0, 'center': [0.0, 0.0, 0.04], 'radius': 0.003,
                                     'period': 4.0, 'plane': 'zx', 'clockwise': True}]})
    np.testing.assert_allclose(cw.sample(1.0)['tip_setpoint'], [-0.003, 0.0, 0.04], atol=1e-12)


def test_sine_with_a_phase_per_entry_continues_from_the_previous_value():
    s = scenario({'pressure_command': [
        {'type': 'step', 'start': 0.0, 'value': [5e4, 5e4, 5e4]},
        {'type': 'sine', 'start': 1.0, 'amplitude': [4e4, 4e4, 4e4], 'frequency': 0.5,
         'phase': [0.0, 2 * math.pi / 3, -2 * math.pi / 3]}]})
    at = s.sample(1.5)['pressure_command']
    expected = 5e4 + 4e4 * np.sin(math.pi * 0.5 + np.array([0.0, 2 * math.pi / 3, -2 * math.pi / 3]))
    np.testing.assert_allclose(at, expected)


def test_sample_clamps_to_the_scenario_span_and_finished_marks_the_end():
    s = scenario({'external_wrench': [{'type': 'ramp', 'start': 0.0, 'duration': 20.0, 'from': [0.0] * 6,
                                       'to': [2.0, 0, 0, 0, 0, 0]}]})
    np.testing.assert_allclose(s.sample(99.0)['external_wrench'][0], 1.0)  # t clamped to duration 10
    assert not s.finished(9.99) and s.finished(10.0)


@pytest.mark.parametrize(('data', 'key'), [
    ({'profiles': {'tip_setpoint': [{'type': 'step', 'start': 0, 'value': [0, 0, 0]}]}}, '`duration`'),
    ({'duration': -1.0, 'profiles': {}}, '`duration`'),
    ({'duration': 1.0, 'profile': {}}, 'unknown key'),
    ({'duration': 1.0, 'profiles': {'tip_setpont': []}}, '`profiles`'),
    ({'duration': 1.0, 'profiles': {'tip_setpoint': [{'type': 'jump', 'start': 0}]}},
     '`profiles.tip_setpoint[0].type`'),
    ({'duration': 1.0, 'profiles': {'tip_setpoint': [{'type': 'step', 'start': 0, 'value': [0, 0]}]}},
     '`profiles.tip_setpoint[0].value`'),
    ({'duration': 1.0, 'profiles': {'tip_setpoint': [{'type': 'ramp', 'start': 0, 'duration': 1, 'to': [0, 0, 0]}]}},
     '`profiles.tip_setpoint[0].from`'),
    ({'duration': 1.0, 'profiles': {'tip_setpoint': [{'type': 'step', 'start': 0.5, 'value': [0, 0, 0]},
                                                     {'type': 'step', 'start': 0.5, 'value': [0, 0, 1]}]}},
     '`profiles.tip_setpoint[1].start`'),
    ({'duration': 1.0, 'profiles': {'external_wrench': [{'type': 'circle', 'start': 0, 'radius': 1, 'period': 1,
                                                         'center': [0] * 6}]}}, '`profiles.external_wrench[0].type`'),
    ({'duration': 1.0, 'n_modules': 2, 'profiles': {'pressure_command': [{'type': 'step', 'start': 0,
                                                                          'value': [0, 0, 0]}]}},
     '`profiles.pressure_command[0].value` must be a list of 6'),
    ({'duration': 4.0, 'profiles': {'pressure_command': [{'type': 'sine', 'start': 0, 'offset': [1e4] * 3,
                                                          'amplitude': [2e4, 0, 0], 'frequency': 1.0}]}},
     'goes negative'),
])
def test_malformed_scenarios_are_refused_naming_file_and_key(data, key):
    with pytest.raises(ScenarioError, match='test.yaml') as err:
        parse_scenario(data, 'test.yaml')
    assert key in str(err.value)


def test_unreadable_and_non_yaml_files_name_the_file(tmp_path):
    with pytest.raises(ScenarioError, match='missing.yaml: cannot read'):
        load_scenario(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('duration: [1.0\n')
    with pytest.raises(ScenarioError, match='bad.yaml: not valid YAML'):
        load_scenario(bad)


@pytest.mark.parametrize('path', sorted(SCENARIOS.glob('*.yaml')), ids=lambda p: p.stem)
def test_shipped_scenarios_load_and_drive_something_at_their_end(path):
    s = load_scenario(path)
    assert s.name == path.stem
    assert s.sample(s.duration)
    assert yaml.safe_load(path.read_text())['description']
