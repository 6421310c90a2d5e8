"""Bad ticks for the controllers, the observer and the test plant (issue 11, classes 6 and 7).

The rule: a malformed or non-finite argument raises ConfigError naming it and changes nothing; a
tick the model cannot compute (or an outlier measurement) returns the previous output flagged
`held` and changes nothing; filters are stable at any tick interval. "Changes nothing" is checked
against a twin that never saw the bad tick: the following ticks are bit-identical.
"""

import math

import numpy as np
import pytest

from flop_ros.model import ConfigError, Manipulator, ModuleParams
from flop_ros.model.control import (
    ConfigurationController,
    ControllerParams,
    ForceObserver,
    ObserverParams,
    TipController,
    make_plant,
)

KPA = 1e3
MM = 1e-3


@pytest.fixture(scope='module')
def robot():
    return Manipulator([ModuleParams.stiff_flop()])


@pytest.fixture(scope='module')
def rest_state(robot):
    plant = make_plant()
    plant.settle(np.full(3, 75 * KPA))
    return plant.q.copy(), plant.v.copy()


def ticks(ctl, q, v, times, setpoint=(1 * MM, 0.0, 0.0)):
    return [ctl.update(t, q, v, setpoint).pressures for t in times]


@pytest.mark.parametrize(('kw', 'field'), [
    ({'node': 5}, 'node'), ({'node': (0,)}, 'node'), ({'node': (0, 1.5)}, 'node'), ({'node': ((0, 2), 3)}, 'node'),
    ({'common_mode': float('nan')}, 'common_mode'), ({'common_mode': ()}, 'common_mode'),
    ({'common_mode': (7e4, 'x')}, 'common_mode'), ({'common_mode': 2e5}, 'common_mode'),
])
def test_controller_params_refuse_malformed_fields(kw, field):
    with pytest.raises(ConfigError, match=f'`{field}`'):
        ControllerParams(**kw)


def test_common_mode_of_the_wrong_length_refused_at_construction(robot):
    with pytest.raises(ConfigError, match='`common_mode`'):
        TipController(robot, ControllerParams(common_mode=(7e4, 7e4)))


@pytest.mark.parametrize('bad', [
    {'t': math.inf}, {'t': math.nan}, {'t': None}, {'q': 'nan'}, {'v': 'short'}, {'setpoint': (math.nan, 0.0, 0.0)},
    {'setpoint': (0.0, 0.0)},
])
def test_controller_bad_tick_raises_and_changes_nothing(robot, rest_state, bad):
    q, v = rest_state
    ctl, twin = TipController(robot), TipController(robot)
    ticks(ctl, q, v, [0.0, 1e-3])
    ticks(twin, q, v, [0.0, 1e-3])
    args = {'t': 2e-3, 'q': q, 'v': v, 'setpoint': (1 * MM, 0.0, 0.0)}
    if 'q' in bad:
        args['q'] = np.full_like(q, math.nan)
    elif 'v' in bad:
        args['v'] = v[:-1]
    else:
        args.update(bad)
    with pytest.raises(ConfigError, match=f'`{next(iter(bad))}`'):
        ctl.update(args['t'], args['q'], args['v'], args['setpoint'])
    np.testing.assert_array_equal(ticks(ctl, q, v, [2e-3, 3e-3]), ticks(twin, q, v, [2e-3, 3e-3]))


@pytest.mark.parametrize('glitch', ['degenerate', 'one_metre'])
def test_controller_holds_a_tick_the_model_cannot_compute(robot, rest_state, glitch):
    q, v = rest_state
    ctl, twin = TipController(robot), TipController(robot)
    before = ticks(ctl, q, v, [0.0, 1e-3])[-1]
    ticks(twin, q, v, [0.0, 1e-3])
    bad = np.zeros_like(q) if glitch == 'degenerate' else q + np.eye(q.shape[0])[3]  # a 1 m glitch of one node
    out = ctl.update(2e-3, bad, v, (1 * MM, 0.0, 0.0))
    assert out.held and out.message
    np.testing.assert_array_equal(out.pressures, before)
    np.testing.assert_array_equal(ticks(ctl, q, v, [3e-3, 4e-3]), ticks(twin, q, v, [3e-3, 4e-3]))


