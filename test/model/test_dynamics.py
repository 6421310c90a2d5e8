"""Tests of the virtual-work ("Ritz") dynamics (flop_ros.model.dynamics), positions-only unless marked sheared."""

import dataclasses

import numpy as np
import pytest

from flop_ros.model import Manipulator, ModuleParams
from flop_ros.model.dynamics import RitzDynamics, RitzSystem, integrate_solve_ivp, simulate
from flop_ros.model.series import Series
from test.model.oracles import assert_forces_are_minus_energy_gradient, energy_history, near_state

KPA = 1e3
MM = 1e-3


def undamped(**overrides):
    return ModuleParams.stiff_flop(damping_linear=0.0, damping_angular=0.0, **overrides)


def rigid_static_tip(robot, pressures, force=(0.0, 0.0, 0.0), points=3):
    """Ritz-Galerkin statics made shear-rigid (lateral K_v huge): the Kirchhoff rod the dynamics models."""
    case = robot.load_case(pressures, force)
    kv = case.kv.copy()
    kv[:, :2] = 1e12
    eq = robot.series_grid(points).solve('ritz_galerkin', dataclasses.replace(case, kv=kv), None)
    assert eq.converged
    return eq


# --- series and kinematics ---------------------------------------------------------------------

@pytest.mark.parametrize('nodes', [2, 4])
def test_series_second_derivative(nodes):
    series = Series((0.044, 0.05), nodes)
    s = np.linspace(0.0, 0.044, 7)
    h = 1e-6
    for k in range(2):
        fd = (series.evaluate(k, s + h, 1) - series.evaluate(k, s - h, 1)) / (2 * h)
        np.testing.assert_allclose(series.evaluate(k, s, 2), fd, atol=1e-4 * np.max(np.abs(fd)))
    with pytest.raises(ValueError, match='derivative'):
        series.evaluate(0, s, 3)


@pytest.mark.parametrize(('n_modules', 'points'), [(1, 3), (1, 5), (2, 3), (2, 4)])
def test_kinematic_gradients_match_finite_differences(n_modules, points):
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    system = RitzSystem(robot, points)
    rng = np.random.default_rng(n_modules * 10 + points)
    q, v = near_state(system, rng), np.zeros(system.n_q)
    loads = system.loads(np.zeros(3 * n_modules))
    terms = system.evaluate(q, v, loads)

    def tangents(x):
        series = Series(tuple(robot.lengths), points - 1)
        s = 0.5 * 0.044 * (np.polynomial.legendre.leggauss(system.weights.shape[1])[0] + 1.0)
        a = np.array([series.evaluate(k, s, 1) @ x for k in range(n_modules)])
        return a / np.linalg.norm(a, axis=-1, keepdims=True)

    h = 1e-7
    for j in range(system.n_q):
        dq = h * np.eye(system.n_q)[j]
        plus, minus = system.evaluate(q + dq, v, loads), system.evaluate(q - dq, v, loads)
        np.testing.assert_allclose(terms.stretch_gradient[..., j], (plus.stretch - minus.stretch) / (2 * h),
                                   atol=1e-7 * np.max(np.abs(terms.stretch_gradient)))
        np.testing.assert_allclose(terms.curvature_gradient[..., j], (plus.curvature - minus.curvature) / (2 * h),
                                   atol=1e-7 * np.max(np.abs(terms.curvature_gradient)))
        np.testing.assert_allclose(terms.tangent_gradient[..., j], (tangents(q + dq) - tangents(q - dq)) / (2 * h),
                                   atol=1e-7 * np.max(np.abs(terms.tangent_gradient)))


