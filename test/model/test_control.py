"""Tests of Eq. 23 control and observation (flop_ros.model.control); short 1 kHz horizons."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from flop_ros.model import ConfigError, Manipulator, ModuleParams
from flop_ros.model.control import (
    CircleReference,
    ConfigurationController,
    ConfigurationParams,
    ControllerParams,
    ForceObserver,
    ModelTerms,
    ObserverParams,
    TipController,
    augmented_solve,
    bounded_lsq,
    bounded_task_solve,
    make_plant,
    run_tip_tracking,
    transmission_zeros,
)
from flop_ros.model.dynamics import RitzSystem

KPA = 1e3
MM = 1e-3
P_MAX = 150 * KPA
#: the circle of the tests and the bench: 5 mm radius at the height the 75 kPa common mode gives
CIRCLE = CircleReference(radius=5 * MM, period=3.0, ramp=1.0)


@pytest.fixture(scope='module')
def robot():
    return Manipulator([ModuleParams.stiff_flop()])


def lateral_rms(run, t_from):
    m = run.t >= t_from
    err = np.linalg.norm((run.tip - run.reference)[m, :2], axis=1)
    return float(np.sqrt(np.mean(err**2))), float(np.max(err))


# --- the Eq. 23 core -------------------------------------------------------------------------------

@pytest.mark.parametrize('n_modules', [1, 2])
def test_forward_task_reproduces_eom(n_modules):
    """A1 = 0, A2 = I, b = inputs: q_ddot = M^-1 Q(q, v, loads(p, f, tau))."""
    system = RitzSystem(Manipulator([ModuleParams.stiff_flop()] * n_modules))
    terms = ModelTerms(system)
    rng = np.random.default_rng(n_modules)
    q = system.straight_q() + 3e-4 * rng.standard_normal(system.n_q)
    v = 1e-2 * rng.standard_normal(system.n_q)
    p = rng.uniform(0, 100 * KPA, 3 * n_modules)
    f, tau = rng.normal(0, 0.2, 3), rng.normal(0, 2e-3, 3)
    zero_loads = np.zeros(6 + 3 * n_modules)
    base = system.evaluate(q, v, zero_loads)
    # the input matrices by exact differences (Q is linear in the loads vector)
    cols = []
    for per in (terms.per_pressure, terms.per_force, terms.per_torque):
        for j in range(per.shape[1]):
            cols.append(system.evaluate(q, v, per[:, j]).force - base.force)
    b_in = np.column_stack(cols)
    u = np.concatenate([p, f, tau])
    n_u = u.shape[0]
    qdd, u_out = augmented_solve(base.mass, base.force, b_in, np.zeros((n_u, system.n_q)), np.eye(n_u), u)
    expected = np.linalg.solve(base.mass, system.evaluate(q, v, system.loads(p, f, tau)).force)
    np.testing.assert_allclose(qdd, expected, rtol=1e-9, atol=1e-9 * np.max(np.abs(expected)))
    np.testing.assert_allclose(u_out, u)


def test_augmented_solve_shapes_are_checked():
    with pytest.raises(ConfigError, match='inconsistent shapes'):
        augmented_solve(np.eye(3), np.zeros(3), np.zeros((3, 2)), np.zeros((2, 3)), np.eye(3), np.zeros(2))


def test_estimation_task_recovers_force(robot):
    """The estimation form: known p, unknown f constrained by the tip acceleration it causes."""
    system = RitzSystem(robot)
    terms = ModelTerms(system)
    rng = np.random.default_rng(5)
    q = system.straight_q() + 3e-4 * rng.standard_normal(system.n_q)
    v = 1e-2 * rng.standard_normal(system.n_q)
    p, f = np.array([30, 60, 10]) * KPA, np.array([0.15, -0.05, 0.3])
    t = terms.at(q, v, p, None, None, want_force=True)
    qdd = np.linalg.solve(t.mass, system.evaluate(q, v, system.loads(p, f)).force)
    rows = np.zeros((3, system.n_q))
    rows[:, terms.tip] = np.eye(3)
    qdd_hat, f_hat = augmented_solve(t.mass, t.h, t.force, rows, np.zeros((3, 3)), rows @ qdd)
    np.testing.assert_allclose(f_hat, f, atol=1e-9)
    np.testing.assert_allclose(qdd_hat, qdd, atol=1e-9 * np.max(np.abs(qdd)))


def test_bounded_lsq_matches_scipy():
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(2, 7))
        a = rng.standard_normal((n + 2, n))
        b = 3.0 * rng.standard_normal(n + 2)
        lo, hi = -rng.uniform(0.1, 1.0, n), rng.uniform(0.1, 1.0, n)
        x, _ = bounded_lsq(a, b, lo, hi, x0=rng.uniform(lo, hi))
        ref = lsq_linear(a, b, bounds=(lo, hi), method='bvls').x
        assert np.all(x >= lo) and np.all(x <= hi)
        cost, cost_ref = np.sum((a @ x - b) ** 2), np.sum((a @ ref - b) ** 2)
        assert cost <= cost_ref * (1 + 1e-9) + 1e-12


def test_bounded_task_solve_reports_infeasible_without_raising(robot):
    system = RitzSystem(robot)
    terms = ModelTerms(system)
    q, v = system.straight_q(), np.zeros(system.n_q)
    t = terms.at(q, v, want_pressure=True)
    rows = np.zeros((2, system.n_q))
    rows[[0, 1], [terms.tip.start, terms.tip.start + 1]] = 1.0
    lo, hi = np.zeros(3), np.full(3, P_MAX)
    cm = np.full((1, 3), 1 / 3)
    ok = bounded_task_solve(t.mass, t.h, t.pressure, rows, np.array([5.0, 0.0]), lo, hi, cm, [75 * KPA], 0.01)
    assert ok.feasible and not ok.saturated and ok.residual < 1e-6
    bad = bounded_task_solve(t.mass, t.h, t.pressure, rows, np.array([5e3, 0.0]), lo, hi, cm, [75 * KPA], 0.01)
    assert not bad.feasible and bad.saturated and bad.residual > 1.0
    assert np.all(bad.inputs >= 0.0) and np.all(bad.inputs <= P_MAX)


# --- tip-position control ----------------------------------------------------------------------------

def test_controller_tracks_circle_nominal(robot):
    """With a matched model the circle is tracked to micrometres; the robust default (model at E 0.95) to 0.2 mm."""
    run = run_tip_tracking(make_plant(), TipController(robot, ControllerParams(model_youngs_scale=1.0)), CIRCLE, 3.0)
    assert run.status == 'finished'
    rms, peak = lateral_rms(run, 1.5)
    assert rms < 0.02 * MM and peak < 0.05 * MM
    robust = run_tip_tracking(make_plant(), TipController(robot), CIRCLE, 3.0)
    assert robust.status == 'finished' and lateral_rms(robust, 1.5)[0] < 0.2 * MM
    assert np.all(run.command >= 0.0) and np.all(run.command <= P_MAX)
    assert np.all(run.feasible)
    # the chambers keep a margin: the common mode keeps all of them positive
    assert run.command.min() > 15 * KPA and run.command.max() < P_MAX - 15 * KPA


@pytest.mark.parametrize('plant_kw', [
    {'youngs_scale': 0.9},
    {'youngs_scale': 1.1},
    {'tip_mass_scale': 1.2, 'pressure_lag': 0.02},
    {'youngs_scale': 0.9, 'tip_mass_scale': 1.2, 'pressure_lag': 0.02},
    {'youngs_scale': 1.1, 'tip_mass_scale': 1.2, 'pressure_lag': 0.02},
], ids=['E-10', 'E+10', 'mass+20_lag20ms', 'E-10_mass+20_lag20ms', 'E+10_mass+20_lag20ms'])
def test_controller_robust_plants_stay_stable(robot, plant_kw):
    run = run_tip_tracking(make_plant(**plant_kw), TipController(robot), CIRCLE, 3.0)
    assert run.status == 'finished'
    rms, _ = lateral_rms(run, 1.5)
    assert rms < 0.5 * MM
    assert np.all(run.command >= 0.0) and np.all(run.command <= P_MAX)
    assert np.all(run.feasible[run.t > 0.1])


def test_infeasible_setpoint_reported_no_windup(robot):
    """Far outside the workspace: infeasible, pressures in bounds, the integral frozen, quick recovery."""
    home, far = np.array([2 * MM, 0.0, 0.0]), np.array([30 * MM, 10 * MM, 0.0])

    def reference(t):
        return (far if 0.3 <= t < 1.3 else home), None, None

    recovery = {}
    for mode in ('freeze', 'none'):
        ctl = TipController(robot, ControllerParams(anti_windup=mode))
        plant = make_plant()
        p0 = np.full(3, 75 * KPA)
        plant.settle(p0)
        ctl.reset(p0)
        infeasible, integral_before, integral_after, err = [], None, None, []
        for i in range(2600):
            t = i * 1e-3
            pos, _, _ = reference(t)
            out = ctl.update(t, plant.q, plant.v, pos)
            assert np.all(out.pressures >= 0.0) and np.all(out.pressures <= P_MAX)
            if 0.35 <= t < 1.3:
                infeasible.append(not out.feasible)
            if i == 299:
                integral_before = out.integral
            if i == 1299:
                integral_after = out.integral
            plant.step(1e-3, out.pressures)
            err.append(np.linalg.norm(plant.tip_position[:2] - home[:2]))
        err = np.array(err)
        bad = np.nonzero(err[1300:] > 0.1 * MM)[0]
        recovery[mode] = (bad[-1] + 1) * 1e-3 if len(bad) else 0.0
        wound = ctl.params.ki * np.max(np.abs(integral_after - integral_before))  # [m/s^2]
        if mode == 'freeze':
            assert np.mean(infeasible) > 0.95
            # it integrates only over the few feasible ticks while the prefiltered setpoint starts to move
            assert wound < 5.0
            assert np.max(err[1800:]) < 0.1 * MM  # back within 0.1 mm 0.5 s after the return
        else:
            assert wound > 100.0  # without anti-windup it runs into the integral limit (200 m/s^2)
    assert recovery['freeze'] < 0.5
    assert recovery['freeze'] < recovery['none']


@pytest.mark.parametrize('youngs_scale', [0.9, 1.0, 1.1], ids=['E-10', 'E', 'E+10'])
def test_tip_force_control_known_position(robot, youngs_scale):
    """Force rows: the tip pressed into a 300 N/m contact reaches the force setpoint (20 ms lag plant, E +-10 %).

    The contact force is sampled once per tick and held over the plant step, as a real sensor loop would:
    its half-step delay is negative damping (k dt / 2) the force mode's damping injection must beat.
    """
    k_env = 300.0
    plant = make_plant(youngs_scale=youngs_scale, pressure_lag=0.02)
    ctl = TipController(robot, ControllerParams(mode='force', force_axes='x'))
    p0 = np.full(3, 75 * KPA)
    plant.settle(p0)
    ctl.reset(p0)
    f_sp = np.array([-0.1, 0.0, 0.0])  # the contact pushes back on the arm with 0.1 N along -x
    forces = []
    for i in range(1500):
        t = i * 1e-3
        f_env = np.array([-k_env * plant.tip_position[0], 0.0, 0.0])
        out = ctl.update(t, plant.q, plant.v, np.zeros(3), np.zeros(3), np.zeros(3), force_setpoint=f_sp,
                         measured_force=f_env)
        assert np.all(out.pressures >= 0.0) and np.all(out.pressures <= P_MAX)
        plant.step(1e-3, out.pressures, f_env)
        forces.append(f_env[0])
    np.testing.assert_allclose(np.mean(forces[-200:]), -0.1, rtol=0.03)
    assert np.ptp(forces[-200:]) < 0.02  # settled, not ringing (the old PI loop rang up to +-7 N)
    assert abs(plant.tip_position[1]) < 0.05 * MM


def test_mid_node_exact_inversion_is_refused_with_its_zeros(robot):
    """Eq. 23 on a mid point or a junction has right-half-plane zeros: refused, naming them."""
    with pytest.raises(ConfigError, match=r'non-minimum phase: transmission zeros \+147\+0j'):
        TipController(robot, ControllerParams(node=(0, 1), model_youngs_scale=1.0))
    two = Manipulator([ModuleParams.stiff_flop()] * 2)
    with pytest.raises(ConfigError, match=r'\+711\+0j, \+711\+0j, \+621\+0j, \+621\+0j rad/s'):
        TipController(two, ControllerParams(node=(0, 2), model_youngs_scale=1.0))  # a real pair: the sign is kept
    for ctl in (TipController(robot), TipController(two)):  # the tips are minimum phase
        assert np.all(ctl.zeros.real <= 1e-3 * np.abs(ctl.zeros))


def test_transmission_zeros_of_the_mid_point_are_its_unstable_zero_dynamics(robot):
    """The +147 rad/s zero is what exact inversion does: the mid node held, the free tip diverges at that rate."""
    lin = TipController(robot, ControllerParams(model_youngs_scale=1.0)).linearisation
    system = RitzSystem(robot)
    mid = system.series.node_index(0, 1)
    rows = np.zeros((2, system.n_q))
    rows[[0, 1], [mid.start, mid.start + 1]] = 1.0
    zeros = transmission_zeros(lin, rows)
    np.testing.assert_allclose(zeros[:2].real, 147.0, rtol=0.01)
    # the zero dynamics directly: lateral x with the mid node's x pinned (q_mid_x = 0 for all t): the tip's x
    # and the pressure that pins the mid node are the unknowns, M q_dd = K q + D q_d + C_p P u
    ix, it = mid.start, system.series.node_index(0, 2).start
    b = lin.pressure @ lin.directions[:, 0]
    m, k, d = lin.mass, lin.stiffness, lin.damping
    # row ix fixes u, row it then gives the tip's 2nd-order ODE: m_tt x'' = k_tt x + d_tt x' + b_t u(x, x', x'')
    u = np.array([m[ix, it], -d[ix, it], -k[ix, it]]) / b[ix]  # u = (m_it x'' - d_it x' - k_it x) / b_i
    poly = np.array([m[it, it], -d[it, it], -k[it, it]]) - b[it] * u
    assert np.max(np.roots(poly).real) == pytest.approx(zeros[0].real, rel=0.05)


CONFIG_PLANTS = [({}, 'nominal'), ({'youngs_scale': 0.9}, 'E-10'), ({'youngs_scale': 1.1}, 'E+10'),
                 ({'youngs_scale': 0.9, 'tip_mass_scale': 1.2, 'pressure_lag': 0.02}, 'E-10_mass+20_lag20ms')]


def node_error(run, t_from):
    m = run.t >= t_from
    err = np.linalg.norm((run.extra['nodes'][:, 0] - run.reference)[m, :2], axis=1)
    return float(np.sqrt(np.mean(err**2))), float(np.max(err))


@pytest.mark.parametrize('plant_kw', [kw for kw, _ in CONFIG_PLANTS], ids=[name for _, name in CONFIG_PLANTS])
def test_configuration_control_one_module_mid_point_circle(robot, plant_kw):
    """One module's mid point on a 1.25 mm circle (the tip on ~5 mm): quasi-static through the tip task."""
    ctl = ConfigurationController(robot)
    assert ctl.static_map[0, 0] == pytest.approx(4.04, abs=0.01) and ctl.outer_gain == pytest.approx(9.45, abs=0.1)
    run = run_tip_tracking(make_plant(**plant_kw), ctl, CircleReference(radius=1.25 * MM), 2.5)
    assert run.status == 'finished'
    rms, peak = node_error(run, 1.5)
    assert rms < 0.03 * MM and peak < 0.05 * MM  # measured 0.006 to 0.019 mm
    assert np.all(run.command >= 0.0) and np.all(run.command <= P_MAX) and np.all(run.feasible)
    tip_radius = np.linalg.norm(run.tip[run.t >= 1.5, :2], axis=1)
    assert np.all(np.abs(tip_radius - 5.05 * MM) < 0.15 * MM)  # the tip goes where the mid point needs it


