"""Control and observation benchmark (Eq. 23, flop_ros.model.control).

- Circle tracking: `TipController` (defaults: three closed-loop poles at 50 rad/s, x, y of the tip
  plus the 75 kPa common-mode row, pressures in [0, 150 kPa]) at 1 kHz on the nominal Table I model,
  against a 1 ms Ritz plant (production ROS2 stepper): nominal, E -10 %, E +10 %, tip mass +20 %, a 20 ms
  first-order pressure lag, and all of E -10 %, mass +20 %, lag together. The circle: 5 mm radius in
  x-y about the axis, period 3 s, the radius ramped in over 1 s; z is not commanded, the 75 kPa
  common mode sets the height (~47.4 mm, 3.3 mm above rest) and keeps every chamber between ~25 and
  ~125 kPa around the circle, for 12 s. Metrics over t >= 1.5 s: lateral RMS and max error,
  commanded pressures outside the bounds (samples), infeasible ticks, controller wall time per tick
  (median and 99th percentile, `TipController.update` including its model evaluations).
- Configuration control (Sec. IV, the mid point): `ConfigurationController` (defaults: Eq. 23 on the
  minimum-phase tip task, the node setpoint mapped onto the tip through the model's static gain plus
  an integral on the node error) on a circle of the node about its rest position, period 3 s, the
  radius ramped in over 1 s: one module's mid point (1.25 mm radius, the tip on ~5 mm) on the six
  plants above; two modules' junction (1 mm, tip ~4.4 mm) and first mid point (0.25 mm, tip
  ~4.6 mm), the modules sharing their bending, on the nominal and E +-10 % plants, and with the
  20 ms lag for comparison (no two-module task survives it at these gains). Metrics over t >= 1.5 s:
  the node's lateral RMS and max error, commanded pressures outside the bounds, infeasible ticks.
- Observer: `ForceObserver` (defaults) at 1 kHz against the plant at a constant 50 kPa common mode
  with a lateral tip force, constant (0.2, -0.1) N or 0.5 Hz (0.2 sin, 0.1 cos) N, tip measured with
  0.02 mm (1 sigma, per axis, white) noise; error = RMS over t >= 0.5 s of the lateral error vector,
  in % of the force amplitude (|(0.2, -0.1)| resp. 0.2 N). Matched model, E -10 % and E +10 %
  plants (the default 'stiffness' mode identifies E from the pressure-driven stretch), and for
  comparison the 'internal' mode (E fixed at nominal: ~f/s, the stiffness-based estimate's own error)
  and the paper's 'coupled' form (all three tip rows, the tip force the only unknown).
- Sheared plant (shear=True, 5 points per module, the model and the plant in the same form): the
  circle (nominal, E -10 %, E +10 %) and the observer (matched, E -10 %, E +10 %), same metrics.
- Tick cost: `TipController.update` and `ForceObserver.update` as a node calls them (float64 arrays,
  and lists), median over 2000 ticks on a held state, beside the bare compiled tick
  (`_kernels.TIP_TICKS` / `OBSERVER_TICKS` of the kind, with the same prepared arguments), for one module
  positions-only (3 points), two modules, one module sheared (5 points); targets 60 / 120 / 150 us.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from flop_ros.model import Manipulator, ModuleParams
from flop_ros.model.control import (
    CircleReference,
    ConfigurationController,
    ConfigurationParams,
    ControllerParams,
    ForceObserver,
    ObserverParams,
    TipController,
    make_plant,
    run_tip_tracking,
)
from flop_ros.model.control import _kernels as _kn

Array = NDArray[np.float64]

MM = 1e-3
KPA = 1e3
P_MIN, P_MAX = 0.0, 150 * KPA
CIRCLE = CircleReference(radius=5 * MM, period=3.0, ramp=1.0)
DURATION = 7.0
#: the tip circle runs 12 s: long enough to show a slowly growing oscillation (see ControllerParams.axial_damping)
CIRCLE_DURATION = 12.0
SETTLE = 1.5
NOISE = 0.02 * MM
#: targets: circle RMS [mm] nominal / with +-10 % stiffness; observer lateral error [%] matched / 10 % stiffness
RMS_NOMINAL, RMS_STIFFNESS = 0.2, 0.5
#: configuration control target: node RMS [mm] (any listed plant but the two-module lag rows)
RMS_CONFIGURATION = 0.05
OBS_MATCHED, OBS_STIFFNESS = 5.0, 10.0
#: tick cost targets [us] per configuration (modules, points per module, shear)
TICK_TARGETS: list[tuple[str, int, int, bool, float]] = [
    ('1 module, positions-only, 3 points', 1, 3, False, 60.0),
    ('2 modules, positions-only, 3 points', 2, 3, False, 120.0),
    ('1 module, sheared, 5 points', 1, 5, True, 150.0),
]
TICKS = 2000

PLANTS: list[tuple[str, dict[str, float]]] = [
    ('nominal', {}),
    ('E -10 %', {'youngs_scale': 0.9}),
    ('E +10 %', {'youngs_scale': 1.1}),
    ('tip mass +20 %', {'tip_mass_scale': 1.2}),
    ('20 ms pressure lag', {'pressure_lag': 0.02}),
    ('E -10 %, mass +20 %, lag', {'youngs_scale': 0.9, 'tip_mass_scale': 1.2, 'pressure_lag': 0.02}),
]


def _verdict(ok: bool) -> str:
    return 'PASS' if ok else 'MISS'


def circle(robot: Manipulator, plant_kw: dict[str, float], shear: bool = False) -> dict[str, float]:
    points = 5 if shear else 3
    run = run_tip_tracking(make_plant(**plant_kw, points_per_module=points, shear=shear),  # type: ignore[arg-type]
                           TipController(robot, points_per_module=points, shear=shear), CIRCLE, CIRCLE_DURATION)
    m = run.t >= SETTLE
    err = np.linalg.norm((run.tip - run.reference)[m, :2], axis=1)
    out_of_bounds = int(np.sum((run.command < P_MIN) | (run.command > P_MAX)))
    return {'rms': float(np.sqrt(np.mean(err**2))) / MM, 'max': float(np.max(err)) / MM, 'oob': out_of_bounds,
            'infeasible': int(np.sum(~run.feasible)), 'p_lo': float(run.command.min()) / KPA,
            'p_hi': float(run.command.max()) / KPA, 'z': float(np.mean(run.tip[m, 2])) / MM,
            'tick_med': float(np.median(run.tick_time)) * 1e6,
            'tick_p99': float(np.percentile(run.tick_time, 99)) * 1e6, 'failed': run.status != 'finished'}


def configuration(robot: Manipulator, node: tuple[int, int], radius: float,
                  plant_kw: dict[str, float]) -> dict[str, float]:
    ctl = ConfigurationController(robot, ConfigurationParams(node=node))
    plant = make_plant(plant_kw.get('youngs_scale', 1.0), plant_kw.get('tip_mass_scale', 1.0),
                       plant_kw.get('pressure_lag', 0.0), n_modules=len(robot.modules))
    run = run_tip_tracking(plant, ctl, CircleReference(radius=radius), DURATION)
    m = run.t >= SETTLE
    err = np.linalg.norm((run.extra['nodes'][:, 0] - run.reference)[m, :2], axis=1) if np.any(m) else np.full(1, np.inf)
    return {'rms': float(np.sqrt(np.mean(err**2))) / MM, 'max': float(np.max(err)) / MM,
            'oob': int(np.sum((run.command < P_MIN) | (run.command > P_MAX))), 'infeasible': int(np.sum(~run.feasible)),
            'p_lo': float(run.command.min()) / KPA, 'p_hi': float(run.command.max()) / KPA,
            'failed': run.status != 'finished'}


def _constant(t: float) -> Array:
    return np.array([0.2, -0.1, 0.0])


def _sine(t: float) -> Array:
    return np.array([0.2 * np.sin(np.pi * t), 0.1 * np.cos(np.pi * t), 0.0])


def observer(robot: Manipulator, sinusoid: bool, youngs_scale: float = 1.0, params: ObserverParams | None = None,
             duration: float = 3.0, shear: bool = False) -> tuple[float, float, float]:
    """Lateral RMS and max error [% of amplitude] and the median tick time [us]."""
    force = _sine if sinusoid else _constant
    amplitude = 0.2 if sinusoid else float(np.linalg.norm([0.2, -0.1]))
    points = 5 if shear else 3
    plant = make_plant(youngs_scale=youngs_scale, points_per_module=points, shear=shear)
    p = np.full(3, 50 * KPA)
    plant.settle(p, force(0.0))
    obs = ForceObserver(robot, params, points_per_module=points, shear=shear)
    obs.reset(pressures=p)
    rng = np.random.default_rng(7)
    n = int(round(duration * 1e3))
    err, ticks = [], []
    for i in range(n):
        t = i * 1e-3
        measured = plant.tip_position + NOISE * rng.standard_normal(3)
        c0 = time.perf_counter()
        out = obs.update(t, measured, plant.applied)
        ticks.append(time.perf_counter() - c0)
        if t >= 0.5:
            err.append(float(np.linalg.norm(out.force[:2] - force(t)[:2])))
        plant.step(1e-3, p, force(t))
    e = np.array(err) / amplitude * 100.0
    return float(np.sqrt(np.mean(e**2))), float(np.max(e)), float(np.median(ticks)) * 1e6


def _median_us(call: object, n: int = TICKS) -> float:
    """Median wall time of `call(i)` over n calls [us]."""
    times = np.empty(n)
    for i in range(n):
        c0 = time.perf_counter()
        call(i)  # type: ignore[operator]
        times[i] = time.perf_counter() - c0
    return float(np.median(times)) * 1e6


def tick_costs(n_modules: int, points: int, shear: bool) -> dict[str, float]:
    """Median tick cost [us] of the controller and the observer: public API (arrays, lists) and the bare kernel."""
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
    plant = make_plant(n_modules=n_modules, points_per_module=points, shear=shear)
    p_ref = np.full(3 * n_modules, 75 * KPA)
    plant.settle(p_ref)
    q, v = plant.q.copy(), plant.v.copy()
    q_list, v_list = q.tolist(), v.tolist()
    setpoint = q[plant.dynamics.system.tip_slice] + np.array([1 * MM, 0.0, 0.0])
    sp_tuple = tuple(setpoint.tolist())
    ctl = TipController(robot, points_per_module=points, shear=shear)
    out: dict[str, float] = {}
    out['ctl_array'] = _median_us(lambda i: ctl.update(1e-3 * i, q, v, setpoint))
    ctl.reset(p_ref)
    out['ctl_list'] = _median_us(lambda i: ctl.update(1e-3 * i, q_list, v_list, sp_tuple))
    sp_rows = setpoint[ctl._ref_index]
    zero = ctl._no_derivative
    forces = np.zeros(13)
    args = (ctl.system.model, ctl._cfg, ctl._task_q, ctl._is_force, ctl._p_cols, ctl._load_map, ctl._per_p,
            ctl._lower, ctl._upper, ctl._p_ref, ctl._extra, ctl._extra_e, ctl._extra_vz, q, v, sp_rows, zero, zero,
            False, forces)
    ctl_tick = _kn.TIP_TICKS[ctl.system.kind]
    out['ctl_kernel'] = _median_us(lambda i: ctl_tick(*args, 1e-3, ctl._state, ctl._out))
    obs = ForceObserver(robot, points_per_module=points, shear=shear)
    p_obs = np.full(3 * n_modules, 50 * KPA)
    obs.reset(pressures=p_obs)
    tip = obs.q_hat[obs.tip].copy()
    tip_list, p_list = tip.tolist(), p_obs.tolist()
    out['obs_array'] = _median_us(lambda i: obs.update(1e-3 * i, tip, p_obs))
    obs.reset(pressures=p_obs)
    out['obs_list'] = _median_us(lambda i: obs.update(1e-3 * i, tip_list, p_list))
    tau = np.zeros(3)
    o_args = (obs.system.model, obs._cfg, obs._columns, obs._combine, obs.system.gravity_force, obs._tip_q,
              obs._load_map, tip, obs._state[:0], obs._state[:0], False, p_obs, tau)
    obs_tick = _kn.OBSERVER_TICKS[obs.system.kind]
    out['obs_kernel'] = _median_us(lambda i: obs_tick(*o_args, 1e-3, False, obs._phi, obs._a_q, obs._a_v, obs._state,
                                                      obs._out))
    return out


def run() -> None:
    robot = Manipulator([ModuleParams.stiff_flop()])
    par = ControllerParams()
    print(f'circle: radius {CIRCLE.radius / MM:g} mm, period {CIRCLE.period:g} s, common mode '
          f'{par.common_mode / KPA if isinstance(par.common_mode, float) else par.common_mode} kPa, bounds '
          f'[{P_MIN / KPA:g}, {P_MAX / KPA:g}] kPa, gains kp {par.kp:g} 1/s^2, kd {par.kd:g} 1/s, ki {par.ki:g} 1/s^3')
    print(f'{"plant":26s} {"RMS mm":>8s} {"max mm":>8s} {"out-of-bounds":>13s} {"infeasible":>10s} '
          f'{"p range kPa":>13s} {"z mm":>6s} {"tick us (med/p99)":>18s}  verdict')
    for name, kw in PLANTS:
        r = circle(robot, kw)
        target = RMS_NOMINAL if not kw else RMS_STIFFNESS
        ok = not r['failed'] and r['rms'] <= target and r['oob'] == 0
        print(f'{name:26s} {r["rms"]:8.4f} {r["max"]:8.4f} {r["oob"]:13d} {r["infeasible"]:10d} '
              f'{r["p_lo"]:6.1f}-{r["p_hi"]:<6.1f} {r["z"]:6.2f} {r["tick_med"]:8.0f}/{r["tick_p99"]:<8.0f}  '
              f'{_verdict(ok)} (RMS <= {target:g} mm, 0 out of bounds)')

    print(f'configuration control: node circle, period {CIRCLE.period:g} s, node lateral error over t >= {SETTLE:g} s')
    print(f'{"task / plant":44s} {"RMS mm":>8s} {"max mm":>8s} {"out-of-bounds":>13s} {"infeasible":>10s} '
          f'{"p range kPa":>13s}  verdict')
    two = Manipulator([ModuleParams.stiff_flop()] * 2)
    lag_rows = {'20 ms pressure lag': {'pressure_lag': 0.02}}
    two_plants = [*PLANTS[:3], *lag_rows.items()]
    tasks: list[tuple[str, Manipulator, tuple[int, int], float, list[tuple[str, dict[str, float]]]]] = [
        ('1 module, mid point, r 1.25 mm', robot, (0, 1), 1.25 * MM, PLANTS),
        ('2 modules, junction, r 1 mm', two, (0, 2), 1.0 * MM, two_plants),
        ('2 modules, mid point 0, r 0.25 mm', two, (0, 1), 0.25 * MM, two_plants),
    ]
    for task, arm, node, radius, plants in tasks:
        for name, kw in plants:
            r = configuration(arm, node, radius, kw)
            ok = not r['failed'] and r['rms'] <= RMS_CONFIGURATION and r['oob'] == 0
            comparison = arm is two and name in lag_rows
            verdict = '(comparison, no target)' if comparison else \
                f'{_verdict(ok)} (RMS <= {RMS_CONFIGURATION:g} mm, 0 out of bounds)'
            print(f'{task + ", " + name:44s} {r["rms"]:8.4f} {r["max"]:8.4f} {r["oob"]:13d} {r["infeasible"]:10d} '
                  f'{r["p_lo"]:6.1f}-{r["p_hi"]:<6.1f}  {verdict}')

    print(f'observer: 50 kPa common mode, tip noise {NOISE / MM:g} mm, lateral error in % of the amplitude '
          '(RMS / max over t >= 0.5 s)')
    cases: list[tuple[str, float, ObserverParams | None, float | None]] = [
        ('matched', 1.0, None, OBS_MATCHED),
        ('E -10 % plant', 0.9, None, OBS_STIFFNESS),
        ('E +10 % plant', 1.1, None, OBS_STIFFNESS),
        ("E -10 % plant, 'internal' mode", 0.9, ObserverParams(axial='internal'), None),
        ("E -10 % plant, 'coupled' form", 0.9, ObserverParams(axial='coupled'), None),
    ]
    for name, scale, params, target in cases:
        for sinusoid in (False, True):
            rms, peak, tick = observer(robot, sinusoid, scale, params)
            kind = '0.5 Hz sinusoid' if sinusoid else 'constant'
            verdict = ('(comparison, no target)' if target is None
                       else f'{_verdict(rms <= target)} (<= {target:g} %)')
            print(f'  {name:31s} {kind:15s} {rms:6.2f} % / {peak:6.2f} %   tick {tick:4.0f} us  {verdict}')

    print('sheared plant and model (shear=True, 5 points per module): circle as above')
    print(f'{"plant":26s} {"RMS mm":>8s} {"max mm":>8s} {"out-of-bounds":>13s} {"infeasible":>10s} '
          f'{"p range kPa":>13s} {"z mm":>6s} {"tick us (med/p99)":>18s}  verdict')
    for name, kw in PLANTS[:3]:
        r = circle(robot, kw, shear=True)
        target = RMS_NOMINAL if not kw else RMS_STIFFNESS
        ok = not r['failed'] and r['rms'] <= target and r['oob'] == 0
        print(f'{name:26s} {r["rms"]:8.4f} {r["max"]:8.4f} {r["oob"]:13d} {r["infeasible"]:10d} '
              f'{r["p_lo"]:6.1f}-{r["p_hi"]:<6.1f} {r["z"]:6.2f} {r["tick_med"]:8.0f}/{r["tick_p99"]:<8.0f}  '
              f'{_verdict(ok)} (RMS <= {target:g} mm, 0 out of bounds)')
    print('sheared observer: lateral error in % of the amplitude (RMS / max over t >= 0.5 s)')
    for name, scale, _, target in cases[:3]:
        for sinusoid in (False, True):
            rms, peak, tick = observer(robot, sinusoid, scale, None, shear=True)
            kind = '0.5 Hz sinusoid' if sinusoid else 'constant'
            print(f'  {name:31s} {kind:15s} {rms:6.2f} % / {peak:6.2f} %   tick {tick:4.0f} us  '
                  f'{_verdict(target is not None and rms <= target)} (<= {target:g} %)')

    print(f'tick cost: median over {TICKS} ticks [us], public update() with float64 arrays / lists, bare '
          'compiled tick; verdict on the slower public form')
    print(f'{"configuration":38s} {"controller arrays/lists/kernel":>31s} {"observer arrays/lists/kernel":>29s}  '
          'verdict')
    for name, n_modules, points, shear, target in TICK_TARGETS:
        c = tick_costs(n_modules, points, shear)
        worst = max(c['ctl_array'], c['ctl_list'], c['obs_array'], c['obs_list'])
        print(f'{name:38s} {c["ctl_array"]:9.1f} {c["ctl_list"]:9.1f} {c["ctl_kernel"]:9.1f}   '
              f'{c["obs_array"]:8.1f} {c["obs_list"]:8.1f} {c["obs_kernel"]:9.1f}  '
              f'{_verdict(worst <= target)} (<= {target:g} us)')


if __name__ == '__main__':
    run()