@pytest.mark.parametrize(('damping', 'shear'), [('lumped', False), ('distributed', False), ('lumped', True)])
@pytest.mark.parametrize('n_modules', [1, 2])
def test_damping_matrix_is_minus_velocity_jacobian(n_modules, damping, shear):
    """Both forms: C = -dQ/dv at v = 0, symmetric, positive semi-definite; M positive definite."""
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    system = RitzSystem(robot, 4, damping=damping, shear=shear)
    q = near_state(system, np.random.default_rng(3))
    loads = system.loads(np.full(3 * n_modules, 2e4))
    zero = np.zeros(system.n_q)
    h = 1e-6
    # at v = 0 the velocity terms (quadratic in v) drop out of dQ/dv: dQ/dv = -C
    jac = np.array([(system.evaluate(q, h * e, loads).force - system.evaluate(q, -h * e, loads).force) / (2 * h)
                    for e in np.eye(system.n_q)]).T
    damping_matrix = system.evaluate(q, zero, loads).damping
    np.testing.assert_allclose(jac, -damping_matrix, atol=1e-8 * np.max(np.abs(damping_matrix)))
    np.testing.assert_allclose(damping_matrix, damping_matrix.T)
    assert np.all(np.linalg.eigvalsh(damping_matrix) > -1e-12 * np.max(np.abs(damping_matrix)))
    assert np.all(np.linalg.eigvalsh(system.evaluate(q, zero, loads).mass) > 0.0)


def test_distributed_damping_is_lumped_over_length():
    robot = Manipulator([ModuleParams.stiff_flop()])
    q = near_state(RitzSystem(robot), np.random.default_rng(4))
    lumped, distributed = RitzSystem(robot, damping='lumped'), RitzSystem(robot, damping='distributed')
    loads, zero = lumped.loads(np.zeros(3)), np.zeros(lumped.n_q)
    np.testing.assert_allclose(distributed.evaluate(q, zero, loads).damping,
                               lumped.evaluate(q, zero, loads).damping / 0.044, rtol=1e-12)


@pytest.mark.parametrize('axial_law', ['linear', 'neo_hookean'])
@pytest.mark.parametrize(('n_modules', 'points'), [(1, 3), (2, 3), (2, 5)])
def test_forces_are_minus_energy_gradient_in_planar_case(n_modules, points, axial_law):
    """Softening off, planar: Q(q, 0) = -dU/dq with U = elastic + pressure + gravity + tip-load potential."""
    robot = Manipulator([undamped()] * n_modules, gravity=(0.0, 0.0, 9.81), stretch_softening=False)
    dyn = RitzDynamics(robot, points, axial_law=axial_law)
    q = near_state(dyn.system, np.random.default_rng(5), planar=True)
    pressures = np.zeros(3 * n_modules)
    pressures[0::3] = [90 * KPA, 40 * KPA][:n_modules]
    assert_forces_are_minus_energy_gradient(dyn, q, pressures, (0.1, 0.0, 0.3), rtol=1e-7)


def test_tip_torque_does_virtual_work_on_tip_rotation():
    """Q_M . dq = M . (t_tip x dt_tip): the torque's work on the virtual rotation of the tip tangent."""
    robot = Manipulator([ModuleParams.stiff_flop()] * 2)
    system = RitzSystem(robot, 3)
    rng = np.random.default_rng(6)
    q, zero = near_state(system, rng), np.zeros(system.n_q)
    pressures = np.array([50, 0, 10, 0, 30, 0]) * KPA
    torque = np.array([3e-3, -2e-3, 1e-3])
    q_torque = (system.evaluate(q, zero, system.loads(pressures, tip_torque=torque)).force
                - system.evaluate(q, zero, system.loads(pressures)).force)
    h = 1e-7
    tangent = system.tip_frame(q)[:, 2]
    for _ in range(5):
        dq = rng.standard_normal(system.n_q)
        dt = (system.tip_frame(q + h * dq)[:, 2] - system.tip_frame(q - h * dq)[:, 2]) / (2 * h)
        assert q_torque @ dq == pytest.approx(torque @ np.cross(tangent, dt), rel=1e-6)


# --- statics agreement -------------------------------------------------------------------------

