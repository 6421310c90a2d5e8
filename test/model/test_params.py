"""ModuleParams: Table I presets, Eq. 6 section properties, validation (DESIGN.md sections 2-3)."""

import dataclasses
import math

import numpy as np
import pytest

from flop_ros.model import ConfigError, ModuleParams

#: Relative tolerance on section properties (pure floating-point arithmetic).
SECTION_RTOL = 1e-12

#: Table I of the paper (planar tests), converted to SI by hand.
TABLE_ONE = {
    'length': 44e-3,
    'outer_radius': 12.5e-3,
    'inner_radius': 4.5e-3,
    'chamber_radius': 2.5e-3,
    'chamber_offset': 8.5e-3,
    'youngs_modulus': 205e3,
    'density': 1300.0,
    'tip_mass': 11e-3,
    'damping_linear': 1e-3,
    'damping_angular': 4e-5,
}

#: The bracketed Table I values of the 3D tests; every other field is the planar value.
TABLE_ONE_3D_CHANGES = {'outer_radius': 12e-3, 'chamber_offset': 9e-3, 'tip_mass': 2e-3}


def eq6_section(r_c2, r_c1, r_p1, r_o, e):
    """Eq. 6 exactly as DESIGN.md section 2 prints it."""
    a_c = math.pi * (r_c2**2 - r_c1**2 - 6.0 * r_p1**2)
    j_o = math.pi / 4.0 * (r_c2**4 - r_c1**4 - 6.0 * r_p1**4)
    a_p = math.pi * r_p1**2
    return {
        'area': a_c,
        'chamber_area': a_p,
        'bending_inertia': j_o - 3.0 * a_p * r_o**2,
        'polar_inertia': 2.0 * j_o - 6.0 * a_p * r_o**2,
        'shear_modulus': e / 3.0,
    }


def expected_section(values):
    return eq6_section(values['outer_radius'], values['inner_radius'], values['chamber_radius'],
                       values['chamber_offset'], values['youngs_modulus'])


@pytest.mark.parametrize('field', sorted(TABLE_ONE))
def test_stiff_flop_preset_is_table_one_in_si(field):
    assert getattr(ModuleParams.stiff_flop(), field) == pytest.approx(TABLE_ONE[field], rel=1e-15)


def test_stiff_flop_3d_preset_differs_only_in_the_bracketed_values():
    planar = dataclasses.asdict(ModuleParams.stiff_flop())
    spatial = dataclasses.asdict(ModuleParams.stiff_flop_3d())
    changed = {k: spatial[k] for k in planar if spatial[k] != planar[k]}
    assert changed == pytest.approx(TABLE_ONE_3D_CHANGES, rel=1e-15)
    assert set(changed) == set(TABLE_ONE_3D_CHANGES)


@pytest.mark.parametrize('preset, values', [
    (ModuleParams.stiff_flop, TABLE_ONE),
    (ModuleParams.stiff_flop_3d, {**TABLE_ONE, **TABLE_ONE_3D_CHANGES}),
])
@pytest.mark.parametrize('prop', ['area', 'chamber_area', 'bending_inertia', 'polar_inertia', 'shear_modulus'])
def test_section_properties_follow_eq6_as_printed(preset, values, prop):
    assert getattr(preset(), prop) == pytest.approx(expected_section(values)[prop], rel=SECTION_RTOL)


def test_table_one_section_has_the_expected_magnitudes():
    # Eq. 6 for Table I evaluated in mm by hand: a_c = 98.5 pi mm^2, J_bend = 14412.7 mm^4, J_polar
    # = 2 J_bend; guards against a unit slip (mm vs m) made the same way in the code and in the test
    module = ModuleParams.stiff_flop()
    assert module.area == pytest.approx(98.5 * math.pi * 1e-6, rel=1e-12)
    assert module.bending_inertia == pytest.approx(14412.74e-12, rel=1e-6)
    assert module.polar_inertia == pytest.approx(28825.49e-12, rel=1e-6)


@pytest.mark.parametrize('preset', [ModuleParams.stiff_flop, ModuleParams.stiff_flop_3d])
def test_stiffness_diagonals_are_ga_ga_ea_and_ej_ej_gjp(preset):
    module = preset()
    e, g = module.youngs_modulus, module.youngs_modulus / 3.0
    section = expected_section(dataclasses.asdict(module))
    a_c, j_b, j_p = section['area'], section['bending_inertia'], section['polar_inertia']
    np.testing.assert_allclose(module.linear_stiffness, [g * a_c, g * a_c, e * a_c], rtol=SECTION_RTOL)
    np.testing.assert_allclose(module.angular_stiffness, [e * j_b, e * j_b, g * j_p], rtol=SECTION_RTOL)


