"""A run's samples and its metrics: the `flop_analyze` metric functions on the samples in memory.

Both backends fill a `flop_ros.bags.synthetic.SuiteRecording` (the topics a suite run publishes, as
arrays on sim time); `metrics(recording, ...)` wraps it as a `flop_ros.bags.analyze.Run` without a bag
and calls analyze's `tracking_metrics`, `pressure_metrics` and `wrench_metrics`, so a study's numbers
are the ones `flop_analyze` prints for the same run recorded to a bag (`outputs.mcap`). Flat columns
(SI units; NaN where a metric has no data):

- tracking_rms_m, tracking_max_m: tip x-y error against the held setpoint, `settle` s after each
  setpoint jump left out (analyze's `xy_settled_m`); tracking_rms_all_m: over the whole run;
- command_at_max_fraction, pressure_at_max_fraction: share of commanded / applied samples with an
  input at pressure_max (saturation); command_out_of_bounds: commanded samples outside [0, pressure_max];
- force_error_rms_n, force_error_max_n, force_lateral_rms_n: estimated_wrench against the applied tip load;
- missed_periods (the driver's), sim_duration_s.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from flop_ros.bags.analyze import Run, pressure_metrics, tracking_metrics, wrench_metrics
from flop_ros.bags.columns import BagScan, Numeric
from flop_ros.bags.synthetic import Series, SuiteRecording

METRICS = ('tracking_rms_m', 'tracking_max_m', 'tracking_rms_all_m', 'command_at_max_fraction',
           'pressure_at_max_fraction', 'command_out_of_bounds', 'force_error_rms_n', 'force_error_max_n',
           'force_lateral_rms_n', 'missed_periods', 'sim_duration_s')
NUMERIC = ('tip_pose', 'tip_setpoint', 'applied_pressure', 'pressure_command', 'applied_wrench', 'estimated_wrench')


def as_run(rec: SuiteRecording, source: str = '<study run>') -> Run:
    """The recording as analyze's Run (stamps and log times both sim time), no bag involved."""
    numeric = {}
    for role in NUMERIC:
        series: Series | None = getattr(rec, role)
        if series is not None and len(series.t):
            numeric[role] = Numeric(log_time=series.t, stamp=series.t, values=series.values)
    scan = BagScan(path=Path(source), topics={}, files=[], warnings=[], bytes_total=0)
    t0 = float(rec.tip_pose.t[0]) if rec.tip_pose is not None and len(rec.tip_pose.t) else 0.0
    return Run(scan=scan, topics={}, numeric=numeric, t0=t0)


def _get(tree: dict[str, Any] | None, *path: str) -> float:
    node: Any = tree
    for key in path:
        if not isinstance(node, dict) or node.get(key) is None:
            return math.nan
        node = node[key]
    return float(node)


def metrics(rec: SuiteRecording, settle: float, pressure_max: float, missed_periods: int) -> dict[str, float]:
    """The flat metrics of a run (module docstring)."""
    run = as_run(rec)
    tracking = tracking_metrics(run, settle)
    pressure = pressure_metrics(run, pressure_max)
    wrench = wrench_metrics(run)
    sim = rec.tip_pose.t if rec.tip_pose is not None else np.zeros(0)
    return {
        'tracking_rms_m': _get(tracking, 'xy_settled_m', 'rms'),
        'tracking_max_m': _get(tracking, 'xy_settled_m', 'max'),
        'tracking_rms_all_m': _get(tracking, 'xy_m', 'rms'),
        'command_at_max_fraction': _get(pressure, 'pressure_command', 'fraction_at_max'),
        'pressure_at_max_fraction': _get(pressure, 'applied_pressure', 'fraction_at_max'),
        'command_out_of_bounds': _get(pressure, 'pressure_command', 'out_of_bounds'),
        'force_error_rms_n': _get(wrench, 'force_n', 'rms'),
        'force_error_max_n': _get(wrench, 'force_n', 'max'),
        'force_lateral_rms_n': _get(wrench, 'force_lateral_rms_n'),
        'missed_periods': float(missed_periods),
        'sim_duration_s': float(sim[-1] - sim[0]) if len(sim) else math.nan,
    }


class Samples:
    """Per-topic samples appended during a run (sim time [s], values), turned into a SuiteRecording."""

    def __init__(self) -> None:
        self._rows: dict[str, tuple[list[float], list[Any]]] = {}

    def add(self, role: str, t: float, values: Any) -> None:
        """One sample of a topic (role as in SuiteRecording: 'tip_pose', 'state', ...)."""
        times, rows = self._rows.setdefault(role, ([], []))
        times.append(t)
        rows.append(np.array(values, dtype=float).ravel())  # a copy: the backends pass arrays they go on changing

    def count(self, role: str) -> int:
        """Samples of a role so far."""
        return len(self._rows.get(role, ([], []))[0])

    def recording(self, state_names: list[str]) -> SuiteRecording:
        """The samples as a recording (sorted by time; a role without samples is left out)."""
        series: dict[str, Series] = {}
        for role, (times, rows) in self._rows.items():
            order = np.argsort(np.asarray(times), kind='stable')
            series[role] = Series(np.asarray(times)[order], np.vstack(rows)[order] if rows else np.zeros((0, 0)))
        return SuiteRecording(state_names=state_names, realtime_factor=1.0, **series)  # type: ignore[arg-type]
