"""The controller's envelope: held setpoints across the workspace x tip loads, and the load-step response.

Model level (`flop_ros.model.control.run_timed_loop`: the suite's model as the driver integrates it, 1 ms
steps behind the 10 ms actuator lag, the controller of `flop_controller` at 250 Hz), in lockstep (the
command of a state acts over the next period) and with a period of delay (real time's commands arriving
a period late), with the node's defaults ("after") and the law of main before issue 16 ("before": poles
at 40 rad/s, axial damping 3000 Pa s/m, no lag, delay or disturbance in the law). The node path runs the
same law (`ControlLoop`), but a grid of hundreds of 5 s runs through ROS would take an hour on two cores,
so the grid is model level; the real-time circle through the nodes is test_closed_loop and
`flop_bringup suite --record DIR` + `flop_analyze DIR`.

Per case: steady (x-y spread <= 0.05 mm over the last second), within 0.1 mm of the setpoint where no
chamber is on a bound at the end, the plant alive. Setpoints at radii 3, 6, 9 and 12 mm in four
directions; loads from t = 1 s: none, 0.2 and 0.4 N toward or away from the setpoint's direction, and
0.2 N across it; 5 s per case (the issue's case set is the first three radii without the cross load).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from flop_ros.model.control import TipController, lateral_spread, load_step_response, run_timed_loop
from flop_ros.nodes.common import ModelConfig
from flop_ros.nodes.control_loop import ControlSettings

PERIOD = 4e-3
RADII_MM = (3.0, 6.0, 9.0, 12.0)
DIRECTIONS = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))
#: (name, magnitude [N], direction relative to the setpoint's: +1 toward, -1 away, 0 across)
LOADS = (('none', 0.0, 1), ('0.2 toward', 0.2, 1), ('0.2 away', 0.2, -1), ('0.4 toward', 0.4, 1),
         ('0.4 away', 0.4, -1), ('0.2 across', 0.2, 0))
DURATION, T_LOAD = 5.0, 1.0
SPREAD_LIMIT, ERROR_LIMIT = 0.05e-3, 0.1e-3
#: the law of main before issue 16 (its node defaults in lockstep; real time used 20 rad/s poles)
BEFORE = ControlSettings(kp=4800.0, kd=120.0, ki=64000.0, axial_damping=3000.0, actuator_time_constant=0.0,
                         disturbance_gain=0.0, common_mode_weight=0.01, error_limit=0.0)
AFTER = ControlSettings()


def _controller(settings: ControlSettings, config: ModelConfig, delay_periods: int) -> TipController:
    system = config.system()
    params = settings.controller_params()
    if delay_periods and settings.actuator_time_constant > 0.0:  # the node's automatic command_delay
        params = replace(params, command_delay=delay_periods * PERIOD)
    return TipController(system.robot, params, system.points_per_module, damping=system.damping, shear=system.shear)


def case(settings: ControlSettings, config: ModelConfig, setpoint_xy: tuple[float, float],
         load: tuple[float, float], delay_periods: int) -> dict[str, float | bool | str]:
    """One held setpoint [m] under a tip-load step [N] at T_LOAD: steady, error, saturated, alive."""
    ctl = _controller(settings, config, delay_periods)
    force = np.array([load[0], load[1], 0.0])
    run = run_timed_loop(config.dynamics(), ctl, np.array([setpoint_xy[0], setpoint_xy[1], 0.0]), DURATION,
                         PERIOD, delay_periods=delay_periods,
                         tip_force=lambda t: force if t >= T_LOAD - 1e-9 else np.zeros(3))
    alive = run.status == 'finished'
    spread = lateral_spread(run) if alive else math.inf
    error = float(np.linalg.norm(run.tip[-1, :2] - np.asarray(setpoint_xy))) if alive else math.inf
    saturated = bool(run.saturated[-1]) if alive else True
    ok = alive and spread <= SPREAD_LIMIT and (saturated or error <= ERROR_LIMIT)
    return {'alive': alive, 'spread': spread, 'error': error, 'saturated': saturated, 'ok': ok,
            'status': run.status}


def grid(settings: ControlSettings, config: ModelConfig, delay_periods: int, radii: tuple[float, ...],
         loads: tuple[tuple[str, float, int], ...]) -> list[tuple[float, tuple[float, float], str, dict]]:
    rows = []
    for radius in radii:
        for d in DIRECTIONS:
            for name, mag, sign in loads:
                direction = (sign * d[0], sign * d[1]) if sign else (-d[1], d[0])
                res = case(settings, config, (radius * 1e-3 * d[0], radius * 1e-3 * d[1]),
                           (mag * direction[0], mag * direction[1]), delay_periods)
                rows.append((radius, d, name, res))
    return rows


def summarise(label: str, rows: list) -> None:
    bad = [r for r in rows if not r[3]['ok']]
    dead = sum(not r[3]['alive'] for r in rows)
    sat = sum(r[3]['saturated'] for r in rows if r[3]['alive'])
    worst = max((r[3]['spread'] for r in rows if r[3]['alive']), default=math.nan)
    print(f'  {label}: {len(rows) - len(bad)}/{len(rows)} cases steady and on target '
          f'({sat} saturated at the end, {dead} plant failures; largest spread {worst * 1e3:.3f} mm)')
    for radius, d, name, res in bad[:12]:
        print(f'    not ok: {radius:4.1f} mm toward ({d[0]:+.0f}, {d[1]:+.0f}), load {name}: '
              f'spread {res["spread"] * 1e3:.3f} mm, error {res["error"] * 1e3:.3f} mm, '
              f'saturated {res["saturated"]}, {res["status"]}')


def load_step(settings: ControlSettings, config: ModelConfig, delay_periods: int) -> tuple[float, float]:
    """(peak [m], back within 0.1 mm [s]) for a 0.15 N lateral load step on the held rest setpoint."""
    ctl = _controller(settings, config, delay_periods)
    lin = ctl.linearisation
    assert lin is not None
    sp = lin.q[ctl.nodes[0]].copy()
    force = np.array([0.15, 0.0, 0.0])
    run = run_timed_loop(config.dynamics(), ctl, sp, T_LOAD + 1.5, PERIOD, delay_periods=delay_periods,
                         tip_force=lambda t: force if t >= T_LOAD - 1e-9 else np.zeros(3))
    return load_step_response(run, sp, T_LOAD)


def suite_circle() -> None:
    """`flop_bringup suite --record DIR` (real time, every default) and `flop_analyze DIR`: the circle's RMS."""
    bin_dir = Path(sys.executable).parent
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'suite'
        run_ = subprocess.run([str(bin_dir / 'flop_bringup'), 'suite', '--record', str(bag)], capture_output=True,
                              text=True, timeout=300, check=False)
        if run_.returncode != 0:
            print(f'  flop_bringup suite failed ({run_.returncode}): {run_.stderr.strip()[-300:]}')
            return
        subprocess.run([str(bin_dir / 'flop_analyze'), str(bag)], capture_output=True, text=True, timeout=300,
                       check=False)
        metrics_file = Path(f'{bag}_analysis') / 'metrics.json'
        if not metrics_file.exists():
            print('  flop_analyze wrote no metrics')
            return
        metrics = json.loads(metrics_file.read_text())
    xy = metrics['tracking']['xy_m']
    print(f'  real-time suite circle (4 mm, 0.15 N step), every default: x-y RMS {xy["rms"] * 1e3:.3f} mm, '
          f'p95 {xy["p95"] * 1e3:.3f} mm (target RMS <= 0.25 mm)')


