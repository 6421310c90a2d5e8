"""Core speed (issue 8): the public dynamics API as users and nodes call it, beside the bare compiled loop.

All in one run, PASS/MISS per target:
- Input forms: `RitzDynamics.step` with a float64 vector, a list, a tuple, a nested (n_modules, 3)
  list and an int array, and `Manipulator.simulate` per step (the difference of two run lengths,
  which cancels its set-up and initial equilibrium), all from rest in the equilibrium of the
  pressures (as simulate starts), against the compiled stepper called in a
  compiled loop (`_bare_loop_*`: the arithmetic alone) and from a Python loop. Targets: simulate per
  step <= 1.3x the compiled loop, step with a list or tuple <= 1.5x step with a float64 vector; one
  and two modules, both kinematic forms, 3 points, the default stepper. Median of REPEATS blocks.
- Accuracy against cost of the stepper choices at the 1 ms control period: peak tip deviation from
  fine RK4 over the 0.3 s after a 100 kPa step, and the real-time factor of one module (2 s run),
  for positions-only 3 points and sheared 3 and 5 points. Target (the default, positions-only,
  3 points): <= 0.15 mm at >= 50x real time.
- The tip orientation the driver publishes every period (`RitzDynamics.tip_orientation`, one
  compiled call over the module tips) beside `tip_position`, both forms. Target: <= 5 us.
- Start-up in fresh processes on a throw-away cache directory: cold (empty cache) and warm, import
  -> first step and import -> first static solve, and which kernels cost what cold (numba's compile
  events). Targets: warm <= 3 s each; cold first step <= 45 s for one configuration.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial

import numpy as np
from numba import njit

from flop_ros.model import Manipulator, ModuleParams, RitzDynamics
from flop_ros.model.integrators import rosenbrock2_kirchhoff, rosenbrock2_sheared

STEPS = 1000
REPEATS = 5
DT = 1e-3
TARGET_SIMULATE = 1.3
TARGET_FORMS = 1.5
TARGET_DEVIATION_MM = 0.15
TARGET_RTF = 50.0
TARGET_TIP_US = 5.0
TARGET_WARM_S = 3.0
TARGET_COLD_S = 45.0


@njit(cache=True)
def _bare_loop_kirchhoff(n, sim, h, pressures):  # type: ignore[no-untyped-def]
    for _ in range(n):
        rosenbrock2_kirchhoff(sim, h, pressures)


@njit(cache=True)
def _bare_loop_sheared(n, sim, h, pressures):  # type: ignore[no-untyped-def]
    for _ in range(n):
        rosenbrock2_sheared(sim, h, pressures)


def _verdict(ok: bool) -> str:
    return 'PASS' if ok else 'MISS'


def _median_per_step(run: Callable[[], object], steps: int) -> float:
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        run()
        times.append((time.perf_counter() - t0) / steps)
    return float(np.median(times))


def _compiled_loop(dyn: RitzDynamics, start: np.ndarray, loop: Callable[..., None], steps: int,
                   pressures: np.ndarray) -> None:
    dyn.reset(start)
    loop(steps, dyn._sim, DT, pressures)


def _python_loop(dyn: RitzDynamics, start: np.ndarray, steps: int, pressures: np.ndarray) -> None:
    dyn.reset(start)
    stepper, sim = dyn._stepper, dyn._sim
    for _ in range(steps):
        stepper(sim, DT, pressures)


def _public_steps(dyn: RitzDynamics, start: np.ndarray, steps: int, pressures: object) -> None:
    dyn.reset(start)
    for _ in range(steps):
        dyn.step(DT, pressures)  # type: ignore[arg-type]


def input_forms(checks: list[tuple[str, float, str, bool]]) -> None:
    """Per-step cost of every input form through the public API beside the bare compiled stepper."""
    print(f'\nPer step [us] at dt = 1 ms (default stepper: ROS2 in 0.5 ms substeps), 3 points, median of {REPEATS}')
    print(f'{"model":>15s} {"mod":>3s} {"compiled":>9s} {"py loop":>8s} {"f64":>7s} {"list":>7s} {"tuple":>7s} '
          f'{"nested":>7s} {"int":>7s} {"simulate":>9s}   list/f64 tuple/f64 simulate/compiled')
    for shear in (False, True):
        for n in (1, 2):
            robot = Manipulator([ModuleParams.stiff_flop()] * n)
            dyn = RitzDynamics(robot, shear=shear)
            p = np.tile([60e3, 0.0, 20e3], n)
            loop = _bare_loop_sheared if shear else _bare_loop_kirchhoff
            loop(1, dyn._sim, DT, p)
            steps = STEPS // 4 if shear else STEPS

            forms = {'f64': p, 'list': p.tolist(), 'tuple': tuple(p.tolist()), 'nested': p.reshape(n, 3).tolist(),
                     'int': p.astype(np.int64)}
            # every run starts at rest in the equilibrium for p, as simulate does (the same Jacobian refreshes)
            start = dyn.equilibrium(p).q
            bare = _median_per_step(partial(_compiled_loop, dyn, start, loop, steps, p), steps)
            py_loop = _median_per_step(partial(_python_loop, dyn, start, steps, p), steps)
            per_form = {name: _median_per_step(partial(_public_steps, dyn, start, steps, form), steps)
                        for name, form in forms.items()}
            pressures = [[60e3, 0.0, 20e3]] * n  # as a user writes it
            short, long_ = 0.1 * steps * DT, 0.6 * steps * DT
            sim_short = _median_per_step(partial(robot.simulate, short, pressures, shear=shear), 1)
            sim_long = _median_per_step(partial(robot.simulate, long_, pressures, shear=shear), 1)
            per_sim = (sim_long - sim_short) / round((long_ - short) / DT)
            model = 'sheared' if shear else 'positions-only'
            r_list, r_tuple = per_form['list'] / per_form['f64'], per_form['tuple'] / per_form['f64']
            r_sim = per_sim / bare
            print(f'{model:>15s} {n:3d} {bare * 1e6:9.2f} {py_loop * 1e6:8.2f} '
                  + ' '.join(f'{per_form[k] * 1e6:7.2f}' for k in forms)
                  + f' {per_sim * 1e6:9.2f}   {r_list:8.2f} {r_tuple:9.2f} {r_sim:17.2f}')
            label = f'{model} {n} mod'
            checks.append((f'{label}: simulate / compiled loop', r_sim, f'<= {TARGET_SIMULATE}x',
                           r_sim <= TARGET_SIMULATE))
            worst = max(r_list, r_tuple)
            checks.append((f'{label}: step list or tuple / f64', worst, f'<= {TARGET_FORMS}x',
                           worst <= TARGET_FORMS))


ACCURACY_T = 0.3
#: (label, RitzDynamics options) of the stepper choices; the first is the default
CHOICES: list[tuple[str, dict[str, object]]] = [
    ('ROS2, driver default (0.5/0.33 ms)', {}),
    ('ROS2, one step per period', {'max_substep': None}),
    ('ROS2, 0.5 ms substeps', {'max_substep': 5e-4}),
    ('ROS2, 1/3 ms substeps', {'max_substep': 1e-3 / 3}),
    ('linearly implicit Euler, 1 step', {'method': 'implicit_euler', 'max_substep': None}),
]


def _tips(dyn: RitzDynamics, dt: float, n_steps: int, every: int = 1) -> np.ndarray:
    dyn.reset(dyn.equilibrium(np.zeros(3)).q)
    pressures = np.array([100e3, 0.0, 0.0])
    tips = []
    for i in range(n_steps):
        dyn.step(dt, pressures)
        if i % every == every - 1:
            tips.append(dyn.tip_position)
    return np.array(tips)


def _rtf(dyn: RitzDynamics) -> float:
    pressures = np.array([100e3, 0.0, 60e3])
    dyn.step(DT, pressures)
    walls = []
    for _ in range(3):
        dyn.reset()
        t0 = time.perf_counter()
        for _ in range(2000):
            dyn.step(DT, pressures)
        walls.append(time.perf_counter() - t0)
    return 2.0 / float(np.median(walls))


def accuracy_and_cost(checks: list[tuple[str, float, str, bool]]) -> None:
    """Peak deviation from fine RK4 and the real-time factor of each stepper choice, one module."""
    print(f'\nStepper choices at the 1 ms period: peak tip deviation from fine RK4 in the {ACCURACY_T:g} s after a '
          '100 kPa step [mm], real-time factor (one module)')
    robot = Manipulator([ModuleParams.stiff_flop()])
    print(f'{"choice":34s} ' + ' '.join(f'{name:>22s}' for name in ('positions-only 3 pts', 'sheared 3 pts',
                                                                    'sheared 5 pts')))
    forms = [(3, False, 2e-5), (3, True, 5e-6), (5, True, 5e-6)]
    references = []
    for points, shear, h in forms:
        every = round(DT / h)
        fine = RitzDynamics(robot, points, method='rk4', shear=shear, max_substep=None)
        references.append(_tips(fine, h, round(ACCURACY_T / h), every))
    for label, options in CHOICES:
        cells = []
        for (points, shear, _), reference in zip(forms, references, strict=True):
            dyn = RitzDynamics(robot, points, shear=shear, **options)  # type: ignore[arg-type]
            deviation = float(np.max(np.linalg.norm(_tips(dyn, DT, round(ACCURACY_T / DT)) - reference, axis=1)))
            rtf = _rtf(RitzDynamics(robot, points, shear=shear, **options))  # type: ignore[arg-type]
            cells.append(f'{deviation * 1e3:8.3f} mm {rtf:7.1f}x  ')
            if not options and points == 3:
                form = 'sheared' if shear else 'pos-only'
                checks.append((f'default stepper deviation ({form} 3 pts)', deviation * 1e3,
                               f'<= {TARGET_DEVIATION_MM} mm', deviation * 1e3 <= TARGET_DEVIATION_MM))
            if not options and not shear:
                checks.append(('default stepper real time (pos-only 3 pts)', rtf, f'>= {TARGET_RTF:g}x',
                               rtf >= TARGET_RTF))
        print(f'{label:34s} ' + ' '.join(cells))


#: a fresh process: import, first step of the default stepper, first static solve; timings and compile events
_START = """
import json, sys, time
t0 = time.perf_counter()
from numba.core import event
with event.install_recorder('numba:compile') as rec:
    from flop_ros.model import Manipulator, ModuleParams, RitzDynamics
    t1 = time.perf_counter()
    robot = Manipulator([ModuleParams.stiff_flop()])
    dyn = RitzDynamics(robot, shear=sys.argv[1] == 'sheared')
    dyn.step(1e-3, [60e3, 0.0, 0.0])
    t2 = time.perf_counter()
    robot.solve_static([60e3, 0.0, 0.0])
    t3 = time.perf_counter()
