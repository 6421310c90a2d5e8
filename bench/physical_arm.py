"""The physical arm (issue 15): modes of every damping law, hostile input sequences, step cost.

- Modal table: for each damping law ('lumped' and 'distributed', Table I's mu read per module and per
  metre (Eq. 18), and 'kelvin_voigt', the suite's default), one module and two, both kinematic forms: the
  frequency and damping ratio of the first bending, axial and torsional mode, from the linearised model
  (flop_ros.model.modes, about the rest state under gravity) and from a simulated free decay (RitzDynamics
  released in that mode alone, 0.1 mm, at 40 steps a period:
  a damped sinusoid fitted to the tip). '-' where the form has no such mode or it is overdamped.
- Random bang-bang: SEEDS seeds x DURATION s, each chamber 0 or pressure_max, switched after random
  times of 2-200 ms, with the driver's first-order actuator lag 0 and 10 ms, and a random tip load of up
  to force_max (1 N) and torque_max (0.02 N m) redrawn every second: through the public
  RitzDynamics.step (lists, as a user sends them) and through the real driver process in lockstep (the
  console script; this process answers every state with the seed's command and sends the loads stamped
  for their period). Reported: failures (model
  failures, the driver's model_recoveries), non-finite outputs, the range of the Gauss-point stretch and of
  the tip's z and lateral distance. Target: 0 failures.
- Step cost: the public RitzDynamics.step of the suite's model (ModelConfig defaults) on one fixed input
  sequence, median per call, in a fresh process each: this tree, and the tree before the physical arm
  (BASELINE_COMMIT, a temporary git worktree: the lumped damping and no stretch limit). Target within 10 %.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from flop_ros.model import Manipulator, ModuleParams, RitzDynamics

SEEDS = 5
DURATION = 60.0  # [s] of sim time per seed
LAGS = (0.0, 0.01)  # actuator_time_constant [s]
PRESSURE_MAX = 150e3
FORCE_MAX = 1.0  # the driver's force_max and torque_max defaults
TORQUE_MAX = 0.02
DT = 1e-3
RATE_HZ = 250.0
BASELINE_COMMIT = 'ea55030'  # main before issue 15
COST_TARGET = 1.10
DAMPINGS = ('lumped', 'distributed', 'kelvin_voigt')
KINDS = ('bending', 'axial', 'torsion')


def _schedule(seed: int, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Per 1 ms step: the bang-bang pressures (n, 3) and the tip load (n, 6: force, torque); switches 2-200 ms."""
    rng = np.random.default_rng(seed)
    n = round(duration / DT)
    pressures = np.empty((n, 3))
    k = 0
    while k < n:
        span = int(rng.integers(2, 201))
        pressures[k:k + span] = rng.choice([0.0, PRESSURE_MAX], 3)
        k += span
    per_second = round(1.0 / DT)
    loads = np.zeros((n, 6))
    for start in range(0, n, per_second):
        force, torque = rng.normal(size=3), rng.normal(size=3)
        loads[start:start + per_second, :3] = rng.uniform(0.0, FORCE_MAX) * force / np.linalg.norm(force)
        loads[start:start + per_second, 3:] = rng.uniform(0.0, TORQUE_MAX) * torque / np.linalg.norm(torque)
    return pressures, loads


def _lagged(commands: np.ndarray, tau: float) -> np.ndarray:
    """The driver's exact first-order lag per 1 ms step (tau 0: none), from the common mode at rest."""
    if tau == 0.0:
        return commands
    gain = -np.expm1(-DT / tau)
    out = np.empty_like(commands)
    applied = np.full(3, 0.5 * PRESSURE_MAX)
    for k, command in enumerate(commands):
        applied += gain * (command - applied)
        out[k] = applied
    return out


def _fit_decay(t: np.ndarray, x: np.ndarray, f0: float, zeta0: float) -> tuple[float, float]:
    """(frequency [Hz], zeta) of x(t) = A e^(-sigma t) cos(omega_d t + phi) + c, least squares from (f0, zeta0)."""
    from scipy.optimize import least_squares

    omega0 = 2.0 * np.pi * f0
    start = [float(np.max(np.abs(x - x[-1]))), zeta0 * omega0, omega0 * np.sqrt(max(1.0 - zeta0**2, 1e-6)), 0.0,
             float(x[-1])]

    def residual(p: np.ndarray) -> np.ndarray:
        amplitude, sigma, omega_d, phase, offset = p
        return amplitude * np.exp(-sigma * t) * np.cos(omega_d * t + phase) + offset - x

    p = least_squares(residual, start, x_scale='jac').x
    sigma, omega_d = p[1], abs(p[2])
    return float(np.hypot(sigma, omega_d) / (2.0 * np.pi)), float(sigma / np.hypot(sigma, omega_d))


