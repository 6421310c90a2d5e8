"""What the cockpit shows, independent of where it comes from (live topics or a bag): a snapshot and histories.

`Telemetry` is filled by the live node's callbacks (any thread) or by the bag player, and read by
the render loop: every setter takes the lock, bumps `version` (so an unchanged scene is not resent)
and appends to the plot histories at most every `history_period` seconds per series.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
#: plot series of the cockpit: name -> number of columns (pressures: as many as the arm has inputs)
SERIES = ('tip', 'setpoint', 'pressure', 'applied_force', 'estimated_force')


@dataclass(frozen=True)
class Snapshot:
    """The latest value of everything the scene draws; None = not received (yet).

    Attributes:
        t: time of the newest data [s] (header stamps: sim or wall time).
        backbone: backbone points, shape (n, 3) [m]; `backbone_source` says where they came from.
        tip: tip position (3,) [m]. setpoint: tip setpoint (3,) [m].
        pressures: applied pressures (3 n_modules,) [Pa].
        applied_force / estimated_force: tip force (3,) [N].
        equilibrium: the static solver's equilibrium backbone, shape (m, 3) [m].
        contact_plane: the driver's contact plane, a point and its normal (6,) [m, -] (None: no plane).
        diagnostics: node status name -> (level 0-3, message, {key: value}).
    """

    t: float = float('nan')
    backbone: Array | None = None
    backbone_source: str = 'backbone'
    tip: Array | None = None
    setpoint: Array | None = None
    pressures: Array | None = None
    applied_force: Array | None = None
    estimated_force: Array | None = None
    equilibrium: Array | None = None
    contact_plane: Array | None = None
    diagnostics: dict[str, tuple[int, str, dict[str, str]]] = field(default_factory=dict)


class History:
    """The last `window` seconds of one plotted series: times [s] and rows of values, appended in time order.

    A ring buffer of `max_rows` rows; the row width is set by the first row, and a row of another
    width (the arm changed) starts the history afresh.
    """

    def __init__(self, window: float, max_rows: int = 1024) -> None:
        self.window = window
        self._times = np.empty(max_rows)
        self._values: Array = np.empty((max_rows, 0))
        self._count = 0  # rows appended since the last clear; the newest is at (count - 1) % max_rows

    def append(self, t: float, values: Array) -> None:
        """Add a row at time t [s]; a time before the last one (a reset, a bag seek) clears the history first."""
        row = np.asarray(values, dtype=np.float64).reshape(-1)
        if self._count and (t < self.last_time or row.size != self._values.shape[1]):
            self._count = 0
        if self._count == 0 and row.size != self._values.shape[1]:
            self._values = np.empty((len(self._times), row.size))
        i = self._count % len(self._times)
        self._times[i] = t
        self._values[i] = row
        self._count += 1

    @property
    def last_time(self) -> float:
        """Time of the newest row [s] (-inf when empty)."""
        return float(self._times[(self._count - 1) % len(self._times)]) if self._count else float('-inf')

    def arrays(self, width: int) -> tuple[Array, Array]:
        """Copies of (times (k,), values (k, width)) of the last `window` seconds; empty for another width."""
        if not self._count or self._values.shape[1] != width:
            return np.empty(0), np.empty((0, width))
        size = len(self._times)
        n = min(self._count, size)
        order = (np.arange(self._count - n, self._count)) % size
        times = self._times[order]
        keep = times >= times[-1] - self.window
        return times[keep], self._values[order[keep]]

    def clear(self) -> None:
        """Forget every row."""
        self._count = 0

    def replace(self, times: Array, values: Array) -> None:
        """Hold exactly these rows (times ascending), the newest max_rows of them."""
        if len(times) == 0:
            self._count = 0
            return
        times = np.asarray(times, dtype=np.float64)[-len(self._times):]
        rows = np.asarray(values, dtype=np.float64).reshape(len(values), -1)[-len(self._times):]
        if rows.shape[1] != self._values.shape[1]:
            self._values = np.empty((len(self._times), rows.shape[1]))
        self._times[:len(times)] = times
        self._values[:len(times)] = rows
        self._count = len(times)


class Telemetry:
    """Thread-safe latest values plus plot histories; `version` counts the changes.

    Setters only store (a dict update under the lock: the live node calls them ~1000 times a second);
    `snapshot()` builds the immutable Snapshot when the render loop asks for one.

    Args:
        window: seconds of history the plots show.
        history_period: shortest time between two history rows of a series [s] (tip_pose comes at
            250 Hz; the plots need far less).
    """

    def __init__(self, window: float = 10.0, history_period: float = 0.02) -> None:
        self._lock = threading.Lock()
        self._values: dict[str, object] = {}
        self._diagnostics: dict[str, tuple[int, str, dict[str, str]]] = {}
        self._built: tuple[int, Snapshot] = (-1, Snapshot())
        self.history_period = history_period
        self.window = window
        self.histories = {name: History(window) for name in SERIES}
        self.version = 0

    def snapshot(self) -> Snapshot:
        """The current values (an immutable copy, rebuilt only after a change)."""
        with self._lock:
            if self._built[0] != self.version:
                self._built = (self.version, Snapshot(**self._values,  # type: ignore[arg-type]
                                                      diagnostics=dict(self._diagnostics)))
            return self._built[1]

    def update(self, t: float | None = None, **values: object) -> None:
        """Set fields of the snapshot (Snapshot's names); the series among them also go into the histories at t."""
        with self._lock:
            self._values.update(values)
            if t is not None:
                self._values['t'] = t
            self.version += 1
            if t is None:
                return
            for key, value in values.items():
                history = self.histories.get(_SERIES_OF.get(key, ''))
                if history is None or value is None:
                    continue
                if t - history.last_time >= self.history_period or t < history.last_time:
                    history.append(t, value)  # type: ignore[arg-type]

    def set_diagnostics(self, name: str, level: int, message: str, values: dict[str, str]) -> None:
        """Replace one status (by name) of the diagnostics the panel lists."""
        with self._lock:
            self._diagnostics[name] = (level, message, values)
            self.version += 1

    def show(self, t: float, values: dict[str, object], windows: dict[str, tuple[Array, Array]]) -> None:
        """Replace everything at once (a bag at time t): the snapshot's fields and each named history's rows.

        Diagnostics are cleared (the caller sets those of time t); unnamed histories are emptied.
        """
        with self._lock:
            self._values = {**values, 't': t}
            self._diagnostics = {}
            for name, history in self.histories.items():
                if name in windows:
                    history.replace(*windows[name])
                else:
                    history.clear()
            self.version += 1

    def reset(self) -> None:
        """Forget everything."""
        with self._lock:
            self._values, self._diagnostics = {}, {}
            for history in self.histories.values():
                history.clear()
            self.version += 1

    def plot_arrays(self, name: str, width: int) -> tuple[Array, Array]:
        """A copy of one history as (times, values (k, width))."""
        with self._lock:
            return self.histories[name].arrays(width)


#: Snapshot field -> its plot series
_SERIES_OF = {'tip': 'tip', 'setpoint': 'setpoint', 'pressures': 'pressure', 'applied_force': 'applied_force',
              'estimated_force': 'estimated_force'}
