"""The shipped demo bag (bags/demo_circle) analyses as the suite demo's run was made.

bags/demo_circle: `flop_bringup demo_recorded` (the `make demo` run: lockstep driver, controller,
observer, static solver and scenario circle_load_step: a 4 mm tip circle at the rest height, a 0.15 N
tip load in +x from 6 s, the last 4 s a hold), recorded by flop_recorder (zstd) with every topic but
/state, /backbone and /markers so the bag stays small.
"""

from pathlib import Path

import numpy as np
import pytest

from flop_ros.bags.analyze import LOAD_STEP_WINDOW, analyze, load_run

DEMO = Path(__file__).resolve().parents[2] / 'bags' / 'demo_circle'
LOAD_X = 0.15  # [N] the scenario's tip load from 6 s
HOLD = 14.0    # [s] of scenario time: the circle is done, the arm holds its end point under the load


@pytest.fixture(scope='module')
def demo():
    run = load_run(DEMO)
    return run, analyze(run)


def test_the_demo_bag_is_a_complete_lockstep_run_that_tracks_the_circle_within_the_bounds(demo):
    _, metrics = demo
    assert metrics['complete'] and not metrics['warnings'] and metrics['sim_duration_s'] > 18.0
    assert metrics['timing']['missed_periods'] == 0 and not metrics['timing']['rejected_commands']
    assert metrics['topics']['/tip_pose']['rate_sim_hz'] == pytest.approx(250.0, rel=1e-3)
    assert metrics['tracking']['xy_settled_m']['rms'] <= 0.3e-3  # issue 9's lockstep target
    for role in ('applied_pressure', 'pressure_command'):
        assert metrics['pressure'][role]['out_of_bounds'] == 0 and metrics['pressure'][role]['fraction_at_max'] == 0.0


def test_the_observer_reads_the_lateral_tip_load_of_the_demo_within_ten_percent(demo):
    run, _ = demo
    t = run.sim_time('estimated_wrench') - run.sim_time('tip_pose')[0]
    force = run.numeric['estimated_wrench'].values[:, :3]
    applied = run.numeric['applied_wrench'].values[:, :3]
    assert np.allclose(applied[-1], [LOAD_X, 0.0, 0.0])
    hold = force[t >= HOLD + 1.0].mean(axis=0)  # a second into the hold, as the suite demo reads it
    assert np.linalg.norm(hold[:2] - [LOAD_X, 0.0]) <= 0.1 * LOAD_X, hold
    before = force[(t > 3.0) & (t < 6.0)]  # on the circle, before the load: only the estimate's dynamic error
    assert np.sqrt(np.mean(np.sum(before[:, :2] ** 2, axis=1))) <= 0.2 * LOAD_X  # ~22 mN while the arm moves


def test_the_load_step_response_is_measured(demo):
    run, metrics = demo
    step = metrics['load_step']
    t0 = run.sim_time('tip_pose')[0]
    assert step['t_s'] - t0 == pytest.approx(6.0, abs=0.05) and step['step_n'] == pytest.approx([LOAD_X, 0.0, 0.0])
    # the load pushes the tip off the circle by millimetres (the closed loop acts within the first swing only)
    assert 1e-3 < step['tracking_peak_m'] < 5e-3
    assert step['tracking_settle_s'] is not None and 0.0 < step['tracking_settle_s'] < LOAD_STEP_WINDOW
    # the estimate of this recording (the observer before issue 16's momentum estimator) overshoots the step
    assert step['estimate_overshoot_pct'] > 10.0
    assert step['estimate_settle_s'] is not None and step['estimate_settle_s'] < LOAD_STEP_WINDOW
