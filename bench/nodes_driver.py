"""stiff_flop_driver benchmark: the model form it runs, and the node as a user meets it.

- Model form: for the sheared and the positions-only form at 3 and 5 points per module, the worst
  distance over tip loads up to 1 N (and 100 kPa on input 1) between the form's equilibrium
  (RitzDynamics.equilibrium, what the driver settles at) and the static solver (solve_static,
  'ritz_galerkin' and 'cosserat'), and the cost of one public RitzDynamics.step at 1 ms. Target: the
  default form within 0.1 mm.
- Work per control period, in-process: a StiffFlopDriver with its timers stopped and a matched
  subscriber on every output, its step, its `_publish_period` (state, tip_pose with the tip
  orientation, applied_pressure, applied_wrench) and `_publish_visuals` (backbone, markers) called
  directly (medians of the calling thread's CPU time per call), and what they add up to at the
  default rates in cores (target: well under DRIVER_CORES_TARGET; the executor's own overhead and
  the DDS threads come on top, see the process CPU below).
- The node: the real console script in a fresh process, real time, at its default rate (250 Hz) and
  at 1 kHz, WINDOW seconds each, on both executors run_node offers (FLOP_EXECUTOR=events, the default,
  and single), observed by this process over tip_pose: achieved rate (published periods / time between
  the first and last publish; target within 1 %), period jitter |interval - 1/rate| (p50, p99; target
  p99 < 1 ms) of the driver's publish times (the DDS source timestamp of each message), and beside it
  of their reception by this process's DDS layer (transport included) and of this process's Python
  callback (what a subscriber on a SingleThreadedExecutor sees); the drift of the stamps against the
  publish times over the window, the driver's CPU (utime + stime of its process from /proc over the
  window, in cores) and its own step-time percentiles and dropped steps from diagnostics.
- Lockstep across processes, on each executor: the driver's console script (lockstep, publish_clock) and
  a minimal controller process (`python -m bench.nodes_driver --answer`: answers every `state` with one
  tagged constant command, no model), LOCKSTEP_WINDOW seconds: control periods per second from the
  driver's own step counter (its diagnostics), missed periods, CPU of both processes. Target >= 800
  periods/s. The transport floor of the loop; bench/nodes_loop.py measures it with the real controller.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from flop_ros.model import Manipulator, ModuleParams, RitzDynamics

WINDOW = 10.0  # [s] of real time per rate
LOCKSTEP_WINDOW = 5.0  # [s] of lockstep per executor
LOCKSTEP_TARGET = 800.0  # periods/s across processes
STEPS_PER_PERIOD = 4  # the driver's defaults: dt 1 ms, rate_hz 250
TIP_LOADS = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.7, 0.7, 0.0),
             (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)]
PRESSURES = [np.zeros(3), np.array([1e5, 0.0, 0.0])]
FORM_TARGET_MM = 0.1
RATE_TOLERANCE = 0.01
JITTER_P99_TARGET_MS = 1.0
LATENCY_COMMANDS = 200  # commands of the real-time latency
DRIVER_CORES_TARGET = 0.4  # the driver's share of the closed loop's 1.2 cores


def _verdict(ok: bool) -> str:
    return 'PASS' if ok else 'MISS'


def model_forms() -> None:
    robot = Manipulator([ModuleParams.stiff_flop()])
    static = {(i, j, method): robot.solve_static(p, tip_force=f, method=method).tip_position
              for i, p in enumerate(PRESSURES) for j, f in enumerate(TIP_LOADS)
              for method in ('ritz_galerkin', 'cosserat')}
    print(f'model form: worst |equilibrium - static| over tip loads <= 1 N (x 0 / 100 kPa), one 1 ms step '
          f'(target <= {FORM_TARGET_MM} mm for the default)')
    for shear, points in ((True, 3), (True, 5), (False, 3), (False, 5)):
        dyn = RitzDynamics(robot, points_per_module=points, shear=shear)
        worst = {'ritz_galerkin': 0.0, 'cosserat': 0.0}
        for i, p in enumerate(PRESSURES):
            for j, f in enumerate(TIP_LOADS):
                eq = dyn.equilibrium(p, tip_force=f)
                for method in worst:
                    worst[method] = max(worst[method], float(np.linalg.norm(eq.tip_position - static[i, j, method])))
        pressures = PRESSURES[1].copy()
        dyn.reset(dyn.equilibrium(pressures).q)
        for _ in range(200):
            dyn.step(1e-3, pressures)
        n = 2000
        t0 = time.perf_counter()
        for _ in range(n):
            dyn.step(1e-3, pressures)
        step_us = (time.perf_counter() - t0) / n * 1e6
        default = shear and points == 3
        label = f'{"sheared" if shear else "positions-only"}, {points} points{" (default)" if default else ""}'
        verdict = f'  {_verdict(worst["ritz_galerkin"] * 1e3 <= FORM_TARGET_MM)}' if default else ''
        print(f'  {label:<30} n_q {dyn.system.n_q:>2}: ritz_galerkin {worst["ritz_galerkin"] * 1e3:7.4f} mm, '
              f'cosserat {worst["cosserat"] * 1e3:7.4f} mm, step {step_us:6.1f} us{verdict}')


def _median_us(call: Callable[[], object], n: int, repeats: int = 5) -> float:
    """Median over repeats of the mean CPU time [us] of this thread per call (not inflated by preemption)."""
    for _ in range(20):
        call()
    runs = []
    for _ in range(repeats):
        t0 = time.thread_time_ns()
        for _ in range(n):
            call()
        runs.append((time.thread_time_ns() - t0) / n * 1e-3)
    return sorted(runs)[repeats // 2]


def period_cost() -> None:
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import MarkerArray

    from flop_ros.nodes.driver import StiffFlopDriver

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))
    context = Context()
    rclpy.init(context=context)
    driver = StiffFlopDriver(context=context, parameter_overrides=[Parameter('autostart', value=False)])
    probe = rclpy.create_node('bench_period_probe', context=context)
    try:
        driver.trigger_configure()
        driver.trigger_activate()
        driver._stop_timers()  # the calls below are the only work
        topics = [(JointState, 'state'), (PoseStamped, 'tip_pose'), (Float64MultiArray, 'applied_pressure'),
                  (PathMsg, 'backbone'), (MarkerArray, 'markers')]
        for msg_type, topic in topics:
            probe.create_subscription(msg_type, topic, lambda msg: None, 10)
        publishers = [driver.pub_state, driver.pub_pose, driver.pub_pressure, driver.pub_backbone, driver.pub_markers]
        deadline = time.monotonic() + 10.0
        while not all(p.get_subscription_count() for p in publishers) and time.monotonic() < deadline:
            time.sleep(0.01)
        driver.command[:] = PRESSURES[1]
        for _ in range(100):
            driver._step()
        rate, visual = driver.p['rate_hz'], driver.p['visual_rate_hz']
        driver.p['visual_rate_hz'] = 0.0  # _publish_period without the visuals, timed on their own
        dyn = driver.dyn
        assert dyn is not None
        step = _median_us(driver._step, 1000)
        publish = _median_us(driver._publish_period, 500)
        orientation = _median_us(lambda: dyn.tip_orientation, 500)
        visuals = _median_us(driver._publish_visuals, 200)
        cores = (driver.steps_per_period * step + publish) * rate * 1e-6 + visuals * visual * 1e-6
        print(f'driver work per control period in-process, matched subscribers (target well under '
              f'{DRIVER_CORES_TARGET:g} cores at the default rates)')
        print(f'  step {step:6.1f} us x {driver.steps_per_period}, publish_period {publish:6.1f} us (of it the tip '
              f'orientation {orientation:5.1f} us), visuals {visuals:6.1f} us at {visual:g} Hz -> {cores:.3f} cores at '
              f'{rate:g} Hz  {_verdict(cores < DRIVER_CORES_TARGET)}')
    finally:
        probe.destroy_node()
        driver.destroy_node()
        context.try_shutdown()


def _cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _stop(proc: subprocess.Popen[bytes], what: str) -> None:
    proc.send_signal(2)
    try:
        code = proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = proc.wait()
    if code != 0:
        print(f'  {what} exit code {code} (expected 0)')


def _probe(name: str) -> tuple[Any, Any, Any]:
    """A private context, a node and its executor in this process."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return context, node, executor