def _free_decay(dyn: RitzDynamics, q_rest: np.ndarray, mode: Any) -> tuple[float, float]:
    """Simulate the arm released in `mode` alone (q = q_e + Re(shape), v = Re(s shape)); (f, zeta) of the tip decay.

    The tip coordinate that moves most (lateral for bending, z for axial, the tip frame's twist for
    torsion) is fitted over 6 periods (or until it has decayed to 1 %), at 40 steps a period.
    """
    shape = mode.shape / np.max(np.abs(mode.shape)) * 1e-4  # 0.1 mm: the linear regime
    s = mode.eigenvalue
    dyn.reset(q_rest + shape.real, (s * shape).real)
    omega = abs(s)
    dt = 2.0 * np.pi / omega / 40.0
    n = int(min(6.0 * 40.0, 4.6 / max(-s.real, 1e-9) / dt))
    zero = np.zeros(3 * dyn.system.n_modules)
    tip = dyn.system.tip_slice
    axis = int(np.argmax(np.abs(shape[tip])))
    out = np.empty(n)
    for k in range(n):
        dyn.step(dt, zero)
        if mode.kind == 'torsion':
            frame = dyn.system.tip_frame(dyn.q)
            out[k] = np.arctan2(frame[1, 0] - frame[0, 1], frame[0, 0] + frame[1, 1])
        else:
            out[k] = dyn.tip_position[axis]
    return _fit_decay(dt * np.arange(1, n + 1), out, mode.frequency, mode.damping_ratio)


def modal_table() -> None:
    from flop_ros.model.modes import first_modes

    print('first modes per damping law, rest under gravity: frequency and zeta of the linearised model | zeta of a '
          'simulated free decay (rosenbrock2, 40 steps a period)')
    print(f'  {"form":<15} {"mods":>4} {"damping":<13}' + ''.join(f'{k:>27}' for k in KINDS))
    for shear in (True, False):
        for n_modules in (1, 2):
            robot = Manipulator([ModuleParams.stiff_flop()] * n_modules, gravity=(0.0, 0.0, 9.81))
            for damping in DAMPINGS:
                dyn = RitzDynamics(robot, 3, shear=shear, damping=damping, max_substep=None)  # type: ignore[arg-type]
                pressures = np.zeros(3 * n_modules)
                eq = dyn.equilibrium(pressures)
                found = first_modes(dyn.system, eq.q, dyn.system.loads(pressures))
                cells = []
                for kind in KINDS:
                    mode = found.get(kind)
                    if mode is None:
                        cells.append('-')
                        continue
                    _, zeta = _free_decay(dyn, eq.q, mode)
                    cells.append(f'{mode.frequency:5.1f} Hz z {mode.damping_ratio:.3f} | {zeta:.3f}')
                form = 'sheared' if shear else 'positions-only'
                print(f'  {form:<15} {n_modules:>4} {damping:<13}' + ''.join(f'{c:>27}' for c in cells))


def _stretch_range(dyn: RitzDynamics, q: np.ndarray) -> tuple[float, float]:
    stretch = dyn.system.evaluate(q, np.zeros_like(q), dyn.system.loads(np.zeros(3))).stretch
    return float(stretch.min()), float(stretch.max())


def bang_bang_model() -> bool:
    print(f'random bang-bang through RitzDynamics.step (suite form, {SEEDS} seeds x {DURATION:g} s, switches 2-200 '
          f'ms, 0/{PRESSURE_MAX / 1e3:g} kPa, loads <= {FORCE_MAX:g} N and {TORQUE_MAX:g} N m):')
    robot = Manipulator([ModuleParams.stiff_flop()])
    ok = True
    for tau in LAGS:
        failures, worst = 0, [np.inf, -np.inf, np.inf, -np.inf, 0.0]
        start = time.perf_counter()
        steps = 0
        for seed in range(SEEDS):
            commands, loads = _schedule(seed, DURATION)
            applied = _lagged(commands, tau)
            dyn = RitzDynamics(robot, 3, shear=True, damping='kelvin_voigt')
            dyn.reset(dyn.equilibrium(np.full(3, 0.5 * PRESSURE_MAX)).q)
            for k in range(len(applied)):
                dyn.step(DT, applied[k].tolist(), loads[k, :3].tolist(), loads[k, 3:].tolist())
                steps += 1
                if dyn.status != 'running':
                    failures += 1
                    print(f'    seed {seed}: {dyn.message}')
                    break
                if k % 10 == 0:
                    lo, hi = _stretch_range(dyn, dyn.q)
                    tip = dyn.tip_position
                    worst = [min(worst[0], lo), max(worst[1], hi), min(worst[2], tip[2]), max(worst[3], tip[2]),
                             max(worst[4], float(np.hypot(tip[0], tip[1])))]
        per_step = (time.perf_counter() - start) / steps * 1e6
        verdict = 'PASS' if failures == 0 else 'MISS'
        ok = ok and failures == 0
        print(f'  lag {tau * 1e3:4.0f} ms: {failures} failures in {steps} steps; '
              f'stretch {worst[0]:.3f}..{worst[1]:.3f}, tip z {worst[2] * 1e3:.1f}..{worst[3] * 1e3:.1f} mm, '
              f'lateral <= {worst[4] * 1e3:.1f} mm ({per_step:.0f} us per step with the checks)  {verdict}')
    return ok


