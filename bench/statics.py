"""Static-model benchmark: the paper's comparison of Ritz, Ritz-Galerkin, constant curvature and Cosserat.

For 1 and 2 stacked STIFF-FLOP modules (Table I, stretch softening on) and a representative set of
load cases, report per method: number of states, median cold and warm-started solve time, median
Newton iterations, and tip error against the Cosserat shooting reference; then check the targets.

Timing: time.perf_counter around `Manipulator.solve_static`, after one untimed warm-up call per
case and method (numba compiles on the first call; the cache in NUMBA_CACHE_DIR makes later runs
start fast). Per case the median over REPEATS solves is taken, then the median over the cases.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flop_ros.model import Equilibrium, Manipulator, ModuleParams, _kernels
from flop_ros.model.cosserat import MAX_EVALUATIONS

Array = NDArray[np.float64]

G = 9.81
KPA = 1e3
#: gravity vectors in flop_base: along the backbone (hanging, the paper's setup), against it, across it
GRAVITY = {'along': (0.0, 0.0, G), 'against': (0.0, 0.0, -G), 'across_x': (G, 0.0, 0.0),
           'across_y': (0.0, G, 0.0)}
#: (method, points per module); points only matter for the series methods
METHODS = [('ritz', 3), ('ritz_galerkin', 3), ('ritz', 5), ('ritz_galerkin', 5),
           ('constant_curvature', 3), ('cosserat', 3)]
SERIES = ('ritz', 'ritz_galerkin')
REFERENCE = ('cosserat', 3)
REPEATS = 7
#: the neighbouring load case of a warm start: +2 kPa on input 1 of every module, +10 mN in x and y
WARM_DP = 2.0 * KPA
WARM_DF = (0.01, 0.01, 0.0)

# targets
COLD_MS = {1: 0.5, 2: 2.0}
WARM_MS = 0.1
SPEEDUP = 100.0
ERROR_PCT = {3: 0.1, 5: 0.02}
#: issue 8 item 1: a list or tuple call may cost at most this multiple of the float64 call
FORM_RATIO = 1.5
#: calls per timed batch and batches (median) of the input-form comparison
FORM_CALLS, FORM_BATCHES = 200, 5


@dataclass(frozen=True)
class Case:
    """One static load case: gravity direction (key of GRAVITY), pressures (n, 3) [Pa], tip force [N]."""

    name: str
    gravity: str
    pressures: Array
    force: Array


def _case(name: str, gravity: str, pressures_kpa: list[list[float]], force: tuple[float, float, float]) -> Case:
    return Case(name, gravity, np.array(pressures_kpa, dtype=float) * KPA, np.array(force, dtype=float))


def load_cases(n_modules: int) -> list[Case]:
    """The representative case set: 0-150 kPa on 1-3 inputs, tip forces up to 1 N, gravity 3 ways.

    Input 1 bends toward -x, so a +x tip force opposes it (S shapes). Two modules buckle under about
    0.9 N of axial compression, so their axial case is tension (+z, along the hanging backbone).
    """
    z = (0.0, 0.0, 0.0)
    if n_modules == 1:
        return [
            _case('p1 50 kPa', 'along', [[50, 0, 0]], z),
            _case('p1 150 kPa', 'along', [[150, 0, 0]], z),
            _case('p1,p2 100,50 kPa', 'along', [[100, 50, 0]], z),
            _case('p 150,100,50 kPa', 'along', [[150, 100, 50]], z),
            _case('p 100,100,100 kPa (elongation)', 'along', [[100, 100, 100]], z),
            _case('S: p1 100 kPa, Fx +0.5 N', 'along', [[100, 0, 0]], (0.5, 0, 0)),
            _case('S: p1 150 kPa, Fx +1 N', 'along', [[150, 0, 0]], (1.0, 0, 0)),
            _case('3D: p1 100 kPa, Fy +0.5 N', 'along', [[100, 0, 0]], (0, 0.5, 0)),
            _case('no p, Fx -1 N', 'along', [[0, 0, 0]], (-1.0, 0, 0)),
            _case('p2 120 kPa, Fz +1 N (tension)', 'along', [[0, 120, 0]], (0, 0, 1.0)),
            _case('p3 120 kPa, Fz -1 N (compression)', 'along', [[0, 0, 120]], (0, 0, -1.0)),
            _case('p1 100 kPa, gravity against', 'against', [[100, 0, 0]], z),
            _case('p1 100 kPa, gravity across x', 'across_x', [[100, 0, 0]], z),
            _case('p1 100 kPa, Fx +0.3 N, g across y', 'across_y', [[100, 0, 0]], (0.3, 0, 0)),
        ]
    if n_modules == 2:
        return [
            _case('m0 p1 100 kPa', 'along', [[100, 0, 0], [0, 0, 0]], z),
            _case('m0, m1 p1 100 kPa', 'along', [[100, 0, 0], [100, 0, 0]], z),
            _case('S: m0 p1 100, m1 p2,p3 80 kPa', 'along', [[100, 0, 0], [0, 80, 80]], z),
            _case('3D: m0 150,50,0, m1 0,120,40 kPa', 'along', [[150, 50, 0], [0, 120, 40]], z),
            _case('S: p1 100 kPa both, Fx +0.5 N', 'along', [[100, 0, 0], [100, 0, 0]], (0.5, 0, 0)),
            _case('S: m1 p1 150 kPa, Fx +1 N', 'along', [[0, 0, 0], [150, 0, 0]], (1.0, 0, 0)),
            _case('3D: m0 p1, m1 p2 100 kPa, Fy +0.5 N', 'along', [[100, 0, 0], [0, 100, 0]], (0, 0.5, 0)),
            _case('m0 p1, m1 p3 120 kPa, Fz +1 N (tension)', 'along', [[120, 0, 0], [0, 0, 120]], (0, 0, 1.0)),
            _case('m0 p1 100 kPa, gravity against', 'against', [[100, 0, 0], [0, 0, 0]], z),
            _case('p1 100 kPa both, gravity across x', 'across_x', [[100, 0, 0], [100, 0, 0]], z),
            _case('m0 p2, m1 p1 100 kPa, F (.3,0,.3) N, g across y', 'across_y',
                  [[0, 100, 0], [100, 0, 0]], (0.3, 0, 0.3)),
        ]
    msg = f'`n_modules` must be 1 or 2, got {n_modules}'
    raise ValueError(msg)


def neighbour(case: Case) -> Case:
    """A slightly different load case whose solution warm-starts `case`."""
    p = case.pressures.copy()
    p[:, 0] += WARM_DP
    return Case(case.name + ' (neighbour)', case.gravity, p, case.force + np.array(WARM_DF))


def _timed(solve: Callable[[], Equilibrium], repeats: int,
           before: Callable[[], None] | None = None) -> tuple[Equilibrium, float]:
    """(result, median wall time [s]) over `repeats` calls after one untimed warm-up call.

    `before`, if given, runs untimed before every call (the warm-up included).
    """
    if before is not None:
        before()
    eq = solve()
    times = []
    for _ in range(repeats):
        if before is not None:
            before()
        t0 = time.perf_counter()
        eq = solve()
        times.append(time.perf_counter() - t0)
    return eq, float(np.median(times))


@dataclass
class Row:
    """Measurements of one method over the case set."""

    method: str
    points: int
    states: int
    unknowns: int
    cold: list[float]
    warm: list[float]
    iters_cold: list[int]
    iters_warm: list[int]
    tips: list[Array]
    converged: int
    problems: list[str]

    @property
    def label(self) -> str:
        """Method name with its points per module (series methods only)."""
        return f'{self.method} ({self.points} pts)' if self.method in SERIES else self.method


def _unknowns(eq: Equilibrium) -> int:
    """Size of the solver's unknown vector: q (series), base moment (cosserat), arc strains (CC)."""
    if eq.method == 'cosserat':
        return int(np.size(eq.extras['base_moment']))
    if eq.method == 'constant_curvature':
        return int(np.size(eq.extras['strains']))
    return int(np.size(eq.q))