def test_design_worked_example():
    """DESIGN.md section 2: 100 kPa on input 1, gravity and softening off: tip (-5.608, 0, 44.896) mm."""
    robot = Manipulator([ModuleParams.stiff_flop()], gravity=(0, 0, 0), stretch_softening=False)
    eq = RitzDynamics(robot, 5).equilibrium([100 * KPA, 0.0, 0.0])
    assert eq.converged
    np.testing.assert_allclose(eq.tip_position / MM, [-5.608, 0.0, 44.896], atol=5e-4)
    eq3 = RitzDynamics(robot, 3).equilibrium([100 * KPA, 0.0, 0.0])
    assert np.linalg.norm(eq3.tip_position / MM - [-5.608, 0.0, 44.896]) < 0.03  # 3-point series error


@pytest.mark.parametrize(('n_modules', 'points', 'tol_mm'), [(1, 3, 0.05), (1, 5, 1e-3), (2, 3, 0.25), (2, 5, 1e-3)])
@pytest.mark.parametrize('pressures', [(100, 0, 0), (60, 20, 0), (0, 30, 70)])
def test_pressure_only_equilibrium_matches_statics(n_modules, points, tol_mm, pressures):
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules, gravity=(0, 0, 0), stretch_softening=False)
    p = np.concatenate([np.roll(pressures, k) for k in range(n_modules)]) * KPA
    eq = RitzDynamics(robot, points).equilibrium(p)
    assert eq.converged and eq.residual <= 1e-9
    gap = np.linalg.norm(eq.tip_position - rigid_static_tip(robot, p, points=points).tip_position)
    assert gap < tol_mm * MM


@pytest.mark.parametrize('softening', [False, True])
@pytest.mark.parametrize(('pressures', 'force'), [((80, 0, 0), (0.01, 0.0, 0.0)), ((0, 50, 20), (0.0, 0.01, 0.02)),
                                                  ((0, 0, 0), (0.05, 0.0, -0.05))])
def test_loaded_equilibrium_matches_shear_rigid_statics(softening, pressures, force):
    """Gravity along the backbone, small tip loads, 1 module, 3 points."""
    robot = Manipulator([ModuleParams.stiff_flop()], gravity=(0, 0, 9.81), stretch_softening=softening)
    p = np.array(pressures) * KPA
    eq = RitzDynamics(robot).equilibrium(p, force)
    assert eq.converged
    gap = np.linalg.norm(eq.tip_position - rigid_static_tip(robot, p, force).tip_position)
    assert gap < 0.05 * MM


def test_lateral_load_shows_the_missing_shear_compliance():
    """A Kirchhoff rod: 0.1 N lateral is stiffer than the sheared statics by about L/(G a) per newton."""
    module = ModuleParams.stiff_flop()
    robot = Manipulator([module], gravity=(0, 0, 0), stretch_softening=False)
    eq = RitzDynamics(robot, 5).equilibrium(np.zeros(3), (0.1, 0.0, 0.0))
    sheared = robot.solve_static(np.zeros(3), (0.1, 0.0, 0.0), points_per_module=5)
    shear_compliance = module.length / (module.shear_modulus * module.area)
    assert sheared.tip_position[0] - eq.tip_position[0] == pytest.approx(0.1 * shear_compliance, rel=0.02)


