"""Eq. 23 control and observation on the sheared kinematic form (shear=True, 5 points per module)."""

import numpy as np
import pytest

from flop_ros.model import Manipulator, ModuleParams
from flop_ros.model.control import CircleReference, ForceObserver, TipController, make_plant, run_tip_tracking

MM = 1e-3
KPA = 1e3
P_MAX = 150 * KPA
POINTS = 5


@pytest.fixture(scope='module')
def robot():
    return Manipulator([ModuleParams.stiff_flop()])


def test_sheared_controller_picks_the_tip_by_the_systems_slice(robot):
    ctl = TipController(robot, points_per_module=POINTS, shear=True)
    assert ctl.system.shear
    assert ctl.nodes == [ctl.system.tip_slice]
    assert ctl.system.n_q > 3 * (POINTS - 1)  # shear and twist coordinates after the nodes


@pytest.mark.parametrize(('youngs_scale', 'limit', 'duration'), [(1.0, 0.2 * MM, 9.0), (1.1, 0.5 * MM, 4.0)])
def test_sheared_controller_tracks_circle_within_bounds(robot, youngs_scale, limit, duration):
    """The 5 mm circle against a sheared plant: RMS <= 0.2 mm nominal, <= 0.5 mm with E +10 %, pressures in bounds.

    The nominal run lasts 9 s: without the axial damping of the common mode a 38 Hz oscillation grew
    from ~5 s on and the plant failed at 7.5 s (`ControllerParams.axial_damping`).
    """
    ctl = TipController(robot, points_per_module=POINTS, shear=True)
    plant = make_plant(youngs_scale=youngs_scale, points_per_module=POINTS, shear=True)
    run = run_tip_tracking(plant, ctl, CircleReference(radius=5 * MM, period=3.0, ramp=1.0), duration)
    assert run.status == 'finished'
    m = run.t >= 1.5
    err = np.linalg.norm((run.tip - run.reference)[m, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) <= limit
    late = run.t >= duration - 1.0
    assert np.max(np.linalg.norm((run.tip - run.reference)[late, :2], axis=1)) <= 1.1 * limit  # no growth
    assert np.all(run.command >= 0.0) and np.all(run.command <= P_MAX)
    assert np.all(np.isfinite(run.command))


@pytest.mark.parametrize(('youngs_scale', 'limit'), [(1.0, 0.05), (0.9, 0.10)])
def test_sheared_observer_recovers_lateral_force(robot, youngs_scale, limit):
    """A constant (0.2, -0.1) N tip force, sheared plant, 50 kPa, 0.02 mm noise: <= 5 % matched, <= 10 % E -10 %."""
    force = np.array([0.2, -0.1, 0.0])
    plant = make_plant(youngs_scale=youngs_scale, points_per_module=POINTS, shear=True)
    p = np.full(3, 50 * KPA)
    plant.settle(p, force)
    obs = ForceObserver(robot, points_per_module=POINTS, shear=True)
    obs.reset(pressures=p)
    rng = np.random.default_rng(3)
    err = []
    for i in range(1500):
        out = obs.update(i * 1e-3, plant.tip_position + 0.02 * MM * rng.standard_normal(3), plant.applied)
        assert not out.held
        if i >= 500:
            err.append(np.linalg.norm(out.force[:2] - force[:2]))
        plant.step(1e-3, p, force)
    assert np.sqrt(np.mean(np.square(err))) <= limit * np.linalg.norm(force[:2])
