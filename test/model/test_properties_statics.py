"""Property-based tests of the static model (hypothesis): the rules of issue 11 on generated input.

Parameters anywhere in ModuleParams' accepted ranges, loads from gentle to absurd, every input form,
every method and points_per_module. The rules: no exception but ConfigError; converged implies a
finite, proper-rotation, reachable answer (`statics_rules`); not converged carries a message; the
work stays inside each method's iteration or evaluation cap; inside the physical range, a series
answer that converges lies close to a converged Cosserat answer. The example budget is the profile
of test/conftest.py, with smaller explicit budgets where one example can cost a Cosserat solve.
"""

import numpy as np
import pytest
from hypothesis import event, given, note, settings
from hypothesis import strategies as st

from flop_ros.model import ConfigError, Manipulator, ModuleParams
from flop_ros.model.constant_curvature import max_evaluations
from flop_ros.model.cosserat import MAX_EVALUATIONS, solve_cosserat
from flop_ros.model.statics import MAX_TOTAL_ITERATIONS
from test.model.statics_rules import assert_valid_or_reported, base_moment

#: Tip error of a converged series answer against the nearest Cosserat equilibrium, over the arm
#: length, by points per module, inside the physical range below. Typical errors are 10x smaller
#: (90 % of 200 random cases: 4.5e-4, 1.6e-4, 6e-5); the worst corner is a long soft arm under
#: 0.5 N of compression and lateral load (found: 6.1e-3 at 3 points, 1.1e-3 at 4).
CLOSE_TO_COSSERAT = {3: 1e-2, 4: 5e-3, 5: 2e-3}
SERIES = st.sampled_from(['ritz', 'ritz_galerkin'])
POINTS = st.sampled_from([3, 4, 5])
#: Budgets of tests whose examples may each cost a Cosserat solve: fractions of the profile's.
FEWER = settings(max_examples=max(1, settings.default.max_examples * 3 // 5))
FEWEST = settings(max_examples=max(1, settings.default.max_examples // 3))


def log_uniform(low, high):
    return st.floats(np.log10(low), np.log10(high)).map(lambda x: float(10.0**x))


@st.composite
def any_module(draw):
    """A module anywhere in the accepted ranges whose cross-section is valid."""
    outer = draw(log_uniform(1e-4, 0.2))
    inner = outer * draw(st.floats(0.0, 0.6))
    chamber = (outer - inner) * draw(st.floats(0.0, 0.3))
    offset = inner + chamber + (outer - inner - 2.0 * chamber) * draw(st.floats(0.0, 1.0))
    values = {
        'length': draw(log_uniform(1e-3, 1.0)), 'outer_radius': outer, 'inner_radius': inner,
        'chamber_radius': chamber, 'chamber_offset': min(offset, outer - chamber),
        'youngs_modulus': draw(log_uniform(1e3, 1e9)), 'density': draw(st.floats(0.0, 2e4)),
        'tip_mass': draw(st.sampled_from([0.0, 1e-3, 0.011, 0.1, 1.0, 10.0])),
    }
    try:
        return ModuleParams(**values)
    except ConfigError:  # the chambers leave no load-bearing section: a refused, not a solved, input
        return ModuleParams.stiff_flop()


def vector(bound):
    return st.lists(st.floats(-bound, bound), min_size=3, max_size=3)


def as_form(values, form, n_modules):
    """The same numbers as a user or node may pass them."""
    flat = [float(x) for x in values]
    if form == 'list':
        return flat
    if form == 'tuple':
        return tuple(flat)
    if form == 'rows':
        return np.array(flat).reshape(n_modules, 3)
    if form == 'int':
        return np.rint(flat).astype(np.int64)
    return np.array(flat)


FORMS = st.sampled_from(['list', 'tuple', 'rows', 'int', 'float64'])


@st.composite
def any_problem(draw, n_max=3):
    """An arm anywhere in the accepted ranges and loads from nothing to absurd (all finite)."""
    n = draw(st.integers(1, n_max))
    modules = [draw(any_module()) for _ in range(n)]
    scale = draw(st.sampled_from([1e3, 1e5, 1e7, 1e12]))
    pressures = [float(np.rint(x)) for x in draw(st.lists(st.floats(-scale, scale), min_size=3 * n, max_size=3 * n))]
    return {
        'arm': Manipulator(modules, gravity=draw(vector(20.0)), stretch_softening=draw(st.booleans())),
        'pressures': pressures,
        'force': draw(vector(draw(st.sampled_from([0.1, 10.0, 1e4])))),
        'torque': draw(vector(draw(st.sampled_from([1e-3, 0.1, 10.0])))),
        'form': draw(FORMS),
    }


def solve(problem, method, points=3):
    arm = problem['arm']
    note(f'modules={arm.modules!r}, gravity={arm.gravity.tolist()}, stretch_softening={arm.stretch_softening}')
    return arm.solve_static(as_form(problem['pressures'], problem['form'], arm.n_modules), problem['force'],
                            problem['torque'], method=method, points_per_module=points)


def assert_within_work_cap(eq, method, n_modules):
    if method == 'cosserat':
        assert int(eq.extras['evaluations']) <= MAX_EVALUATIONS
    elif method == 'constant_curvature':
        assert eq.iterations <= max_evaluations(n_modules)
    else:
        assert eq.iterations <= MAX_TOTAL_ITERATIONS


@given(problem=any_problem(), method=SERIES, points=POINTS)
def test_series_solve_is_valid_or_reported_within_its_iteration_cap(problem, method, points):
    eq = solve(problem, method, points)
    assert_valid_or_reported(eq, problem['arm'], problem['pressures'], problem['force'])
    assert_within_work_cap(eq, method, problem['arm'].n_modules)


@pytest.mark.parametrize('method', ['constant_curvature', 'cosserat'])
@FEWEST
@given(problem=any_problem(n_max=2))
def test_reference_solve_is_valid_or_reported_within_its_evaluation_cap(method, problem):
    eq = solve(problem, method)
    assert_valid_or_reported(eq, problem['arm'], problem['pressures'], problem['force'])
    assert_within_work_cap(eq, method, problem['arm'].n_modules)


@given(problem=any_problem(n_max=2), method=SERIES, points=POINTS, form=FORMS)
def test_every_input_form_gives_the_bits_of_float64(problem, method, points, form):
    arm = problem['arm']
    # int arrays carry integers: round the values once so that every form holds the same numbers
    values = [float(x) for x in problem['pressures']]
    reference = arm.solve_static(np.array(values), np.array(problem['force']), method=method,
                                 points_per_module=points)
    eq = arm.solve_static(as_form(values, form, arm.n_modules), list(problem['force']), method=method,
                          points_per_module=points)
    assert eq.converged == reference.converged
    assert eq.message == reference.message
    assert np.array_equal(eq.q, reference.q, equal_nan=True)
    assert np.array_equal(eq.points, reference.points, equal_nan=True)


@st.composite
def physical_problem(draw):
    """A STIFF-FLOP-like hanging arm (or one without gravity) under working loads."""
    n = draw(st.integers(1, 2))
    modules = [ModuleParams.stiff_flop(length=draw(st.floats(0.02, 0.1)), youngs_modulus=draw(st.floats(1e5, 1e6)))
               for _ in range(n)]
    gravity = draw(st.sampled_from([(0.0, 0.0, 9.81), (0.0, 0.0, 0.0)]))
    pressures = draw(st.lists(st.sampled_from([0.0, 25e3, 60e3, 100e3, 150e3]), min_size=3 * n, max_size=3 * n))
    return {
        'arm': Manipulator(modules, gravity=gravity, stretch_softening=draw(st.booleans())),
        'pressures': pressures, 'force': draw(vector(0.5)), 'torque': draw(vector(0.01)), 'form': 'list',
    }


@FEWER
@given(problem=physical_problem(), method=SERIES, points=POINTS)
def test_converged_series_answers_lie_close_to_a_cosserat_equilibrium_in_the_physical_range(problem, method,
                                                                                           points):
    # a soft arm under a lateral load can have several equilibria: compare with the Cosserat one
    # nearest the series answer (shooting started from the base moment of the series backbone)
    arm = problem['arm']
    eq = solve(problem, method, points)
    assert_valid_or_reported(eq, arm, problem['pressures'], problem['force'])
    event(f'series converged: {eq.converged}')
    if not eq.converged:
        return
    case = arm.load_case(problem['pressures'], problem['force'], problem['torque'])
    reference = solve_cosserat(arm.lengths, case, arm.series_grid(points).node_arc,
                               base_moment=base_moment(eq, arm, problem['force'], problem['torque']))
    event(f'cosserat from the series answer converged: {reference.converged}')
    if reference.converged:
        error = np.linalg.norm(eq.tip_position - reference.tip_position) / float(np.sum(arm.lengths))
        assert error <= CLOSE_TO_COSSERAT[points]
