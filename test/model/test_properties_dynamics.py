"""Property-based tests of the dynamics API (hypothesis): whatever a caller passes, the answer is valid or the
failure is reported; no internal exception escapes, nothing hangs, the state is never poisoned.

Budgets are explicit and small (CI); HYPOTHESIS_PROFILE=thorough in test/conftest.py runs more where
the settings allow. Cases the generators found are kept below as plain regression tests.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flop_ros.model import ConfigError, DynamicsError, Manipulator, ModuleParams, RitzDynamics

KPA = 1e3
ROBOTS = {n: Manipulator([ModuleParams.stiff_flop()] * n) for n in (1, 2)}
BUDGET = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])

finite = st.floats(allow_nan=False, allow_infinity=False)
anything = st.one_of(finite, st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.just(1e300))
pressure_value = st.one_of(st.floats(-100 * KPA, 400 * KPA), anything)
dt_value = st.one_of(st.floats(1e-5, 5e-3), st.sampled_from([0.0, -1e-3, math.nan, math.inf, 10.0, 'x', None, True]))


def _pressure_forms(n_modules):
    """Any form: flat or (n, 3), list, tuple, array, int array, or a wrong shape."""
    def build(values, form):
        arr = np.array(values)
        return [arr, arr.reshape(n_modules, 3), list(values), tuple(values), arr.reshape(n_modules, 3).tolist(),
                np.round(np.clip(np.nan_to_num(arr), -1e6, 1e6)).astype(np.int64), arr[:-1]][form]
    return st.builds(build, st.lists(pressure_value, min_size=3 * n_modules, max_size=3 * n_modules),
                     st.integers(0, 6))


def _assert_state_sane(dyn):
    assert np.all(np.isfinite(dyn.q)) and np.all(np.isfinite(dyn.v)) and math.isfinite(dyn.t)
    assert dyn.status in ('running', 'failed')


@pytest.mark.parametrize(('n_modules', 'shear'), [(1, False), (2, False), (1, True)])
def test_any_step_sequence_fails_cleanly_or_advances(n_modules, shear):
    """Random steps (good and bad dt, pressures, tip loads in any form): ConfigError with the state unchanged,
    a finite advance, or a reported failure; never another exception, never a non-finite state."""
    dyn = RitzDynamics(ROBOTS[n_modules], shear=shear)
    step = st.tuples(dt_value, _pressure_forms(n_modules), st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))

    @BUDGET
    @given(st.lists(step, min_size=1, max_size=6))
    def run(steps):
        dyn.reset()
        for dt, pressures, force in steps:
            before = (dyn.q, dyn.v, dyn.t)
            try:
                dyn.step(dt, pressures, tip_force=force)
            except ConfigError:
                np.testing.assert_array_equal(dyn.q, before[0])
                np.testing.assert_array_equal(dyn.v, before[1])
                assert dyn.t == before[2]
            except DynamicsError:
                assert dyn.status == 'failed'
            _assert_state_sane(dyn)
            if dyn.status == 'failed':
                assert dyn.message
                dyn.reset()

    run()


@pytest.mark.parametrize(('points', 'shear'), [(3, False), (5, False), (3, True)])
def test_equilibrium_is_valid_or_reported(points, shear):
    """Random pressures (in range and absurd), tip forces and torques: converged answers are finite rest states
    within the stretch bound; anything else is converged=False with a message; nothing raises."""
    robot = Manipulator([ModuleParams.stiff_flop()], stretch_softening=False)
    dyn = RitzDynamics(robot, points, shear=shear)
    big = st.one_of(st.floats(-20.0, 20.0), st.sampled_from([1e6, -1e9, 1e300]))

    @settings(max_examples=12 if shear else 20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(st.lists(st.one_of(st.floats(0.0, 300 * KPA), st.sampled_from([1e7, 1e300])), min_size=3, max_size=3),
           st.lists(big, min_size=3, max_size=3), st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
    def run(pressures, force, torque):
        eq = dyn.equilibrium(pressures, force, torque, max_iter=30)
        assert eq.message
        if eq.converged:
            assert np.all(np.isfinite(eq.q)) and eq.residual <= 1e-9
            stretch = dyn.system.evaluate(eq.q, np.zeros(dyn.system.n_q), dyn.system.loads(pressures, force,
                                                                                           torque)).stretch
            assert np.all((stretch > 0.0) & (stretch < 2.0))
            assert np.linalg.norm(eq.tip_position) < 2.0 * robot.lengths.sum()

    run()


@BUDGET
@given(st.lists(st.floats(0.0, 200 * KPA), min_size=3, max_size=3), st.integers(0, 4),
       st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
def test_input_forms_agree_for_any_values(values, form, force):
    """Any value, in any form, steps exactly as the float64 vector does."""
    arr = np.array(values)
    forms = [list(values), tuple(values), arr.reshape(1, 3), arr.reshape(1, 3).tolist(), arr.astype(np.float32)]
    given_form = forms[form]
    exact = given_form.astype(np.float64) if isinstance(given_form, np.ndarray) else arr
    a, b = RitzDynamics(ROBOTS[1]), RitzDynamics(ROBOTS[1])
    for _ in range(3):
        a.step(1e-3, exact, tuple(force))
        b.step(1e-3, given_form, list(force))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.v, b.v)


# --- regression cases (issue 11 and found by the generators) ------------------------------------

def test_absurd_pressures_do_not_blame_an_argument_never_passed():
    """Issue 11 class 5: 1e300 Pa made a trial state raise "`q` must be a finite array"."""
    dyn = RitzDynamics(ROBOTS[1], 5, shear=True)
    eq = dyn.equilibrium([1e300, 0.0, 0.0])
    assert not eq.converged and '`q`' not in eq.message and eq.message


def test_equilibrium_beyond_the_stretch_bound_is_not_converged():
    """Issue 11 class 2: a huge pressure without softening 'converged' to a tip metres away on an 88 mm arm."""
    robot = Manipulator([ModuleParams.stiff_flop()] * 2, stretch_softening=False)
    eq = RitzDynamics(robot).equilibrium([1e7, 0.0, 0.0] * 2)
    assert not eq.converged and 'stretch' in eq.message


@pytest.mark.parametrize(('kwargs', 'name'), [({'tol': 0.0}, 'tol'), ({'tol': math.nan}, 'tol'), ({'tol': True}, 'tol'),
                                              ({'max_iter': 0}, 'max_iter'), ({'max_iter': 2.0}, 'max_iter'),
                                              ({'max_iter': 10**9}, 'max_iter')])
def test_equilibrium_refuses_bad_solver_options(kwargs, name):
    with pytest.raises(ConfigError, match=name):
        RitzDynamics(ROBOTS[1]).equilibrium(np.zeros(3), **kwargs)


@pytest.mark.parametrize('t', [math.nan, 'soon', True])
def test_reset_refuses_a_bad_time(t):
    dyn = RitzDynamics(ROBOTS[1])
    with pytest.raises(ConfigError, match='`t`'):
        dyn.reset(t=t)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.02, 0.2), st.floats(5e4, 2e6), st.floats(0.0, 0.05), st.booleans(), st.booleans(),
       st.lists(st.floats(0.0, 150 * KPA), min_size=3, max_size=3))
def test_any_accepted_module_simulates_or_fails_cleanly(length, youngs, tip_mass, softening, shear, pressures):
    """Random accepted module parameters: the default simulator starts and steps for 50 ms with a finite state,
    or reports a failure; the start is a valid equilibrium or reported as none."""
    module = ModuleParams.stiff_flop(length=length, youngs_modulus=youngs, tip_mass=tip_mass)
    dyn = RitzDynamics(Manipulator([module], stretch_softening=softening), shear=shear)
    eq = dyn.equilibrium(np.zeros(3))
    if eq.converged:
        dyn.reset(eq.q)
    for _ in range(50):
        dyn.step(1e-3, pressures)
        _assert_state_sane(dyn)
        if dyn.status == 'failed':
            assert dyn.message
            break