def test_configuration_control_one_module_mid_point_step(robot):
    """A 1 mm mid-point step: settled within 0.5 s, no windup, pressures inside the bounds."""
    target = np.array([0.8, 0.6, 0.0]) * MM
    run = run_tip_tracking(make_plant(youngs_scale=0.9), ConfigurationController(robot),
                           lambda t: (target if t >= 0.1 else np.zeros(3), None, None), 1.0)
    err = np.linalg.norm(run.extra['nodes'][:, 0, :2] - target[:2], axis=1)
    assert np.max(err[run.t >= 0.6]) < 0.02 * MM
    assert np.all(run.command >= 0.0) and np.all(run.command <= P_MAX)


@pytest.mark.parametrize('youngs_scale', [0.9, 1.0, 1.1], ids=['E-10', 'E', 'E+10'])
def test_configuration_control_two_module_junction_step(youngs_scale):
    """The junction of two modules (the tip free, the modules sharing their bending): a 1 mm step settles."""
    two = Manipulator([ModuleParams.stiff_flop()] * 2)
    ctl = ConfigurationController(two, ConfigurationParams(node=(0, 2)))
    target = np.array([0.8, 0.6, 0.0]) * MM
    run = run_tip_tracking(make_plant(youngs_scale=youngs_scale, n_modules=2), ctl,
                           lambda t: (target if t >= 0.1 else np.zeros(3), None, None), 1.6)
    assert run.status == 'finished'
    err = np.linalg.norm(run.extra['nodes'][:, 0, :2] - target[:2], axis=1)
    assert np.max(err[run.t >= 1.1]) < 0.03 * MM
    assert np.all(run.command >= 0.0) and np.all(run.command <= P_MAX) and np.all(run.feasible)
    p = run.command[-1]
    np.testing.assert_allclose(p[3:] - p[:3], 0.0, atol=10.0)  # shared bending: module 1 copies module 0 [Pa]


