"""`flop_view BAG`: a recorded run in the cockpit's scene and plots, with a time slider, play/pause and speed.

No ROS is needed: the bag layer reads the recording (`flop_ros.bags.analyze.load_run`: the suite
topics, decoded, every series on the sim-time axis of the stamps; unstamped ones mapped through
/clock or tip_pose). What the scene shows at time t is each topic's last message stamped at or
before t, so the arm, the setpoint, the forces and the plots are synchronised by stamp. A bag
without `backbone` (the suite demo records the numeric topics only) shows the arm as the static
equilibrium of the applied pressures and tip load at t (the panel says so), computed with the
model of config/stiff_flop.yaml.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flop_ros.bags.analyze import AnalysisError, Run, load_run
from flop_ros.bags.columns import decode_messages, scan_bag
from flop_ros.bags.errors import BagError
from flop_ros.viewer.state import SERIES, Array, Telemetry

SPEEDS = ('0.1', '0.25', '0.5', '1', '2', '4', '10')
#: telemetry field <- bag role (numeric: the float64 tail of each message)
ROLES = {'tip': 'tip_pose', 'setpoint': 'tip_setpoint', 'pressures': 'applied_pressure',
         'applied_force': 'applied_wrench', 'estimated_force': 'estimated_wrench'}


@dataclass
class Series:
    """One numeric role: sim times [s] (sorted) and the values shown (k, w)."""

    t: Array
    values: Array

    def at(self, t: float) -> Array | None:
        """The last row stamped at or before t, None before the first."""
        i = int(np.searchsorted(self.t, t, side='right')) - 1
        return None if i < 0 else self.values[i]

    def window(self, t: float, seconds: float, every: float) -> tuple[Array, Array]:
        """Rows in (t - seconds, t], thinned to one per `every` seconds."""
        lo, hi = np.searchsorted(self.t, [t - seconds, t], side='right')
        times, values = self.t[lo:hi], self.values[lo:hi]
        if len(times) > 2 and every > 0:
            keep = np.concatenate([[True], np.diff(np.floor(times / every)) > 0])
            times, values = times[keep], values[keep]
        return times, values


@dataclass
class Recording:
    """The parts of a bag the cockpit shows, on one time axis."""

    name: str
    series: dict[str, Series]
    start: float
    end: float
    backbones: Series | None = None  # (n_points 3) flattened rows
    equilibrium: Array | None = None
    diagnostics: list[tuple[float, list[tuple[str, int, str, dict[str, str]]]]] = field(default_factory=list)

    @property
    def n_modules(self) -> int:
        """Modules of the recorded arm (from the applied pressures; 1 without them)."""
        pressures = self.series.get('pressures')
        return max(1, pressures.values.shape[1] // 3) if pressures is not None else 1


def load_recording(bag: str | Path, namespace: str | None = None) -> Recording:
    """Read a bag for viewing.

    Raises:
        BagError: unreadable, or no tip_pose to show.
    """
    try:
        run = load_run(bag, namespace)
    except AnalysisError as err:
        raise BagError(f'{bag}: {err}') from None
    series = {name: _series(run, role) for name, role in ROLES.items() if role in run.numeric
              and len(run.numeric[role].log_time)}
    if 'tip' not in series:
        raise BagError(f'{bag}: no tip_pose messages to show')
    tip = series['tip']
    recording = Recording(name=Path(bag).name, series=series, start=float(tip.t[0]), end=float(tip.t[-1]))
    paths = scan_bag(bag, lambda topic, msgtype: msgtype == 'nav_msgs/msg/Path')
    for topic in paths.topics.values():
        messages = decode_messages(topic)
        if not messages:
            continue
        points = [np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in m.poses])
                  for _, m in messages]
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in messages])
        if topic.topic.endswith('/equilibrium/backbone'):
            recording.equilibrium = points[-1]
        elif topic.topic.rsplit('/', 1)[-1] == 'backbone' and len({len(p) for p in points}) == 1:
            order = np.argsort(stamps, kind='stable')
            recording.backbones = Series(stamps[order], np.stack([points[i].reshape(-1) for i in order]))
    if 'diagnostics' in run.topics:
        for log_t, msg in decode_messages(run.topics['diagnostics']):
            statuses = [(s.name, int(s.level[0] if isinstance(s.level, bytes) else s.level), s.message,
                         {kv.key: kv.value for kv in s.values}) for s in msg.status]
            recording.diagnostics.append((float(run.log_to_sim(np.array([log_t]))[0]), statuses))
    return recording


def _series(run: Run, role: str) -> Series:
    values = run.numeric[role].values
    if role == 'tip_pose':
        values = values[:, :3]
    elif role.endswith('wrench'):
        values = values[:, :3]
    t = run.sim_time(role)
    order = np.argsort(t, kind='stable')
    return Series(t[order], values[order])


class BagPlayer:
    """Fills a Telemetry with what a recording shows at a time; the arm shape as recorded or as the equilibrium.

    Args:
        recording: the bag's content.
        telemetry: the cockpit's source.
        model: a flop_ros.nodes.common.ModelConfig for the equilibrium shape of a bag without backbone
            (None: config/stiff_flop.yaml's, loaded when first needed).
    """

    def __init__(self, recording: Recording, telemetry: Telemetry, model: Any = None,
                 backbone_points: int = 21) -> None:
        self.recording, self.telemetry = recording, telemetry
        self._model = model
        self._dynamics: Any = None
        self._points = backbone_points
        self._shape_key: tuple[float, ...] | None = None
        self._shape: Array | None = None

    def show(self, t: float) -> None:
        """Set the telemetry to time t [s] (clamped to the recording): latest values and plot windows."""
        rec = self.recording
        t = min(max(t, rec.start), rec.end)
        values: dict[str, Any] = {name: s.at(t) for name, s in rec.series.items()}
        backbone, source = self._backbone(t, values)
        values.update(backbone=backbone, backbone_source=source, equilibrium=rec.equilibrium)
        self.telemetry.show(t, values, {name: rec.series[ROLES_OF_SERIES[name]].window(
            t, self.telemetry.window, self.telemetry.history_period)
            for name in SERIES if ROLES_OF_SERIES[name] in rec.series})
        for when, statuses in rec.diagnostics:
            if when > t:
                break
            for name, level, message, kv in statuses:
                self.telemetry.set_diagnostics(name, level, message, kv)

    def _backbone(self, t: float, values: dict[str, Any]) -> tuple[Array | None, str]:
        rec = self.recording
        if rec.backbones is not None:
            row = rec.backbones.at(t)
            return (None if row is None else row.reshape(-1, 3)), 'backbone (recorded)'
        pressures, force = values.get('pressures'), values.get('applied_force')
        if pressures is None:
            return None, 'no backbone and no applied pressure in the bag'
        force = np.zeros(3) if force is None else force
        key = tuple(np.round(np.concatenate([pressures, force]), 6).tolist())
        if key != self._shape_key:
            self._shape_key = key
            self._shape = self._equilibrium(pressures, force)
        return self._shape, 'equilibrium of the applied pressure and load (the bag has no backbone)'

    def _equilibrium(self, pressures: Array, force: Array) -> Array | None:
        if self._dynamics is None:
            if self._model is None:
                from flop_ros.config_files import ConfigFileError, read_yaml
                from flop_ros.nodes.common import ModelConfig, find_config
                data = read_yaml(find_config('stiff_flop.yaml'), 'model parameters', ConfigFileError)
                section = data.get('/**', {}).get('ros__parameters', {}) if isinstance(data, dict) else {}
                section = {**section, 'n_modules': self.recording.n_modules}
                self._model = ModelConfig.from_mapping(section)
            self._dynamics = self._model.dynamics()
        try:
            eq = self._dynamics.equilibrium(pressures, tip_force=force)
        except (ValueError, RuntimeError):
            return None
        points: Array = self._dynamics.system.backbone(eq.q, self._points)
        return points


#: telemetry plot series -> the recording's series name
ROLES_OF_SERIES = {'tip': 'tip', 'setpoint': 'setpoint', 'pressure': 'pressures', 'applied_force': 'applied_force',
                   'estimated_force': 'estimated_force'}


class BagView:
    """A Cockpit on a recording, with the playback panel; `run()` plays until stopped."""

    def __init__(self, recording: Recording, host: str = '127.0.0.1', port: int = 8080, speed: float = 1.0,
                 rate_hz: float = 30.0) -> None:
        import viser

        from flop_ros.viewer.cockpit import Cockpit

        self.recording = recording
        self.telemetry = Telemetry()
        self.player = BagPlayer(recording, self.telemetry)
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.url = f'http://{host}:{self.server.get_port()}'
        self.rate_hz = rate_hz
        gui = self.server.gui
        with gui.add_folder('Playback'):
            duration = max(recording.end - recording.start, 1e-3)
            self.time: Any = gui.add_slider('time [s]', 0.0, duration, 0.01, 0.0)
            self.playing: Any = gui.add_checkbox('playing', True)
            self.speed: Any = gui.add_dropdown('speed', SPEEDS, initial_value=_speed_text(speed))
            self.loop: Any = gui.add_checkbox('loop', True)
        self.cockpit = Cockpit(self.server, self.telemetry, None, n_modules=recording.n_modules,
                               title=f'flop_view {recording.name}')
        self._stop = threading.Event()

    def step(self, dt: float) -> None:
        """Advance the playback by dt wall seconds (when playing) and render."""
        t = float(self.time.value)
        duration = self.recording.end - self.recording.start
        if self.playing.value:
            t += dt * float(self.speed.value)
            if t > duration:
                t = 0.0 if self.loop.value else duration
            self.time.value = min(t, duration)
        self.player.show(self.recording.start + t)
        snap = self.telemetry.snapshot()
        self.cockpit.render(f'**flop_view** `{self.recording.name}` · t = {t:.2f} / {duration:.2f} s · '
                            f'{snap.backbone_source}')

    def run(self) -> None:
        """Play and render at rate_hz until stop()."""
        period = 1.0 / self.rate_hz
        last = time.monotonic()
        while not self._stop.wait(period):
            now = time.monotonic()
            self.step(now - last)
            last = now

    def stop(self) -> None:
        """End run() and the web server."""
        self._stop.set()
        self.server.stop()


def _speed_text(speed: float) -> str:
    return min(SPEEDS, key=lambda s: abs(math.log(float(s) / speed))) if speed > 0 else '1'


def main(argv: Sequence[str] | None = None) -> int:
    """Console script `flop_view BAG`."""
    parser = argparse.ArgumentParser(prog='flop_view', description='Open a recorded bag in the web cockpit '
                                     '(3D scene, plots, time slider, play/pause, speed). No ROS needed.')
    parser.add_argument('bag', help='rosbag2 directory with MCAP storage (e.g. bags/demo_circle)')
    parser.add_argument('--namespace', help='the suite in this namespace (a bag of several arms)')
    parser.add_argument('--host', default='127.0.0.1', help='address to listen on (default 127.0.0.1)')
    parser.add_argument('--port', type=int, default=8080, help='port (default 8080; the next free one if taken)')
    parser.add_argument('--speed', type=float, default=1.0, help='initial playback speed (default 1)')
    args = parser.parse_args(argv)
    try:
        recording = load_recording(args.bag, args.namespace)
    except BagError as err:
        print(f'flop_view: {err}', file=sys.stderr)
        return 2
    view = BagView(recording, args.host, args.port, args.speed)
    print(f'flop_view: {recording.name} ({recording.end - recording.start:.1f} s) at {view.url}  (Ctrl-C stops)',
          flush=True)
    try:
        view.run()
    except KeyboardInterrupt:
        pass
    finally:
        view.stop()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
