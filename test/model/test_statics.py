"""Static model: Ritz, Ritz-Galerkin and Cosserat against closed forms, symmetry and each other.

The references below are written from DESIGN.md section 2 and textbook beam theory only; nothing is
imported from the solver internals except where a test needs a lower-level entry point (the
inextensible Cosserat limit, an iteration cap).
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc

from flop_ros.model import Manipulator, ModuleParams, StaticSolveError
from flop_ros.model.cosserat import solve_cosserat

# --- tolerances --------------------------------------------------------------------------------
#: Pure pressure: every method must reproduce the exact arc (DESIGN.md model notes) [m].
ARC_TIP_ATOL = 1e-6
#: Pure pressure: measured curvature and stretch against Eq. 6 values (relative).
ARC_STRAIN_RTOL = 1e-7
#: Tip quaternion against the closed-form R(L) (absolute, per component).
QUATERNION_ATOL = 1e-7  # RK4 with 4 steps per node interval: ~1e-8 rad at the tip, i.e. nanometres
#: Small lateral tip load against Timoshenko bending + shear (relative).
TIMOSHENKO_RTOL = 1e-3
#: Large-deflection elastica, tip coordinates normalised by L (relative).
ELASTICA_RTOL = 1e-4
#: Rotating the inputs by one position must rotate the solution by 120 deg [m].
SYMMETRY_ATOL = 1e-9
#: A straight arm and in-plane bending: off-plane components and azimuth errors.
STRAIGHT_ATOL = 1e-12
AZIMUTH_ATOL = 1e-9
#: Ritz shooting: the integrated backbone passes through the series nodes [m].
RITZ_NODE_ATOL = 1e-9
#: A warm start converges to the cold-start tip [m].
WARM_START_ATOL = 1e-9
#: A Cosserat solve takes 10-700 ms; one that has not returned after this long hangs [s].
COSSERAT_HANG_TIMEOUT = 5
#: Accuracy of the series methods against Cosserat: max tip error / arm length, by points per module.
GRID_BOUND = {3: 1e-3, 5: 2e-4}

SERIES_METHODS = ('ritz', 'ritz_galerkin')
EXACT_ARC_METHODS = ('ritz', 'ritz_galerkin', 'cosserat')
ALL_METHODS = ('ritz', 'ritz_galerkin', 'cosserat', 'constant_curvature')

KPA = 1e3
NO_GRAVITY = (0.0, 0.0, 0.0)
ALONG = (0.0, 0.0, 9.81)  # the paper's hanging set-up (DESIGN.md default)
AGAINST = (0.0, 0.0, -9.81)
ACROSS_X = (9.81, 0.0, 0.0)
ACROSS_Y = (0.0, 9.81, 0.0)

TABLE_ONE = ModuleParams.stiff_flop()
TABLE_ONE_3D = ModuleParams.stiff_flop_3d()


# --- independent references --------------------------------------------------------------------
def section(module):
    """Eq. 6 as DESIGN.md prints it, from the raw fields: (a_c, J_bend, J_polar, G)."""
    r_c2, r_c1, r_p1, r_o = module.outer_radius, module.inner_radius, module.chamber_radius, module.chamber_offset
    a_c = math.pi * (r_c2**2 - r_c1**2 - 6.0 * r_p1**2)
    j_o = math.pi / 4.0 * (r_c2**4 - r_c1**4 - 6.0 * r_p1**4)
    a_p = math.pi * r_p1**2
    return a_c, j_o - 3.0 * a_p * r_o**2, 2.0 * j_o - 6.0 * a_p * r_o**2, module.youngs_modulus / 3.0


def hat(vec):
    """[a]x, so that [a]x b = a x b."""
    x, y, z = vec
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pressure_wrench(module, pressures):
    """f_p = A_p sum(p) e_z, tau_p = A_p sum(p_i r_i x e_z), r_i = r_o (cos th_i, sin th_i, 0)."""
    e_z = np.array([0.0, 0.0, 1.0])
    f_p = module.pressure_area * float(np.sum(pressures)) * e_z
    tau_p = np.zeros(3)
    for p_i, angle in zip(pressures, (0.0, 120.0, -120.0), strict=True):
        r_i = module.chamber_offset * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
        tau_p += module.pressure_area * p_i * np.cross(r_i, e_z)
    return f_p, tau_p


def pressure_strains(module, pressures, softening):
    """Constant (u, v) of a module under its own pressures only (the constitutive law solved by hand)."""
    a_c, j_bend, j_polar, g = section(module)
    e = module.youngs_modulus
    f_p, tau_p = pressure_wrench(module, pressures)
    k_u = np.array([e * j_bend, e * j_bend, g * j_polar])
    k_v = np.array([g * a_c, g * a_c, e * a_c])
    if softening:
        lam = 2.0 / (1.0 + math.sqrt(1.0 - 4.0 * f_p[2] / (e * a_c)))
        return lam**3 * tau_p / k_u, np.array([0.0, 0.0, lam])
    return tau_p / k_u, np.array([0.0, 0.0, 1.0]) + f_p / k_v


def exp_rotation(u, s):
    """R(s) = exp(s [u]x)."""
    kappa = float(np.linalg.norm(u))
    if kappa * s == 0.0:
        return np.eye(3)
    k = hat(u / kappa)
    return np.eye(3) + math.sin(kappa * s) * k + (1.0 - math.cos(kappa * s)) * k @ k


def arc_integral(u, s):
    """Phi(s) = int_0^s R dsigma = s I + (1 - cos th)/k K + (s - sin th/k) K^2, th = |u| s."""
    kappa = float(np.linalg.norm(u))
    if kappa * s == 0.0:
        return s * np.eye(3)
    k = hat(u / kappa)
    th = kappa * s
    return s * np.eye(3) + (1.0 - math.cos(th)) / kappa * k + (s - math.sin(th) / kappa) * k @ k


class PressureArcs:
    """Closed-form backbone under pressure alone: exp-map arcs, module k starting at module k-1's tip pose."""

    def __init__(self, modules, pressures, softening):
        pressures = np.asarray(pressures, dtype=float).reshape(len(modules), 3)
        self.lengths = [m.length for m in modules]
        self.strains = [pressure_strains(m, p, softening) for m, p in zip(modules, pressures, strict=True)]
        self.bases = []
        p, rot = np.zeros(3), np.eye(3)
        for (u, v), length in zip(self.strains, self.lengths, strict=True):
            self.bases.append((p, rot))
            p = p + rot @ arc_integral(u, length) @ v
            rot = rot @ exp_rotation(u, length)
        self.tip_position, self.tip_frame = p, rot

    def position(self, s):
        start = 0.0
        for k, length in enumerate(self.lengths):
            if s <= start + length or k == len(self.lengths) - 1:
                p0, r0 = self.bases[k]
                u, v = self.strains[k]
                return p0 + r0 @ arc_integral(u, s - start) @ v
            start += length
        raise AssertionError('no modules')