def measure(n_modules: int, repeats: int = REPEATS) -> tuple[list[Case], list[Row]]:
    """Solve every case with every method; time cold and (series) warm-started solves."""
    cases = load_cases(n_modules)
    robots = {key: Manipulator([ModuleParams.stiff_flop()] * n_modules, gravity=g, stretch_softening=True)
              for key, g in GRAVITY.items()}
    rows = []
    for method, points in METHODS:
        row = Row(method, points, 0, 0, [], [], [], [], [], 0, [])
        for case in cases:
            robot = robots[case.gravity]

            def cold(robot: Manipulator = robot, case: Case = case, method: str = method,
                     points: int = points) -> Equilibrium:
                return robot.solve_static(case.pressures, case.force, method=method,
                                          points_per_module=points)

            eq, t_cold = _timed(cold, repeats)
            row.states, row.unknowns = int(np.size(eq.q)), _unknowns(eq)
            row.cold.append(t_cold)
            row.iters_cold.append(eq.iterations)
            row.tips.append(eq.tip_position)
            row.converged += int(eq.converged)
            if not eq.converged:
                row.problems.append(f'{case.name}: cold solve not converged ({eq.message}, '
                                    f'residual {eq.residual:.3g} m)')
            if method not in SERIES:
                continue
            near = neighbour(case)
            start: list[Array] = []

            def solve_neighbour(robot: Manipulator = robot, near: Case = near, method: str = method,
                                points: int = points, start: list[Array] = start) -> None:
                """The previous solve of a sequence: the neighbouring case, whose q is the warm start."""
                start[:] = [robot.solve_static(near.pressures, near.force, method=method,
                                               points_per_module=points).q]

            def warm(robot: Manipulator = robot, case: Case = case, method: str = method,
                     points: int = points, start: list[Array] = start) -> Equilibrium:
                return robot.solve_static(case.pressures, case.force, method=method, q0=start[0],
                                          points_per_module=points)

            eq_w, t_warm = _timed(warm, repeats, before=solve_neighbour)
            row.warm.append(t_warm)
            row.iters_warm.append(eq_w.iterations)
            gap = float(np.linalg.norm(eq_w.tip_position - eq.tip_position))
            if not eq_w.converged or gap > 1e-6:
                row.problems.append(f'{case.name}: warm start converged={eq_w.converged}, '
                                    f'{gap * 1e3:.4f} mm from the cold solution')
        rows.append(row)
    return cases, rows


