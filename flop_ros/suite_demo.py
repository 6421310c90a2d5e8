"""`flop_suite_demo`: the node suite end to end, and what a user should see.

Starts `flop_bringup demo` (driver, controller, observer and static solver in lockstep sim time, the
circle_load_step scenario: a 4 mm tip circle, a 0.15 N lateral tip load from 6 s, a 4 s hold at the
end), listens to the suite's topics, asks the static solver about the final rest, stops the run and
prints: the tracking error, the observer's estimate against the applied load, the rest against the
static solver, and timing (start-up, sim time against wall time, driver step times, CPU per node).
Usage: `flop_suite_demo [--bringup NAME] [--out DIR]`; the bringup's output goes to DIR/suite_demo.log.
"""

from __future__ import annotations

import argparse
import bisect
import json
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from flop_ros.bringup import executable_path, suite_environment
from flop_ros.cli import NoAnswerError, Tool
from flop_ros.nodes.scenario import scenario_path
from flop_ros.scenarios import load_scenario
from msg_bridges import stamp_ns, status_values

SCENARIO = 'circle_load_step'
#: targets of issue 9: tracking RMS [m], observer's lateral error [-], rest against the static solver [m]
TRACKING_RMS_MAX = 0.3e-3
OBSERVER_ERROR_MAX = 0.10
REST_ERROR_MAX = 0.1e-3
SETTLE = 1.0  # [s] of sim time after a change (the ramp's end, the load step) left out of the figures


@dataclass
class Series:
    """Stamped samples of one topic [sim time s, values], appended from the spin thread."""

    t: list[float] = field(default_factory=list)
    values: list[list[float]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, t: float, values: list[float]) -> None:
        """Append one sample."""
        with self.lock:
            self.t.append(t)
            self.values.append(values)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Times (n,) [s] and values (n, k) so far."""
        with self.lock:
            return np.array(self.t), np.array(self.values)

    def latest(self) -> list[float]:
        """The last values."""
        with self.lock:
            return self.values[-1]


class Listener:
    """Subscriptions of the demo: tip, setpoint, loads, applied pressure, diagnostics."""

    def __init__(self, tool: Tool) -> None:
        self.tip, self.setpoint, self.applied, self.estimated, self.pressure = (Series() for _ in range(5))
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.first_tip_wall: float | None = None
        node = tool.node
        node.create_subscription(PoseStamped, 'tip_pose', self.on_tip, 100)
        node.create_subscription(PointStamped, 'tip_setpoint', lambda m: self.setpoint.add(
            stamp_ns(m.header.stamp) * 1e-9, [m.point.x, m.point.y, m.point.z]), 100)
        node.create_subscription(WrenchStamped, 'applied_wrench', lambda m: self.applied.add(
            stamp_ns(m.header.stamp) * 1e-9, [m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]), 100)
        node.create_subscription(WrenchStamped, 'estimated_wrench', lambda m: self.estimated.add(
            stamp_ns(m.header.stamp) * 1e-9, [m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]), 100)
        node.create_subscription(Float64MultiArray, 'applied_pressure', lambda m: self.pressure.add(
            0.0, list(m.data)), 10)
        node.create_subscription(DiagnosticArray, 'diagnostics', self.on_diagnostics, 10)

    def on_tip(self, msg: PoseStamped) -> None:
        """Record the tip and when the first one arrived."""
        if self.first_tip_wall is None:
            self.first_tip_wall = time.monotonic()
        p = msg.pose.position
        self.tip.add(stamp_ns(msg.header.stamp) * 1e-9, [p.x, p.y, p.z])

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """Keep the latest status of every node."""
        for status in msg.status:
            self.diagnostics[status.name] = {'message': status.message, **status_values(status)}

    def sim_time(self) -> float:
        """Stamp of the latest tip [s of sim time], -1 before the first."""
        with self.tip.lock:
            return self.tip.t[-1] if self.tip.t else -1.0


def rms(values: np.ndarray) -> float:
    """Root mean square (nan when empty)."""
    return float(np.sqrt(np.mean(values ** 2))) if values.size else float('nan')


def mark(ok: bool) -> str:
    """PASS or MISS."""
    return 'PASS' if ok else 'MISS'


def tracking(listener: Listener, load_on: float, end: float) -> dict[str, float]:
    """Lateral (xy) tracking RMS [m] per phase: circle before the load, circle under load, final hold."""
    t_tip, tip = listener.tip.arrays()
    t_set, setpoint = listener.setpoint.arrays()
    idx = np.array([bisect.bisect_right(t_set.tolist(), t) - 1 for t in t_tip])
    valid = idx >= 0
    error = np.full(len(t_tip), np.nan)
    error[valid] = np.linalg.norm(tip[valid, :2] - setpoint[idx[valid], :2], axis=1)
    start = t_set[0]
    phases = {'before the load step': (start + 2.0 + SETTLE, load_on),
              'under the load': (load_on + SETTLE, start + 14.0),
              'final hold': (start + 14.0 + SETTLE, end)}
    return {name: rms(error[valid & (t_tip >= a) & (t_tip < b)]) for name, (a, b) in phases.items()}


def solve_rest(tool: Tool, pressures: list[float], force: list[float]) -> dict[str, object]:
    """The static solver's answer for the applied pressures and load."""
    request = SetParametersAtomically.Request(parameters=[
        Parameter('pressures', value=[float(p) for p in pressures]).to_parameter_msg(),
        Parameter('tip_force', value=[float(f) for f in force]).to_parameter_msg()])
    tool.call(SetParametersAtomically, 'flop_static_solver/set_parameters_atomically', request)
    answer: dict[str, object] = json.loads(tool.call(Trigger, 'flop_static_solver/solve', Trigger.Request()).message)
    return answer