def elastica_tip(alpha):
    """Inextensible, unshearable cantilever with a perpendicular dead tip load, alpha = F L^2/(E J).

    theta'' = -alpha cos(theta), theta(0) = 0, theta'(1) = 0 (theta from the undeformed axis toward the
    load). With k^2 = (1 + sin theta_tip)/2 and sin phi1 = 1/(sqrt(2) k): sqrt(alpha) = K(k) - F(phi1, k),
    axial tip = sqrt(2 sin theta_tip/alpha), transverse tip = 1 - 2/sqrt(alpha) (E(k) - E(phi1, k)).
    Checked against a 1e-13 shooting of the same ODE while writing this test (agreement 3e-15).

    Returns:
        (axial, transverse) tip coordinates divided by L.
    """
    def phi1(k):
        return math.asin(1.0 / (math.sqrt(2.0) * k))

    def mismatch(k):
        return ellipk(k**2) - ellipkinc(phi1(k), k**2) - math.sqrt(alpha)

    k = brentq(mismatch, 1.0 / math.sqrt(2.0) + 1e-15, 1.0 - 1e-15, xtol=1e-15, rtol=1e-15)
    axial = math.sqrt(2.0 * (2.0 * k**2 - 1.0) / alpha)
    transverse = 1.0 - 2.0 / math.sqrt(alpha) * (ellipe(k**2) - ellipeinc(phi1(k), k**2))
    return axial, transverse


def quaternion_w_positive(rot):
    quat = Rotation.from_matrix(rot).as_quat()  # (x, y, z, w)
    return quat if quat[3] >= 0.0 else -quat


def robot(n_modules=1, gravity=ALONG, softening=True, module=TABLE_ONE):
    return Manipulator([module] * n_modules, gravity=gravity, stretch_softening=softening)