def test_tip_orientation_and_backbone():
    robot = Manipulator([ModuleParams.stiff_flop()] * 2, gravity=(0, 0, 0), stretch_softening=False)
    p = np.array([60, 0, 0, 0, 40, 0]) * KPA
    dyn = RitzDynamics(robot, 5)
    dyn.reset(dyn.equilibrium(p).q)
    static = rigid_static_tip(robot, p, points=5)
    quat, ref = dyn.tip_orientation, static.tip_orientation
    assert min(np.linalg.norm(quat - ref), np.linalg.norm(quat + ref)) < 1e-4
    points = dyn.backbone(30)
    assert points.shape == (30, 3)
    np.testing.assert_allclose(points[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(points[-1], dyn.tip_position, atol=1e-12)
    np.testing.assert_allclose(points, static.backbone(30), atol=0.01 * MM)  # 5-point series error


# --- energy ------------------------------------------------------------------------------------

def planar_loads(n_modules):
    pressures = np.zeros(3 * n_modules)
    pressures[0::3] = 80 * KPA
    return pressures, np.array([0.05, 0.0, 0.1])


@pytest.mark.parametrize(('n_modules', 'axial_law'), [(1, 'linear'), (2, 'linear'), (1, 'neo_hookean')])
def test_energy_conserved_without_damping(n_modules, axial_law):
    robot = Manipulator([undamped()] * n_modules, gravity=(0, 0, 9.81), stretch_softening=False)
    dyn = RitzDynamics(robot, 3, method='rk4', axial_law=axial_law)
    pressures, force = planar_loads(n_modules)
    energies, kinetic = energy_history(dyn, pressures, force, 1e-5, 20000, 200)  # 0.2 s from straight rest
    assert max(kinetic) > 1e-3  # the motion is real
    assert np.max(np.abs(np.array(energies) - energies[0])) < 1e-6 * max(kinetic)
    np.testing.assert_allclose(dyn.q[1::3], 0.0, atol=1e-12)  # stays planar


@pytest.mark.parametrize(('method', 'dt'), [('rk4', 1e-5), ('implicit_euler', 1e-3), ('rosenbrock2', 1e-3)])
def test_energy_decays_monotonically_with_damping(method, dt):
    robot = Manipulator([ModuleParams.stiff_flop()] * 2, gravity=(0, 0, 9.81), stretch_softening=False)
    dyn = RitzDynamics(robot, 3, method=method)
    pressures, force = planar_loads(2)
    sample = max(1, round(1e-3 / dt))
    energies, _ = energy_history(dyn, pressures, force, dt, round(0.2 / dt), sample)
    assert np.all(np.diff(energies) < 0.0)


def test_energy_refuses_softening():
    dyn = RitzDynamics(Manipulator([ModuleParams.stiff_flop()], stretch_softening=True))
    with pytest.raises(ValueError, match='stretch_softening'):
        dyn.energy(np.zeros(3))


# --- time integration --------------------------------------------------------------------------

@pytest.mark.parametrize(('n_modules', 'damping'), [(1, 'lumped'), (2, 'distributed')])
def test_long_simulation_comes_to_rest_at_equilibrium(n_modules, damping):
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    # implicit Euler: its numerical damping lets the almost undamped 46 Hz axial mode (Table I damping,
    # decay time ~34 s) settle within the run; ROS2 keeps it ringing, as the physics does
    dyn = RitzDynamics(robot, 3, damping=damping, method='implicit_euler')
    pressures = np.tile([60 * KPA, 20 * KPA, 0.0], n_modules)
    force = (0.02, -0.01, 0.0)
    eq = dyn.equilibrium(pressures, force)
    assert eq.converged
    for _ in range(3000):  # from the straight arm at rest
        dyn.step(1e-3, pressures, force)
    assert np.max(np.abs(dyn.q - eq.q)) < 1e-6
    assert np.max(np.abs(dyn.v)) < 1e-4


def test_simulate_starts_at_rest_in_equilibrium():
    robot = Manipulator([ModuleParams.stiff_flop()] * 2)
    pressures = np.array([[50 * KPA, 0, 0], [0, 0, 30 * KPA]])
    traj = simulate(robot, 0.1, pressures, tip_force=(0.0, 0.02, 0.0))
    assert traj.status == 'finished'
    assert traj.t.shape == (101,) and traj.q.shape == (101, 12) and traj.tip_position.shape == (101, 3)
    assert traj.t[-1] == pytest.approx(0.1)
    assert np.max(np.abs(traj.q - traj.q[0])) < 1e-9


def test_simulate_with_functions_of_time():
    robot = Manipulator([ModuleParams.stiff_flop()])
    traj = simulate(robot, 0.0255, lambda t: [1e5 * (t >= 0.01), 0.0, 0.0], tip_torque=lambda t: (0.0, 0.0, 0.0))
    assert traj.t.shape == (27,) and traj.t[-1] == pytest.approx(0.0255)
    assert np.max(np.abs(traj.q[:11] - traj.q[0])) < 1e-10  # the step arrives at t = 10 ms
    assert traj.tip_position[-1, 0] < -1e-3  # input 1 bends toward -x


def test_rosenbrock2_converges_at_second_order():
    robot = Manipulator([ModuleParams.stiff_flop()])
    q0 = RitzDynamics(robot).equilibrium(np.zeros(3)).q
    pressures = [50 * KPA, 0.0, 0.0]
    reference = simulate(robot, 0.02, pressures, q0=q0, dt=2.5e-6, method='rk4').q[-1]
    errors = [np.max(np.abs(simulate(robot, 0.02, pressures, q0=q0, dt=dt, method='rosenbrock2').q[-1] - reference))
              for dt in (1e-4, 5e-5, 2.5e-5)]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 3.5) & (ratios < 4.6)), ratios  # measured 4.07, 4.15


