"""The closed loop as a user runs it: driver, controller (and observer) through topics.

- Lockstep across processes: `stiff_flop_driver` (lockstep, /clock, realtime_factor 0) and
  `flop_controller` (lockstep, sim time) as console-script processes, the controller holding the tip
  at rest; closed-loop periods per second (the driver's step counter from its diagnostics over 10 s,
  nothing else subscribed). Then, in the same run, the latency from a tagged `pressure_command` (as this
  process receives it) to the `tip_pose` of the next period, the one that reflects it (p50 / p99). In
  real time a command also waits up to one driver period (1/rate_hz) for the driver's next tick.
- Lockstep in one process: the same two nodes on one executor (`flop_ros.nodes.compose`), the suite's
  default (rclpy.experimental.EventsExecutor, `common.make_executor()`), and for comparison on rclpy's
  SingleThreadedExecutor (its wait set is rebuilt in Python for every turn).
- Real time at default rates over 60 s: driver, controller and observer processes; CPU per node and of
  the whole loop (utime + stime from /proc over the window, in cores), control periods the controller
  missed (`missed_periods`), states too old to act on, and the driver's dropped steps.
Targets (issue 9): >= 800 periods/s across processes, >= 1500 in one process, <= 1.2 cores, 0 missed.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from flop_ros.nodes.common import find_config, make_executor
from msg_bridges import find_status, lockstep_stamp, stamp_ns, status_values

RATE_HZ = 250.0
PERIOD_NS = int(round(1e9 / RATE_HZ))
LOCKSTEP_DRIVER = {'lockstep': True, 'publish_clock': True, 'realtime_factor': 0.0, 'rate_hz': RATE_HZ}
LOCKSTEP_CONTROLLER = {'lockstep': True, 'use_sim_time': True}
WINDOW = 10.0
LATENCY_WINDOW = 5.0
CPU_WINDOW = 60.0
STEPS_PER_PERIOD = 4  # the driver's defaults: dt 1 ms, rate_hz 250
TARGET_ACROSS, TARGET_ONE, TARGET_CORES = 800.0, 1500.0, 1.2


def _environment() -> None:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(find_config('fastdds_localhost.xml')))


def _verdict(ok: bool) -> str:
    return 'PASS' if ok else 'MISS'


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process [s] (/proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _diagnostics(collector: Any, prefix: str) -> dict[str, str]:
    for msg in collector.messages[::-1]:
        status = find_status(msg, prefix)
        if status is not None:
            return status_values(status)
    return {}


def lockstep_across_processes() -> None:
    """Periods per second and command -> tip_pose latency, driver and controller in two processes.

    The rate is taken first with nothing but a 1 Hz diagnostics subscriber beside the loop (the
    driver's step counter over WINDOW); then this process subscribes tip_pose and pressure_command for
    LATENCY_WINDOW (a Python subscriber of both ~800 Hz streams costs CPU on the same 2 cores, so that
    rate is printed too).
    """
    from flop_ros.testing import Launcher, RosSession, wait_for

    with TemporaryDirectory() as logs:
        launcher = Launcher(Path(logs))
        session = RosSession()
        try:
            diagnostics = session.collect(DiagnosticArray, 'diagnostics')
            launcher.start('stiff_flop_driver', LOCKSTEP_DRIVER)
            launcher.start('flop_controller', LOCKSTEP_CONTROLLER)

            def steps() -> tuple[float, int, int]:
                """(arrival time, steps, missed periods) of the driver's latest diagnostics."""
                times, messages = diagnostics.times, diagnostics.messages
                count = min(len(times), len(messages))  # (one may have arrived between the two copies)
                for arrived, msg in zip(times[count - 1::-1], messages[count - 1::-1], strict=True):
                    status = find_status(msg, 'stiff_flop_driver')
                    if status is not None:
                        values = status_values(status)
                        return arrived, int(values['steps']), int(values['missed_periods'])
                return time.monotonic(), 0, 0

            def newer(than: int) -> tuple[float, int, int]:
                wait_for(lambda: steps()[1] > than, timeout=60.0, what='driver diagnostics')
                return steps()

            wait_for(lambda: steps()[1] > 100 * STEPS_PER_PERIOD, timeout=60.0, what='the lockstep loop running')
            t0, k0, missed0 = newer(steps()[1])
            threading.Event().wait(WINDOW)  # the measurement window itself
            t1, k1, missed1 = newer(steps()[1])
            rate = (k1 - k0) / STEPS_PER_PERIOD / (t1 - t0)
            poses = session.collect(PoseStamped, 'tip_pose', depth=1000)
            commands = session.collect(Float64MultiArray, 'pressure_command', depth=1000)
            wait_for(lambda: len(poses) > 100 and len(commands) > 100, timeout=30.0, what='the observed streams')
            poses.clear()
            commands.clear()
            threading.Event().wait(LATENCY_WINDOW)
            received, stamps = poses.times, [stamp_ns(m.header.stamp) for m in poses.messages]
            cmd_times = {lockstep_stamp(m): t for t, m in zip(commands.times, commands.messages, strict=True)}
        finally:
            codes = launcher.stop_all()
            session.close()
    observed = (stamps[-1] - stamps[0]) / PERIOD_NS / (received[-1] - received[0])
    latency = np.array([t_pose - cmd_times[s - PERIOD_NS] for s, t_pose in zip(stamps, received, strict=True)
                        if (s - PERIOD_NS) in cmd_times]) * 1e3
    print(f'lockstep, driver + controller processes: {rate:7.0f} periods/s (target >= {TARGET_ACROSS:.0f}), missed '
          f'{missed1 - missed0}   {_verdict(rate >= TARGET_ACROSS and missed1 == missed0)}   exit codes {codes}')
    print(f'  pressure_command -> tip_pose reflecting it: p50 {np.percentile(latency, 50):.2f} ms, '
          f'p99 {np.percentile(latency, 99):.2f} ms ({latency.size} periods, {observed:.0f} periods/s while this '
          f'process subscribes both streams; real time adds up to {1e3 / RATE_HZ:.0f} ms waiting for the driver\'s '
          'next tick)')


def lockstep_one_process(kind: str = 'events') -> None:
    """Periods per second with driver and controller on one executor in this process.

    kind: the executor, as common.make_executor takes it ('events', the suite's default, or 'single').
    """
    from flop_ros.nodes.compose import build

    context = Context()
    rclpy.init(context=context)
    executor = make_executor(kind, context=context)
    params = {'stiff_flop_driver': LOCKSTEP_DRIVER, 'flop_controller': LOCKSTEP_CONTROLLER}
    nodes = [build([name], context=context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])[0]
             for name, values in params.items()]
    try:
        for node in nodes:
            executor.add_node(node)
        controller = nodes[1]
        deadline = time.monotonic() + 30.0
        while controller.stats['ticks'] < 100 and time.monotonic() < deadline:  # type: ignore[attr-defined]
            executor.spin_once(timeout_sec=0.1)
        start_ticks, start = controller.stats['ticks'], time.perf_counter()  # type: ignore[attr-defined]
        while time.perf_counter() - start < WINDOW:
            executor.spin_once(timeout_sec=0.1)
        rate = (controller.stats['ticks'] - start_ticks) / (time.perf_counter() - start)  # type: ignore[attr-defined]
        update = controller.update_us.percentile(50)  # type: ignore[attr-defined]
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    if kind == 'single':
        print(f'  the same on rclpy\'s SingleThreadedExecutor: {rate:7.0f} periods/s (for comparison)')
    else:
        print(f'lockstep, driver + controller in one process (EventsExecutor, the default): {rate:7.0f} periods/s '
              f'(target >= {TARGET_ONE:.0f})   {_verdict(rate >= TARGET_ONE)}   (controller update p50 '
              f'{update:.0f} us)')


