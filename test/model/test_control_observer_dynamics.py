"""The observer through the arm's dynamics (issue 16 item 4): a lateral tip-load step while the arm rings.

Every run is `observer_runs.run_load_step`: the suite's arm held at 75 kPa, a +x tip-load step at 0.5 s,
the observer at 250 Hz as the node feeds it; deterministic (seeded noise).
"""

import numpy as np
import pytest

from flop_ros.model import ConfigError
from flop_ros.model.control import ForceObserver, ObserverParams
from flop_ros.model.control.observer_runs import POINTS, run_load_step
from flop_ros.model.control.plants import off_nominal_robot

SPLIT = ObserverParams(estimator='split')


@pytest.fixture(scope='module')
def step_runs():
    return {'split': run_load_step(SPLIT), 'tip': run_load_step(), 'state': run_load_step(from_state=True)}


def test_the_former_estimate_reads_the_ring_as_force(step_runs):
    """The case is hard: the arm rings by millimetres and the split estimate overshoots by far more than 20 %."""
    split = step_runs['split']
    assert split.tip_swing > 1e-3
    assert split.overshoot_pct > 50.0 and (split.settle_s is None or split.settle_s > 0.3)


@pytest.mark.parametrize('source', ['tip', 'state'])
def test_load_step_reads_within_ten_percent_in_a_tenth_of_a_second(step_runs, source):
    run = step_runs[source]
    assert run.tip_swing > 1e-3  # the arm rings as much as for the split estimate
    assert run.overshoot_pct <= 20.0
    assert run.settle_s is not None and run.settle_s <= 0.1
    assert run.rms_pct <= 2.0 and run.held == 0
    assert np.all(np.abs(run.force[:, 2]) < 0.02)  # no axial load: the axial reading stays near zero


def test_noisy_tip_reads_a_lateral_load_within_ten_percent_rms():
    run = run_load_step(load=0.2, noise_std=1e-4)
    assert run.rms_pct <= 10.0
    assert run.rms_pct > 0.5  # the noise shows: the measurement was noisy


@pytest.mark.parametrize('youngs_scale', [0.9, 1.1])
@pytest.mark.parametrize('from_state', [False, True])
def test_stiffness_error_of_ten_percent_reads_within_ten_percent(youngs_scale, from_state):
    run = run_load_step(load=0.2, youngs_scale=youngs_scale, from_state=from_state)
    assert run.rms_pct <= 10.0
    assert run.overshoot_pct <= 20.0 and run.settle_s is not None and run.settle_s <= 0.1


def test_axial_mode_internal_reads_the_stiffness_error_laterally_the_default_does_not():
    """Without the 'stiffness' identification a 10 % softer plant reads ~10 % more force: the dynamics
    are seen through, the statics' conditioning stays the statics'."""
    internal = run_load_step(ObserverParams(axial='internal'), load=0.2, youngs_scale=0.9)
    default = run_load_step(load=0.2, youngs_scale=0.9)
    assert internal.rms_pct > 5.0 > default.rms_pct


def test_update_state_refuses_decoupled_mode_and_bad_states():
    robot = off_nominal_robot()
    obs = ForceObserver(robot, ObserverParams(axial='decoupled'), POINTS, damping='kelvin_voigt', shear=True)
    q = obs.q_hat.copy()
    with pytest.raises(ConfigError, match='decoupled'):
        obs.update_state(0.0, q, np.zeros_like(q), np.zeros(3))
    obs = ForceObserver(robot, points_per_module=POINTS, damping='kelvin_voigt', shear=True)
    with pytest.raises(ConfigError):
        obs.update_state(0.0, q[:-1], np.zeros_like(q), np.zeros(3))
    with pytest.raises(ConfigError):
        obs.update_state(0.0, q, np.full_like(q, np.nan), np.zeros(3))
    assert not obs.update_state(0.0, q, np.zeros_like(q), np.zeros(3)).held


def test_estimator_parameters_validated():
    with pytest.raises(ConfigError, match='estimator'):
        ObserverParams(estimator='kalman')  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match='momentum_gain'):
        ObserverParams(momentum_gain=0.0)