def _verdict(ok: bool) -> str:
    return 'PASS' if ok else 'MISS'


def report(n_modules: int, cases: list[Case], rows: list[Row]) -> list[tuple[str, float, str, bool]]:
    """Print the comparison table of one arm; return the target checks (what, value, target, ok)."""
    length = n_modules * ModuleParams.stiff_flop().length
    ref = next(r for r in rows if (r.method, r.points) == REFERENCE)
    ref_tips = np.array(ref.tips)
    print(f'\n{n_modules} module(s), arm length {length * 1e3:.0f} mm, {len(cases)} load cases, '
          f'median of {REPEATS} solves per case')
    head = (f'{"method":26s} {"states":>6s} {"unkn":>5s} {"cold ms":>8s} {"(max)":>8s} {"warm ms":>8s} '
            f'{"(max)":>8s} {"it c/w":>7s} {"err max":>9s} {"mean":>9s} {"max %L":>8s} {"mean %L":>8s} '
            f'{"conv":>6s}')
    print(head)
    print('-' * len(head))
    checks: list[tuple[str, float, str, bool]] = []
    for r in rows:
        err = np.linalg.norm(np.array(r.tips) - ref_tips, axis=1)
        warm = (f'{np.median(r.warm) * 1e3:8.3f} {np.max(r.warm) * 1e3:8.3f}' if r.warm
                else f'{"-":>8s} {"-":>8s}')
        its = (f'{np.median(r.iters_cold):g}/{np.median(r.iters_warm):g}' if r.iters_warm
               else f'{np.median(r.iters_cold):g}/-')
        if r is ref:
            errs = f'{"(ref)":>9s} {"":>9s} {"":>8s} {"":>8s}'
        else:
            errs = (f'{err.max() * 1e3:7.4f}mm {err.mean() * 1e3:7.4f}mm {err.max() / length * 100:7.4f}% '
                    f'{err.mean() / length * 100:7.4f}%')
        print(f'{r.label:26s} {r.states:6d} {r.unknowns:5d} {np.median(r.cold) * 1e3:8.3f} '
              f'{np.max(r.cold) * 1e3:8.3f} {warm} {its:>7s} {errs} {r.converged:>3d}/{len(cases):<2d}')
        if r.method in SERIES:
            pct = float(err.max() / length * 100)
            checks.append((f'{n_modules} mod {r.label}: max tip error', pct, f'<= {ERROR_PCT[r.points]:g} %',
                           pct <= ERROR_PCT[r.points]))
            if r.points == 3:
                cold_ms = float(np.median(r.cold) * 1e3)
                warm_ms = float(np.median(r.warm) * 1e3)
                checks.append((f'{n_modules} mod {r.label}: cold solve', cold_ms,
                               f'<= {COLD_MS[n_modules]:g} ms', cold_ms <= COLD_MS[n_modules]))
                checks.append((f'{n_modules} mod {r.label}: warm solve', warm_ms, f'<= {WARM_MS:g} ms',
                               warm_ms <= WARM_MS))
    rg3 = next(r for r in rows if (r.method, r.points) == ('ritz_galerkin', 3))
    ratio = float(np.median(ref.cold) / np.median(rg3.cold))
    per_case = np.array(ref.cold) / np.array(rg3.cold)
    print(f'speed ratio ritz_galerkin (3 pts) : cosserat = 1 : {ratio:.0f} (ratio of medians; '
          f'per case {per_case.min():.0f}-{per_case.max():.0f})')
    checks.append((f'{n_modules} mod speed-up ritz_galerkin (3 pts) vs cosserat', ratio, f'>= {SPEEDUP:g} x',
                   ratio >= SPEEDUP))
    for r in rows:
        for p in r.problems:
            print(f'  ! {r.label}: {p}')
    return checks