def cpu_lines(log: Path) -> list[str]:
    """The bringup's CPU summary lines."""
    pattern = re.compile(r'^\[bringup\] (\S+) .*CPU ([\d.]+) s \((\d+) % of one core')
    out = []
    for line in log.read_text(errors='replace').splitlines():
        match = pattern.match(line)
        if match:
            out.append(f'{match.group(1)} {match.group(3)} %')
    return out


def run(bringup: str, out: Path, timeout: float) -> int:
    """Run the demo; 0 when the suite ran and answered (targets are reported PASS/MISS), 1 otherwise."""
    scenario = load_scenario(scenario_path(SCENARIO))
    out.mkdir(parents=True, exist_ok=True)
    log_path = out / 'suite_demo.log'
    print(f'flop_suite_demo: `flop_bringup {bringup}` (driver, controller, observer, static solver, scenario '
          f'{scenario.name}: {scenario.description}); node output in {log_path}')
    env = suite_environment()
    tool = Tool('', timeout=30.0)
    listener = Listener(tool)
    launched = time.monotonic()
    with log_path.open('wb') as log:
        proc = subprocess.Popen([str(executable_path('flop_bringup')), bringup], stdout=log, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)
        try:
            tool.wait(lambda: listener.first_tip_wall is not None or proc.poll() is not None, 'tip_pose', 60.0)
            if proc.poll() is not None:
                print(f'the suite stopped early (exit code {proc.returncode}); see {log_path}')
                return 1
            startup = (listener.first_tip_wall or launched) - launched
            first_sim, first_wall = listener.sim_time(), time.monotonic()
            tool.wait(lambda: listener.setpoint.t and listener.sim_time() >= listener.setpoint.t[0] +
                      scenario.duration or proc.poll() is not None, 'the end of the scenario', timeout)
            sim_span, wall_span = listener.sim_time() - first_sim, time.monotonic() - first_wall
            end = listener.setpoint.t[0] + scenario.duration
            rest = solve_rest(tool, listener.pressure.latest(), listener.applied.latest())
            tool.wait(lambda: any(': control' in k for k in listener.diagnostics), 'controller diagnostics', 5.0)
        except NoAnswerError as err:
            print(f'flop_suite_demo: {err}; see {log_path}')
            return 1
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                code = proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = proc.wait()
            tool.close()
    report(listener, rest, startup, sim_span, wall_span, end, code, log_path)
    return 0 if code == 0 else 1


