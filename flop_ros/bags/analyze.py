"""`flop_analyze BAG [--out DIR]`: metrics and plots of a recorded suite run, without ROS.

Reads a rosbag2 directory (or one .mcap file) with `columns.scan_bag`, finds the suite topics by their
relative names (DESIGN.md section 4; a namespace prefix is allowed, `--namespace` picks one of several),
and computes:

- tracking: tip_pose against the tip_setpoint held at each tip sample (zero-order hold, sim time);
  the error in x-y (the controller tracks x, y with the common-mode pressure as its third row) and in 3D.
- pressure: applied and commanded pressures against their bounds [0, pressure_max].
- force estimation: estimated_wrench against the applied_wrench held at each estimate.
- timing: achieved rate of every topic (log time and sim time), the largest gap, the real-time factor
  (/clock, else tip_pose stamps, against log time), the driver's diagnostics (missed periods, rejected
  commands, step time).

Prints a table, writes metrics.json and PNG plots (`plots.py`). A metric whose topics are missing is
n/a (null in JSON). A truncated or corrupt bag yields the metrics of what could be read and a warning;
a bag with nothing readable gives one error line and exit code 1; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flop_ros.bags.columns import BagScan, Numeric, TopicData, decode_messages, decode_numeric, scan_bag
from flop_ros.bags.errors import BagError

Array = NDArray[np.float64]

#: suite topics by relative name -> ROS type (DESIGN.md section 4)
SUITE_TOPICS = {
    'tip_pose': 'geometry_msgs/msg/PoseStamped',
    'state': 'sensor_msgs/msg/JointState',
    'tip_setpoint': 'geometry_msgs/msg/PointStamped',
    'applied_pressure': 'std_msgs/msg/Float64MultiArray',
    'pressure_command': 'std_msgs/msg/Float64MultiArray',
    'applied_wrench': 'geometry_msgs/msg/WrenchStamped',
    'external_wrench': 'geometry_msgs/msg/WrenchStamped',
    'estimated_wrench': 'geometry_msgs/msg/WrenchStamped',
    'wrench_setpoint': 'geometry_msgs/msg/WrenchStamped',
    'backbone': 'nav_msgs/msg/Path',
    'markers': 'visualization_msgs/msg/MarkerArray',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'clock': 'rosgraph_msgs/msg/Clock',
}
NUMERIC_ROLES = ('tip_pose', 'tip_setpoint', 'applied_pressure', 'pressure_command', 'applied_wrench',
                 'external_wrench', 'estimated_wrench', 'wrench_setpoint', 'clock')
#: numeric KeyValues of the driver's diagnostics reported (its last message), when present
DRIVER_KEYS = ('sim_time', 'realtime_factor', 'realtime_factor_target', 'steps', 'published_periods', 'missed_periods',
               'rejected_commands', 'rejected_wrenches', 'stale_commands', 'dropped_steps', 'step_time_us_p50',
               'step_time_us_p99', 'tick_time_us_p50', 'tick_time_us_p99', 'pressure_max')
DRIVER_PRESSURE_MAX = 150e3  # [Pa] stiff_flop_driver's default `pressure_max`, the bound when the bag does not say
SIM_LOG_TIME_LIMIT_NS = 10**18  # [ns] receive times before 2001-09-09 are not wall-clock times
SETPOINT_JUMP = 2e-3  # [m] a setpoint change larger than this starts a settling interval
FINAL_WINDOW = 1.0  # [s of sim time] the end of a run whose applied and estimated tip load are compared


class AnalysisError(Exception):
    """The bag cannot be analysed as asked (e.g. an ambiguous or unknown namespace)."""


@dataclass
class Run:
    """The suite topics of one bag, decoded.

    Attributes:
        scan: the raw scan.
        topics: role (relative name, 'clock' for /clock) -> its topic.
        numeric: role -> decoded stamp and values, for the numeric roles present.
        driver: the driver's diagnostics over time: (log time [s], KeyValues).
        t0: sim time origin of the plots [s] (first tip_pose stamp, else the earliest sim time).
    """

    scan: BagScan
    topics: dict[str, TopicData]
    numeric: dict[str, Numeric]
    driver: list[tuple[float, dict[str, str]]] = field(default_factory=list)
    t0: float = 0.0

    def sim_time(self, role: str) -> Array:
        """Sim time of each message of a numeric role [s].

        Its stamp, or for unstamped types (and all-zero stamps) its log time mapped through /clock (else
        tip_pose stamps) to sim time.
        """
        num = self.numeric[role]
        if np.isfinite(num.stamp).all() and (num.stamp != 0.0).any():
            return num.stamp
        return self.log_to_sim(num.log_time)

    def log_to_sim(self, log_time: Array) -> Array:
        """Map log times [s] to sim time [s] through /clock or tip_pose stamps (identity if neither)."""
        for role in ('clock', 'tip_pose'):
            ref = self.numeric.get(role)
            if ref is not None and len(ref.log_time) >= 2 and (ref.stamp != 0.0).any():
                order = np.argsort(ref.log_time, kind='stable')  # receive order may differ from stamp order
                out: Array = np.interp(log_time, ref.log_time[order], ref.stamp[order])
                return out
        return log_time


def resolve_topics(scan: BagScan, namespace: str | None) -> dict[str, TopicData]:
    """Suite role -> topic: the topic whose last name component is the role (clock: '/clock').

    A namespace picks `<namespace>/<role>`; without one the shortest such name of the suite type wins
    (so `flop_static_solver/equilibrium/tip_pose` does not shadow `tip_pose`).

    Raises:
        AnalysisError: topics of one role in several namespaces and no `namespace`, or a namespace
            that holds no suite topic.
    """
    found: dict[str, TopicData] = {}
    prefix = None if namespace is None else '/' + namespace.strip('/')
    for role, msgtype in SUITE_TOPICS.items():
        if role == 'clock':
            if '/clock' in scan.topics:
                found[role] = scan.topics['/clock']
            continue
        cands = [t for name, t in scan.topics.items() if name.rsplit('/', 1)[-1] == role and t.msgtype == msgtype]
        if prefix is not None:
            cands = [t for t in cands if t.topic == (f'{prefix}/{role}' if prefix != '/' else f'/{role}')]
        if not cands:
            continue
        depth = min(t.topic.count('/') for t in cands)
        best = [t for t in cands if t.topic.count('/') == depth]
        if len(best) > 1:
            spaces = ', '.join(sorted(t.topic.rsplit('/', 1)[0] or '/' for t in best))
            msg = f'topics of several suites in the bag ({spaces}): pick one with --namespace'
            raise AnalysisError(msg)
        found[role] = best[0]
    if prefix is not None and not found.keys() - {'clock'}:
        msg = f'no suite topic in namespace {prefix!r}'
        raise AnalysisError(msg)
    return found


def load_run(bag: Path | str, namespace: str | None = None, progress: Any = None) -> Run:
    """Scan a bag and decode the suite topics analysis needs (payloads of the others are not kept)."""
    def wanted(topic: str, msgtype: str) -> bool:
        role = 'clock' if topic == '/clock' else topic.rsplit('/', 1)[-1]
        return role in NUMERIC_ROLES or role in ('diagnostics', 'state')
    scan = scan_bag(bag, wanted, progress)
    topics = resolve_topics(scan, namespace)
    numeric = {role: decode_numeric(topics[role]) for role in NUMERIC_ROLES if role in topics}
    run = Run(scan=scan, topics=topics, numeric=numeric)
    for role, num in numeric.items():
        if num.dropped:
            scan.warnings.append(f'{topics[role].topic}: {num.dropped} unreadable message(s) skipped')
    if 'diagnostics' in topics:
        run.driver = driver_diagnostics(topics['diagnostics'])
    starts = [run.sim_time(role)[0] for role in numeric if role != 'clock' and len(numeric[role].log_time)]
    if 'tip_pose' in numeric and len(numeric['tip_pose'].log_time):
        run.t0 = float(run.sim_time('tip_pose')[0])
    elif starts:
        run.t0 = float(min(starts))
    return run


def driver_diagnostics(topic: TopicData) -> list[tuple[float, dict[str, str]]]:
    """The driver's status of each diagnostics message: the status carrying the driver keys."""
    out = []
    for t, msg in decode_messages(topic):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if 'missed_periods' in values or 'sim_time' in values:
                out.append((t, values))
                break
    return out