def _step_response_tips(dyn, dt, n_steps, every=1):
    """Tip positions [m] every `every` steps of dt after a 100 kPa step on input 1 of each module, from rest."""
    n_modules = dyn.system.n_modules
    dyn.reset(dyn.equilibrium(np.zeros(3 * n_modules)).q)
    pressures = np.tile([100 * KPA, 0.0, 0.0], n_modules)
    tips = []
    for i in range(n_steps):
        dyn.step(dt, pressures)
        if i % every == every - 1:
            tips.append(dyn.tip_position)
    return np.array(tips)


@pytest.mark.parametrize(('n_modules', 'shear'), [(1, False), (2, False), (1, True)])
def test_default_stepper_is_driver_grade_at_1ms(n_modules, shear):
    """The default stepper (ROS2 in 0.5 ms substeps, 1/3 ms sheared) at a 1 ms period stays within 0.15 mm
    of fine RK4 over the 0.3 s after a 100 kPa step, when the lightly damped 46 Hz axial mode rings; one
    ROS2 step per period does not (3 points)."""
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    h = 5e-6 if shear else 2e-5  # RK4 within its stability limit (the sheared form's fast shear modes)
    fine = RitzDynamics(robot, method='rk4', max_substep=None, shear=shear)
    reference = _step_response_tips(fine, h, round(0.3 / h), every=round(1e-3 / h))
    deviation = np.max(np.linalg.norm(_step_response_tips(RitzDynamics(robot, shear=shear), 1e-3, 300) - reference,
                                      axis=1))
    assert deviation <= 0.15 * MM  # measured 0.138 mm (one module), 0.073 mm (two), sheared 0.077 mm
    one_step = RitzDynamics(robot, max_substep=None, shear=shear)
    assert np.max(np.linalg.norm(_step_response_tips(one_step, 1e-3, 300) - reference, axis=1)) > 1.5 * deviation


def test_implicit_euler_converges_at_first_order():
    robot = Manipulator([ModuleParams.stiff_flop()])
    q0 = RitzDynamics(robot).equilibrium(np.zeros(3)).q
    pressures = [50 * KPA, 0.0, 0.0]
    reference = simulate(robot, 0.04, pressures, q0=q0, dt=2e-5, method='rk4').q[-1]
    errors = [np.max(np.abs(simulate(robot, 0.04, pressures, q0=q0, dt=dt, method='implicit_euler',
                                     max_substep=None).q[-1] - reference)) for dt in (2e-3, 1e-3, 5e-4, 2.5e-4)]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), ratios  # measured 1.90, 1.84, 1.96
    assert errors[1] < 0.5 * MM


@pytest.mark.parametrize('method', ['rosenbrock2', 'implicit_euler'])
@pytest.mark.parametrize('damping', ['lumped', 'distributed'])
@pytest.mark.parametrize('points', [3, 4, 5])
@pytest.mark.parametrize('n_modules', [1, 2])
def test_implicit_methods_stable_at_1ms(n_modules, points, damping, method):
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    pressures = np.zeros(3 * n_modules)
    pressures[0], pressures[-2] = 100 * KPA, 60 * KPA
    traj = simulate(robot, 2.0, lambda t: pressures * (t >= 0.1), dt=1e-3, points_per_module=points,
                    damping=damping, method=method, max_substep=None)  # one step per ms: the stiff case
    assert traj.status == 'finished' and traj.t.shape == (2001,)
    assert np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.v))
    assert np.max(np.abs(traj.q)) < 0.1 * n_modules and np.max(np.abs(traj.v)) < 1.0