def run() -> None:
    """Measure and print the static comparison table for 1 and 2 modules, then the targets."""
    t_start = time.perf_counter()
    print('Static equilibrium: Ritz / Ritz-Galerkin (Eq. 21-22) vs constant curvature vs Cosserat shooting')
    print('STIFF-FLOP Table I modules, stretch softening on; tip error = |tip - tip_cosserat|; %L = % of arm length')
    print('states = size of eq.q; unkn = size of the solver unknowns (q; cosserat: base moment; CC: arc strains)')
    print(f'cold: q0=None; warm: q0 = solution of the neighbouring case (+{WARM_DP / KPA:g} kPa on input 1 of every '
          f'module, +{WARM_DF[0] * 1e3:g} mN in x and y),')
    print('      solved (untimed) just before each timed warm solve, as in a sequence of solves; '
          'it c/w = median Newton iterations cold/warm')
    checks = []
    for n in (1, 2):
        cases, rows = measure(n)
        checks += report(n, cases, rows)
    checks += input_forms()
    worst_cases()
    cold_start()
    print('\ntargets')
    for what, value, target, ok in checks:
        unit = '%' if 'error' in what else ('x' if 'speed-up' in what or '/' in what else 'ms')
        print(f'  {what:50s} {value:9.4g} {unit:2s}  target {target:10s}  {_verdict(ok)}')
    n_pass = sum(ok for *_, ok in checks)
    print(f'{n_pass}/{len(checks)} targets met; statics benchmark took {time.perf_counter() - t_start:.0f} s')


def _per_call(calls: dict[str, Callable[[], object]]) -> dict[str, float]:
    """Time of one call [s] of each callable: the best of FORM_BATCHES rounds of FORM_CALLS calls.

    The callables take turns within every round, so a change of machine load hits them all alike.
    """
    for call in calls.values():
        call()
    best = dict.fromkeys(calls, math.inf)
    for _ in range(FORM_BATCHES):
        for name, call in calls.items():
            t0 = time.perf_counter()
            for _ in range(FORM_CALLS):
                call()
            best[name] = min(best[name], (time.perf_counter() - t0) / FORM_CALLS)
    return best


def _bare_kernel(robot: Manipulator, pressures: Array, force: Array, points: int) -> Callable[[], object]:
    """The compiled Newton solve of ritz_galerkin with every array prepared once: the floor of a solve."""
    grid = robot.series_grid(points)
    case = robot.load_case(pressures, force)
    n_mod, n_grid = grid.psi_grid.shape[:2]
    outputs = (np.empty((n_mod, n_grid, 3)), np.empty((n_mod, n_grid, 3, 3)), np.empty((n_mod, n_grid, 3)))
    jac = np.empty((grid.n_q, grid.n_q))
    start = grid.straight_q()

    def call() -> object:
        return _kernels.solve_newton(
            _kernels.GALERKIN, start, case.force, case.torque, case.gravity, grid.mu_half, grid.ptip_half,
            grid.pgrav_half, grid.psi_grid, grid.weights, grid.galerkin_matrix, grid.node_grid, case.kv, case.ku,
            case.fp, case.tp, grid.steps, case.softening, 1e-11, 50, grid.fd_step, jac, False, *outputs)
    return call