# --- metrics -----------------------------------------------------------------------------------

def _stats(x: Array) -> dict[str, float]:
    return {'rms': float(np.sqrt(np.mean(x**2))), 'mean': float(np.mean(x)), 'p95': float(np.percentile(x, 95)),
            'max': float(np.max(x))}


def held(t_ref: Array, values: Array, t: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Zero-order hold: `values` (rows at times t_ref) at times t, and which t have a sample at or before them."""
    order = np.argsort(t_ref, kind='stable')
    idx = np.searchsorted(t_ref[order], t, side='right') - 1
    valid = idx >= 0
    out: Array = values[order][np.clip(idx, 0, None)]
    return out, valid


def _held_error(run: Run, role: str, reference: str, width: int) -> tuple[NDArray[np.bool_], Array] | None:
    """(valid, error): the first `width` values of `role` minus `reference` held at each sample (sim time).

    valid marks the samples of `role` with a reference before them; None when either topic is missing or
    no sample has a reference.
    """
    if role not in run.numeric or reference not in run.numeric:
        return None
    t, values = run.sim_time(role), run.numeric[role].values[:, :width]
    t_ref, ref = run.sim_time(reference), run.numeric[reference].values
    if len(t) == 0 or len(t_ref) == 0:
        return None
    target, valid = held(t_ref, ref, t)
    if not valid.any():
        return None
    return valid, (values - target)[valid]


def tracking_metrics(run: Run, settle: float) -> dict[str, Any] | None:
    """Tip against the held setpoint: x-y and 3D error statistics [m], also after `settle` s past each jump."""
    found = _held_error(run, 'tip_pose', 'tip_setpoint', 3)
    if found is None:
        return None
    valid, err = found
    t_tip, t_sp, sp = run.sim_time('tip_pose'), run.sim_time('tip_setpoint'), run.numeric['tip_setpoint'].values
    xy, xyz = np.hypot(err[:, 0], err[:, 1]), np.linalg.norm(err, axis=1)
    order = np.argsort(t_sp, kind='stable')
    jumps = t_sp[order][1:][np.linalg.norm(np.diff(sp[order], axis=0), axis=1) > SETPOINT_JUMP]
    jumps = np.concatenate([[t_sp[order][0]], jumps])
    since = t_tip[valid] - held(jumps, jumps, t_tip[valid])[0]
    settled = since >= settle
    out: dict[str, Any] = {'samples': int(valid.sum()), 'xy_m': _stats(xy), 'xyz_m': _stats(xyz),
                           'bias_m': err.mean(axis=0).tolist(), 'settle_s': settle,
                           'xy_settled_m': _stats(xy[settled]) if settled.any() else None}
    return out


def pressure_metrics(run: Run, pressure_max: float | None) -> dict[str, Any] | None:
    """Applied (and commanded) pressures [Pa] against the bounds [0, pressure_max].

    fraction_at_max: share of samples with any input at pressure_max (saturated); fraction_at_zero: per
    input, the share at 0 (a chamber that only pushes often rests there); out_of_bounds: samples outside.
    """
    if 'applied_pressure' not in run.numeric and 'pressure_command' not in run.numeric:
        return None
    out: dict[str, Any] = {'pressure_max_pa': pressure_max}
    for role in ('applied_pressure', 'pressure_command'):
        num = run.numeric.get(role)
        if num is None or len(num.values) == 0:
            out[role] = None
            continue
        p = num.values
        tol = 1e-3 * (pressure_max or float(np.max(np.abs(p))) or 1.0)
        upper = (p >= pressure_max - tol) if pressure_max is not None else np.zeros(p.shape, dtype=bool)
        outside = (p < -tol) | ((p > pressure_max + tol) if pressure_max is not None else False)
        out[role] = {'min_pa': p.min(axis=0).tolist(), 'max_pa': p.max(axis=0).tolist(),
                     'mean_pa': p.mean(axis=0).tolist(),
                     'fraction_at_max': float(np.mean(upper.any(axis=1))),
                     'fraction_at_zero': np.mean(p <= tol, axis=0).tolist(),
                     'out_of_bounds': int(np.sum(outside.any(axis=1)))}
    if out.get('applied_pressure') and out.get('pressure_command'):
        cmd, t_cmd = run.numeric['pressure_command'].values, run.sim_time('pressure_command')
        app, t_app = run.numeric['applied_pressure'].values, run.sim_time('applied_pressure')
        if cmd.shape[1] == app.shape[1]:
            target, valid = held(t_cmd, cmd, t_app)
            if valid.any():
                out['command_minus_applied_rms_pa'] = float(np.sqrt(np.mean((target - app)[valid] ** 2)))
    return out


def wrench_metrics(run: Run) -> dict[str, Any] | None:
    """estimated_wrench against the applied_wrench (else external_wrench) held at each estimate [N, N m]."""
    truth_role = 'applied_wrench' if 'applied_wrench' in run.numeric else 'external_wrench'
    found = _held_error(run, 'estimated_wrench', truth_role, 6)
    if found is None:
        return None
    valid, err = found
    t = run.sim_time('estimated_wrench')[valid]
    estimate = run.numeric['estimated_wrench'].values[valid, :3]
    final = t >= t[-1] - FINAL_WINDOW  # the last second: the load the run ends with, against its estimate
    return {'samples': int(valid.sum()), 'reference': truth_role,
            'final_applied_force_n': (estimate[final] - err[final, :3]).mean(axis=0).tolist(),
            'final_estimated_force_n': estimate[final].mean(axis=0).tolist(),
            'force_n': _stats(np.linalg.norm(err[:, :3], axis=1)),
            'force_lateral_rms_n': float(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2))),
            'force_axial_rms_n': float(np.sqrt(np.mean(err[:, 2] ** 2))),
            'force_bias_n': err[:, :3].mean(axis=0).tolist(),
            'torque_rms_nm': float(np.sqrt(np.mean(np.sum(err[:, 3:] ** 2, axis=1))))}


#: a tip-load change of at least this much is a load step [N]
LOAD_STEP = 0.05
#: the window after a load step the response is judged in [s]
LOAD_STEP_WINDOW = 3.0


def _settle_time(t: Array, outside: NDArray[np.bool_]) -> float | None:
    """Time from t[0] to the end of the last sample outside its band (0 if none is); None if outside at the end."""
    if not outside.any():
        return 0.0
    last = int(np.nonzero(outside)[0][-1])
    return None if last == len(t) - 1 else float(t[last + 1] - t[0])


def load_step_metrics(run: Run) -> dict[str, Any] | None:
    """The response to the run's first tip-load step (external_wrench force changing by >= LOAD_STEP N).

    Tracking: the x-y tip error against the held setpoint in the LOAD_STEP_WINDOW after the step: its peak,
    and the settle time, after which it stays within max(0.1 mm, twice its rms over the second before).
    Estimate: estimated_wrench's force along the step against the load after it: overshoot [% of the step]
    and the time after which it stays within 10 % of the step. None without a step.
    """
    loads = run.numeric.get('external_wrench')
    if loads is None or len(loads.values) < 2:
        return None
    t_load, force = run.sim_time('external_wrench'), loads.values[:, :3]
    change = np.linalg.norm(np.diff(force, axis=0), axis=1)
    steps = np.nonzero(change >= LOAD_STEP)[0]
    if not len(steps):
        return None
    i = int(steps[0]) + 1
    t_step, before, after = float(t_load[i]), force[i - 1], force[i]
    step = after - before
    out: dict[str, Any] = {'t_s': t_step, 'step_n': step.tolist()}
    found = _held_error(run, 'tip_pose', 'tip_setpoint', 3)
    if found is not None:
        valid, err = found
        t = run.sim_time('tip_pose')[valid]
        xy = np.hypot(err[:, 0], err[:, 1])
        prior = (t >= t_step - 1.0) & (t < t_step)
        window = (t >= t_step) & (t < t_step + LOAD_STEP_WINDOW)
        if prior.any() and window.any():
            band = max(1e-4, 2.0 * float(np.sqrt(np.mean(xy[prior] ** 2))))
            out.update(tracking_peak_m=float(xy[window].max()), tracking_band_m=band,
                       tracking_settle_s=_settle_time(t[window], xy[window] > band))
    estimate = run.numeric.get('estimated_wrench')
    if estimate is not None and len(estimate.values):
        t = run.sim_time('estimated_wrench')
        window = (t >= t_step) & (t < t_step + LOAD_STEP_WINDOW)
        if window.any():
            size = float(np.linalg.norm(step))
            along = (estimate.values[window, :3] - before) @ (step / size)
            out.update(estimate_overshoot_pct=max(0.0, float(along.max()) / size - 1.0) * 100.0,
                       estimate_settle_s=_settle_time(t[window], np.abs(along - size) > 0.1 * size))
    return out


def topic_rates(run: Run) -> dict[str, dict[str, Any]]:
    """Per topic: type, count, rate in log time and (stamped/numeric topics) sim time [Hz], largest log gap [s]."""
    out: dict[str, dict[str, Any]] = {}
    roles = {t.topic: role for role, t in run.topics.items()}
    for name, topic in sorted(run.scan.topics.items()):
        log = topic.log_time
        entry: dict[str, Any] = {'type': topic.msgtype, 'count': len(log), 'role': roles.get(name)}
        if len(log) >= 2:
            span = float(log.max() - log.min())
            entry['rate_hz'] = (len(log) - 1) / span if span > 0 else None
            entry['max_gap_s'] = float(np.max(np.diff(np.sort(log))))
        role = roles.get(name)
        if role in run.numeric and len(run.numeric[role].log_time) >= 2:
            sim = run.sim_time(role)
            span = float(sim.max() - sim.min())
            entry['rate_sim_hz'] = (len(sim) - 1) / span if span > 0 else None
        out[name] = entry
    return out


def _number(text: str | None) -> float | None:
    try:
        value = float(text) if text is not None else None
    except ValueError:
        return None
    return value if value is not None and math.isfinite(value) else None


def timing_metrics(run: Run) -> dict[str, Any]:
    """Real-time factor (sim s per log s), its source, and the driver's last diagnostics."""
    out: dict[str, Any] = {'realtime_factor': None, 'realtime_factor_source': None}
    log0 = min((t.log_ns[0] for t in run.scan.topics.values() if t.log_ns), default=0)
    if log0 < SIM_LOG_TIME_LIMIT_NS:  # a recorder with use_sim_time: receive times are sim time too
        out['realtime_factor_source'] = 'none: the log times are sim time (recorder with use_sim_time)'
        return _driver_timing(run, out)
    for role in ('clock', 'tip_pose'):
        num = run.numeric.get(role)
        if num is not None and len(num.log_time) >= 2 and (num.stamp != 0.0).any():
            span = float(num.log_time[-1] - num.log_time[0])
            if span > 0:
                out['realtime_factor'] = float(num.stamp[-1] - num.stamp[0]) / span
                out['realtime_factor_source'] = run.topics[role].topic
                break
    return _driver_timing(run, out)


def _driver_timing(run: Run, out: dict[str, Any]) -> dict[str, Any]:
    """`out` with the driver's last diagnostics added: each key's latest value (a status may carry only some keys)."""
    last: dict[str, str] = {}
    for _, values in run.driver:
        last.update(values)
    out['driver_status'] = last.get('status')
    out['driver'] = {key: _number(last.get(key)) for key in DRIVER_KEYS if key in last}
    for key in ('missed_periods', 'rejected_commands', 'step_time_us_p50', 'step_time_us_p99'):
        out[key] = out['driver'].get(key)
    return out


def analyze(run: Run, pressure_max: float | None = None, settle: float = 0.5) -> dict[str, Any]:
    """All metrics of a run as one JSON-able dict (SI units; None = n/a)."""
    log = [t.log_time for t in run.scan.topics.values() if t.log_ns]
    timing = timing_metrics(run)
    if pressure_max is not None:
        bound, source = pressure_max, 'command line'
    elif timing['driver'].get('pressure_max') is not None:
        bound, source = timing['driver']['pressure_max'], 'driver diagnostics'
    else:
        bound, source = DRIVER_PRESSURE_MAX, 'driver default'
    pressure = pressure_metrics(run, bound)
    if pressure is not None:
        pressure['pressure_max_source'] = source
    sim = run.sim_time('tip_pose') if 'tip_pose' in run.numeric else None
    return {
        'bag': str(run.scan.path),
        'complete': run.scan.complete, 'warnings': list(run.scan.warnings),
        'messages': run.scan.message_count,
        'duration_s': float(max(x.max() for x in log) - min(x.min() for x in log)) if log else 0.0,
        'sim_duration_s': float(sim[-1] - sim[0]) if sim is not None and len(sim) else None,
        'topics_missing': sorted(set(SUITE_TOPICS) - set(run.topics)),
        'tracking': tracking_metrics(run, settle), 'pressure': pressure,
        'wrench_estimation': wrench_metrics(run), 'load_step': load_step_metrics(run), 'timing': timing,
        'topics': topic_rates(run),
    }


# --- the table ---------------------------------------------------------------------------------

def _fmt(value: Any, scale: float = 1.0, digits: int = 3) -> str:
    if value is None:
        return 'n/a'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_fmt(v, scale, digits) for v in value) + ']'
    return f'{value * scale:.{digits}g}'