def _close(context: Any, node: Any, executor: Any) -> None:
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    context.try_shutdown()


def _ros_env(executor: str) -> dict[str, str]:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))
    return {**os.environ, 'FLOP_EXECUTOR': executor}


def _jitter(times_ns: np.ndarray, rate: float) -> tuple[float, float]:
    """p50, p99 of |interval - 1/rate| [ms] of a series of times [ns]."""
    jitter = np.abs(np.diff(times_ns) * 1e-6 - 1e3 / rate)
    p50, p99 = np.percentile(jitter, [50, 99])
    return float(p50), float(p99)


def node_rates() -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped

    from msg_bridges import find_status, stamp_ns, status_values

    exe = Path(sys.executable).parent / 'stiff_flop_driver'
    print(f'driver in real time, {WINDOW:g} s per rate, observed over tip_pose from another process (targets: rate '
          f'within {RATE_TOLERANCE:.0%}, p99 jitter < {JITTER_P99_TARGET_MS:g} ms of the driver\'s publish times)')
    print('  jitter |interval - 1/rate| p50/p99 [ms] of: the driver\'s publish times (DDS source timestamps), '
          'their arrival in this process (DDS reception), the subscriber\'s Python callback')
    for rate, executor_kind in ((250.0, 'events'), (1000.0, 'events'), (250.0, 'single'), (1000.0, 'single')):
        proc = subprocess.Popen([str(exe), '--ros-args', '-p', f'rate_hz:={rate!r}'], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True, env=_ros_env(executor_kind))
        context, node, executor = _probe('bench_driver_probe')
        arrivals: list[tuple[int, int, int, int]] = []  # callback (monotonic), source, received (system), stamp
        diagnostics: list[DiagnosticArray] = []

        def on_pose(msg: PoseStamped, info: dict[str, int], arrivals: list[tuple[int, int, int, int]] = arrivals
                    ) -> None:
            arrivals.append((time.monotonic_ns(), info['source_timestamp'], info['received_timestamp'],
                             stamp_ns(msg.header.stamp)))

        node.create_subscription(PoseStamped, 'tip_pose', on_pose, 100)
        node.create_subscription(DiagnosticArray, 'diagnostics', diagnostics.append, 10)
        label = f'{rate:6.0f} Hz, {executor_kind:<6} executor'
        try:
            deadline = time.monotonic() + 120.0
            while len(arrivals) < int(rate) and time.monotonic() < deadline:  # start-up and one second of warm-up
                executor.spin_once(timeout_sec=0.1)
            if len(arrivals) < int(rate):
                print(f'  {label}: the driver published nothing within 120 s  MISS')
                continue
            cpu0, first = _cpu_seconds(proc.pid), len(arrivals)
            wall0 = time.monotonic_ns()
            end = time.monotonic() + WINDOW
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            wall = (time.monotonic_ns() - wall0) * 1e-9
            cpu = (_cpu_seconds(proc.pid) - cpu0) / wall
            got = np.array(arrivals[first:], dtype=np.int64)
            callback, source, received, sim = got.T
            achieved = (len(source) - 1) / ((source[-1] - source[0]) * 1e-9)
            drift = ((sim[-1] - sim[0]) - (source[-1] - source[0])) * 1e-6
            jitters = [_jitter(series, rate) for series in (source, received, callback)]
            status = find_status(diagnostics[-1], 'stiff_flop_driver') if diagnostics else None
            values = status_values(status) if status is not None else {}
            ok = abs(achieved / rate - 1.0) <= RATE_TOLERANCE and jitters[0][1] < JITTER_P99_TARGET_MS
            print(f'  {label}: achieved {achieved:8.2f} Hz ({achieved / rate - 1.0:+.2%}), jitter '
                  + ', '.join(f'{p50:.3f}/{p99:.3f}' for p50, p99 in jitters)
                  + f' ms, stamp drift {drift:+.2f} ms over {wall:.1f} s, driver CPU {cpu:.2f} cores, step p50/p99 '
                  f'{values.get("step_time_us_p50", "?")}/{values.get("step_time_us_p99", "?")} us, tick p50/p99 '
                  f'{values.get("tick_time_us_p50", "?")}/{values.get("tick_time_us_p99", "?")} us, dropped steps '
                  f'{values.get("dropped_steps", "?")}  {_verdict(ok)}')
        finally:
            _close(context, node, executor)
            _stop(proc, 'driver')