def test_pressure_area_defaults_to_the_chamber_area_and_can_be_overridden():
    assert ModuleParams.stiff_flop().pressure_area == pytest.approx(math.pi * 2.5e-3**2, rel=SECTION_RTOL)
    assert ModuleParams.stiff_flop(pressure_area=3e-5).pressure_area == 3e-5


def test_line_density_is_density_times_load_bearing_area():
    module = ModuleParams.stiff_flop()
    assert module.line_density == pytest.approx(1300.0 * expected_section(TABLE_ONE)['area'], rel=SECTION_RTOL)


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


@pytest.mark.parametrize('overrides, field', [
    ({'length': -0.01}, 'length'),
    ({'length': 0.0}, 'length'),
    ({'length': 'long'}, 'length'),
    ({'length': None}, 'length'),
    ({'youngs_modulus': float('nan')}, 'youngs_modulus'),
    ({'youngs_modulus': -205e3}, 'youngs_modulus'),
    ({'density': float('inf')}, 'density'),
    ({'tip_mass': -1e-3}, 'tip_mass'),
    ({'outer_radius': 0.0}, 'outer_radius'),
    ({'inner_radius': 12.5e-3}, 'inner_radius'),  # == outer radius
    ({'inner_radius': 20e-3}, 'inner_radius'),  # > outer radius
    ({'chamber_offset': 11e-3}, 'chamber_offset'),  # chambers poke through the outer wall
    ({'chamber_offset': 6e-3}, 'chamber_offset'),  # chambers cut into the central channel
    ({'chamber_radius': 5e-3}, 'chamber_offset'),  # chambers wider than the wall
    ({'pressure_area': -1e-5}, 'pressure_area'),
    ({'damping_linear': -1.0}, 'damping_linear'),
    ({'damping_angular': float('nan')}, 'damping_angular'),
])
def test_invalid_values_raise_value_error_naming_the_field(overrides, field):
    with pytest.raises(ValueError, match=f'`{field}`'):
        ModuleParams.stiff_flop(**overrides)


@pytest.mark.parametrize('overrides, field', [
    ({'length': 1e-130}, 'length'),  # once accepted, then a singular matrix in the solve
    ({'length': 10.0}, 'length'),  # once accepted, then a 136 s Cosserat solve
    ({'youngs_modulus': 1e12}, 'youngs_modulus'),
    ({'youngs_modulus': 1.0}, 'youngs_modulus'),
    ({'outer_radius': 1e-6, 'inner_radius': 0.0, 'chamber_radius': 0.0, 'chamber_offset': 0.0}, 'outer_radius'),
    ({'tip_mass': 50.0}, 'tip_mass'),
    ({'density': 1e5}, 'density'),
    ({'pressure_area': 0.5}, 'pressure_area'),
    ({'length': True}, 'length'),
])
def test_values_the_model_cannot_compute_with_are_refused_with_their_range(overrides, field):
    with pytest.raises(ConfigError, match=rf'`{field}` must (be in \[|be a real number)'):
        ModuleParams.stiff_flop(**overrides)


@pytest.mark.parametrize('field, edge', [('length', 1e-3), ('length', 1.0), ('youngs_modulus', 1e3),
                                         ('youngs_modulus', 1e9), ('tip_mass', 0.0), ('density', 0.0)])
def test_range_edges_are_accepted(field, edge):
    assert getattr(ModuleParams.stiff_flop(**{field: edge}), field) == edge


@pytest.mark.parametrize('values', [None, 3.0, 'length=0.044', [('length', 0.044)]])
def test_from_mapping_refuses_what_is_not_a_mapping(values):
    with pytest.raises(ConfigError, match='`values` must be a mapping'):
        ModuleParams.from_mapping(values)


def test_from_mapping_names_the_missing_fields():
    values = dataclasses.asdict(ModuleParams.stiff_flop())
    del values['density'], values['tip_mass']
    with pytest.raises(ConfigError, match="density.*tip_mass"):
        ModuleParams.from_mapping(values)


def test_from_mapping_ignores_keys_that_are_not_fields():
    values = {**dataclasses.asdict(ModuleParams.stiff_flop()), 'use_sim_time': True, 7: 'x'}
    assert ModuleParams.from_mapping(values) == ModuleParams.stiff_flop()
