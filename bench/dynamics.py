"""Dynamics benchmark: cost of the Ritz EOM, real-time factor of the 1 ms driver step, linearised modes.

- EOM evaluation: one evaluation of the packed model (`_packed.evaluate_kirchhoff` / `evaluate_sheared`,
  M, Q and C in one pass, what the steppers call) by a compiled call from Python with preallocated
  outputs, i.e. including numba's dispatch; time.perf_counter over CALLS calls after a warm-up, median
  of REPEATS such blocks. Also the same evaluations in a compiled loop: the arithmetic alone, as the
  steppers see it. Both the
  positions-only (paper) model and the sheared one (shear and twist coordinates, `shear=True`).
- Real-time factor: `RitzDynamics.step` (the production ROS2 Rosenbrock-W and the linearly implicit
  Euler, dt = 1 ms, input validation included) over a 2 s pressure step from the straight arm at
  rest: simulated time / wall time, median of REPEATS runs.
- Accuracy at 1 ms: the largest tip deviation from a fine RK4 solution (dt = 10 us) during the
  first 0.3 s after a 100 kPa step, when the lightly damped 46 Hz axial mode rings.
- Equilibrium vs the Cosserat statics: the rest state F(q, 0) = 0 of both models.
- Modes: eigenvalues of the first-order system [[0, I], [M^-1 K, -M^-1 C]] of one module at rest
  under gravity (K = dQ/dq), for both readings of the damping (see flop_ros.model.dynamics).

Table I modules, stretch softening on, gravity along the backbone.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from numba import njit
from numpy.typing import NDArray

from flop_ros.model import Manipulator, ModuleParams, _packed
from flop_ros.model._dynamics_kernels import MASS_AND_DAMPING
from flop_ros.model.cosserat import solve_cosserat
from flop_ros.model.dynamics import RitzDynamics, RitzSystem

Array = NDArray[np.float64]

CALLS = 20000
REPEATS = 5
DURATION = 2.0
DT = 1e-3
#: targets at 3 points per module: EOM time [us] and real-time factor, per number of modules
EOM_US = {1: 10.0, 2: 20.0}
RTF = {1: 100.0, 2: 25.0}
#: RK4's stability limit on the imaginary and negative real axis, |h lambda| <~ 2.8
RK4_BOUND = 2.785


def _robot(n_modules: int) -> Manipulator:
    return Manipulator([ModuleParams.stiff_flop()] * n_modules, gravity=(0.0, 0.0, 9.81), stretch_softening=True)


@njit(cache=True)
def _eom_loop_kirchhoff(n, model, n_mod, n_g, q, v, loads, softening, law, want_matrices, m, f, c):  # type: ignore[no-untyped-def]
    for _ in range(n):
        _packed.evaluate_kirchhoff(model, n_mod, n_g, q, v, loads, softening, law, want_matrices, m, f, c)


@njit(cache=True)
def _eom_loop_sheared(n, model, n_mod, n_g, q, v, loads, softening, law, want_matrices, m, f, c):  # type: ignore[no-untyped-def]
    for _ in range(n):
        _packed.evaluate_sheared(model, n_mod, n_g, q, v, loads, softening, law, want_matrices, m, f, c)


def eom_time(n_modules: int, points: int, shear: bool = False) -> tuple[float, float, int]:
    """Median time of one compiled EOM evaluation called from Python and from compiled code [s], and n_q."""
    system = RitzSystem(_robot(n_modules), points, shear=shear)
    rng = np.random.default_rng(0)
    q = system.straight_q() + 1e-4 * rng.standard_normal(system.n_q)
    v = 1e-2 * rng.standard_normal(system.n_q)
    loads = system.loads(np.full(3 * n_modules, 30e3), (0.01, 0.0, 0.0))
    n_q, n_g = system.n_q, system.weights.shape[1]
    args = (system.model, n_modules, n_g, q, v, loads, system.softening, system.law, MASS_AND_DAMPING,
            np.empty((n_q, n_q)), np.empty(n_q), np.empty((n_q, n_q)))
    loop = _eom_loop_sheared if shear else _eom_loop_kirchhoff
    loop(1, *args)
    calls = CALLS if not shear else CALLS // 10
    times, inner = [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(calls):
            loop(1, *args)
        times.append((time.perf_counter() - t0) / calls)
        t0 = time.perf_counter()
        loop(calls, *args)
        inner.append((time.perf_counter() - t0) / calls)
    return float(np.median(times)), float(np.median(inner)), n_q


def realtime_factor(n_modules: int, points: int, method: str, shear: bool = False) -> tuple[float, float, float]:
    """(median and best real-time factor, median step time [s]) of RitzDynamics.step at 1 ms, 2 s pressure step.

    One step of each method per 1 ms (max_substep=None): the cost of the methods themselves. The driver's
    default, ROS2 in substeps, is measured by bench/core_speed.py against its own target.
    """
    dyn = RitzDynamics(_robot(n_modules), points, method=method, shear=shear,  # type: ignore[arg-type]
                       max_substep=None)
    pressures = np.zeros(3 * n_modules)
    pressures[0], pressures[-2] = 100e3, 60e3
    n_steps = round(DURATION / DT)
    dyn.step(DT, pressures)
    walls = []
    for _ in range(REPEATS if not shear else 2):
        dyn.reset()
        t0 = time.perf_counter()
        for _ in range(n_steps):
            dyn.step(DT, pressures)
        walls.append(time.perf_counter() - t0)
        if dyn.status != 'running':
            raise RuntimeError(dyn.message)
    wall = float(np.median(walls))
    return DURATION / wall, DURATION / min(walls), wall / n_steps


ACCURACY_T = 0.3


def step_response(n_modules: int, method: str, dt: float) -> Array:
    """Tip positions [m] every dt after a 100 kPa step on input 1 of every module, from rest, shape (T, 3)."""
    dyn = RitzDynamics(_robot(n_modules), 3, method=method, max_substep=None)  # type: ignore[arg-type]
    dyn.reset(dyn.equilibrium(np.zeros(3 * n_modules)).q)
    pressures = np.tile([100e3, 0.0, 0.0], n_modules)
    tips = []
    for _ in range(round(ACCURACY_T / dt)):
        dyn.step(dt, pressures)
        tips.append(dyn.tip_position)
    return np.array(tips)


def modes(damping: str, points: int = 3, shear: bool = False) -> tuple[Array, Array, Array]:
    """Linearised modes of one module at rest: (eigenvalues [1/s], undamped frequencies [Hz], axial share).

    Eigenvalues are those with Im >= 0, sorted by modulus; the axial share of an undamped mode is the
    fraction of its mass-weighted shape in the z coordinates.
    """
    dyn = RitzDynamics(_robot(1), points, damping=damping, shear=shear)  # type: ignore[arg-type]
    system = dyn.system
    pressures = np.zeros(3)
    eq = dyn.equilibrium(pressures)
    if not eq.converged:
        raise RuntimeError(eq.message)
    loads, zero = system.loads(pressures), np.zeros(system.n_q)
    terms = system.evaluate(eq.q, zero, loads)
    stiffness = system.stiffness(eq.q, zero, loads)
    n_q = system.n_q
    jac = np.block([[np.zeros((n_q, n_q)), np.eye(n_q)],
                    [np.linalg.solve(terms.mass, stiffness), -np.linalg.solve(terms.mass, terms.damping)]])
    eig = np.linalg.eigvals(jac)
    eig = eig[eig.imag >= 0.0]
    eig = eig[np.argsort(np.abs(eig))]
    omega2, shapes = np.linalg.eig(-np.linalg.solve(terms.mass, stiffness))
    order = np.argsort(omega2.real)
    freqs = np.sqrt(omega2.real[order]) / (2 * np.pi)
    shapes = shapes.real[:, order]
    weighted = shapes * (terms.mass @ shapes)
    axial = np.sum(weighted[2:system.series.n_nodes_q:3], axis=0) / np.sum(weighted, axis=0)
    return eig, freqs, axial


def _verdict(ok: bool) -> str:
    return 'PASS' if ok else 'MISS'


#: (label, pressures per module [Pa], tip force [N]) for the equilibrium comparison
EQUILIBRIUM_CASES = [
    ('150 kPa input 1', (150e3, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ('150 kPa + 1 N axial', (150e3, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ('150 kPa + 1 N in plane', (150e3, 0.0, 0.0), (1.0, 0.0, 0.0)),
    ('150 kPa + 1 N out of plane', (150e3, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ('150 kPa + 1 N oblique', (150e3, 0.0, 0.0), (0.0, 0.7, -0.7)),
    ('1 N lateral, no pressure', (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
]
#: the sheared model's target: within 0.1 mm of the Cosserat statics
SHEAR_GAP_MM = 0.1


def equilibrium_gaps(checks: list[tuple[str, float, str, bool]]) -> None:
    """Print how far the dynamics' equilibria lie from the Cosserat statics, with and without shear.

    Positions-only (3 points) against the Cosserat rod as is, with torsion made rigid (K_u,z x 1e6) and
    with shear and torsion made rigid (K_v,xy x 1e6 too: the Kirchhoff rod it models); the sheared
    model (3, 4, 5 points) against the Cosserat rod as is.
    """
    print('\nDynamics equilibrium (F(q, 0) = 0) vs Cosserat statics: tip distance [mm]')
    print(f'{"":36s} {"positions-only, 3 points":^30s} {"sheared":^26s}')
    print(f'{"modules":>7s} {"case":28s} {"cosserat":>9s} {"no twist":>9s} {"Kirchhoff":>10s} '
          f'{"3 pts":>8s} {"4 pts":>8s} {"5 pts":>8s}')
    worst = {points: 0.0 for points in (3, 4, 5)}
    for n in (1, 2):
        robot = _robot(n)
        grid = robot.series_grid(3)
        dyn = RitzDynamics(robot, 3)
        sheared = {points: RitzDynamics(robot, points, shear=True) for points in (3, 4, 5)}
        for label, per_module, force in EQUILIBRIUM_CASES:
            pressures = np.tile(per_module, n)
            tip = dyn.equilibrium(pressures, force).tip_position
            case = robot.load_case(pressures, force)
            ku_rigid = case.ku * np.array([1.0, 1.0, 1e6])
            kv_rigid = case.kv * np.array([1e6, 1e6, 1.0])
            refs = [solve_cosserat(robot.lengths, c, grid.node_arc).tip_position
                    for c in (case, replace(case, ku=ku_rigid), replace(case, ku=ku_rigid, kv=kv_rigid))]
            gaps = ' '.join(f'{np.linalg.norm(tip - r) * 1e3:9.3f}' for r in refs)
            shear_gaps = []
            for points, sim in sheared.items():
                eq = sim.equilibrium(pressures, force)
                gap = np.linalg.norm(eq.tip_position - refs[0]) * 1e3 if eq.converged else math.inf
                worst[points] = max(worst[points], gap)
                shear_gaps.append(f'{gap:8.4f}')
            print(f'{n:7d} {label:28s} {gaps}  {" ".join(shear_gaps)}')
    print('  (positions-only: shear, about L/(G a) = 2.1 mm/N, and torsion are missing; sheared: the rest is the '
          'Ritz series of the backbone, which converges with points)')
    print('  worst sheared gap: ' + ', '.join(f'{gap:.4f} mm at {points} points' for points, gap in worst.items()))
    checks.append(('sheared equilibrium vs cosserat (5 pts)', worst[5], f'<= {SHEAR_GAP_MM:g} mm',
                   worst[5] <= SHEAR_GAP_MM))


def run() -> None:
    """Measure and print EOM cost, real-time factors and the linearised modes, then the targets."""
    t_start = time.perf_counter()
    print('Ritz dynamics (PVW, Eq. 8-19; positions-only and sheared): Table I modules, stretch softening on, '
          'gravity along z')
    checks: list[tuple[str, float, str, bool]] = []

    print(f'\nEOM evaluation (compiled M, Q, C in one pass, called from Python; median of {REPEATS} blocks)')
    print(f'{"model":>15s} {"modules":>7s} {"points":>6s} {"n_q":>4s} {"us/call":>8s} {"compiled loop":>14s}')
    for shear in (False, True):
        for n in (1, 2):
            for points in (3, 4, 5):
                seconds, inner, n_q = eom_time(n, points, shear)
                us = seconds * 1e6
                model = 'sheared' if shear else 'positions-only'
                print(f'{model:>15s} {n:7d} {points:6d} {n_q:4d} {us:8.2f} {inner * 1e6:11.2f} us')
                if points == 3 and not shear:
                    checks.append((f'{n} mod EOM evaluation (3 pts)', us, f'<= {EOM_US[n]:g} us', us <= EOM_US[n]))

    print(f'\nReal-time factor of RitzDynamics.step, one step per period (max_substep=None; the substepped default '
          f'is in core_speed)\n  (dt = {DT * 1e3:g} ms, {DURATION:g} s pressure step 100/60 kPa; '
          f'median of {REPEATS} runs)')
    print(f'{"model":>15s} {"method":>14s} {"modules":>7s} {"points":>6s} {"us/step":>8s} {"RTF":>7s} {"(best)":>8s}')
    for shear in (False, True):
        for method in ('rosenbrock2', 'implicit_euler'):
            for n in (1, 2):
                for points in (3, 4, 5):
                    rtf, best, step = realtime_factor(n, points, method, shear)
                    model = 'sheared' if shear else 'positions-only'
                    print(f'{model:>15s} {method:>14s} {n:7d} {points:6d} {step * 1e6:8.2f} {rtf:7.1f}x {best:7.1f}x')
                    if points == 3 and not shear:
                        checks.append((f'{n} mod real-time factor ({method}, 3 pts)', rtf, f'>= {RTF[n]:g} x',
                                       rtf >= RTF[n]))

    print(f'\nAccuracy at dt = 1 ms: largest tip deviation from RK4 (dt = 10 us) in the first {ACCURACY_T:g} s '
          'after a 100 kPa step on input 1 (3 points)')
    for n in (1, 2):
        reference = step_response(n, 'rk4', 1e-5)[99::100]  # at the times of the 1 ms steps
        for method in ('rosenbrock2', 'implicit_euler'):
            deviation = np.max(np.linalg.norm(step_response(n, method, DT) - reference, axis=1))
            print(f'  {n} module(s) {method:>14s}: {deviation * 1e3:7.3f} mm')

    equilibrium_gaps(checks)

    print('\nLinearised modes of one module at rest (hanging under gravity, no pressure)')
    for damping, shear in (('lumped', False), ('distributed', False), ('lumped', True)):
        for points in (3, 5):
            eig, freqs, axial = modes(damping, points, shear)
            is_axial = axial > 0.5
            first_axial = freqs[is_axial][0]
            first_bending = freqs[~is_axial][0]
            fastest = eig[np.argmax(np.abs(eig))]
            model = 'sheared ' if shear else ''
            print(f'{model}damping={damping:11s} points={points}: undamped first bending {first_bending:6.1f} Hz, '
                  f'first axial {first_axial:6.1f} Hz; fastest eigenvalue {fastest.real:9.1f}{fastest.imag:+9.1f}j 1/s '
                  f'(RK4 needs dt <~ {RK4_BOUND / np.abs(fastest) * 1e3:.2f} ms)')
            shown = ', '.join(f'{e.real:.1f}{e.imag:+.1f}j' for e in eig)
            print(f'    eigenvalues (Im >= 0) [1/s]: {shown}')

    print('\ntargets')
    for what, value, target, ok in checks:
        unit = 'us' if 'EOM' in what else 'mm' if 'cosserat' in what else 'x'
        print(f'  {what:40s} {value:9.4g} {unit:2s}  target {target:10s}  {_verdict(ok)}')
    n_pass = sum(ok for *_, ok in checks)
    print(f'{n_pass}/{len(checks)} targets met; dynamics benchmark took {time.perf_counter() - t_start:.0f} s')


if __name__ == '__main__':
    run()