def run() -> None:
    config = ModelConfig.from_mapping({})
    print('load step 0.15 N lateral on the held rest setpoint (model level, 250 Hz, 10 ms lag); '
          'target lockstep <= 1.2 mm / <= 0.4 s, real time <= 1.5 mm / <= 0.6 s')
    for label, settings in (('before', BEFORE), ('after', AFTER)):
        for mode, delay in (('lockstep', 0), ('a period late', 1)):
            peak, settle = load_step(settings, config, delay)
            print(f'  {label:6s} {mode:14s}: peak {peak * 1e3:.3f} mm, back within 0.1 mm after {settle:.3f} s')
    print(f'envelope: setpoints at {RADII_MM} mm x {len(DIRECTIONS)} directions x loads '
          f'{[n for n, _, _ in LOADS]} from t = {T_LOAD} s, {DURATION} s each (model level)')
    issue_loads = LOADS[:5]
    for label, settings in (('before', BEFORE), ('after', AFTER)):
        t0 = time.perf_counter()
        rows = grid(settings, config, 0, RADII_MM[:3], issue_loads)
        summarise(f'{label}, lockstep, the issue\'s 60 cases [{time.perf_counter() - t0:.0f} s]', rows)
    for mode, delay in (('lockstep', 0), ('a period late', 1)):
        t0 = time.perf_counter()
        rows = grid(AFTER, config, delay, RADII_MM, LOADS)
        summarise(f'after, {mode}, full grid [{time.perf_counter() - t0:.0f} s]', rows)
    suite_circle()