def test_configuration_control_two_module_mid_point_circle():
    """The first module's mid point of two modules on a 0.25 mm circle (the tip on ~4.6 mm)."""
    two = Manipulator([ModuleParams.stiff_flop()] * 2)
    ctl = ConfigurationController(two)
    run = run_tip_tracking(make_plant(n_modules=2), ctl, CircleReference(radius=0.25 * MM), 2.5)
    rms, peak = node_error(run, 1.5)
    assert rms < 0.02 * MM and peak < 0.03 * MM  # measured 0.010 mm
    assert np.all(run.command >= 0.0) and np.all(run.command <= P_MAX) and np.all(run.feasible)


def test_configuration_params_validated(robot):
    with pytest.raises(ConfigError, match='inner.node'):
        ConfigurationParams(inner=ControllerParams(node=(0, 1)))
    with pytest.raises(ConfigError, match='node'):
        ConfigurationController(robot, ConfigurationParams(node=(1, 1)))
    with pytest.raises(ConfigError, match='a tenth of the node'):
        ConfigurationController(robot, ConfigurationParams(outer_gain=20.0))  # above 147 / 10


@pytest.mark.parametrize(('kw', 'match'), [
    ({'p_min': 10.0, 'p_max': 5.0}, 'p_min'),
    ({'axes': 'xq'}, 'axes'),
    ({'kp': -1.0}, 'kp'),
    ({'anti_windup': 'clamp'}, 'anti_windup'),
    ({'mode': 'force'}, 'force_axes'),
])
def test_controller_params_validated(kw, match):
    with pytest.raises(ConfigError, match=match):
        ControllerParams(**kw)


