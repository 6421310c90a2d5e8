"""The law's command path (issue 16): the lag inversion, the delay prediction, the disturbance estimate,
one set of defaults in lockstep and a period late, steady at the bounds (`CommandPath`, `run_timed_loop`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flop_ros.model import ConfigError
from flop_ros.model.control import (
    CommandPath,
    ControllerParams,
    TipController,
    lateral_spread,
    load_step_response,
    run_timed_loop,
)
from flop_ros.nodes.common import ModelConfig
from flop_ros.nodes.control_loop import ControlSettings

PERIOD, TAU = 4e-3, 0.01
CONFIG = ModelConfig.from_mapping({})
#: the law of main before issue 16 in lockstep (poles at 40 rad/s, axial damping, no lag in the law)
BEFORE = ControlSettings(kp=4800.0, kd=120.0, ki=64000.0, axial_damping=3000.0, actuator_time_constant=0.0,
                         disturbance_gain=0.0, common_mode_weight=0.01, error_limit=0.0)


DEFAULTS = ControlSettings()


def controller(settings: ControlSettings = DEFAULTS, delay_periods: int = 0) -> TipController:
    system = CONFIG.system()
    params = settings.controller_params()
    if delay_periods:
        params = replace(params, command_delay=delay_periods * PERIOD)
    return TipController(system.robot, params, system.points_per_module, damping=system.damping, shear=system.shear)


def load_step(settings: ControlSettings, delay_periods: int) -> tuple[float, float]:
    ctl = controller(settings, delay_periods)
    assert ctl.linearisation is not None
    sp = ctl.linearisation.q[ctl.nodes[0]].copy()
    force = np.array([0.15, 0.0, 0.0])
    run = run_timed_loop(CONFIG.dynamics(), ctl, sp, 1.5, PERIOD, delay_periods=delay_periods,
                         tip_force=lambda t: force if t >= 0.5 - 1e-9 else np.zeros(3))
    assert run.status == 'finished'
    return load_step_response(run, sp, 0.5)


def test_lag_inversion_reaches_the_target_in_one_period_and_stays_in_bounds():
    system = CONFIG.system()
    lo, hi = np.zeros(3), np.full(3, 150e3)
    path = CommandPath(system, lo, hi, TAU, 0.0, 1.0, 0.0, system.tip_slice)
    path.reset(np.full(3, 75e3))
    q = system.straight_q()
    path.before_solve(0.0, q, np.zeros_like(q))
    path.after_solve(q, np.zeros_like(q), np.full(3, 75e3))
    path.before_solve(PERIOD, q, np.zeros_like(q))  # the period is known from now on
    target = np.array([80e3, 75e3, 70e3])
    u = path.command(target)
    lag = -math.expm1(-PERIOD / TAU)
    assert np.allclose(path.pressure_effect + lag * (u - path.pressure_effect), target)  # deadbeat
    assert np.all(np.abs(u - 75e3) > np.abs(target - 75e3) - 1e-9)  # a lead beyond the target
    far = path.command(np.array([149e3, 0.0, 75e3]))
    assert np.all((far >= lo) & (far <= hi)) and far[1] == 0.0  # a chamber held on a bound gets the bound


def test_the_new_parameters_are_validated():
    with pytest.raises(ConfigError, match='lag_compensation'):
        ControllerParams(lag_compensation=1.5)
    with pytest.raises(ConfigError, match='disturbance_gain'):
        ControllerParams(disturbance_gain=-0.1)
    with pytest.raises(ConfigError, match='actuator_time_constant'):
        ControllerParams(actuator_time_constant=math.nan)


@pytest.mark.parametrize(('delay_periods', 'peak_limit', 'settle_limit'), [(0, 1.2e-3, 0.4), (1, 1.5e-3, 0.6)])
def test_the_defaults_reject_a_load_step_in_lockstep_and_a_period_late(delay_periods, peak_limit, settle_limit):
    peak, settle = load_step(ControlSettings(), delay_periods)
    assert peak <= peak_limit and settle <= settle_limit, (peak, settle)


def test_the_law_before_issue_16_swung_further_and_a_period_late_did_not_settle():
    peak, settle = load_step(BEFORE, 0)
    assert peak > 2.5e-3 and settle > 0.5
    late_peak, late_settle = load_step(BEFORE, 1)
    assert late_peak > peak and late_settle > settle


def test_a_period_of_delay_the_law_does_not_predict_destabilises_it():
    """The prediction is what makes the same gains work a period late: without it the hold rings."""
    ctl = controller(replace(ControlSettings(), command_delay=0.0))
    assert ctl.linearisation is not None
    sp = ctl.linearisation.q[ctl.nodes[0]].copy()
    force = np.array([0.15, 0.0, 0.0])
    run = run_timed_loop(CONFIG.dynamics(), ctl, sp, 2.0, PERIOD, delay_periods=1,
                         tip_force=lambda t: force if t >= 0.5 - 1e-9 else np.zeros(3))
    assert run.status != 'finished' or lateral_spread(run) > 1e-3


@pytest.mark.parametrize('delay_periods', [0, 1])
def test_a_load_beyond_the_bounds_is_held_steadily_and_flagged(delay_periods):
    """-6 mm with 0.2 N pushing away: chamber 1 saturates; the tip holds the nearest point it can, steadily."""
    ctl = controller(ControlSettings(), delay_periods)
    sp = np.array([-6e-3, 0.0, 0.0])
    force = np.array([0.2, 0.0, 0.0])
    run = run_timed_loop(CONFIG.dynamics(), ctl, sp, 3.0, PERIOD, delay_periods=delay_periods,
                         tip_force=lambda t: force if t >= 0.5 - 1e-9 else np.zeros(3))
    assert run.status == 'finished'
    assert lateral_spread(run) <= 0.05e-3
    assert run.saturated[-1] and np.all(run.command >= 0.0) and np.all(run.command <= 150e3)
    assert np.linalg.norm(run.tip[-1, :2] - sp[:2]) < 0.5e-3  # as near as the bounds allow


@pytest.mark.parametrize('setpoint', [(-15e-3, 0.0), (0.0, 20e-3)])
def test_a_setpoint_out_of_reach_is_held_steadily_at_the_edge_and_is_infeasible(setpoint):
    """Out of reach with one chamber (-x) or two (+y) on a bound, a period late: held at the edge, steadily
    (without the error limit -15 mm limit-cycles over 39 mm with the commands banging between the bounds)."""
    ctl = controller(ControlSettings(), 1)
    sp = np.array([*setpoint, 0.0])
    run = run_timed_loop(CONFIG.dynamics(), ctl, sp, 3.0, PERIOD, delay_periods=1)
    assert run.status == 'finished'
    assert lateral_spread(run) <= 0.05e-3
    assert run.saturated[-1] and not run.feasible[-1]
    reach = float(np.dot(run.tip[-1, :2], sp[:2]) / np.linalg.norm(sp[:2]))
    assert 8e-3 < reach < np.linalg.norm(sp[:2])  # went toward the setpoint as far as the bounds let it
    unlimited = controller(replace(ControlSettings(), error_limit=0.0), 1)
    wild = run_timed_loop(CONFIG.dynamics(), unlimited, sp, 3.0, PERIOD, delay_periods=1)
    assert wild.status != 'finished' or lateral_spread(wild) > 0.05e-3


def test_predicting_a_period_that_does_not_come_is_safe():
    """Real time's automatic one-period prediction against a plant whose commands arrive in time (delay 0)."""
    peak_late, settle_late = load_step(DEFAULTS, 1)
    ctl = controller(DEFAULTS, 1)  # predicts a period ...
    assert ctl.linearisation is not None
    sp = ctl.linearisation.q[ctl.nodes[0]].copy()
    force = np.array([0.15, 0.0, 0.0])
    run = run_timed_loop(CONFIG.dynamics(), ctl, sp, 1.5, PERIOD, delay_periods=0,  # ... that does not come
                         tip_force=lambda t: force if t >= 0.5 - 1e-9 else np.zeros(3))
    peak, settle = load_step_response(run, sp, 0.5)
    assert run.status == 'finished' and peak <= 1.5e-3 and settle <= 0.6, (peak, settle)