def metrics_table(m: dict[str, Any]) -> str:
    """The metrics as an aligned two-column text table (mm, kPa, N, Hz)."""
    rows: list[tuple[str, str]] = [('bag', m['bag']), ('messages', str(m['messages'])),
                                   ('duration (log) [s]', _fmt(m['duration_s'], digits=4)),
                                   ('duration (sim) [s]', _fmt(m['sim_duration_s'], digits=4))]
    tr = m['tracking'] or {}
    xy, xyz, settled = tr.get('xy_m') or {}, tr.get('xyz_m') or {}, tr.get('xy_settled_m') or {}
    rows += [('tracking x-y rms / p95 / max [mm]',
              ' / '.join(_fmt(xy.get(k), 1e3) for k in ('rms', 'p95', 'max'))),
             ('tracking x-y rms, settled (--settle) [mm]', _fmt(settled.get('rms'), 1e3)),
             ('tracking 3D rms [mm]', _fmt(xyz.get('rms'), 1e3)),
             ('tracking bias x, y, z [mm]', _fmt(tr.get('bias_m'), 1e3))]
    pr = m['pressure'] or {}
    app = pr.get('applied_pressure') or {}
    rows += [('pressure bounds [kPa]', f'0 .. {_fmt(pr.get("pressure_max_pa"), 1e-3)}'
              + (f' ({pr["pressure_max_source"]})' if pr.get('pressure_max_source') else '')),
             ('applied pressure min [kPa]', _fmt(app.get('min_pa'), 1e-3)),
             ('applied pressure max [kPa]', _fmt(app.get('max_pa'), 1e-3)),
             ('time at pressure_max (any input) [%]', _fmt(app.get('fraction_at_max'), 100.0)),
             ('time at 0 per input [%]', _fmt(app.get('fraction_at_zero'), 100.0)),
             ('command - applied rms [kPa]', _fmt(pr.get('command_minus_applied_rms_pa'), 1e-3))]
    we = m['wrench_estimation'] or {}
    rows += [('force estimate error rms / max [N]',
              ' / '.join(_fmt((we.get('force_n') or {}).get(k)) for k in ('rms', 'max'))),
             ('force estimate error lateral / axial rms [N]',
              f'{_fmt(we.get("force_lateral_rms_n"))} / {_fmt(we.get("force_axial_rms_n"))}'),
             (f'tip load applied / estimated, last {FINAL_WINDOW:g} s [N]',
              f'{_fmt(we.get("final_applied_force_n"))} / {_fmt(we.get("final_estimated_force_n"))}')]
    ls = m.get('load_step') or {}
    if ls:
        rows += [(f'load step at {_fmt(ls["t_s"], digits=4)} s {_fmt(ls["step_n"])} N: tracking peak [mm]',
                  _fmt(ls.get('tracking_peak_m'), 1e3)),
                 (f'  back within {_fmt(ls.get("tracking_band_m"), 1e3)} mm after [s]',
                  _fmt(ls.get('tracking_settle_s'))),
                 ('  estimate overshoot [%] / within 10 % after [s]',
                  f'{_fmt(ls.get("estimate_overshoot_pct"))} / {_fmt(ls.get("estimate_settle_s"))}')]
    tm = m['timing']
    target = tm['driver'].get('realtime_factor_target')
    source = tm['realtime_factor_source'] or 'none'
    rows += [('real-time factor', f'{_fmt(tm["realtime_factor"])} ' + (f'({source})' if source.startswith('none')
                                                                       else f'(from {source})')
              + (f', target {_fmt(target)}' if target is not None else '')
              + (' (as fast as it computes)' if target == 0.0 else '')),
             ('missed periods', _fmt(tm.get('missed_periods'), digits=9)),
             ('rejected commands', _fmt(tm.get('rejected_commands'), digits=9)),
             ('driver step time p50 / p99 [us]',
              f'{_fmt(tm.get("step_time_us_p50"))} / {_fmt(tm.get("step_time_us_p99"))}')]
    for name, entry in m['topics'].items():
        rate = _fmt(entry.get('rate_hz'), digits=4)
        sim = entry.get('rate_sim_hz')
        rows.append((f'rate {name} [Hz]', rate + (f' ({_fmt(sim, digits=4)} sim)' if sim is not None else '')
                     + f', {entry["count"]} msgs'))
    width = max(len(r[0]) for r in rows)
    return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


