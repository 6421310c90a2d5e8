"""Tests of the sheared virtual-work dynamics (RitzSystem(shear=True), flop_ros.model._shear_kernels)."""

import numpy as np
import pytest

from flop_ros.model import ConfigError, Manipulator, ModuleParams
from flop_ros.model.dynamics import RitzDynamics, RitzSystem, simulate
from test.model.oracles import assert_forces_are_minus_energy_gradient, energy_history, near_state

KPA = 1e3
MM = 1e-3


def undamped():
    return ModuleParams.stiff_flop(damping_linear=0.0, damping_angular=0.0)


def axial_vector(skew):
    return 0.5 * np.array([skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0], skew[1, 0] - skew[0, 1]])


def test_layout_appends_shear_and_twist_states():
    robot = Manipulator([ModuleParams.stiff_flop()] * 2)
    kirchhoff, sheared = RitzSystem(robot, 3), RitzSystem(robot, 3, shear=True)
    assert kirchhoff.n_q == 12 and kirchhoff.tip_slice == slice(9, 12)
    # nodes (12), module 0's base slope (2), per module one shear node (2) and a quadratic twist (2)
    assert sheared.n_q == 12 + 2 + 2 * 4 and sheared.tip_slice == slice(9, 12)
    assert kirchhoff.state_names() == [f'm{k}_{n}_{c}' for k in (0, 1) for n in ('mid', 'tip') for c in 'xyz']
    assert sheared.state_names() == kirchhoff.state_names() + [
        'base_slope_x', 'base_slope_y', 'm0_shear1_x', 'm0_shear1_y', 'm0_twist1', 'm0_twist2',
        'm1_shear1_x', 'm1_shear1_y', 'm1_twist1', 'm1_twist2']
    assert RitzSystem(robot, 4).state_names()[:6] == ['m0_node1_x', 'm0_node1_y', 'm0_node1_z',
                                                      'm0_node2_x', 'm0_node2_y', 'm0_node2_z']
    np.testing.assert_array_equal(sheared.straight_q()[:12], kirchhoff.straight_q())
    np.testing.assert_array_equal(sheared.straight_q()[12:], 0.0)
    eq = RitzDynamics(robot, 3, shear=True).equilibrium(np.zeros(6))
    hanging = robot.solve_static(np.zeros(6), method='cosserat').tip_position  # straight, stretched by its weight
    np.testing.assert_allclose(eq.tip_position, hanging, atol=1e-7)
    np.testing.assert_array_equal(eq.q[12:], 0.0)


@pytest.mark.parametrize(('kwargs', 'name'), [({'shear': 1}, 'shear'),
                                              ({'shear': True, 'shear_nodes': 0}, 'shear_nodes'),
                                              ({'shear': True, 'twist_degree': 2.0}, 'twist_degree')])
def test_bad_shear_options_raise(kwargs, name):
    with pytest.raises(ConfigError, match=name):
        RitzSystem(Manipulator([ModuleParams.stiff_flop()]), **kwargs)


@pytest.mark.parametrize('axial_law', ['linear', 'neo_hookean'])
@pytest.mark.parametrize(('n_modules', 'points'), [(1, 3), (2, 3), (2, 4)])
def test_forces_are_minus_energy_gradient(n_modules, points, axial_law):
    """Softening off, any 3D state: Q(q, 0) = -dU/dq, U = elastic + pressure + gravity + tip-load potential.

    With twist coordinates the pressure work has an exact potential in 3D as well (tau_p is fixed in the
    section), so this checks every analytic derivative of the kernel (shear, twist, frames carried over
    the modules) against finite differences of its energy.
    """
    robot = Manipulator([undamped()] * n_modules, gravity=(0.0, 9.81, 0.0), stretch_softening=False)
    dyn = RitzDynamics(robot, points, axial_law=axial_law, shear=True)
    q = near_state(dyn.system, np.random.default_rng(n_modules + points), extra_scale=0.05)
    pressures = np.array([90, 20, 0, 10, 0, 60])[:3 * n_modules] * KPA
    assert_forces_are_minus_energy_gradient(dyn, q, pressures, (0.1, -0.2, 0.3), rtol=1e-6)


def test_tip_torque_does_virtual_work_on_the_tip_section_rotation():
    """Q_M . dq = M . dtheta_tip, the virtual rotation of the tip section frame (twist included)."""
    robot = Manipulator([ModuleParams.stiff_flop()] * 2)
    system = RitzSystem(robot, 3, shear=True)
    rng = np.random.default_rng(6)
    q, zero = near_state(system, rng, extra_scale=0.05), np.zeros(system.n_q)
    pressures = np.array([50, 0, 10, 0, 30, 0]) * KPA
    torque = np.array([3e-3, -2e-3, 1e-3])
    q_torque = (system.evaluate(q, zero, system.loads(pressures, tip_torque=torque)).force
                - system.evaluate(q, zero, system.loads(pressures)).force)
    h = 1e-7
    frame = system.tip_frame(q)
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-12)
    for _ in range(5):
        dq = rng.standard_normal(system.n_q)
        d_frame = (system.tip_frame(q + h * dq) - system.tip_frame(q - h * dq)) / (2 * h)
        rotation = axial_vector(d_frame @ frame.T)
        assert q_torque @ dq == pytest.approx(torque @ rotation, rel=1e-6)


