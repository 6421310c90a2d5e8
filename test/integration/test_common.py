import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from flop_ros.model import ConfigError, ModuleParams
from flop_ros.nodes.common import (
    ModelConfig,
    Param,
    ParameterGuard,
    declare_model_parameters,
    declare_parameters,
    find_config,
)

RATE = Param('rate_hz', 250.0, 'publish rate', 'Hz', 1.0, 2000.0)
MODE = Param('mode', 'off', 'mode', choices=('off', 'position'))
GAINS = Param('gains', [1.0, 2.0, 3.0], 'gains', low=0.0, length=3)


def test_model_config_defaults_are_table_one_in_the_suite_form():
    config = ModelConfig.from_mapping({})
    assert config.module == ModuleParams.stiff_flop()
    assert (config.n_modules, config.n_inputs, config.gravity) == (1, 3, (0.0, 0.0, 9.81))
    assert config.shear and config.points_per_module == 3
    assert config.manipulator() is config.manipulator()


@pytest.mark.parametrize(('values', 'match'), [
    ({'points_per_module': 6}, 'points_per_module'),
    ({'stepper': 'euler'}, 'stepper'),
    ({'youngs_modulus': -1.0}, 'youngs_modulus'),
    ({'gravity': [0.0, 9.81]}, 'gravity'),
])
def test_model_config_refuses_bad_values_by_name(values, match):
    with pytest.raises(ConfigError, match=match):
        ModelConfig.from_mapping(values)


def test_param_problems_name_the_parameter_and_the_rule():
    assert RATE.problem(250.0) is None
    assert 'rate_hz' in RATE.problem(0.5) and '[1, 2000] Hz' in RATE.problem(0.5)
    assert 'one of' in MODE.problem('fast')
    assert '3 entries' in GAINS.problem([1.0])
    assert 'finite' in GAINS.problem([1.0, float('nan'), 1.0])


def test_shipped_config_files_are_found():
    assert find_config('stiff_flop.yaml').name == 'stiff_flop.yaml'
    with pytest.raises(FileNotFoundError, match='no_such.yaml'):
        find_config('no_such.yaml')


def test_parameters_are_declared_with_descriptors_and_bad_sets_refused(ros):
    node = ros.add(Node('guarded', context=ros.context,
                        parameter_overrides=[Parameter('youngs_modulus', value=190e3)]))
    config = declare_model_parameters(node)
    assert config.module.youngs_modulus == 190e3
    applied = []
    declare_parameters(node, [RATE, MODE, GAINS])
    ParameterGuard(node, [RATE, MODE, GAINS], check=lambda v: 'mode off needs rate 250' if (
        v['mode'] == 'off' and v['rate_hz'] != 250.0) else None, apply=applied.append)
    descriptor = node.describe_parameter('youngs_modulus')
    assert descriptor.read_only and '[Pa]' in descriptor.description
    assert not node.set_parameters([Parameter('youngs_modulus', value=1e5)])[0].successful
    assert not node.set_parameters([Parameter('mode', value='fast')])[0].successful
    refused = node.set_parameters([Parameter('rate_hz', value=300.0)])[0]
    assert not refused.successful and 'needs rate 250' in refused.reason
    assert node.set_parameters([Parameter('mode', value='position')])[0].successful
    assert node.set_parameters([Parameter('rate_hz', value=300)])[0].successful  # an int for a double is coerced
    assert node.get_parameter('rate_hz').value == 300.0
    assert applied == [{'mode': 'position'}, {'rate_hz': 300.0}]


def test_an_int_for_a_double_at_start_is_a_clear_error(ros):
    node = ros.add(Node('typed', context=ros.context, parameter_overrides=[Parameter('rate_hz', value=250)]))
    with pytest.raises(ConfigError, match='decimal point'):
        declare_parameters(node, [RATE])