def _driver_run(seed: int, tau: float, dyn: Any, worst: list[float]) -> tuple[int, int, int, bool, float]:
    """One seed through the driver process in lockstep: (periods, non-finite states, recoveries, done, wall [s])."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Header

    from msg_bridges import find_status, pressure_msg, set_lockstep_tag, stamp_ns, status_values, wrench_msg

    commands, loads = _schedule(seed, DURATION)
    steps_per_period = round(1.0 / (RATE_HZ * DT))
    n_periods = round(DURATION * RATE_HZ)
    exe = Path(sys.executable).parent / 'stiff_flop_driver'
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'publish_clock:=true', '-p', 'lockstep:=true',
                             '-p', f'actuator_time_constant:={tau!r}', '-p', f'rate_hz:={RATE_HZ!r}',
                             '-p', f'initial_pressure:={0.5 * PRESSURE_MAX!r}', '-p', 'lockstep_timeout:=5.0'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_bang_bang', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    command_pub = node.create_publisher(Float64MultiArray, 'pressure_command', 10)
    wrench_pub = node.create_publisher(WrenchStamped, 'external_wrench', 10)
    command = pressure_msg([0.0, 0.0, 0.0], lockstep_ns=0)
    seen = {'periods': 0, 'last_ns': -1, 'nonfinite': 0}
    diag: list[dict[str, str]] = []
    tip_slice = dyn.system.tip_slice

    def on_state(msg: JointState) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        if t_ns <= seen['last_ns']:
            return
        seen['last_ns'] = t_ns
        q = np.asarray(msg.position)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(msg.velocity))):
            seen['nonfinite'] += 1
            return
        period = seen['periods']
        seen['periods'] += 1
        if period % 5 == 0:
            lo, hi = _stretch_range(dyn, q)
            tip = q[tip_slice]
            worst[:] = [min(worst[0], lo), max(worst[1], hi), min(worst[2], tip[2]), max(worst[3], tip[2]),
                        max(worst[4], float(np.hypot(tip[0], tip[1])))]
        if period >= n_periods:
            return
        k = period * steps_per_period
        if k % 1000 == 0:  # a new load each second, stamped for this period (stamp 0 would mean at once)
            header = Header(frame_id='flop_base')
            header.stamp.sec, header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
            wrench_pub.publish(wrench_msg(loads[k, :3], loads[k, 3:], header))
        command.data = commands[k].tolist()
        set_lockstep_tag(command, t_ns)
        command_pub.publish(command)

    def on_diag(msg: DiagnosticArray) -> None:
        status = find_status(msg, 'stiff_flop_driver')
        if status is not None:
            diag.append(status_values(status))

    node.create_subscription(JointState, 'state', on_state, 100)
    node.create_subscription(DiagnosticArray, 'diagnostics', on_diag, 10)
    start = time.monotonic()
    try:
        while seen['periods'] <= n_periods and time.monotonic() - start < 600.0:
            executor.spin_once(timeout_sec=0.1)
        wall = time.monotonic() - start
        count, end = len(diag), time.monotonic() + 3.0
        while len(diag) <= count and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        context.try_shutdown()
        proc.send_signal(2)
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    recoveries = int(diag[-1].get('model_recoveries', '0')) if diag else -1
    return seen['periods'], seen['nonfinite'], recoveries, seen['periods'] > n_periods, wall


def bang_bang_driver() -> bool:
    from flop_ros.nodes.common import ModelConfig

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))
    dyn = ModelConfig.from_mapping({}).dynamics()
    print(f'random bang-bang through the driver process in lockstep ({RATE_HZ:g} Hz, the same schedules):')
    ok = True
    for tau in LAGS:
        periods = nonfinite = recoveries = 0
        worst = [np.inf, -np.inf, np.inf, -np.inf, 0.0]
        wall = 0.0
        for seed in range(SEEDS):
            n, bad, recovered, done, seconds = _driver_run(seed, tau, dyn, worst)
            periods, nonfinite, wall = periods + n, nonfinite + bad, wall + seconds
            recoveries += max(recovered, 0)
            if not done or recovered < 0:
                print(f'    seed {seed}: the loop stopped after {n} periods (diagnostics seen: {recovered >= 0})')
                ok = False
        good = nonfinite == 0 and recoveries == 0
        ok = ok and good
        print(f'  lag {tau * 1e3:4.0f} ms: {periods} periods, {recoveries} model recoveries, {nonfinite} non-finite '
              f'states; stretch {worst[0]:.3f}..{worst[1]:.3f}, tip z {worst[2] * 1e3:.1f}..{worst[3] * 1e3:.1f} mm, '
              f'lateral <= {worst[4] * 1e3:.1f} mm ({wall:.0f} s wall)  {"PASS" if good else "MISS"}')
    return ok


def step_cost_here() -> dict[str, float]:
    """`python -m bench.physical_arm --cost`: median public step of the suite's model on a fixed sequence [us]."""
    from flop_ros.nodes.common import ModelConfig

    dyn = ModelConfig.from_mapping({}).dynamics()
    commands, _ = _schedule(123, 4.0)
    smooth = _lagged(np.clip(commands, 0.0, 0.6 * PRESSURE_MAX), 0.02)  # hard but within the old model's reach
    dyn.reset(dyn.equilibrium(smooth[0]).q)
    times = np.empty(len(smooth))
    for k, p in enumerate(smooth):
        t0 = time.perf_counter_ns()
        dyn.step(DT, p.tolist())
        times[k] = time.perf_counter_ns() - t0
    at_rest = RitzDynamics(dyn.system.robot, 3, shear=True)
    rest_times = np.empty(2000)
    for k in range(2000):
        t0 = time.perf_counter_ns()
        at_rest.step(DT, [0.0, 0.0, 0.0])
        rest_times[k] = time.perf_counter_ns() - t0
    return {'moving_us': float(np.median(times)) * 1e-3, 'rest_us': float(np.median(rest_times)) * 1e-3,
            'status': 1.0 if dyn.status == 'running' else 0.0}