def module_samples(eq, lengths, k):
    """Indices of the integrated samples strictly inside module k."""
    start, end = float(np.sum(lengths[:k])), float(np.sum(lengths[:k + 1]))
    eps = 1e-12
    return np.flatnonzero((eq.arc > start + eps) & (eq.arc < end - eps))


# --- 2. pure pressure bending is an exact arc ------------------------------------------------------
PRESSURE_CASES = {
    'input1': (1, [150 * KPA, 0.0, 0.0]),
    'input3': (1, [0.0, 0.0, 150 * KPA]),
    'inputs12': (1, [100 * KPA, 50 * KPA, 0.0]),
    'inputs123': (1, [150 * KPA, 70 * KPA, 20 * KPA]),
    'two_modules_planar': (2, [150 * KPA, 0.0, 0.0, 150 * KPA, 0.0, 0.0]),
    'two_modules_spatial': (2, [150 * KPA, 70 * KPA, 20 * KPA, 0.0, 40 * KPA, 120 * KPA]),
}
pressure_case = pytest.mark.parametrize('case', sorted(PRESSURE_CASES))
exact_method = pytest.mark.parametrize('method', EXACT_ARC_METHODS)
softening_flag = pytest.mark.parametrize('softening', [False, True], ids=['rigid_section', 'softening'])


def solve_pressure_case(case, softening, method):
    n_modules, pressures = PRESSURE_CASES[case]
    eq = robot(n_modules, NO_GRAVITY, softening).solve_static(pressures, method=method)
    assert eq.converged, eq.message
    return eq, PressureArcs([TABLE_ONE] * n_modules, pressures, softening)


@pressure_case
@softening_flag
@exact_method
def test_pure_pressure_tip_is_the_closed_form_arc_tip(case, softening, method):
    eq, ref = solve_pressure_case(case, softening, method)
    np.testing.assert_allclose(eq.tip_position, ref.tip_position, rtol=0.0, atol=ARC_TIP_ATOL)


@pressure_case
@softening_flag
@exact_method
def test_pure_pressure_backbone_is_the_closed_form_arc(case, softening, method):
    eq, ref = solve_pressure_case(case, softening, method)
    s = np.linspace(0.0, sum(ref.lengths), 23)
    expected = np.array([ref.position(float(x)) for x in s])
    np.testing.assert_allclose(eq.backbone_at(s), expected, rtol=0.0, atol=ARC_TIP_ATOL)


@pressure_case
@softening_flag
@exact_method
def test_pure_pressure_curvature_and_stretch_are_the_eq6_values(case, softening, method):
    eq, ref = solve_pressure_case(case, softening, method)
    n_modules, pressures = PRESSURE_CASES[case]
    a_c, j_bend, _, _ = section(TABLE_ONE)
    e = TABLE_ONE.youngs_modulus
    for k, p in enumerate(np.reshape(pressures, (n_modules, 3))):
        f_p, tau_p = pressure_wrench(TABLE_ONE, p)
        if softening:
            stretch = 2.0 / (1.0 + math.sqrt(1.0 - 4.0 * f_p[2] / (e * a_c)))
            curvature = stretch**3 * np.linalg.norm(tau_p) / (e * j_bend)
        else:
            stretch = 1.0 + TABLE_ONE.pressure_area * float(np.sum(p)) / (e * a_c)
            curvature = np.linalg.norm(tau_p) / (e * j_bend)
        idx = module_samples(eq, ref.lengths, k)
        tangents = eq.tangents[idx]
        np.testing.assert_allclose(np.linalg.norm(tangents, axis=1), stretch, rtol=ARC_STRAIN_RTOL)
        t_a, t_b = tangents[0], tangents[-1]
        turned = math.atan2(np.linalg.norm(np.cross(t_a, t_b)), float(t_a @ t_b))
        measured = turned / (eq.arc[idx[-1]] - eq.arc[idx[0]])
        assert measured == pytest.approx(curvature, rel=ARC_STRAIN_RTOL)


@pressure_case
@softening_flag
@exact_method
def test_pure_pressure_tip_orientation_is_the_closed_form_quaternion(case, softening, method):
    eq, ref = solve_pressure_case(case, softening, method)
    quat = eq.tip_orientation
    assert quat.shape == (4,)
    assert quat[3] >= 0.0
    np.testing.assert_allclose(quat, quaternion_w_positive(ref.tip_frame), rtol=0.0, atol=QUATERNION_ATOL)