def test_controller_rejects_bad_state(robot):
    ctl = TipController(robot)
    with pytest.raises(ConfigError):
        ctl.update(0.0, np.zeros(5), np.zeros(6), np.zeros(3))
    with pytest.raises(ConfigError):
        ctl.update(0.0, ctl.system.straight_q(), np.zeros(6), [np.nan, 0.0, 0.0])


# --- the force observer ------------------------------------------------------------------------------

def observe(robot, force, duration=2.5, noise=0.02 * MM, youngs_scale=1.0, params=None, seed=1,
            pressures=(50 * KPA,) * 3):
    plant = make_plant(youngs_scale=youngs_scale)
    p = np.array(pressures, dtype=float)
    plant.settle(p, force(0.0))
    obs = ForceObserver(robot, params)
    obs.reset(pressures=p)
    rng = np.random.default_rng(seed)
    n = int(round(duration * 1e3))
    est, true = np.zeros((n, 3)), np.zeros((n, 3))
    for i in range(n):
        t = i * 1e-3
        out = obs.update(t, plant.tip_position + noise * rng.standard_normal(3), plant.applied)
        est[i], true[i] = out.force, force(t)
        plant.step(1e-3, p, force(t))
    return est[500:], true[500:], out


def test_observer_recovers_constant_lateral_force(robot):
    est, true, out = observe(robot, lambda t: np.array([0.2, -0.1, 0.0]))
    err = np.linalg.norm((est - true)[:, :2], axis=1)
    amplitude = np.linalg.norm([0.2, -0.1])
    assert np.sqrt(np.mean(err**2)) < 0.03 * amplitude
    assert abs(np.mean(est[:, 2])) < 0.02  # the axial reading: no axial force applied
    assert out.stiffness_sensitivity[2] > 5 * out.stiffness_sensitivity[0]  # axial conditioning is worse


