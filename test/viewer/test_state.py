"""Telemetry and History: latest values, windowed plot histories, restarts."""

import numpy as np

from flop_ros.viewer.state import History, Telemetry


def test_a_history_keeps_the_last_window_in_time_order():
    history = History(window=1.0, max_rows=8)
    for i in range(20):
        history.append(0.25 * i, np.array([i, -i]))
    times, values = history.arrays(2)
    np.testing.assert_allclose(times, [3.75, 4.0, 4.25, 4.5, 4.75])
    np.testing.assert_allclose(values[:, 0], [15, 16, 17, 18, 19])


def test_a_history_restarts_when_time_goes_back_or_the_width_changes():
    history = History(window=10.0)
    history.append(5.0, np.zeros(3))
    history.append(1.0, np.ones(3))  # a reset, a bag seek
    assert history.arrays(3)[0].tolist() == [1.0]
    history.append(2.0, np.ones(6))  # the arm changed
    assert history.arrays(3)[0].size == 0 and history.arrays(6)[0].tolist() == [2.0]


def test_telemetry_counts_changes_and_thins_the_histories():
    telemetry = Telemetry(window=10.0, history_period=0.1)
    for i in range(100):
        telemetry.update(0.01 * i, tip=np.array([0.0, 0.0, 0.01 * i]))
    assert telemetry.version == 100
    times, tips = telemetry.plot_arrays('tip', 3)
    assert 9 <= len(times) <= 11 and np.all(np.diff(times) >= 0.1 - 1e-12)
    assert telemetry.snapshot().tip[2] == 0.99 and telemetry.snapshot().t == 0.99
    telemetry.set_diagnostics('driver', 0, 'ok', {'missed_periods': '0'})
    assert telemetry.snapshot().diagnostics['driver'][2] == {'missed_periods': '0'}
