"""Static solve on hostile input (issue 11): a valid answer or an honest failure, no escape, no hang.

Every case here was once a confident wrong answer, an internal exception or a hang; the helper
`assert_valid_or_reported` states the rule each must now follow, checked from the result alone.
"""

import math

import numpy as np
import pytest

from flop_ros.model import ConfigError, Manipulator, ModuleParams
from flop_ros.model._kernels import _solve_linear
from flop_ros.model.constant_curvature import max_evaluations
from flop_ros.model.cosserat import MAX_EVALUATIONS, _Shooter
from flop_ros.model.statics import MAX_TOTAL_ITERATIONS
from test.model.statics_rules import assert_valid_or_reported

ALL_METHODS = ('ritz', 'ritz_galerkin', 'cosserat', 'constant_curvature')
SERIES_METHODS = ('ritz', 'ritz_galerkin')
TABLE_ONE = ModuleParams.stiff_flop()


# --- class 1: converged=True with a non-finite result --------------------------------------------
@pytest.mark.parametrize('method', ALL_METHODS)
def test_huge_pressure_without_softening_is_reported_not_a_nan_success(method):
    arm = Manipulator([TABLE_ONE], stretch_softening=False)
    eq = arm.solve_static([1e300, 0.0, 0.0], method=method)
    assert not eq.converged
    assert eq.message


@pytest.mark.parametrize('method', ALL_METHODS)
def test_a_failed_solve_reports_nan_orientation_instead_of_raising(method):
    eq = Manipulator([TABLE_ONE]).solve_static([1e300, 0.0, 0.0], method=method)
    assert not eq.converged
    assert np.all(np.isnan(eq.tip_orientation)) or np.all(np.isfinite(eq.tip_orientation))
    assert eq.backbone(5).shape == (5, 3)


# --- class 2: converged=True with impossible geometry ----------------------------------------------
#: (method, points per module): points matter only for the series methods
METHOD_POINTS = [('ritz', 3), ('ritz', 5), ('ritz_galerkin', 3), ('ritz_galerkin', 5), ('cosserat', 3),
                 ('constant_curvature', 3)]


@pytest.mark.parametrize('method, points', METHOD_POINTS)
@pytest.mark.parametrize('pressures', [[1e7, 0, 0, 0, 0, 0], [1e7, 0, 0, 1e7, 0, 0], [0, 1e7, 0, 0, 0, 1e7]])
def test_two_modules_at_ten_megapascal_give_a_reachable_answer_or_report(method, points, pressures):
    arm = Manipulator([TABLE_ONE, TABLE_ONE], stretch_softening=False)
    eq = arm.solve_static(pressures, method=method, points_per_module=points)
    assert_valid_or_reported(eq, arm, pressures)


@pytest.mark.parametrize('method', SERIES_METHODS)
@pytest.mark.parametrize('points', [3, 5])
def test_one_newton_metre_bending_torque_is_reported_beyond_the_grid(method, points):
    # 1 N m coils the 44 mm module through 15 rad (2.4 turns): 1.9 rad per RK4 step at 3 points, where
    # RK4 shrinks the frame by ~18 % a step. The series cannot resolve it and must say so
    arm = Manipulator([TABLE_ONE])
    eq = arm.solve_static([0.0, 0.0, 0.0], tip_torque=(1.0, 0.0, 0.0), method=method, points_per_module=points)
    assert not eq.converged
    assert 'not a rotation' in eq.message


def test_one_newton_metre_bending_torque_coils_the_cosserat_rod_into_a_circle():
    # the resolved answer: a pure moment gives constant curvature u = lambda^3 M / (E J), a circle
    arm = Manipulator([TABLE_ONE], gravity=(0.0, 0.0, 0.0))
    eq = arm.solve_static([0.0, 0.0, 0.0], tip_torque=(1.0, 0.0, 0.0), method='cosserat')
    assert eq.converged
    radius = TABLE_ONE.angular_stiffness[0] / 1.0
    assert np.allclose(np.linalg.norm(eq.points - [0.0, -radius, 0.0], axis=1), radius, atol=1e-9)