# --- the command -------------------------------------------------------------------------------

class _Progress:
    """A one-line progress bar on stderr, shown only on a terminal for bags above `min_bytes`."""

    def __init__(self, min_bytes: int = 16 * 2**20) -> None:
        self.min_bytes = min_bytes
        self.shown = False
        self.enabled = sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total < self.min_bytes:
            return
        frac = min(1.0, done / total)
        bar = '#' * int(30 * frac)
        sys.stderr.write(f'\rreading {bar:<30} {100 * frac:3.0f}% of {total / 2**20:.0f} MB')
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write('\n')


def build_parser() -> argparse.ArgumentParser:
    """The flop_analyze command line."""
    p = argparse.ArgumentParser(prog='flop_analyze', description='Metrics and plots of a recorded flop_ros run '
                                '(rosbag2 directory or .mcap file); no ROS needed.')
    p.add_argument('bag', type=Path, help='rosbag2 directory (metadata.yaml + .mcap) or an .mcap file')
    p.add_argument('--out', type=Path, default=None, help='directory for metrics.json and the PNG plots '
                   '(default: <bag>_analysis beside the bag)')
    p.add_argument('--namespace', default=None, help='suite namespace when the bag holds several (e.g. /arm1)')
    p.add_argument('--pressure-max', type=float, default=None,
                   help='upper pressure bound [Pa] (default: from the driver diagnostics, else the driver default '
                   f'{DRIVER_PRESSURE_MAX:g})')
    p.add_argument('--settle', type=float, default=0.5, help='seconds after a setpoint jump left out of the '
                   'settled tracking error (default 0.5)')
    p.add_argument('--no-plots', action='store_true', help='metrics only')
    p.add_argument('--json', action='store_true', help='print the metrics JSON instead of the table')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `flop_analyze`; returns the exit code (0 ok, 1 unreadable bag, 2 bad usage)."""
    args = build_parser().parse_args(argv)
    start = time.perf_counter()
    progress = _Progress()
    try:
        try:
            run = load_run(args.bag, args.namespace, progress)
        finally:
            progress.close()
        metrics = analyze(run, args.pressure_max, args.settle)
        out = args.out or args.bag.with_name(args.bag.name.rstrip('/').removesuffix('.mcap') + '_analysis')
        out.mkdir(parents=True, exist_ok=True)
        plots: list[str] = []
        if not args.no_plots:
            from flop_ros.bags.plots import write_plots
            plots = [str(p) for p in write_plots(run, metrics, out)]
        metrics['plots'] = plots
        metrics['analysis_time_s'] = time.perf_counter() - start
        (out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n')
    except (BagError, AnalysisError, OSError) as err:
        print(f'flop_analyze: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception as err:  # never a traceback for a bad bag: one line naming the failure
        print(f'flop_analyze: error: cannot analyse {args.bag}: {type(err).__name__}: {err}', file=sys.stderr)
        return 1
    for warning in metrics['warnings']:
        print(f'flop_analyze: warning: {warning} (metrics cover what was read)', file=sys.stderr)
    try:
        print(json.dumps(metrics, indent=2) if args.json else metrics_table(metrics))
        if not args.json:
            print(f'\nwrote {out / "metrics.json"}' + (f' and {len(plots)} plots' if plots else '')
                  + f' in {metrics["analysis_time_s"]:.2f} s')
        sys.stdout.flush()
    except BrokenPipeError:  # `flop_analyze BAG | head`: the reader left; stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