# --- 4. small lateral tip load: Timoshenko bending + shear -------------------------------------------
@pytest.mark.parametrize('method', EXACT_ARC_METHODS)
@pytest.mark.parametrize('points', [3, 5])
@pytest.mark.parametrize('direction', [(1.0, 0.0, 0.0), (0.0, -1.0, 0.0)], ids=['+x', '-y'])
def test_small_lateral_tip_load_deflects_as_timoshenko_beam(method, points, direction):
    force = 1e-3  # N: deflection ~ 12 um, geometric nonlinearity ~ 1e-7 relative
    a_c, j_bend, _, g = section(TABLE_ONE)
    e, length = TABLE_ONE.youngs_modulus, TABLE_ONE.length
    expected = force * length**3 / (3.0 * e * j_bend) + force * length / (g * a_c)
    eq = robot(1, NO_GRAVITY, softening=False).solve_static(
        [0.0, 0.0, 0.0], tip_force=force * np.array(direction), method=method, points_per_module=points)
    assert eq.converged, eq.message
    along = float(eq.tip_position @ direction)
    lateral = eq.tip_position[:2] - along * np.array(direction)[:2]
    assert along == pytest.approx(expected, rel=TIMOSHENKO_RTOL)
    assert np.linalg.norm(lateral) <= TIMOSHENKO_RTOL * expected


# --- 5. large-deflection elastica (Cosserat, inextensible limit) --------------------------------------
@pytest.mark.parametrize('alpha', [1.0, 3.0, 10.0])
def test_cosserat_matches_the_elliptic_integral_elastica(alpha):
    arm = robot(1, NO_GRAVITY, softening=False)
    e_j = TABLE_ONE.youngs_modulus * section(TABLE_ONE)[1]
    length = TABLE_ONE.length
    case = arm.load_case([0.0, 0.0, 0.0], tip_force=(alpha * e_j / length**2, 0.0, 0.0))
    stiff = dataclasses.replace(case, kv=case.kv * 1e6)  # no shear, no extension
    eq = solve_cosserat(arm.lengths, stiff, arm.series_grid(3).node_arc)
    assert eq.converged, eq.message
    axial, transverse = elastica_tip(alpha)
    assert eq.tip_position[2] / length == pytest.approx(axial, rel=ELASTICA_RTOL)
    assert eq.tip_position[0] / length == pytest.approx(transverse, rel=ELASTICA_RTOL)
    assert abs(eq.tip_position[1]) <= STRAIGHT_ATOL


# --- 6. rotating the inputs rotates the solution ------------------------------------------------
@pytest.mark.parametrize('method', ['ritz_galerkin', 'cosserat'])
@pytest.mark.parametrize('n_modules', [1, 2])
def test_rotating_pressures_by_one_input_rotates_tip_by_120_degrees(method, n_modules):
    arm = robot(n_modules, ALONG, softening=True)
    pressures = np.array([[120 * KPA, 40 * KPA, 10 * KPA], [20 * KPA, 90 * KPA, 30 * KPA]][:n_modules])
    axial = (0.0, 0.0, 0.3)  # a symmetric load, like gravity along the axis
    base = arm.solve_static(pressures, tip_force=axial, method=method)
    turned = arm.solve_static(pressures[:, [2, 0, 1]], tip_force=axial, method=method)
    assert base.converged and turned.converged
    rot = rot_z(math.radians(120.0))
    assert np.linalg.norm(base.tip_position[:2]) > 1e-3  # a real bend, not a trivial symmetry
    np.testing.assert_allclose(turned.tip_position, rot @ base.tip_position, rtol=0.0, atol=SYMMETRY_ATOL)
    np.testing.assert_allclose(turned.tip_frame, rot @ base.tip_frame @ rot.T, rtol=0.0, atol=SYMMETRY_ATOL)


# --- 7. sign conventions ------------------------------------------------------------------------
@pytest.mark.parametrize('method', ALL_METHODS)
def test_zero_input_with_gravity_along_the_axis_leaves_the_arm_straight(method):
    eq = robot(2, ALONG).solve_static(np.zeros(6), method=method)
    assert eq.converged, eq.message
    points = eq.backbone(20)
    np.testing.assert_allclose(points[:, :2], 0.0, rtol=0.0, atol=STRAIGHT_ATOL)
    assert eq.tip_position[2] > 2 * TABLE_ONE.length  # hanging: stretched by its weight