# --- class 3: internal errors escaping -----------------------------------------------------------
@pytest.mark.parametrize('method', ALL_METHODS)
def test_twenty_newton_lateral_force_on_three_modules_raises_nothing_internal(method):
    arm = Manipulator([TABLE_ONE] * 3, stretch_softening=False)
    eq = arm.solve_static([0.0] * 9, tip_force=(20.0, 0.0, 0.0), method=method)
    assert_valid_or_reported(eq, arm, [0.0] * 9, (20.0, 0.0, 0.0))


@pytest.mark.parametrize('method', ALL_METHODS)
@pytest.mark.parametrize('twist', [0.01, 1.0])
def test_twisting_tip_torque_leaves_the_backbone_straight_or_is_reported(method, twist):
    # a pure twist leaves the backbone straight along z. 1 N m turns the tip frame through 22 rad:
    # cosserat (whose sampling pass once handed strided rows to a compiled kernel here) and the arcs
    # resolve it; the series' RK4 grid cannot, and says so
    arm = Manipulator([TABLE_ONE], gravity=(0.0, 0.0, 0.0))
    eq = arm.solve_static([0.0, 0.0, 0.0], tip_torque=(0.0, 0.0, twist), method=method)
    if method in SERIES_METHODS and twist == 1.0:
        assert not eq.converged
        assert 'not a rotation' in eq.message
        return
    assert eq.converged, eq.message
    assert eq.tip_position == pytest.approx([0.0, 0.0, TABLE_ONE.length], abs=1e-9)
    twist_angle = twist / (TABLE_ONE.angular_stiffness[2]) * TABLE_ONE.length
    c, s = math.cos(twist_angle), math.sin(twist_angle)
    np.testing.assert_allclose(eq.tip_frame, [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], atol=1e-6)


def test_cosserat_shooting_from_an_overflowed_base_moment_reports_instead_of_raising():
    # found by test_properties_statics (a 10 N m torque on a stiff, heavy-capped module over a Table I
    # one): a Newton iterate of the base moment overflowed to inf and solve_ivp raised ValueError
    arm = Manipulator([TABLE_ONE])
    shooter = _Shooter(arm.lengths, arm.load_case([0.0, 0.0, 0.0]), MAX_EVALUATIONS)
    state, _ = shooter.integrate(np.array([np.inf, 0.0, 0.0]), 1.0)
    assert np.all(np.isnan(state))
    assert 'non-finite' in shooter.failure


# --- class 4: bounded time -------------------------------------------------------------------------
#: A one-metre, very soft arm under gravity across it: the longest work found for each method.
WORST_MODULE = ModuleParams.stiff_flop(length=1.0, youngs_modulus=1e3)


@pytest.mark.parametrize('method', ALL_METHODS)
def test_the_costliest_accepted_arm_finishes_within_its_iteration_budget(method):
    arm = Manipulator([WORST_MODULE, WORST_MODULE], gravity=(9.81, 0.0, 0.0))
    eq = arm.solve_static([1e5, 0.0, 0.0, 0.0, 1e5, 0.0], tip_force=(0.0, 1.0, 0.0), method=method)
    assert_valid_or_reported(eq, arm, [1e5, 0, 0, 0, 1e5, 0], (0.0, 1.0, 0.0))
    if method == 'cosserat':
        assert int(eq.extras['evaluations']) <= MAX_EVALUATIONS
    elif method == 'constant_curvature':
        assert eq.iterations <= max_evaluations(arm.n_modules)
    else:
        assert eq.iterations <= MAX_TOTAL_ITERATIONS


def test_constant_curvature_overshoot_of_its_evaluation_cap_stays_within_the_stated_bound():
    # found by test_properties_statics: MINPACK checks maxfev only after a trial step, so a hair-thin
    # soft module under a twist reported 148 evaluations against a cap of 140
    module = ModuleParams(length=0.1778279410038923, outer_radius=0.0001036632928437698, inner_radius=0.0,
                          chamber_radius=1.2957911605471224e-05, chamber_offset=9.070538123829857e-05,
                          youngs_modulus=1000.0, density=0.0, tip_mass=0.0)
    arm = Manipulator([module], gravity=(0.0, 0.0, 0.0))
    eq = arm.solve_static([1.0, 798.0, 132.0], tip_force=(0.03125, 0.0, 0.0), tip_torque=(0.0, 0.25, 3.62109375),
                          method='constant_curvature')
    assert_valid_or_reported(eq, arm, [1.0, 798.0, 132.0], (0.03125, 0.0, 0.0))
    assert eq.iterations <= max_evaluations(1)