def real_time_cpu() -> None:
    """CPU per node and of the loop, missed periods, at default rates in real time over CPU_WINDOW."""
    from flop_ros.testing import Launcher, RosSession, wait_for

    with TemporaryDirectory() as logs:
        launcher = Launcher(Path(logs))
        session = RosSession()
        try:
            diagnostics = session.collect(DiagnosticArray, 'diagnostics')
            procs = {exe: launcher.start(exe, {})
                     for exe in ('stiff_flop_driver', 'flop_controller', 'flop_observer')}
            wait_for(lambda: int(_diagnostics(diagnostics, 'flop_controller').get('commands', '0')) > 0
                     and int(_diagnostics(diagnostics, 'flop_observer').get('estimates', '0')) > 0,
                     timeout=60.0, what='the real-time loop running')
            threading.Event().wait(3.0)  # settle before the window
            before_ctrl = _diagnostics(diagnostics, 'flop_controller')
            before_drv = _diagnostics(diagnostics, 'stiff_flop_driver')
            cpu0 = {exe: _cpu_seconds(p.popen.pid) for exe, p in procs.items()}
            t0 = time.monotonic()
            threading.Event().wait(CPU_WINDOW)
            cpu = {exe: (_cpu_seconds(p.popen.pid) - cpu0[exe]) / (time.monotonic() - t0) for exe, p in procs.items()}
            threading.Event().wait(1.2)  # one more diagnostics period, so the counters cover the window
            after_ctrl = _diagnostics(diagnostics, 'flop_controller')
            after_drv = _diagnostics(diagnostics, 'stiff_flop_driver')
        finally:
            codes = launcher.stop_all()
            session.close()

    def delta(after: dict[str, str], before: dict[str, str], key: str) -> int:
        return int(after.get(key, '0')) - int(before.get(key, '0'))
    missed = delta(after_ctrl, before_ctrl, 'missed_periods')
    stale = delta(after_ctrl, before_ctrl, 'stale_states')
    dropped = delta(after_drv, before_drv, 'dropped_steps')
    total = sum(cpu.values())
    print(f'real time at default rates ({RATE_HZ:.0f} Hz), {CPU_WINDOW:.0f} s:')
    for exe, cores in cpu.items():
        print(f'  {exe:<18} {cores:5.2f} cores')
    print(f'  whole loop         {total:5.2f} cores (target <= {TARGET_CORES})   {_verdict(total <= TARGET_CORES)}')
    print(f'  missed control periods {missed}, stale states {stale}, driver dropped steps {dropped} (target 0)   '
          f'{_verdict(missed == 0 and stale == 0 and dropped == 0)}   exit codes {codes}')


def run() -> None:
    """The section (about 2 minutes)."""
    _environment()
    print(f'model form: the suite default (config/stiff_flop.yaml: sheared, 3 points), 1 module; '
          f'control period {1e3 / RATE_HZ:.0f} ms')
    lockstep_across_processes()
    lockstep_one_process()
    lockstep_one_process('single')
    real_time_cpu()


if __name__ == '__main__':
    run()