def test_prefilter_stable_at_5_hz(robot, rest_state):
    """A step setpoint through the prefilter ticked at 5 Hz for 100 s: finite, in bounds, the reference settles."""
    q, v = rest_state
    ctl = TipController(robot)
    outs = [ctl.update(0.2 * i, q, v, (2 * MM, 0.0, 0.0)) for i in range(500)]
    p = np.array([o.pressures for o in outs])
    assert np.all(np.isfinite(p)) and np.all((p >= 0.0) & (p <= 150 * KPA))
    x_ref = ctl._state[ctl._offsets[2]]  # the prefilter's position of the x row
    assert abs(x_ref - 2 * MM) < 1e-9


def test_controller_recovers_from_a_gap_in_closed_loop(robot):
    """0.2 s without ticks (the plant runs on the last pressures), then the hold-still task settles again."""
    ctl, plant = TipController(robot), make_plant()
    p0 = np.full(3, 75 * KPA)
    plant.settle(p0)
    ctl.reset(p0)
    target = (1 * MM, 0.0, 0.0)
    t, p = 0.0, p0
    for i in range(2000):
        if 500 <= i < 700:  # the gap: no controller tick
            plant.step(1e-3, p)
            t += 1e-3
            continue
        out = ctl.update(t, plant.q, plant.v, target)
        assert not out.held and np.all(np.isfinite(out.pressures))
        p = out.pressures
        plant.step(1e-3, p)
        t += 1e-3
    assert abs(plant.tip_position[0] - 1 * MM) < 0.02 * MM


def test_configuration_controller_bad_tick_changes_nothing(robot, rest_state):
    q, v = rest_state
    ctl, twin = ConfigurationController(robot), ConfigurationController(robot)
    sp = (0.3 * MM, 0.0, 0.0)
    for c in (ctl, twin):
        c.update(0.0, q, v, sp)
    with pytest.raises(ConfigError, match='`v`'):
        ctl.update(1e-3, q, np.full_like(v, math.inf), sp)
    with pytest.raises(ConfigError, match='`t`'):
        ctl.update(math.inf, q, v, sp)
    assert ctl.update(1e-3, np.zeros_like(q), v, sp).held
    for t in (1e-3, 2e-3):
        np.testing.assert_array_equal(ctl.update(t, q, v, sp).pressures, twin.update(t, q, v, sp).pressures)


def test_plant_refuses_bad_steps_before_changing_anything():
    plant = make_plant(pressure_lag=0.02)
    plant.settle(np.full(3, 50 * KPA))
    applied, q = plant.applied.copy(), plant.q.copy()
    for args, field in (((math.nan, [1e4] * 3), '`dt`'), ((-1e-3, [1e4] * 3), '`dt`'),
                        ((1e-3, [math.nan, 0.0, 0.0]), 'pressure'),
                        ((1e-3, [1e4] * 3, (math.inf, 0, 0)), '`tip_force`')):
        with pytest.raises(ConfigError, match=field):
            plant.step(*args)
        np.testing.assert_array_equal(plant.applied, applied)
        np.testing.assert_array_equal(plant.q, q)


def observer_run(robot, glitches, n=1200, force=(0.2, -0.1, 0.0)):
    """Observer ticks on a plant held at 50 kPa under a constant tip force; glitches: tick -> kind."""
    f = np.array(force)
    plant = make_plant()
    p = np.full(3, 50 * KPA)
    plant.settle(p, f)
    obs = ForceObserver(robot)
    obs.reset(pressures=p)
    outs, t = [], 0.0
    for i in range(n):
        kind = glitches.get(i)
        if kind == 'gap':
            t += 0.2
        measured = plant.tip_position + (np.array([1.0, 0.0, 0.0]) if kind == 'outlier' else 0.0)
        outs.append(obs.update(t, measured, p))
        t += 1e-3
    return obs, outs, f