def test_rk4_and_implicit_euler_agree_with_solve_ivp():
    robot = Manipulator([ModuleParams.stiff_flop()])
    dyn = RitzDynamics(robot)
    system = dyn.system
    pressures, force = [40 * KPA, 0.0, 10 * KPA], (0.0, 0.01, 0.0)
    q0 = dyn.equilibrium(np.zeros(3)).q
    loads = system.loads(pressures, force)
    result = integrate_solve_ivp(system, (0.0, 0.02), np.concatenate([q0, np.zeros(system.n_q)]),
                                 lambda t: loads, method='Radau', rtol=1e-9, atol=1e-12, t_eval=np.array([0.02]))
    assert result.status == 0
    rk4 = simulate(robot, 0.02, pressures, force, q0=q0, dt=2e-5, method='rk4').q[-1]
    implicit = simulate(robot, 0.02, pressures, force, q0=q0, dt=1e-4).q[-1]
    np.testing.assert_allclose(rk4, result.y[:system.n_q, -1], atol=1e-8)
    np.testing.assert_allclose(implicit, result.y[:system.n_q, -1], atol=0.05 * MM)


# --- failures and validation -------------------------------------------------------------------

def test_degenerate_state_fails():
    dyn = RitzDynamics(Manipulator([ModuleParams.stiff_flop()]))
    dyn.reset(q=np.zeros(dyn.system.n_q))
    dyn.step(1e-3, np.zeros(3))
    assert dyn.status == 'failed' and 'degenerate' in dyn.message
    with pytest.raises(RuntimeError):
        dyn.step(1e-3, np.zeros(3))
    dyn.reset()
    dyn.step(1e-3, np.zeros(3))
    assert dyn.status == 'running'


@pytest.mark.parametrize(('kwargs', 'name'), [
    ({'dt': 0.0}, 'dt'), ({'dt': float('nan')}, 'dt'), ({'dt': 'fast'}, 'dt'),
    ({'pressures': np.zeros(4)}, 'pressures'), ({'pressures': np.zeros((3, 2))}, 'pressures'),
    ({'pressures': [0.0, np.nan, 0.0, 0.0, 0.0, 0.0]}, 'pressures'),
    ({'pressures': np.array([[0.0, 0.0, 0.0], [0.0, np.inf, 0.0]])}, 'pressures'),
    ({'tip_force': (0.0, 0.0)}, 'tip_force'), ({'tip_force': (0.0, np.nan, 0.0)}, 'tip_force'),
    ({'tip_torque': np.zeros((3, 1))}, 'tip_torque'), ({'tip_torque': (np.inf, 0.0, 0.0)}, 'tip_torque'),
    # float64 arrays and float dt go to the compiled stepper unchecked: it must report them
    ({'dt': -1e-3}, 'dt'), ({'dt': float('inf')}, 'dt'), ({'dt': 10.0}, 'dt'),  # 10 s: > MAX_SUBSTEPS substeps
    ({'pressures': np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0])}, 'pressures'),
    ({'tip_force': np.array([0.0, np.nan, 0.0])}, 'tip_force'),
    ({'tip_torque': np.array([0.0, 0.0, -np.inf])}, 'tip_torque'),
])
def test_bad_step_inputs_raise_value_error(kwargs, name):
    dyn = RitzDynamics(Manipulator([ModuleParams.stiff_flop()] * 2))
    args = {'dt': 1e-3, 'pressures': np.zeros(6)} | kwargs
    y0, t0 = np.concatenate([dyn.q, dyn.v]), dyn.t
    with pytest.raises(ValueError, match=name):
        dyn.step(**args)
    assert dyn.status == 'running' and dyn.t == t0
    np.testing.assert_array_equal(np.concatenate([dyn.q, dyn.v]), y0)