stack, inclusive = [], {}
for ts, ev in rec.buffer:
    name = ev.data['dispatcher'].py_func.__module__.split('.')[-1] + '.' + ev.data['dispatcher'].py_func.__qualname__
    if ev.is_start:
        stack.append((name, ts))
    else:
        name, start = stack.pop()
        if not stack:  # top-level compiles only: what a caller waited for
            inclusive[name] = inclusive.get(name, 0.0) + ts - start
print(json.dumps({'import': t1 - t0, 'step': t2 - t0, 'static': t3 - t2 + (t1 - t0), 'compiles': inclusive}))
"""


def _read(dyn: RitzDynamics, name: str, n: int) -> None:
    for _ in range(n):
        getattr(dyn, name)


def tip_pose_cost(checks: list[tuple[str, float, str, bool]]) -> None:
    """Median cost of the driver's per-period pose reads, one module, each form, on a bent state."""
    print('\nPose reads per driver period [us] (one module, bent state): tip_orientation, tip_position')
    robot = Manipulator([ModuleParams.stiff_flop()])
    for points, shear in ((3, False), (3, True), (5, True)):
        dyn = RitzDynamics(robot, points, shear=shear)
        dyn.reset(dyn.equilibrium([60e3, 0.0, 20e3]).q)
        costs = [1e6 * _median_per_step(partial(_read, dyn, name, 200), 200)
                 for name in ('tip_orientation', 'tip_position')]
        label = f'{"sheared" if shear else "pos-only"} {points} pts'
        print(f'  {label:18s} {costs[0]:7.2f} {costs[1]:7.2f}')
        checks.append((f'tip_orientation ({label})', costs[0], f'<= {TARGET_TIP_US:g} us',
                       costs[0] <= TARGET_TIP_US))