def test_the_ten_metre_module_that_took_136_s_is_refused_at_construction():
    with pytest.raises(ConfigError, match='`length`'):
        ModuleParams.stiff_flop(length=10.0)


# --- class 7: validation gaps -----------------------------------------------------------------------
@pytest.mark.parametrize('points', [3.0, 4.5, True, '3', None, np.float64(3.0)])
def test_points_per_module_must_be_an_integer(points):
    with pytest.raises(ConfigError, match='`points_per_module`'):
        Manipulator([TABLE_ONE]).solve_static([0.0, 0.0, 0.0], points_per_module=points)


def test_points_per_module_accepts_a_numpy_integer():
    eq = Manipulator([TABLE_ONE]).solve_static([5e4, 0.0, 0.0], points_per_module=np.int64(4))
    assert eq.converged


@pytest.mark.parametrize('kwargs, name', [
    ({'pressures': ['1', '2', '3']}, 'pressures'),
    ({'pressures': [True, False, False]}, 'pressures'),
    ({'pressures': [1j, 0.0, 0.0]}, 'pressures'),
    ({'pressures': [0.0, 0.0, 0.0], 'tip_force': 'abc'}, 'tip_force'),
    ({'pressures': [0.0, 0.0, 0.0], 'tip_torque': [None, 0.0, 0.0]}, 'tip_torque'),
    ({'pressures': [0.0, 0.0, 0.0], 'q0': ['x'] * 6}, 'q0'),
])
def test_non_numeric_inputs_are_refused_naming_the_argument(kwargs, name):
    with pytest.raises(ConfigError, match=f'`{name}`'):
        Manipulator([TABLE_ONE]).solve_static(**kwargs)


@pytest.mark.parametrize('method', [None, 3, ['ritz']])
def test_a_method_that_is_not_a_name_is_refused(method):
    with pytest.raises(ConfigError, match='`method`'):
        Manipulator([TABLE_ONE]).solve_static([0.0, 0.0, 0.0], method=method)


# --- issue 8 item 1: every input form gives the same bits --------------------------------------------
def input_forms(pressures_2d):
    """The same pressures as a user or a node may pass them."""
    flat = [float(x) for x in np.ravel(pressures_2d)]
    return {
        'float64 flat': np.array(flat),
        'list': flat,
        'tuple': tuple(flat),
        'nested list': [list(map(float, row)) for row in pressures_2d],
        '(n, 3) array': np.array(pressures_2d, dtype=float),
        'int array': np.array(pressures_2d, dtype=np.int64),
        'strided view': np.array([flat, flat]).T[:, 0],
    }


@pytest.mark.parametrize('method', ALL_METHODS)
@pytest.mark.parametrize('n_modules', [1, 2])
def test_every_input_form_gives_bit_identical_results(method, n_modules):
    arm = Manipulator([TABLE_ONE] * n_modules)
    pressures = [[60000, 0, 20000], [0, 40000, 0]][:n_modules]
    results = {}
    for form, value in input_forms(pressures).items():
        for force in ([0.1, 0.0, 0.2], (0.1, 0.0, 0.2), np.array([0.1, 0.0, 0.2])):
            eq = arm.solve_static(value, tip_force=force, method=method)
            assert eq.converged, (form, eq.message)
            results[(form, type(force).__name__)] = np.concatenate([eq.q, eq.points.ravel(), eq.tip_frame.ravel()])
    first = next(iter(results.values()))
    for key, value in results.items():
        assert np.array_equal(value, first), key


# --- the compiled linear solve that replaced LAPACK inside the Newton loop -------------------------
def test_newton_linear_solve_matches_numpy_and_refuses_a_singular_matrix():
    rng = np.random.default_rng(3)
    jac, r = rng.normal(size=(12, 12)), rng.normal(size=12)
    step, lu = np.empty(12), np.empty((12, 12))
    assert _solve_linear(jac, r, lu, step)
    np.testing.assert_allclose(step, np.linalg.solve(jac, -r), rtol=1e-10)
    jac[:, 4] = 0.0  # exactly singular: a zero pivot
    assert not _solve_linear(jac, r, lu, step)
    jac[3, 3] = np.nan
    assert not _solve_linear(jac, r, lu, step)
