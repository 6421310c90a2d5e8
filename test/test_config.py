import pathlib

import yaml

from flop_ros.model import ModuleParams

CONFIG = pathlib.Path(__file__).resolve().parents[1] / 'config'


def test_shared_physical_parameters_are_table_one():
    params = yaml.safe_load((CONFIG / 'stiff_flop.yaml').read_text())['/**']['ros__parameters']
    assert ModuleParams.from_mapping(params) == ModuleParams.stiff_flop()


def test_double_parameters_are_written_as_floats():
    # an int for a double parameter crashes a node at start (DESIGN.md section 7)
    params = yaml.safe_load((CONFIG / 'stiff_flop.yaml').read_text())['/**']['ros__parameters']
    for name in ('length', 'youngs_modulus', 'density', 'tip_mass', 'damping_linear', 'damping_angular'):
        assert isinstance(params[name], float), name