def _fresh_process(cache: str, form: str) -> dict[str, object]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, '-c', _START, form], env=env, capture_output=True, text=True, check=True)
    result: dict[str, object] = json.loads(out.stdout)
    return result


def start_up(checks: list[tuple[str, float, str, bool]]) -> None:
    """Cold and warm start-up in fresh processes on throw-away cache directories, per kinematic form."""
    print('\nStart-up in a fresh process (throw-away NUMBA_CACHE_DIR): import -> first step (default stepper) and '
          'import -> first static solve (ritz_galerkin) [s]')
    for form in ('positions-only', 'sheared'):
        with tempfile.TemporaryDirectory(prefix='flop_cache_') as cache:
            cold = _fresh_process(cache, form)
            warm = _fresh_process(cache, form)
        print(f'  {form:15s} cold: import {cold["import"]:5.1f}, first step {cold["step"]:6.1f}, '
              f'first static {cold["static"]:6.1f};  warm: import {warm["import"]:4.2f}, first step '
              f'{warm["step"]:4.2f}, first static {warm["static"]:4.2f}')
        compiles = sorted(cold['compiles'].items(), key=lambda kv: -kv[1])  # type: ignore[attr-defined]
        print('    cold compiles (top level, inclusive): ' + ', '.join(f'{k} {v:.1f} s' for k, v in compiles))
        for what in ('step', 'static'):
            seconds = float(warm[what])  # type: ignore[arg-type]
            checks.append((f'{form} warm import -> first {what}', seconds, f'<= {TARGET_WARM_S:g} s',
                           seconds <= TARGET_WARM_S))
        seconds = float(cold['step'])  # type: ignore[arg-type]
        checks.append((f'{form} cold import -> first step', seconds, f'<= {TARGET_COLD_S:g} s',
                       seconds <= TARGET_COLD_S))


def run() -> None:
    """Measure and print every figure of issue 8's dynamics side, then the targets."""
    t_start = time.perf_counter()
    print('Core speed: the public dynamics API beside the compiled stepper (Table I modules, softening on)')
    checks: list[tuple[str, float, str, bool]] = []
    input_forms(checks)
    accuracy_and_cost(checks)
    tip_pose_cost(checks)
    start_up(checks)
    print('\ntargets')
    for what, value, target, ok in checks:
        print(f'  {what:48s} {value:9.3f}  target {target:10s}  {_verdict(ok)}')
    n_pass = sum(ok for *_, ok in checks)
    print(f'{n_pass}/{len(checks)} targets met; core_speed benchmark took {time.perf_counter() - t_start:.0f} s')


if __name__ == '__main__':
    run()