@pytest.mark.parametrize('n_modules', [1, 2])
def test_energy_conserved_without_damping(n_modules):
    """RK4 at 10 us, 3D pressures and tip force, gravity across the arm: the total energy stays put."""
    robot = Manipulator([undamped()] * n_modules, gravity=(0, 4.0, 9.0), stretch_softening=False)
    dyn = RitzDynamics(robot, 3, method='rk4', shear=True)
    pressures = np.array([80, 0, 30, 0, 50, 0])[:3 * n_modules] * KPA
    force = np.array([0.05, -0.1, 0.1])
    energies, kinetic = energy_history(dyn, pressures, force, 1e-5, 10000, 200)  # 0.1 s into the 3D motion
    assert max(kinetic) > 1e-4  # the motion is real
    assert np.max(np.abs(np.array(energies) - energies[0])) < 1e-6 * max(kinetic)
    assert np.max(np.abs(dyn.q[dyn.system.series.n_q:])) > 1e-3  # shear and twist took part


def test_energy_decays_with_damping():
    robot = Manipulator([ModuleParams.stiff_flop()] * 2, gravity=(0, 0, 9.81), stretch_softening=False)
    dyn = RitzDynamics(robot, 3, shear=True)
    pressures, force = np.array([80, 0, 0, 0, 0, 40]) * KPA, np.array([0.1, 0.2, 0.0])
    energies, _ = energy_history(dyn, pressures, force, 1e-3, 200)
    assert np.all(np.diff(energies) < 0.0)


CASES = [((150, 0, 0), (0.0, 1.0, 0.0)), ((150, 0, 0), (0.0, 0.7, -0.7)), ((0, 150, 0), (1.0, 0.0, 0.0)),
         ((0, 0, 0), (-1.0, 0.0, 0.0)), ((100, 50, 0), (0.0, -0.5, 0.5)), ((150, 0, 0), (0.0, 0.0, 0.0))]


@pytest.mark.parametrize(('n_modules', 'points'), [(1, 4), (1, 5), (2, 5)])
@pytest.mark.parametrize(('pressures', 'force'), CASES)
def test_equilibrium_matches_cosserat_statics(n_modules, points, pressures, force):
    """With shear and twist the rest state lies within 0.1 mm of the full Cosserat rod (1 N, 150 kPa)."""
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)  # gravity on, softening on
    p = np.zeros(3 * n_modules)
    p[:3] = np.array(pressures) * KPA
    p[-3:] = np.roll(np.array(pressures) * KPA, 1) if n_modules == 2 else p[-3:]
    eq = RitzDynamics(robot, points, shear=True).equilibrium(p, force)
    assert eq.converged
    reference = robot.solve_static(p, tip_force=force, method='cosserat').require_converged()
    assert np.linalg.norm(eq.tip_position - reference.tip_position) < 0.1 * MM


def test_positions_only_form_misses_the_shear_the_sheared_form_recovers():
    robot = Manipulator([ModuleParams.stiff_flop()])
    force = (0.0, 1.0, 0.0)
    p = np.array([150, 0, 0]) * KPA
    reference = robot.solve_static(p, tip_force=force, method='cosserat').tip_position
    kirchhoff = RitzDynamics(robot, 5).equilibrium(p, force).tip_position
    sheared = RitzDynamics(robot, 5, shear=True).equilibrium(p, force).tip_position
    assert np.linalg.norm(kirchhoff - reference) > 1.5 * MM  # ~2 mm/N of shear compliance
    assert np.linalg.norm(sheared - reference) < 0.01 * MM


@pytest.mark.parametrize('n_modules', [1, 2])
def test_implicit_methods_stable_and_rosenbrock2_accurate_at_1ms(n_modules):
    """A pressure step with a side load: both implicit methods stay stable at 1 ms; ROS2 follows RK4 at 0.1 ms."""
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    pressures = np.zeros(3 * n_modules)
    pressures[0], pressures[-2] = 100 * KPA, 60 * KPA

    def run(method, dt):
        return simulate(robot, 0.5, lambda t: pressures * (t >= 0.05), tip_force=(0.0, 0.3, 0.0), dt=dt, shear=True,
                        method=method)

    reference = run('rk4', 1e-4)
    assert np.max(np.linalg.norm(reference.tip_position - reference.tip_position[0], axis=1)) > 10 * MM
    for method in ('rosenbrock2', 'implicit_euler'):
        traj = run(method, 1e-3)
        assert traj.status == 'finished' and np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.v))
        nodes = traj.q.shape[1] - 4 * n_modules - 2
        assert np.max(np.abs(traj.v[:, :nodes])) < 1.0
    deviation = np.linalg.norm(run('rosenbrock2', 1e-3).tip_position - reference.tip_position[::10], axis=1)
    assert np.max(deviation) < 1.0 * MM


def test_simulation_settles_at_the_equilibrium():
    robot = Manipulator([ModuleParams.stiff_flop()])
    pressures, force = np.array([100, 0, 60]) * KPA, np.array([0.0, 0.3, 0.0])
    traj = simulate(robot, 3.0, lambda t: pressures * (t >= 0.05), tip_force=force, dt=1e-3, shear=True,
                    method='implicit_euler')
    eq = RitzDynamics(robot, 3, shear=True).equilibrium(pressures, force)
    assert eq.converged
    assert np.linalg.norm(traj.tip_position[-1] - eq.tip_position) < 0.02 * MM