def input_forms() -> list[tuple[str, float, str, bool]]:
    """Public solve_static with each input form beside the float64 call and the bare compiled kernel."""
    print(f'\ninput forms (issue 8 item 1): ritz_galerkin cold solve through Manipulator.solve_static, '
          f'best of {FORM_BATCHES} interleaved rounds of {FORM_CALLS} calls')
    checks = []
    for n_modules in (1, 2):
        robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
        flat = [100e3, 0.0, 40e3, 0.0, 80e3, 0.0][:3 * n_modules]
        force = [0.2, 0.1, 0.0]
        forms: dict[str, tuple[object, object]] = {
            'float64 (n*3,)': (np.array(flat), np.array(force)),
            'list': (flat, force),
            'tuple': (tuple(flat), tuple(force)),
            '(n, 3) array': (np.array(flat).reshape(n_modules, 3), np.array(force)),
            'int array': (np.array(flat, dtype=np.int64), np.array(force)),
        }
        for points in (3, 5):
            calls: dict[str, Callable[[], object]] = {
                'bare kernel': _bare_kernel(robot, np.array(flat), np.array(force), points)}
            for name, (p, f) in forms.items():
                def call(p: object = p, f: object = f, robot: Manipulator = robot, points: int = points) -> Equilibrium:
                    return robot.solve_static(p, f, points_per_module=points)  # type: ignore[arg-type]
                calls[name] = call
            times = _per_call(calls)
            bare = times.pop('bare kernel')
            results = {name: np.concatenate([eq.q, eq.points.ravel()])
                       for name, eq in ((name, calls[name]()) for name in forms)}
            base = times['float64 (n*3,)']
            same = all(np.array_equal(r, results['float64 (n*3,)']) for r in results.values())
            print(f'  {n_modules} module(s), {points} pts: bare kernel {bare * 1e6:7.1f} us; '
                  f'bit-identical over forms: {same}')
            for name, t in times.items():
                print(f'    {name:16s} {t * 1e6:8.1f} us  {t / base:5.2f}x float64  {t / bare:5.2f}x bare kernel')
            for name in ('list', 'tuple'):
                ratio = times[name] / base
                checks.append((f'{n_modules} mod {points} pts solve_static({name}) / float64', ratio,
                               f'<= {FORM_RATIO:g} x', ratio <= FORM_RATIO and same))
    return checks


def worst_cases() -> None:
    """Wall time and work of the costliest accepted problems found (bounded by the iteration caps)."""
    print('\nbounded time: the costliest accepted problems found, per method (one solve each)')
    soft = ModuleParams.stiff_flop(length=1.0, youngs_modulus=1e3)
    table_one = ModuleParams.stiff_flop()
    problems = [
        ('2 x (1 m, 1 kPa), g across, 1 N', Manipulator([soft, soft], gravity=(9.81, 0.0, 0.0)),
         [1e5, 0, 0, 0, 1e5, 0], (0.0, 1.0, 0.0)),
        ('2 x Table I, no softening, 10 MPa', Manipulator([table_one] * 2, stretch_softening=False),
         [0, 1e7, 0, 0, 0, 1e7], (0.0, 0.0, 0.0)),
        ('3 x Table I, no softening, 20 N lateral', Manipulator([table_one] * 3, stretch_softening=False),
         [0.0] * 9, (20.0, 0.0, 0.0)),
    ]
    for label, robot, pressures, force in problems:
        for method in ('ritz_galerkin', 'ritz', 'constant_curvature', 'cosserat'):
            for points in ((3, 5) if method in SERIES else (3,)):
                t0 = time.perf_counter()
                eq = robot.solve_static(pressures, force, method=method, points_per_module=points)
                wall = time.perf_counter() - t0
                work = (f'{int(eq.extras["evaluations"])}/{MAX_EVALUATIONS} evaluations' if method == 'cosserat'
                        else f'{eq.iterations} iterations')
                name = f'{method} ({points} pts)' if method in SERIES else method
                print(f'  {label:40s} {name:22s} {wall:7.3f} s  {work:28s} converged={eq.converged}  '
                      f'{eq.message[:60]}')


COLD_SCRIPT = """
import time
t0, c0 = time.perf_counter(), time.process_time()
from flop_ros.model import Manipulator, ModuleParams
out = [f'import {time.perf_counter() - t0:.2f} s']
robot = Manipulator([ModuleParams.stiff_flop()])
for method in ('ritz_galerkin', 'cosserat', 'constant_curvature'):
    t, c = time.perf_counter(), time.process_time()
    robot.solve_static([50e3, 0.0, 0.0], method=method)
    out.append(f'first {method} {time.perf_counter() - t:.2f} s (cpu {time.process_time() - c:.2f} s)')
print('; '.join(out))
"""


def cold_start() -> None:
    """First static solves in fresh processes on an empty, then a filled, throw-away numba cache."""
    print('\nstart-up in fresh processes (throw-away NUMBA_CACHE_DIR): first solve per method')
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, 'NUMBA_CACHE_DIR': cache}
        for label in ('cold cache', 'warm cache'):
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, '-c', COLD_SCRIPT], env=env, capture_output=True, text=True,
                                 check=False)
            lines = (out.stdout.strip() or out.stderr.strip()[-200:])
            print(f'  {label}: process {time.perf_counter() - t0:.1f} s; {lines}')