def _cost_in(tree: Path) -> dict[str, float] | None:
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    code = ('import json, sys; sys.path.insert(0, sys.argv[1]); import bench.physical_arm as b; '
            'print(json.dumps(b.step_cost_here()))')
    here = Path(__file__).resolve().parent
    if not (tree / 'bench' / 'physical_arm.py').exists():  # the baseline tree: this file's copy measures it
        code = ('import json, sys, runpy; sys.path.insert(0, sys.argv[1]); '
                f'm = runpy.run_path({str(here / "physical_arm.py")!r}); print(json.dumps(m["step_cost_here"]()))')
    out = subprocess.run([sys.executable, '-c', code, str(tree)], cwd=tree, env=env, capture_output=True, text=True,
                         timeout=900, check=False)
    if out.returncode != 0:
        print(f'  (could not measure {tree}: {out.stderr.strip().splitlines()[-1:] or out.returncode})')
        return None
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def step_cost() -> bool:
    root = Path(__file__).resolve().parent.parent
    print(f'cost of the public RitzDynamics.step, suite defaults, fresh processes: this tree and {BASELINE_COMMIT} '
          f'(before issue 15; target within {COST_TARGET - 1:.0%}):')
    now = _cost_in(root)
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / 'baseline'
        made = subprocess.run(['git', '-C', str(root), 'worktree', 'add', '--detach', str(tree), BASELINE_COMMIT],
                              capture_output=True, text=True, check=False)
        before = _cost_in(tree) if made.returncode == 0 else None
        if made.returncode == 0:
            subprocess.run(['git', '-C', str(root), 'worktree', 'remove', '--force', str(tree)], capture_output=True,
                           check=False)
        else:
            print(f'  (no baseline worktree: {made.stderr.strip()})')
    if now is None or before is None:
        return False
    for key, what in (('moving_us', 'hard switching sequence'), ('rest_us', 'at rest')):
        ratio = now[key] / before[key]
        print(f'  {what:<24} {before[key]:7.1f} us before, {now[key]:7.1f} us now ({ratio:.2f}x)  '
              f'{"PASS" if ratio <= COST_TARGET else "MISS"}')
    return now['moving_us'] / before['moving_us'] <= COST_TARGET


def run() -> None:
    modal_table()
    bang_bang_model()
    bang_bang_driver()
    step_cost()


if __name__ == '__main__':
    if sys.argv[1:] == ['--cost']:
        print(json.dumps(step_cost_here()))
    else:
        run()