def realtime_latency() -> None:
    """Latency from a `pressure_command` to the first `tip_pose` that reflects it, the driver in real time.

    This process publishes commands alternating between two pressures at random intervals of 40-60 ms
    (so they fall at every phase of the driver's period); the first
    `applied_pressure` that moved toward a command's value names the period that reflects it (the
    actuator lag moves the applied pressure in the first step after the command arrived), and the
    `tip_pose` of that period's stamp is the one. Latency: from just before publish to that pose's
    reception by this process's DDS layer (MessageInfo received_timestamp, both on the system clock). It
    includes the wait for the driver's next tick (0 to 1/rate_hz), the period's steps and publishing.
    """
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64MultiArray

    from msg_bridges import applied_pressure_stamp, pressure_msg, stamp_ns

    exe = Path(sys.executable).parent / 'stiff_flop_driver'
    proc = subprocess.Popen([str(exe)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                            env=_ros_env('events'))
    context, node, executor = _probe('bench_latency_probe')
    poses: dict[int, int] = {}  # stamp -> received [ns, system clock]
    applied: list[tuple[int, float]] = []  # (period stamp, applied pressure of input 0)

    def on_pose(msg: PoseStamped, info: dict[str, int]) -> None:
        poses[stamp_ns(msg.header.stamp)] = info['received_timestamp']

    def on_applied(msg: Float64MultiArray) -> None:
        applied.append((applied_pressure_stamp(msg), msg.data[0]))

    node.create_subscription(PoseStamped, 'tip_pose', on_pose, 1000)
    node.create_subscription(Float64MultiArray, 'applied_pressure', on_applied, 1000)
    commands = node.create_publisher(Float64MultiArray, 'pressure_command', 10)
    sent: list[tuple[int, float]] = []  # (publish time [ns, system clock], pressure of input 0)
    rng = np.random.default_rng(7)
    try:
        deadline = time.monotonic() + 120.0
        while (len(applied) < 250 or commands.get_subscription_count() == 0) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        for i in range(LATENCY_COMMANDS):
            value = (4e4, 6e4)[i % 2]
            sent.append((time.time_ns(), value))
            commands.publish(pressure_msg([value, 0.0, 0.0]))
            end = time.monotonic() + rng.uniform(0.04, 0.06)
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.005)
    finally:
        _close(context, node, executor)
        _stop(proc, 'driver')
    latencies = []
    for (t_sent, value), (t_next, _) in zip(sent, [*sent[1:], (2**62, 0.0)], strict=True):
        previous = None
        for stamp, pressure in applied:
            if stamp < t_sent - 10**9:  # periods long before this command
                continue
            if previous is not None and stamp > t_sent and abs(value - pressure) < abs(value - previous) - 1.0:
                if stamp in poses and stamp < t_next:
                    latencies.append((poses[stamp] - t_sent) * 1e-6)
                break
            previous = pressure
    lat = np.array(latencies)
    print(f'real time at 250 Hz: pressure_command -> first tip_pose reflecting it (received by this process\'s DDS '
          f'layer), {lat.size} of {len(sent)} commands: min {lat.min():.2f} ms, p50 {np.percentile(lat, 50):.2f} ms, '
          f'p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms (the wait for the next tick alone is 0-4 ms)')