@pytest.mark.parametrize(('estimator', 'limit'), [('split', 0.04), ('momentum', 0.07)])
def test_observer_recovers_sinusoidal_lateral_force(robot, estimator, limit):
    """0.5 Hz: the split estimate lags by the tip filter (~7.5 ms), the momentum observer by 1/K_O more
    (12.5 ms at 80 1/s): ~4 % of the amplitude in phase at 0.5 Hz, the price of seeing through the ring."""
    def force(t):
        return np.array([0.2 * np.sin(np.pi * t), 0.1 * np.cos(np.pi * t), 0.0])  # 0.5 Hz

    est, true, _ = observe(robot, force, params=ObserverParams(estimator=estimator))
    err = np.linalg.norm((est - true)[:, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) < limit * 0.2


@pytest.mark.parametrize('scale', [0.9, 1.1])
def test_observer_internal_mode_reads_force_over_stiffness_scale(robot, scale):
    """'internal': a plant with E * s reads ~f / s laterally (the axial mismatch is kept out, the lateral
    stiffness mismatch is not; the E-independent part of the balance, ~5 %, pulls it slightly toward f)."""
    params = ObserverParams(axial='internal')
    est, _, out = observe(robot, lambda t: np.array([0.2, 0.0, 0.0]), duration=1.5, noise=0.0,
                          youngs_scale=scale, params=params)
    ratio = np.mean(est[:, 0]) / 0.2
    assert abs(ratio - 1.0 / scale) < 0.015
    assert abs(ratio - 1.0) > 0.08  # a 10 % stiffness error is a ~10 % force error here
    assert out.youngs_scale == 1.0


@pytest.mark.parametrize(('scale', 'pressures'), [(0.9, (50 * KPA,) * 3), (1.1, (50 * KPA,) * 3),
                                                  (0.9, (80 * KPA, 20 * KPA, 50 * KPA))])
def test_observer_identifies_stiffness_scale(robot, scale, pressures):
    """'stiffness' (default): the pressure-driven stretch identifies E, so +-10 % E costs ~1 % laterally,
    also with a pressure bending moment (the scale is in the model, so its interior node follows the plant's)."""
    force = np.array([0.2, -0.1, 0.0])
    est, _, out = observe(robot, lambda t: force, duration=1.5, youngs_scale=scale, pressures=pressures)
    err = np.linalg.norm(est[:, :2] - force[:2], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.03 * np.linalg.norm(force[:2])
    assert abs(out.youngs_scale - scale) < 0.006
    assert abs(np.mean(est[:, 2])) < 0.02  # the axial residual after the identification


def test_observer_stiffness_scale_uses_axial_prior(robot):
    """An axial tip force is read as stiffness unless known: with axial_prior it is, and it is reported."""
    force = np.array([0.2, -0.1, 0.1])
    _, _, blind = observe(robot, lambda t: force, duration=1.5, noise=0.0, youngs_scale=0.9)
    est, _, out = observe(robot, lambda t: force, duration=1.5, noise=0.0, youngs_scale=0.9,
                          params=ObserverParams(axial_prior=0.1))
    assert blind.youngs_scale < 0.88  # s off by about -F_z / (axial elastic force ~3 N)
    assert abs(out.youngs_scale - 0.9) < 0.005
    assert np.max(np.abs(est[:, :2] - force[:2])) < 0.01 * 0.2 + 0.005
    assert abs(np.mean(est[:, 2]) - 0.1) < 0.01


def test_observer_stiffness_scale_stays_nominal_without_pressure(robot):
    """At 0 kPa only the weight stretches the arm: the nominal scale outweighs the reading."""
    _, _, out = observe(robot, lambda t: np.array([0.2, 0.0, 0.0]), duration=1.0, youngs_scale=0.9,
                        pressures=(0.0, 0.0, 0.0))
    assert abs(out.youngs_scale - 1.0) < 0.02


def test_observer_params_validated():
    with pytest.raises(ConfigError, match='axial'):
        ObserverParams(axial='ignore')
    with pytest.raises(ConfigError, match='cutoff'):
        ObserverParams(cutoff=0.0)
    with pytest.raises(ConfigError, match='scale_prior_force'):
        ObserverParams(scale_prior_force=-1.0)
