"""A hand-built suite run with known metrics (analysis tests)."""

from __future__ import annotations

import numpy as np

from flop_ros.bags.synthetic import Series, SuiteRecording

#: the known answers of `known_recording`
SIM_RATE = 200.0  # tip_pose, pressures, wrenches [Hz of sim time]
SETPOINT_RATE = 20.0
REALTIME_FACTOR = 2.0
TIP_OFFSET = np.array([1e-3, 0.0, 0.5e-3])  # tip - setpoint [m]
FORCE_OFFSET = np.array([0.1, 0.0, 0.0])  # estimated - applied force [N]
PRESSURE_MAX = 50e3
MISSED_PERIODS = 3


def known_recording(duration: float = 5.0) -> SuiteRecording:
    """A run whose metrics are known: constant tracking and estimation offsets, rates, real-time factor."""
    t = np.arange(int(duration * SIM_RATE)) / SIM_RATE
    t_sp = np.arange(int(duration * SETPOINT_RATE)) / SETPOINT_RATE
    setpoint = np.column_stack([4e-3 * np.cos(t_sp), 4e-3 * np.sin(t_sp), np.full(len(t_sp), 0.044)])
    held = setpoint[np.searchsorted(t_sp, t, side='right') - 1]
    tip = np.column_stack([held + TIP_OFFSET, np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))])
    pressure = np.where((t < duration / 2)[:, None], [10e3, 20e3, 30e3], [10e3, 20e3, PRESSURE_MAX])
    force = np.column_stack([0.2 * np.sin(t), 0.1 * np.cos(t), np.zeros((len(t), 4))])
    estimated = force + np.concatenate([FORCE_OFFSET, np.zeros(3)])
    diagnostics = [(float(s), {'sim_time': f'{s:g}', 'missed_periods': str(MISSED_PERIODS if s > 2 else 0),
                               'rejected_commands': '0', 'steps': str(int(s * 1000)), 'step_time_us_p50': '12',
                               'step_time_us_p99': '40', 'status': 'running'})
                   for s in np.arange(0.0, duration, 1.0)]
    return SuiteRecording(tip_pose=Series(t, tip), tip_setpoint=Series(t_sp, setpoint),
                          applied_pressure=Series(t, pressure), pressure_command=Series(t, pressure),
                          applied_wrench=Series(t, force), estimated_wrench=Series(t, estimated),
                          diagnostics=diagnostics, realtime_factor=REALTIME_FACTOR)