def answer() -> int:
    """`python -m bench.nodes_driver --answer`: a minimal lockstep controller (one tagged command per state)."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from flop_ros.nodes.common import run_node
    from msg_bridges import pressure_msg, set_lockstep_tag, stamp_ns

    def build() -> Any:
        node = rclpy.create_node('bench_answer')
        publisher = node.create_publisher(Float64MultiArray, 'pressure_command', 10)
        command = pressure_msg([2e4, 0.0, 0.0], lockstep_ns=0)

        def on_state(msg: JointState) -> None:
            set_lockstep_tag(command, stamp_ns(msg.header.stamp))
            publisher.publish(command)

        node.create_subscription(JointState, 'state', on_state, 10)
        return node

    return run_node(build)


def lockstep_processes() -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    from msg_bridges import find_status, status_values

    exe = Path(sys.executable).parent / 'stiff_flop_driver'
    root = Path(__file__).resolve().parent.parent
    print(f'lockstep across processes: driver + minimal controller (answers each state, no model), '
          f'{LOCKSTEP_WINDOW:g} s per executor (target >= {LOCKSTEP_TARGET:g} periods/s)')
    for executor_kind in ('events', 'single'):
        env = _ros_env(executor_kind)
        driver = subprocess.Popen([str(exe), '--ros-args', '-p', 'publish_clock:=true', '-p', 'lockstep:=true'],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=env)
        controller = subprocess.Popen([sys.executable, '-m', 'bench.nodes_driver', '--answer'], cwd=root,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                                      env=env)
        context, node, executor = _probe('bench_lockstep_probe')
        seen: list[tuple[int, dict[str, str]]] = []

        def on_diagnostics(msg: DiagnosticArray, seen: list[tuple[int, dict[str, str]]] = seen) -> None:
            status = find_status(msg, 'stiff_flop_driver')
            if status is not None:
                seen.append((time.monotonic_ns(), status_values(status)))

        node.create_subscription(DiagnosticArray, 'diagnostics', on_diagnostics, 10)
        try:
            deadline = time.monotonic() + 120.0
            while time.monotonic() < deadline and not (seen and int(seen[-1][1]['steps']) > 0):
                executor.spin_once(timeout_sec=0.1)  # start-up until the loop runs
            if not seen or int(seen[-1][1]['steps']) == 0:
                print(f'  {executor_kind:<6} executor: the loop did not start within 120 s  MISS')
                continue
            first = len(seen)
            cpu0, cpu_wall0 = (_cpu_seconds(driver.pid), _cpu_seconds(controller.pid)), time.monotonic()
            end = time.monotonic() + LOCKSTEP_WINDOW
            while time.monotonic() < end or len(seen) < first + 2:
                executor.spin_once(timeout_sec=0.05)
            cpu1, span = (_cpu_seconds(driver.pid), _cpu_seconds(controller.pid)), time.monotonic() - cpu_wall0
            (wall0, v0), (wall1, v1) = seen[first], seen[-1]
            wall = (wall1 - wall0) * 1e-9
            periods = (int(v1['steps']) - int(v0['steps'])) / STEPS_PER_PERIOD / wall
            missed = int(v1['missed_periods']) - int(v0['missed_periods'])
            print(f'  {executor_kind:<6} executor: {periods:7.0f} periods/s, missed {missed}, CPU driver '
                  f'{(cpu1[0] - cpu0[0]) / span:.2f} + controller {(cpu1[1] - cpu0[1]) / span:.2f} cores  '
                  f'{_verdict(periods >= LOCKSTEP_TARGET and missed == 0)}')
        finally:
            _close(context, node, executor)
            _stop(controller, 'controller')
            _stop(driver, 'driver')


def run() -> None:
    model_forms()
    period_cost()
    node_rates()
    realtime_latency()
    lockstep_processes()


if __name__ == '__main__':
    raise SystemExit(answer() if sys.argv[1:] == ['--answer'] else run())