@pytest.mark.parametrize('kind', ['outlier', 'gap'])
def test_observer_recovers_from_an_outlier_or_a_gap(robot, kind):
    """One 1 m glitch or a 0.2 s gap at 0.6 s: at most that tick held, the estimate back within 3 % by the end."""
    _, outs, f = observer_run(robot, {600: kind})
    held = [i for i, o in enumerate(outs) if o.held]
    assert held == ([600] if kind == 'outlier' else [])
    assert all(np.all(np.isfinite(o.force)) for o in outs)
    assert np.linalg.norm(outs[-1].force[:2] - f[:2]) < 0.03 * np.linalg.norm(f[:2])


def test_observer_accepts_a_jump_that_persists(robot):
    """A 15 mm jump of the measurement that persists is the arm, not a glitch: held for outlier_ticks, then tracked."""
    obs = ForceObserver(robot)
    obs.reset(pressures=np.full(3, 50 * KPA))
    tip = obs.q_hat[obs.tip].copy()
    for i in range(5):
        obs.update(i * 1e-3, tip, np.full(3, 50 * KPA))
    jumped = tip + np.array([0.0, 0.0, 15 * MM])
    held = [obs.update((5 + i) * 1e-3, jumped, np.full(3, 50 * KPA)).held for i in range(6)]
    assert held == [True] * ObserverParams().outlier_ticks + [False] * (6 - ObserverParams().outlier_ticks)


def test_observer_bad_tick_raises_and_changes_nothing(robot):
    obs, twin = ForceObserver(robot), ForceObserver(robot)
    p = np.full(3, 50 * KPA)
    for o in (obs, twin):
        o.reset(pressures=p)
    tip = obs.q_hat[obs.tip].copy()
    for o in (obs, twin):
        o.update(0.0, tip, p)
    for args, field in (((math.inf, tip, p), '`t`'), ((1e-3, [math.nan, 0, 0], p), '`tip_measured`'),
                        ((1e-3, tip, [math.nan] * 3), 'pressure')):
        with pytest.raises(ConfigError, match=field):
            obs.update(*args)
    for t in (1e-3, 2e-3):
        np.testing.assert_array_equal(obs.update(t, tip, p).force, twin.update(t, tip, p).force)


@pytest.mark.parametrize(('kw', 'field'), [
    ({'max_step': 0.0}, 'max_step'), ({'outlier_distance': -1.0}, 'outlier_distance'),
    ({'outlier_ticks': 1.5}, 'outlier_ticks'),
])
def test_observer_params_refuse_malformed_fields(kw, field):
    with pytest.raises(ConfigError, match=f'`{field}`'):
        ObserverParams(**kw)


@pytest.mark.parametrize('form', [list, tuple, lambda a: np.repeat(np.asarray(a), 2)[::2]])  # strided views too
def test_every_input_form_gives_bit_identical_ticks(robot, rest_state, form):
    """Lists, tuples and float64 arrays through the public update(): the same pressures and estimates, bit for bit."""
    q, v = rest_state
    ctl_a, ctl_b = TipController(robot), TipController(robot)
    obs_a, obs_b = ForceObserver(robot), ForceObserver(robot)
    p = np.full(3, 50 * KPA)
    for o in (obs_a, obs_b):
        o.reset(pressures=p)
    tip = obs_a.q_hat[obs_a.tip] + np.array([0.2 * MM, 0.0, 0.0])
    sp = np.array([1 * MM, -0.5 * MM, 0.0])
    for i in range(5):
        t = 1e-3 * i
        a = ctl_a.update(t, q, v, sp, tip_force=np.zeros(3))
        b = ctl_b.update(t, form(q.tolist()), form(v.tolist()), form(sp.tolist()), tip_force=form([0.0, 0.0, 0.0]))
        np.testing.assert_array_equal(a.pressures, b.pressures)
        fa = obs_a.update(t, tip, p).force
        fb = obs_b.update(t, form(tip.tolist()), form(p.tolist())).force
        np.testing.assert_array_equal(fa, fb)
