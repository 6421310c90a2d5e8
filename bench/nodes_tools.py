"""Static solver over its service, and flop_bringup's two modes (processes, one process).

- `flop_static_solver`: the round trip of `~/solve` as a client sees it (set nothing, call, parse the
  JSON), the node's own solve_time_ms, and the bare `Manipulator.solve_static` / `RitzDynamics.equilibrium`
  call, warm-started, for the suite's default model form. Target: millisecond solves.
- `flop_bringup lockstep` (driver, controller, observer, static solver, the circle scenario: 16 s of
  sim time, the run ends with the scenario) as one process per node and with `--one-process`: time to
  the first `tip_pose` after launch, wall time of the run, lockstep periods per second and the CPU of
  the whole run (every node, from launch to exit).
- `flop_observer` in lockstep (driver, controller, observer processes; OBSERVER_PERIODS periods of
  position mode holding the rest): estimates against control periods (target: one per period, none
  missing), the loop's rate and how far the observer's last estimate came after the driver's last period.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from std_srvs.srv import Trigger

from flop_ros.bringup import executable_path, suite_environment
from flop_ros.cli import Tool
from flop_ros.nodes.common import ModelConfig
from msg_bridges import find_status, stamp_ns, status_values

BRINGUP = 'lockstep'
RATE_HZ = 250.0  # the driver's default control rate: one lockstep period per 1/RATE_HZ of sim time
SOLVES = 50
SOLVE_TARGET_MS = 1.0
OBSERVER_PERIODS = 2000


def children_cpu() -> float:
    """User + system CPU of every waited-for descendant so far [s]."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def static_solver() -> None:
    """Round trip of ~/solve against the bare model call."""
    config = ModelConfig.from_mapping({})
    dyn = config.dynamics()
    pressures, force = np.array([80e3, 20e3, 0.0]), np.array([0.3, 0.0, 0.0])
    q = dyn.equilibrium(pressures, force).q
    start = time.perf_counter()
    for _ in range(SOLVES):
        dyn.equilibrium(pressures, force, q0=q)
    bare_ms = 1e3 * (time.perf_counter() - start) / SOLVES
    robot = config.manipulator()
    eq = robot.solve_static(pressures, force)
    start = time.perf_counter()
    for _ in range(SOLVES):
        robot.solve_static(pressures, force, q0=eq.q)
    galerkin_ms = 1e3 * (time.perf_counter() - start) / SOLVES

    env = suite_environment()
    proc = subprocess.Popen([str(executable_path('flop_static_solver')), '--ros-args', '-r', '__ns:=/bench_solver',
                             '-p', f'pressures:={pressures.tolist()}', '-p', f'tip_force:={force.tolist()}'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True)
    tool = Tool('/bench_solver', timeout=60.0)
    try:
        tool.call(Trigger, 'flop_static_solver/solve', Trigger.Request())
        node_ms, round_ms = [], []
        for _ in range(SOLVES):
            start = time.perf_counter()
            answer = json.loads(tool.call(Trigger, 'flop_static_solver/solve', Trigger.Request()).message)
            round_ms.append(1e3 * (time.perf_counter() - start))
            node_ms.append(answer['solve_time_ms'])
    finally:
        tool.close()
        proc.send_signal(subprocess.signal.SIGINT)
        proc.wait(timeout=15)
    p50 = float(np.median(node_ms))
    print(f'static solver, default form (dynamics rest state), warm: bare RitzDynamics.equilibrium {bare_ms:.3f} ms; '
          f'node solve_time_ms p50 {p50:.3f} ms; ~/solve round trip p50 {np.median(round_ms):.2f} ms, '
          f'p99 {np.percentile(round_ms, 99):.2f} ms   [{"PASS" if p50 <= SOLVE_TARGET_MS else "MISS"}: node solve '
          f'<= {SOLVE_TARGET_MS:g} ms]')
    print(f'  (ritz_galerkin through the Python API, warm: {galerkin_ms:.3f} ms)')


def bringup_run(bringup: str, one_process: bool) -> dict[str, float]:
    """One lockstep run of `bringup`: start-up, wall time, periods per second, CPU."""
    tips: list[tuple[float, float]] = []  # (wall [s, monotonic], stamp [s of sim time]) of the first and last tip
    lock = threading.Lock()
    tool = Tool('', timeout=60.0)

    def on_tip(msg: PoseStamped) -> None:
        sample = (time.monotonic(), msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        with lock:
            tips[1:] = [sample] if tips else []
            if not tips:
                tips.append(sample)
    tool.node.create_subscription(PoseStamped, 'tip_pose', on_tip, 100)
    argv = [str(executable_path('flop_bringup')), bringup, *(['--one-process'] if one_process else [])]
    cpu0, launched = children_cpu(), time.monotonic()
    proc = subprocess.run(argv, env=suite_environment(), capture_output=True, text=True, timeout=600, check=False)
    wall = time.monotonic() - launched
    cpu = children_cpu() - cpu0
    tool.close()
    if proc.returncode != 0 or len(tips) < 2:
        tail = '\n'.join(proc.stdout.splitlines()[-8:])
        print(f'  {"one process" if one_process else "processes"}: the run failed (exit {proc.returncode}):\n{tail}')
        return {}
    (first_wall, first_sim), (last_wall, last_sim) = tips
    return {'startup': first_wall - launched, 'wall': wall,
            'periods_per_s': (last_sim - first_sim) * RATE_HZ / (last_wall - first_wall),
            'cpu': cpu, 'cores': cpu / wall}


def bringup_modes(bringup: str = BRINGUP) -> None:
    """Both modes of the same bringup file, one run each."""
    print(f'flop_bringup {bringup}: 16 s of sim time in lockstep, driver + controller + observer + static solver + '
          'scenario; the run ends with the scenario')
    for one_process in (False, True):
        figures = bringup_run(bringup, one_process)
        if figures:
            print(f'  {"one process (--one-process)" if one_process else "one process per node":28s}: first '
                  f'tip_pose {figures["startup"]:.1f} s after launch, run {figures["wall"]:.1f} s wall, '
                  f'{figures["periods_per_s"]:.0f} lockstep periods/s, CPU {figures["cpu"]:.1f} s '
                  f'({figures["cores"]:.2f} cores on average)')


def observer_lockstep(n: int = OBSERVER_PERIODS) -> None:
    """One lockstep hold of n control periods: the observer's estimates per period, the loop rate, its lag."""
    from tempfile import TemporaryDirectory

    from flop_ros.testing import Launcher, RosSession, wait_for

    period_ns = int(round(1e9 / RATE_HZ))
    with TemporaryDirectory() as logs:
        launcher, session = Launcher(Path(logs)), RosSession()
        try:
            launcher.start('stiff_flop_driver', {'lockstep': True, 'publish_clock': True, 'realtime_factor': 0.0})
            launcher.start('flop_controller', {'lockstep': True, 'use_sim_time': True, 'mode': 'off'})
            launcher.start('flop_observer', {'use_sim_time': True, 'diagnostics_period': 0.2})
            poses = session.collect(PoseStamped, 'tip_pose', depth=n + 100)
            estimates = session.collect(WrenchStamped, 'estimated_wrench', depth=n + 100)
            diagnostics = session.collect(DiagnosticArray, 'diagnostics')
            graph = session.node('graph')

            def observer_estimates() -> int:
                for msg in diagnostics.messages[::-1]:
                    status = find_status(msg, 'flop_observer')
                    if status is not None:
                        return int(status_values(status).get('estimates', '0'))
                return 0
            wait_for(lambda: len(poses) and observer_estimates() and graph.count_publishers('estimated_wrench'),
                     timeout=60.0, what='the suite (period 0 estimated)')
            assert session.set_parameters('flop_controller', {'mode': 'position'})[0].successful
            start = time.monotonic()
            poses.wait_until(lambda m: stamp_ns(m.header.stamp) >= n * period_ns, timeout=120.0, what='the run')
            loop_s = time.monotonic() - start
            estimates.wait_until(lambda m: stamp_ns(m.header.stamp) >= n * period_ns, timeout=120.0,
                                 what='the last estimate')
            lag_s = time.monotonic() - start - loop_s
        finally:
            codes = launcher.stop_all()
            session.close()
    got = {stamp_ns(m.header.stamp) for m in estimates.messages}
    missing = sum(k * period_ns not in got for k in range(1, n + 1))
    print(f'flop_observer in lockstep (driver + controller + observer processes, {n} periods): '
          f'{n - missing} estimates for {n} control periods, {missing} missing; loop {n / loop_s:.0f} periods/s, '
          f'the last estimate {lag_s * 1e3:.0f} ms after the last period   [{"PASS" if missing == 0 else "MISS"}: '
          f'one estimate per period]   exit codes {codes}')


def run() -> None:
    """The benchmarks of this file."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    static_solver()
    bringup_modes()
    observer_lockstep()