@pytest.mark.parametrize('method', ALL_METHODS)
@pytest.mark.parametrize('n_modules', [1, 2])
@pytest.mark.parametrize('active, azimuth_deg', [(0, 180.0), (1, 120.0 + 180.0), (2, -120.0 + 180.0)],
                         ids=['input1_toward_-x', 'input2_toward_300deg', 'input3_toward_60deg'])
def test_pressurising_one_input_bends_the_tip_away_from_that_input(method, n_modules, active, azimuth_deg):
    pressures = np.zeros((n_modules, 3))
    pressures[:, active] = 100 * KPA
    eq = robot(n_modules, ALONG).solve_static(pressures, method=method)
    assert eq.converged, eq.message
    x, y = eq.tip_position[:2]
    assert math.hypot(x, y) > 1e-3
    error = math.remainder(math.atan2(y, x) - math.radians(azimuth_deg), 2.0 * math.pi)
    assert abs(error) <= AZIMUTH_ATOL
    if active == 0:
        assert x < 0.0
        assert abs(y) <= STRAIGHT_ATOL


# --- 8. bad inputs and reported failures --------------------------------------------------------------
@pytest.mark.parametrize('n_modules, kwargs, name', [
    (1, {'pressures': np.zeros(4)}, 'pressures'),
    (1, {'pressures': np.zeros((2, 3))}, 'pressures'),
    (1, {'pressures': np.zeros((3, 1))}, 'pressures'),
    (2, {'pressures': np.zeros(3)}, 'pressures'),
    (2, {'pressures': np.zeros((3, 2))}, 'pressures'),
    (1, {'pressures': [np.nan, 0.0, 0.0]}, 'pressures'),
    (1, {'pressures': [0.0, np.inf, 0.0]}, 'pressures'),
    (1, {'tip_force': (1.0, 0.0)}, 'tip_force'),
    (1, {'tip_force': (0.0, 0.0, np.nan)}, 'tip_force'),
    (1, {'tip_torque': (0.0, 0.0, 0.0, 0.0)}, 'tip_torque'),
    (1, {'method': 'newton'}, 'method'),
    (1, {'points_per_module': 6}, 'points_per_module'),
    (1, {'points_per_module': 2}, 'points_per_module'),
    (1, {'q0': np.zeros(5)}, 'q0'),
    (1, {'q0': np.zeros(12)}, 'q0'),  # 5-point shape with the default 3 points
    (2, {'q0': np.zeros(6)}, 'q0'),
    (1, {'q0': np.full(6, np.nan)}, 'q0'),
])
def test_bad_solve_inputs_raise_value_error_naming_the_argument(n_modules, kwargs, name):
    args = {'pressures': np.zeros(3 * n_modules), **kwargs}
    with pytest.raises(ValueError, match=f'`{name}`'):
        robot(n_modules).solve_static(**args)


NON_NUMERIC_INPUTS = pytest.mark.parametrize('kwargs, name', [
    ({'pressures': 'high'}, 'pressures'),
    ({'pressures': [[0.0, 0.0, 0.0], [0.0, 0.0]]}, 'pressures'),
    ({'tip_force': 'up'}, 'tip_force'),
    ({'tip_torque': (0.0, 'x', 0.0)}, 'tip_torque'),
    ({'q0': ['a'] * 6}, 'q0'),
])


@NON_NUMERIC_INPUTS
def test_non_numeric_solve_inputs_raise_value_error(kwargs, name):
    with pytest.raises(ValueError):
        robot(1).solve_static(**{'pressures': np.zeros(3), **kwargs})


@NON_NUMERIC_INPUTS
def test_non_numeric_solve_inputs_name_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=f'`{name}`'):
        robot(1).solve_static(**{'pressures': np.zeros(3), **kwargs})


@pytest.mark.parametrize('gravity', [(0.0, 9.81), (0.0, 0.0, np.inf)])
def test_bad_gravity_raises_value_error_naming_it(gravity):
    with pytest.raises(ValueError, match='`gravity`'):
        Manipulator([TABLE_ONE], gravity=gravity)