def report(listener: Listener, rest: dict[str, object], startup: float, sim_span: float, wall_span: float,
           end: float, code: int, log_path: Path) -> None:
    """Print what the run showed."""
    t_load, load = listener.applied.arrays()
    on = np.flatnonzero(np.linalg.norm(load, axis=1) > 1e-6)
    load_on = float(t_load[on[0]]) if on.size else end
    applied = load[-1]
    phases = tracking(listener, load_on, end)
    worst = max(v for v in phases.values() if np.isfinite(v))
    print('  tracking (xy RMS): ' + ', '.join(f'{1e3 * v:.3f} mm {k}' for k, v in phases.items())
          + f'   [{mark(worst <= TRACKING_RMS_MAX)}: <= {1e3 * TRACKING_RMS_MAX:g} mm]')
    t_est, est = listener.estimated.arrays()
    hold = est[(t_est >= end - 4.0 + SETTLE) & (t_est <= end)]
    if hold.size:
        mean = hold.mean(axis=0)
        error = float(np.linalg.norm(mean[:2] - applied[:2]) / max(np.linalg.norm(applied[:2]), 1e-9))
        print(f'  tip load from {load_on:.2f} s: applied ({applied[0]:.3f}, {applied[1]:.3f}) N in x, y; estimated '
              f'({mean[0]:.3f}, {mean[1]:.3f}) N in the final hold, lateral error {100 * error:.1f} %'
              f'   [{mark(error <= OBSERVER_ERROR_MAX)}: <= {100 * OBSERVER_ERROR_MAX:g} %] (axial estimate '
              f'{mean[2]:+.3f} N: the axial channel is ill conditioned, read the lateral components)')
    else:
        print(f'  tip load from {load_on:.2f} s: applied ({applied[0]:.3f}, {applied[1]:.3f}) N in x, y; no '
              f'estimated_wrench in the final hold ({len(t_est)} estimates in all)   [MISS]')
    t_tip, tip = listener.tip.arrays()
    rest_tip = tip[(t_tip >= end - 1.0) & (t_tip <= end)].mean(axis=0)
    if rest.get('converged'):
        gap = float(np.linalg.norm(rest_tip - np.array(rest['tip_position'], dtype=float)))
        print(f'  final rest: the driver holds {1e3 * gap:.3f} mm from flop_static_solver\'s answer for the applied '
              f'pressures and load ({rest["method"]}, solved in {rest["solve_time_ms"]:.2f} ms)'
              f'   [{mark(gap <= REST_ERROR_MAX)}: <= {1e3 * REST_ERROR_MAX:g} mm]')
    else:
        print(f'  final rest: the static solver did not converge: {rest.get("error")}')
    driver = next((v for k, v in listener.diagnostics.items() if k.endswith(': simulation')), {})
    print(f'  timing: first tip_pose {startup:.1f} s after launch; {sim_span:.1f} s of sim time in {wall_span:.1f} s '
          f'of wall time ({sim_span / max(wall_span, 1e-9):.1f}x real time); driver: {driver.get("steps", "?")} steps, '
          f'{driver.get("missed_periods", "?")} missed periods, step p50 {driver.get("step_time_us_p50", "?")} us, '
          f'p99 {driver.get("step_time_us_p99", "?")} us')
    cpu = cpu_lines(log_path)
    if cpu:
        print(f'  CPU (share of one core over the run): {", ".join(cpu)}')
    print(f'  the run stopped {"cleanly" if code == 0 else f"with exit code {code}"}')


def main(argv: Sequence[str] | None = None) -> int:
    """Console script `flop_suite_demo`."""
    from rclpy.utilities import remove_ros_args
    args_in = remove_ros_args(['flop_suite_demo', *(sys.argv[1:] if argv is None else argv)])[1:]
    parser = argparse.ArgumentParser(prog='flop_suite_demo', description=__doc__.split('\n\n')[0])
    parser.add_argument('--bringup', default='demo', help='bringup file or shipped name (default demo)')
    parser.add_argument('--out', type=Path, default=Path('report'), help='directory of the log (default report)')
    parser.add_argument('--timeout', type=float, default=100.0, metavar='S',
                        help='longest wait for the scenario to end [s, wall] (default 100)')
    args = parser.parse_args(args_in)
    return run(args.bringup, args.out, args.timeout)


if __name__ == '__main__':
    raise SystemExit(main())
