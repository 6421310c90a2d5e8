"""The physical arm (issue 15): Kelvin-Voigt material damping, the sleeve's stretch limit, a stepper that
survives every in-range input, and the tip contact plane (dynamics force law and statics)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flop_ros.model import ConfigError, ContactPlane, Manipulator, ModuleParams, RitzDynamics, RitzSystem
from flop_ros.model._kernels import SLEEVE_STRETCH, softened_axial_force, softened_stretch
from flop_ros.model.contact import TipContact
from flop_ros.model.modes import linearised_matrices, modes

KPA = 1e3
MM = 1e-3
TABLE_ONE = ModuleParams.stiff_flop()
EA = TABLE_ONE.youngs_modulus * TABLE_ONE.area
PRESSURE_MAX = 150 * KPA
FORCE_MAX = 1.0  # the driver's force_max default [N]
TORQUE_MAX = 0.02  # and torque_max [N m]


def arm(n_modules=1, gravity=(0.0, 0.0, 9.81)):
    return Manipulator([TABLE_ONE] * n_modules, gravity=gravity, stretch_softening=True)


# --- Kelvin-Voigt damping -------------------------------------------------------------------------

@pytest.mark.parametrize('shear', [False, True])
@pytest.mark.parametrize('n_modules', [1, 2])
def test_kelvin_voigt_modes_have_the_closed_form_damping_ratio(shear, n_modules):
    # about the straight unloaded arm (no gravity, no pressure) C = tau K, so every mode has zeta = omega tau / 2
    system = RitzSystem(arm(n_modules, gravity=(0.0, 0.0, 0.0)), 3, damping='kelvin_voigt', shear=shear)
    q = system.straight_q()
    loads = system.loads(np.zeros(3 * n_modules))
    _, damping, stiffness = linearised_matrices(system, q, loads)
    tau = TABLE_ONE.retardation_time
    np.testing.assert_allclose(damping, tau * stiffness, rtol=1e-4, atol=1e-6 * np.abs(tau * stiffness).max())
    checked = 0
    for mode in modes(system, q, loads):
        omega = 2.0 * math.pi * mode.frequency
        if mode.damping_ratio < 0.9:
            assert mode.damping_ratio == pytest.approx(omega * tau / 2.0, rel=1e-3)
            checked += 1
    assert checked >= 3


def test_kelvin_voigt_damps_the_axial_mode_that_lumped_damping_leaves_free():
    system_lumped = RitzSystem(arm(), 3, damping='lumped', shear=True)
    system_kv = RitzSystem(arm(), 3, damping='kelvin_voigt', shear=True)
    ratios = {}
    for name, system in (('lumped', system_lumped), ('kelvin_voigt', system_kv)):
        dyn = RitzDynamics(system.robot, 3, shear=True, damping=system.damping)
        eq = dyn.equilibrium(np.zeros(3))
        found = {m.kind: m for m in reversed(modes(system, eq.q, system.loads(np.zeros(3))))}
        ratios[name] = found['axial'].damping_ratio
    assert ratios['lumped'] < 0.01 < 0.15 < ratios['kelvin_voigt']


def test_unknown_damping_is_refused():
    with pytest.raises(ConfigError, match='damping'):
        RitzSystem(arm(), 3, damping='viscous')
    with pytest.raises(ConfigError, match='retardation_time'):
        ModuleParams.stiff_flop(retardation_time=-1.0)


# --- the sleeve's stretch limit -------------------------------------------------------------------

def test_sleeve_law_is_the_papers_below_the_sleeve_and_monotone_above():
    lam = np.linspace(0.5, SLEEVE_STRETCH, 50)
    np.testing.assert_array_equal([softened_axial_force(EA, x) for x in lam], EA * (lam - 1.0) / lam**2)
    above = np.linspace(SLEEVE_STRETCH, 3.0, 200)
    force = np.array([softened_axial_force(EA, x) for x in above])
    assert np.all(np.diff(force) > 0.0)
    for n_z in (-5.0, 0.0, 5.0, 14.0, 0.25 * EA, 0.3 * EA, EA):
        root = softened_stretch(n_z, EA)
        assert softened_axial_force(EA, root) == pytest.approx(n_z, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize('method', ['ritz', 'ritz_galerkin', 'cosserat'])
def test_tension_beyond_the_softening_peak_rests_on_the_sleeve(method):
    # 0.3 E a pulls past the softened law's peak (E a/4): the sleeve holds the module at the law's root
    force = (0.0, 0.0, 0.3 * EA)
    eq = arm(gravity=(0.0, 0.0, 0.0)).solve_static(np.zeros(3), tip_force=force, method=method).require_converged()
    expected = softened_stretch(0.3 * EA, EA) * TABLE_ONE.length
    assert SLEEVE_STRETCH * TABLE_ONE.length < eq.tip_position[2] < 1.7 * TABLE_ONE.length
    assert eq.tip_position[2] == pytest.approx(expected, abs=0.01 * MM)


def test_pressure_beyond_the_softening_peak_settles_in_the_dynamics():
    dyn = RitzDynamics(arm(), shear=True, damping='kelvin_voigt')
    too_much = np.full(3, 350 * KPA)  # f_pz = 20.6 N > E a/4 = 15.9 N: the paper's law has no rest state
    for _ in range(300):
        dyn.step(1e-3, too_much)
    assert dyn.status == 'running'
    eq = dyn.equilibrium(too_much)
    assert eq.converged
    assert SLEEVE_STRETCH * TABLE_ONE.length < eq.tip_position[2] < 1.7 * TABLE_ONE.length


# --- every in-range input sequence ----------------------------------------------------------------

@st.composite
def bang_bang(draw):
    """A random bang-bang pressure schedule (switch times 2-200 ms) and a tip load within force_max, torque_max."""
    n_switches = draw(st.integers(3, 12))
    periods = draw(st.lists(st.integers(2, 200), min_size=n_switches, max_size=n_switches))
    levels = draw(st.lists(st.lists(st.sampled_from([0.0, PRESSURE_MAX]), min_size=3, max_size=3),
                           min_size=n_switches, max_size=n_switches))
    loads = []
    for limit in (FORCE_MAX, TORQUE_MAX):
        direction = draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
        magnitude = draw(st.floats(0.0, limit))
        norm = math.sqrt(sum(c * c for c in direction)) or 1.0
        loads.append([magnitude * c / norm for c in direction])
    return periods, levels, loads


@pytest.mark.parametrize('shear', [True, False])
@settings(max_examples=6, deadline=None, derandomize=True)
@given(schedule=bang_bang())
def test_any_bang_bang_sequence_within_the_bounds_leaves_a_running_arm(shear, schedule):
    periods, levels, (force, torque) = schedule
    dyn = RitzDynamics(arm(), shear=shear, damping='kelvin_voigt')
    dyn.reset(dyn.equilibrium(np.full(3, 75 * KPA)).q)
    for period_ms, level in zip(periods, levels, strict=True):
        for _ in range(period_ms):
            dyn.step(1e-3, level, force, torque)  # lists, as a user sends them
            assert dyn.status == 'running', dyn.message
    assert np.all(np.isfinite(dyn.q)) and np.all(np.isfinite(dyn.v))
    assert np.linalg.norm(dyn.tip_position) < 1.7 * TABLE_ONE.length


# --- contact --------------------------------------------------------------------------------------

def plane_below_tip(gap, stiffness=5000.0, friction=0.3):
    """A plane normal to the (hanging, +z) arm, `gap` [m] beyond the free straight tip, facing the base."""
    return ContactPlane(point=(0.0, 0.0, TABLE_ONE.length + gap), normal=(0.0, 0.0, -1.0), stiffness=stiffness,
                        damping=2.0, friction=friction)


def test_contact_force_law_sticks_and_slips():
    plane = plane_below_tip(0.0, stiffness=1000.0, friction=0.5)
    contact = TipContact(plane)
    above = (0.0, 0.0, TABLE_ONE.length - 1 * MM)
    np.testing.assert_array_equal(contact.force(above, (0.0, 0.0, 1.0)), np.zeros(3))
    inside = np.array([0.0, 0.0, TABLE_ONE.length + 1 * MM])
    np.testing.assert_allclose(contact.force(inside, np.zeros(3)), [0.0, 0.0, -1.0], atol=1e-12)  # k d, toward -z
    # moved 0.2 mm along +x from where it touched down: it sticks, the plane pulls it back with k x
    np.testing.assert_allclose(contact.force(inside + [0.2 * MM, 0.0, 0.0], np.zeros(3)), [-0.2, 0.0, -1.0],
                               atol=1e-12)
    # 2 mm: beyond mu f_n = 0.5 N it slips, the anchor follows and the force stays at mu f_n
    slipped = contact.force(inside + [2 * MM, 0.0, 0.0], np.zeros(3))
    np.testing.assert_allclose(slipped, [-0.5, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(contact.force(inside + [2 * MM, 0.0, 0.0], np.zeros(3)), [-0.5, 0.0, -1.0],
                               atol=1e-12)
    # moving back by 0.5 mm from the slipped anchor: it sticks again and the force reverses through zero
    back = contact.force(inside + [1.5 * MM, 0.0, 0.0], np.zeros(3))
    assert back[0] == pytest.approx(0.0, abs=1e-12)
    # moving out of the plane fast: the damping would pull, but the contact never adheres
    np.testing.assert_array_equal(contact.force(inside, (0.0, 0.0, -10.0)), np.zeros(3))
    # leaving the plane forgets the anchor
    contact.force(above, np.zeros(3))
    assert contact.anchor is None


def test_contact_plane_validation():
    with pytest.raises(ConfigError, match='normal'):
        ContactPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match='stiffness'):
        ContactPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), stiffness=1e6)
    with pytest.raises(ConfigError, match='point'):
        ContactPlane(point=(0.0, math.nan, 0.0), normal=(0.0, 0.0, 1.0))
    assert ContactPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, -2.0)).normal == (0.0, 0.0, -1.0)


@pytest.mark.parametrize('method', ['ritz', 'ritz_galerkin', 'cosserat'])
def test_straight_arm_pushed_axially_onto_a_stiff_plane(method):
    # by hand: a straight, unloaded arm (no gravity, no pressure, the linear section law) has the axial tip
    # stiffness k_a = E a / l; a plane of stiffness k placed d0 inside its free tip is in series with it, so
    # f_n = k (d0 - f_n / k_a), f_n = k d0 / (1 + k / k_a)
    robot = Manipulator([TABLE_ONE], gravity=(0.0, 0.0, 0.0), stretch_softening=False)
    d0 = 0.5 * MM
    plane = ContactPlane(point=(0.0, 0.0, TABLE_ONE.length - d0), normal=(0.0, 0.0, -1.0), stiffness=5000.0)
    eq = robot.solve_static(np.zeros(3), method=method, contact=plane).require_converged()
    k_axial = EA / TABLE_ONE.length
    expected = plane.stiffness * d0 / (1.0 + plane.stiffness / k_axial)
    np.testing.assert_allclose(eq.extras['contact_force'], [0.0, 0.0, -expected], rtol=1e-5, atol=1e-12)
    assert eq.tip_position[2] == pytest.approx(TABLE_ONE.length - expected / k_axial, abs=1e-9)
    np.testing.assert_allclose(eq.tip_position[:2], 0.0, atol=1e-9)


def test_a_plane_out_of_reach_changes_nothing():
    robot = arm()
    free = robot.solve_static([50 * KPA, 0.0, 0.0]).require_converged()
    eq = robot.solve_static([50 * KPA, 0.0, 0.0], contact=plane_below_tip(10 * MM)).require_converged()
    np.testing.assert_array_equal(eq.tip_position, free.tip_position)
    np.testing.assert_array_equal(eq.extras['contact_force'], np.zeros(3))