def _input_forms(base):
    """The forms a caller may pass for one input: float64 flat, (n_modules, 3), list, nested list, tuple, int,
    float32 (exact values), read-only and strided arrays."""
    read_only = base.copy()
    read_only.flags.writeable = False
    grid = base.reshape(-1, 3)
    return [base, grid, list(base), grid.tolist(), tuple(base.tolist()), base.astype(np.int64),
            base.astype(np.float32), read_only, np.repeat(base, 2)[::2]]


@pytest.mark.parametrize(('n_modules', 'shear'), [(1, False), (2, False), (1, True), (2, True)])
def test_every_input_form_steps_bit_identically(n_modules, shear):
    """Every form of the pressures and the tip load (`_input_forms`) gives the float64 path's state exactly."""
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    base = np.tile([100e3, 0.0, 60e3], n_modules)
    force = np.array([0.0, 0.25, -0.5])
    force_forms = [force, list(force), tuple(force.tolist()), force.astype(np.float32)]
    states = []
    for i, pressures in enumerate(_input_forms(base)):
        dyn = RitzDynamics(robot, shear=shear)
        for _ in range(3):
            dyn.step(1e-3, pressures, tip_force=force_forms[i % len(force_forms)])
        states.append(np.concatenate([dyn.q, dyn.v]))
        assert dyn.t == pytest.approx(3e-3)
    for state in states[1:]:
        np.testing.assert_array_equal(state, states[0])
    assert np.linalg.norm(states[0][:dyn.system.n_q] - dyn.system.straight_q()) > 1e-6


@pytest.mark.parametrize('shear', [False, True])
def test_simulate_takes_every_input_form_alike(shear):
    """Constants of any form, and functions returning any form, give one trajectory bit for bit."""
    robot = Manipulator([ModuleParams.stiff_flop()])
    base = np.array([60e3, 0.0, 0.0])
    runs = [robot.simulate(0.01, form, dt=1e-3, shear=shear) for form in _input_forms(base)[:5]]
    runs.append(robot.simulate(0.01, lambda t: [[60e3, 0, 0]], tip_force=lambda t: (0, 0, 0), dt=1e-3, shear=shear))
    runs.append(robot.simulate(0.01, base, tip_force=[0, 0, 0], tip_torque=np.zeros(3, dtype=np.int64), dt=1e-3,
                               shear=shear))
    for run in runs:
        assert run.status == 'finished' and run.q.shape == runs[0].q.shape
        np.testing.assert_array_equal(run.q, runs[0].q)
        np.testing.assert_array_equal(run.v, runs[0].v)


def test_bad_options_raise_value_error():
    robot = Manipulator([ModuleParams.stiff_flop()])
    for kwargs, name in [({'points_per_module': 6}, 'points_per_module'), ({'method': 'euler'}, 'method'),
                         ({'axial_law': 'mooney'}, 'axial_law'), ({'damping': 'none'}, 'damping'),
                         ({'jacobian_every': 0}, 'jacobian_every'), ({'points_per_module': 3.0}, 'points_per_module'),
                         ({'points_per_module': True}, 'points_per_module'),
                         ({'jacobian_every': True}, 'jacobian_every'), ({'gauss_points': 4.0}, 'gauss_points'),
                         ({'jacobian_move': True}, 'jacobian_move')]:
        with pytest.raises(ValueError, match=name):
            RitzDynamics(robot, **kwargs)
    with pytest.raises(ValueError, match='duration'):
        simulate(robot, -1.0, np.zeros(3))
    with pytest.raises(ValueError, match='duration'):  # a run beyond MAX_SIMULATE_STEPS is refused, not started
        simulate(robot, 1e4, np.zeros(3), dt=1e-4)
    with pytest.raises(ValueError, match='dt'):
        simulate(robot, 1.0, np.zeros(3), dt=True)
    with pytest.raises(ValueError, match='q0'):
        RitzDynamics(robot).equilibrium(np.zeros(3), q0=np.zeros(5))