def test_backbone_with_fewer_than_two_points_raises():
    eq = robot().solve_static([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='`n`'):
        eq.backbone(1)


def beyond_softening_limit():
    """A pure axial tension of 0.3 E a_c: N_z > E a/4, beyond the softened law's peak (held by the sleeve)."""
    return (0.0, 0.0, 0.3 * TABLE_ONE.youngs_modulus * section(TABLE_ONE)[0])


@pytest.mark.parametrize('method', SERIES_METHODS)
@pytest.mark.parametrize('n_modules', [1, 2])
def test_tension_beyond_softening_peak_converges_on_the_sleeve(method, n_modules):
    eq = robot(n_modules, softening=True).solve_static(np.zeros(3 * n_modules), tip_force=beyond_softening_limit(),
                                                       method=method)
    assert eq.require_converged() is eq
    assert np.all(np.isfinite(eq.tip_position))
    assert eq.tip_position[2] > 1.5 * sum(robot(n_modules).lengths)  # every module past the sleeve's 1.5


@pytest.mark.parametrize('method', SERIES_METHODS)
def test_same_tension_with_linear_section_law_converges(method):
    eq = robot(1, softening=False).solve_static([0.0, 0.0, 0.0], tip_force=beyond_softening_limit(), method=method)
    assert eq.require_converged() is eq


@pytest.mark.timeout(COSSERAT_HANG_TIMEOUT, method='signal')
def test_cosserat_solves_tension_beyond_softening_peak_without_hanging():
    eq = robot(1, softening=True).solve_static([0.0, 0.0, 0.0], tip_force=beyond_softening_limit(), method='cosserat')
    assert eq.converged


@pytest.mark.parametrize('method', SERIES_METHODS)
def test_iteration_cap_is_reported_not_converged(method):
    arm = robot(1)
    case = arm.load_case([100 * KPA, 0.0, 0.0], tip_force=(0.2, 0.0, 0.0))
    eq = arm.series_grid(3).solve(method, case, None, max_iter=0)
    assert eq.converged is False
    assert 'iterations' in eq.message
    assert eq.residual > 0.0
    with pytest.raises(StaticSolveError):
        eq.require_converged()


@pytest.mark.parametrize('n_modules', [1, 2])
@pytest.mark.parametrize('points', [3, 5])
def test_ritz_integrated_backbone_passes_through_the_series_nodes(n_modules, points):
    arm = robot(n_modules, ALONG)
    pressures = np.tile([120 * KPA, 0.0, 30 * KPA], n_modules)
    eq = arm.solve_static(pressures, tip_force=(0.6, -0.2, 0.3), method='ritz', points_per_module=points)
    assert eq.converged, eq.message
    # q = [m0 node 1 (x, y, z), ..., m0 tip, m1 node 1, ...], nodes evenly spaced in reference arc length
    node_arc = [k * TABLE_ONE.length + TABLE_ONE.length * j / (points - 1)
                for k in range(n_modules) for j in range(1, points)]
    assert eq.q.shape == (3 * len(node_arc),)
    np.testing.assert_allclose(eq.backbone_at(np.array(node_arc)).ravel(), eq.q, rtol=0.0, atol=RITZ_NODE_ATOL)


# --- 9. warm start ----------------------------------------------------------------------------
@pytest.mark.parametrize('method', SERIES_METHODS)
@pytest.mark.parametrize('n_modules', [1, 2])
@pytest.mark.parametrize('points', [3, 5])
def test_warm_start_from_a_nearby_solution_needs_no_more_iterations(method, n_modules, points):
    pressures = np.tile([120 * KPA, 30 * KPA, 0.0], n_modules)
    force = np.array([0.4, 0.1, 0.2])
    step = 1.01  # one step of a quasi-static sweep
    warm_arm = robot(n_modules)
    previous = warm_arm.solve_static(pressures, tip_force=force, method=method, points_per_module=points)
    warm = warm_arm.solve_static(step * pressures, tip_force=step * force, method=method,
                                 points_per_module=points, q0=previous.q)
    cold = robot(n_modules).solve_static(step * pressures, tip_force=step * force, method=method,
                                         points_per_module=points)
    assert previous.converged and warm.converged and cold.converged
    assert warm.iterations <= cold.iterations
    np.testing.assert_allclose(warm.tip_position, cold.tip_position, rtol=0.0, atol=WARM_START_ATOL)


@pytest.mark.parametrize('method', SERIES_METHODS)
def test_warm_start_at_the_solution_needs_no_iteration(method):
    arm = robot(2)
    pressures = [150 * KPA, 0.0, 0.0, 0.0, 150 * KPA, 0.0]
    first = arm.solve_static(pressures, tip_force=(0.5, 0.0, 0.0), method=method)
    again = arm.solve_static(pressures, tip_force=(0.5, 0.0, 0.0), method=method, q0=first.q)
    assert again.converged
    assert again.iterations == 0
    np.testing.assert_allclose(again.tip_position, first.tip_position, rtol=0.0, atol=WARM_START_ATOL)


# --- 10. accuracy of the series methods against Cosserat ------------------------------------------
TWO_PRESETS = (TABLE_ONE, TABLE_ONE_3D)
#: (modules, pressures [Pa], tip force [N], gravity, softening). Axial forces are tension (+z) except
#: compression on single modules (two modules buckle near 0.9 N); S shapes have the force opposing
#: the pressure bending (input 1 bends toward -x).
GRID_CASES = [
    (1, (0, 0, 0), (0, 0, 0), ALONG, True),
    (1, (150 * KPA, 0, 0), (0, 0, 0), ALONG, True),
    (1, (150 * KPA, 0, 0), (0, 0, 0), ALONG, False),
    (1, (0, 150 * KPA, 0), (0, 0, 0), ACROSS_X, True),
    (1, (100 * KPA, 100 * KPA, 0), (0, 0, 0), AGAINST, True),
    (1, (150 * KPA, 75 * KPA, 30 * KPA), (0, 0, 0), ACROSS_Y, False),
    (1, (50 * KPA, 50 * KPA, 50 * KPA), (0, 0, 0), ALONG, True),
    (1, (0, 0, 0), (1, 0, 0), ALONG, True),
    (1, (0, 0, 0), (0, 1, 0), ACROSS_X, False),
    (1, (0, 0, 0), (0, 0, 1), ALONG, True),
    (1, (0, 0, 0), (0, 0, -1), ALONG, True),
    (1, (0, 0, 0), (0, 0, -1), AGAINST, False),
    (1, (0, 0, 0), (0.6, 0, -0.8), ALONG, True),
    (1, (150 * KPA, 0, 0), (1, 0, 0), ALONG, True),
    (1, (150 * KPA, 0, 0), (1, 0, 0), AGAINST, False),
    (1, (150 * KPA, 0, 0), (0.5, 0, 0), ACROSS_Y, True),
    (1, (0, 150 * KPA, 0), (-0.5, 0.866, 0), ALONG, True),
    (1, (100 * KPA, 0, 50 * KPA), (0.3, 0.4, 0.5), ACROSS_X, True),
    (1, (150 * KPA, 0, 0), (0, 0, 1), ALONG, True),
    (1, (150 * KPA, 0, 0), (0, 0, -1), ALONG, False),
    (1, (150 * KPA, 150 * KPA, 150 * KPA), (1, 0, 0), ALONG, True),
    (1, (0, 0, 150 * KPA), (0.7, 0.7, 0), AGAINST, True),
    (2, (0, 0, 0, 0, 0, 0), (0, 0, 0), ACROSS_Y, True),
    (2, (150 * KPA, 0, 0, 0, 0, 0), (0, 0, 0), ALONG, True),
    (2, (150 * KPA, 0, 0, 150 * KPA, 0, 0), (0, 0, 0), ALONG, False),
    (2, (150 * KPA, 0, 0, 0, 0, 150 * KPA), (0, 0, 0), ACROSS_X, True),
    (2, (150 * KPA, 0, 0, 0, 150 * KPA, 0), (0, 0, 0), AGAINST, True),
    (2, (0, 0, 0, 150 * KPA, 0, 0), (0, 0, 0), ACROSS_X, True),
    (2, (0, 0, 0, 0, 0, 0), (1, 0, 0), ALONG, True),
    (2, (0, 0, 0, 0, 0, 0), (0, 0, 1), ALONG, True),
    (2, (0, 0, 0, 0, 0, 0), (0, 1, 0), AGAINST, False),
    (2, (0, 0, 0, 0, 0, 0), (0.7, 0.7, 0.14), ALONG, True),
    (2, (150 * KPA, 0, 0, 150 * KPA, 0, 0), (1, 0, 0), ALONG, True),
    (2, (150 * KPA, 0, 0, 0, 0, 0), (0.5, 0, 0), ALONG, False),
    (2, (0, 0, 0, 150 * KPA, 0, 0), (1, 0, 0), ACROSS_Y, True),
    (2, (0, 100 * KPA, 0, 0, 0, 100 * KPA), (0.3, -0.3, 0.5), ACROSS_X, False),
    (2, (150 * KPA, 0, 0, 0, 0, 150 * KPA), (0, 0, 1), ALONG, True),
    (2, (150 * KPA, 50 * KPA, 0, 0, 50 * KPA, 150 * KPA), (0, 0.5, 0.5), AGAINST, True),
    (2, (150 * KPA, 150 * KPA, 150 * KPA, 0, 0, 0), (1, 0, 0), ALONG, True),
    (2, (80 * KPA, 0, 0, 0, 80 * KPA, 0), (0, 0, 0.3), ACROSS_Y, False),
    (TWO_PRESETS, (150 * KPA, 0, 0, 0, 150 * KPA, 0), (0.5, 0, 0.2), ALONG, True),
    (TWO_PRESETS, (0, 0, 0, 100 * KPA, 100 * KPA, 0), (0, -0.8, 0), ACROSS_X, False),
    ((TABLE_ONE_3D,), (150 * KPA, 0, 60 * KPA), (0.8, 0, -0.4), ALONG, True),
]


def grid_arm(modules, gravity, softening):
    stack = [TABLE_ONE] * modules if isinstance(modules, int) else list(modules)
    return Manipulator(stack, gravity=gravity, stretch_softening=softening)


@pytest.fixture(scope='module')
def grid_references():
    """Cosserat tips of every grid case (the reference; about 2 s in all)."""
    tips = []
    for modules, pressures, force, gravity, softening in GRID_CASES:
        eq = grid_arm(modules, gravity, softening).solve_static(pressures, tip_force=force, method='cosserat')
        assert eq.converged, (modules, pressures, force, eq.message)
        tips.append(eq.tip_position)
    return tips


@pytest.mark.parametrize('method', SERIES_METHODS)
@pytest.mark.parametrize('points', sorted(GRID_BOUND))
def test_series_tip_error_against_cosserat_over_the_load_grid(grid_references, method, points):
    errors = []
    for (modules, pressures, force, gravity, softening), reference in zip(GRID_CASES, grid_references, strict=True):
        arm = grid_arm(modules, gravity, softening)
        eq = arm.solve_static(pressures, tip_force=force, method=method, points_per_module=points)
        assert eq.converged, (modules, pressures, force, eq.message)
        errors.append(np.linalg.norm(eq.tip_position - reference) / float(np.sum(arm.lengths)))
    worst = int(np.argmax(errors))
    assert errors[worst] <= GRID_BOUND[points], (errors[worst], GRID_CASES[worst])


# --- 11. shapes of the result ---------------------------------------------------------------------
def solve_stack(method, n_modules, points):
    pressures = np.tile([60 * KPA, 0.0, 20 * KPA], n_modules)
    eq = robot(n_modules).solve_static(pressures, tip_force=(0.1, 0.0, 0.0), method=method,
                                       points_per_module=points)
    assert eq.converged, eq.message
    return eq


@pytest.mark.parametrize('method', ALL_METHODS)
@pytest.mark.parametrize('n_modules', [1, 2, 3])
@pytest.mark.parametrize('n', [2, 17])
def test_backbone_returns_n_points_from_the_base_to_the_tip(method, n_modules, n):
    eq = solve_stack(method, n_modules, 3)
    assert eq.tip_position.shape == (3,)
    points = eq.backbone(n)
    assert points.shape == (n, 3)
    np.testing.assert_array_equal(points[0], 0.0)
    np.testing.assert_allclose(points[-1], eq.tip_position, rtol=0.0, atol=1e-15)
    assert eq.tip_position[2] > 0.9 * n_modules * TABLE_ONE.length


@pytest.mark.parametrize('method', ['ritz', 'ritz_galerkin', 'cosserat', 'constant_curvature'])
@pytest.mark.parametrize('n_modules', [1, 2, 3])
@pytest.mark.parametrize('points, q_per_module', [(3, 6), (4, 9), (5, 12)])
def test_q_holds_three_coordinates_per_series_node_of_every_module(method, n_modules, points, q_per_module):
    assert solve_stack(method, n_modules, points).q.shape == (q_per_module * n_modules,)
