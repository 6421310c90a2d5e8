"""`flop_viewer`: the live web cockpit of a suite, served by viser at http://<host>:<port> (default 127.0.0.1:8080).

Subscribes (all relative, so `-r __ns:=/arm1` views that arm): `backbone` (nav_msgs/Path), `tip_pose`
(raw CDR), `tip_setpoint`, `applied_pressure` (raw CDR), `applied_wrench`, `estimated_wrench`,
`diagnostics`, `markers` (only the driver's contact plane is read from it) and
`<solver_node>/equilibrium/backbone` (transient local). The page's controls publish
`tip_setpoint` (the draggable handle, or the setpoint fields), `pressure_command` (sliders, within
[0, pressure_max] of the driver: its diagnostics report the bound), `external_wrench` (tip-load
sliders, |F| <= force_max), set the controller's `mode` through its parameter service and call the
driver's `~/reset` and `~/pause`. Input from the page is validated as any topic's input: refused with
the reason in the panel, counted, warned about (throttled), never published.

The scene is rendered by a thread of its own at `rate_hz` (only when something changed) and the plots
at `plot_rate_hz`; every browser tab sees the same cockpit. Nodes may come and go: a missing service
is a refusal ('driver not available'), a silent topic shows its age in the panel's header.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from flop_ros.model import ModuleParams
from flop_ros.nodes.common import Health, Param, declare_parameters, run_node
from flop_ros.viewer.cockpit import MODES, Cockpit
from flop_ros.viewer.state import Array, Telemetry
from msg_bridges import (
    BridgeError,
    finite_values,
    point_from_msg,
    point_msg,
    pressure_msg,
    pressures_from_msg,
    status_values,
    wrench_from_msg,
    wrench_msg,
)
from msg_bridges.cdr import pressures_from_cdr, tip_from_pose_cdr
from msg_bridges.cdr_views import points_from_path_cdr, wrench_from_cdr
from msg_bridges.markers import CONTACT_NAMESPACE_SUFFIX, contact_plane_from_markers

NAME = 'flop_viewer'
_TABLE_ONE = ModuleParams.stiff_flop()
PARAMS = [
    Param('host', '127.0.0.1', 'address the web server listens on (0.0.0.0: every interface)', read_only=True),
    Param('port', 8080, 'web server port (the next free one when taken; 0 = any free port)', '', 0, 65535,
          read_only=True),
    Param('rate_hz', 30.0, 'scene updates per second (only when something changed)', 'Hz', 1.0, 120.0,
          read_only=True),
    Param('plot_rate_hz', 5.0, 'plot (and tip trail) updates per second', 'Hz', 0.5, 60.0, read_only=True),
    Param('history', 10.0, 'seconds of history the plots show', 's', 1.0, 120.0, read_only=True),
    Param('base_frame', 'flop_base', 'frame of every position and force', read_only=True),
    Param('driver_node', 'stiff_flop_driver', 'the driver (its ~/reset and ~/pause), relative to the namespace',
          read_only=True),
    Param('controller_node', 'flop_controller', 'the controller whose `mode` the panel sets', read_only=True),
    Param('solver_node', 'flop_static_solver', 'the static solver whose ~/equilibrium/backbone is the ghost',
          read_only=True),
    Param('pressure_max', 150000.0, "pressure bound until the driver's diagnostics report its own", 'Pa', 0.0,
          1e7, positive=True),
    Param('force_max', 1.0, 'largest tip load the sliders send (the driver\'s default force_max)', 'N', 0.0, 100.0,
          positive=True),
    Param('setpoint_reach', 0.5, 'largest distance of a setpoint from the base the page may send', 'm', 0.0, 10.0,
          positive=True),
    Param('n_modules', 1, 'modules of the arm (config/stiff_flop.yaml): the number of pressure sliders', '', 1, 10,
          read_only=True),
    Param('outer_radius', float(_TABLE_ONE.outer_radius), 'drawn tube radius (the model\'s r_c2)', 'm', 0.0, 1.0,
          read_only=True, positive=True),
    Param('chamber_offset', float(_TABLE_ONE.chamber_offset), 'drawn chamber radius (the model\'s r_o)', 'm', 0.0,
          1.0, read_only=True, positive=True),
]
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
DEPTH = 10
HISTORY_PERIOD = 0.05  # [s] between two plotted points of a series (200 per series over 10 s)
IDLE_RATE = 1.0  # [Hz] scene updates while no browser is connected (a new page gets the state at once)
STALE_AFTER = 2.0  # [s] without tip_pose: the header says how old the data is


class ViewerNode(Node):
    """The cockpit node (see the module docstring). kwargs go to rclpy's Node (context, parameter_overrides ...).

    Attributes:
        telemetry: what the page shows. cockpit: the viser scene and panel. url: where it is served.
    """

    def __init__(self, **kwargs: Any) -> None:
        import viser

        super().__init__(NAME, **kwargs)
        self.p = declare_parameters(self, PARAMS)
        self.health = Health(self)
        self.pressure_max: float = self.p['pressure_max']
        self.telemetry = Telemetry(window=self.p['history'], history_period=HISTORY_PERIOD)
        self._last_tip = -math.inf  # monotonic time of the last tip_pose
        self._t = 0.0  # newest stamp [s]
        self._sent = {'setpoints': 0, 'pressure_commands': 0, 'wrenches': 0, 'service_calls': 0}
        self.server = viser.ViserServer(host=self.p['host'], port=self.p['port'], verbose=False)
        self.url = f'http://{self.p["host"]}:{self.server.get_port()}'
        self.cockpit = Cockpit(self.server, self.telemetry, self, pressure_max=self.pressure_max,
                               force_max=self.p['force_max'], n_modules=self.p['n_modules'],
                               outer_radius=self.p['outer_radius'], chamber_offset=self.p['chamber_offset'],
                               title=f'flop_viewer {self.get_namespace()}')

        self.pub_setpoint = self.create_publisher(PointStamped, 'tip_setpoint', DEPTH)
        self.pub_pressure = self.create_publisher(Float64MultiArray, 'pressure_command', DEPTH)
        self.pub_wrench = self.create_publisher(WrenchStamped, 'external_wrench', DEPTH)
        driver, controller = self.p['driver_node'], self.p['controller_node']
        self.reset_client = self.create_client(Trigger, f'{driver}/reset')
        self.pause_client = self.create_client(SetBool, f'{driver}/pause')
        self.param_client = self.create_client(SetParameters, f'{controller}/set_parameters')
        self.create_subscription(Path, 'backbone', self._on_path('backbone', 'rejected_backbones'), DEPTH, raw=True)
        self.create_subscription(Path, f'{self.p["solver_node"]}/equilibrium/backbone',
                                 self._on_path('equilibrium', 'rejected_equilibria'), LATCHED, raw=True)
        self.create_subscription(Float64MultiArray, 'applied_pressure', self._on_pressure, DEPTH, raw=True)
        self.create_subscription(PointStamped, 'tip_setpoint', self._on_setpoint, DEPTH)
        self.create_subscription(WrenchStamped, 'applied_wrench', self._on_wrench('applied_force'), DEPTH, raw=True)
        self.create_subscription(WrenchStamped, 'estimated_wrench', self._on_wrench('estimated_force'), DEPTH,
                                 raw=True)
        self.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics, DEPTH)
        self.create_subscription(PoseStamped, 'tip_pose', self._on_tip, DEPTH, raw=True)
        self.create_subscription(MarkerArray, 'markers', self._on_markers, DEPTH, raw=True)
        self._stop = threading.Event()
        self._renderer = threading.Thread(target=self._render_loop, name='flop_viewer render', daemon=True)
        self._renderer.start()
        self.get_logger().info(f'cockpit at {self.url} (scene {self.p["rate_hz"]:g} Hz, plots '
                               f'{self.p["plot_rate_hz"]:g} Hz)')

    # --- topics in ----------------------------------------------------------------------------------

    def _stamp(self, header: Header) -> float:
        """A header's stamp [s]; an unstamped message (0) takes the newest stamp seen."""
        t = header.stamp.sec + header.stamp.nanosec * 1e-9
        return t if t > 0 else self._t

    def _on_tip(self, data: bytes) -> None:
        try:
            t_ns, position = tip_from_pose_cdr(data, self.p['base_frame'])
        except BridgeError as err:
            self.health.reject('rejected_tips', str(err))
            return
        self._t = t_ns * 1e-9
        self._last_tip = time.monotonic()
        self.telemetry.update(self._t, tip=position)

    def _on_path(self, field: str, counter: str) -> Any:
        """A raw Path callback that sets `field` (backbone, equilibrium) of the telemetry."""
        def callback(data: bytes) -> None:
            try:
                _, points = points_from_path_cdr(data, self.p['base_frame'])
            except BridgeError as err:
                self.health.reject(counter, str(err))
                return
            self.telemetry.update(**{field: points})
        return callback

    def _on_pressure(self, data: bytes) -> None:
        try:
            _, pressures = pressures_from_cdr(data, 'applied pressure', 3 * self.p['n_modules'])
        except BridgeError as err:
            self.health.reject('rejected_pressures', str(err))
            return
        self.telemetry.update(self._t, pressures=pressures)

    def _on_setpoint(self, msg: PointStamped) -> None:
        try:
            position = point_from_msg(msg, self.p['base_frame'])
        except BridgeError as err:
            self.health.reject('rejected_setpoints', str(err))
            return
        self.telemetry.update(self._stamp(msg.header), setpoint=position)

    def _on_wrench(self, field: str) -> Any:
        def callback(data: bytes) -> None:
            try:
                t_ns, force, _ = wrench_from_cdr(data, self.p['base_frame'])
            except BridgeError as err:
                self.health.reject('rejected_wrenches', str(err))
                return
            self.telemetry.update(t_ns * 1e-9 if t_ns > 0 else self._t, **{field: force})
        return callback

    def _on_markers(self, data: bytes) -> None:
        """The driver's contact plane, from the (rare) `markers` messages that carry it; the others are not decoded."""
        if CONTACT_NAMESPACE_SUFFIX.encode() not in data:
            return
        found, plane = contact_plane_from_markers(deserialize_message(data, MarkerArray))
        if found:
            self.telemetry.update(contact_plane=plane)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            level = status.level[0] if isinstance(status.level, (bytes, bytearray)) else int(status.level)
            values = status_values(status)
            self.telemetry.set_diagnostics(status.name, level, status.message, values)
            name = status.name.split(':')[0].rsplit('/', 1)[-1]
            if name == self.p['driver_node'] and 'pressure_max' in values:
                self._driver_bound(values['pressure_max'])
            if name == self.p['controller_node'] and values.get('mode') in MODES:
                self.cockpit.set_mode_shown(values['mode'])

    def _driver_bound(self, text: str) -> None:
        try:
            bound = float(text)
        except ValueError:
            return
        if math.isfinite(bound) and bound > 0 and bound != self.pressure_max:
            self.pressure_max = bound
            self.cockpit.set_pressure_max(bound)

    # --- the page's controls (Actions) --------------------------------------------------------------

    def _header(self) -> Header:
        return Header(stamp=self.get_clock().now().to_msg(), frame_id=self.p['base_frame'])

    def _refuse(self, reason: str) -> str:
        self.health.reject('refused_page_inputs', reason)
        return reason

    def set_setpoint(self, position: Array) -> str | None:
        """Publish `tip_setpoint` [m]; refused when not finite or farther than setpoint_reach from the base."""
        try:
            point = finite_values(list(np.asarray(position, dtype=np.float64).reshape(-1)), 'setpoint', 3)
        except BridgeError as err:
            return self._refuse(str(err))
        if float(np.linalg.norm(point)) > self.p['setpoint_reach']:
            return self._refuse(f'setpoint {point.tolist()} m is farther than {self.p["setpoint_reach"]:g} m '
                                'from the base')
        self.pub_setpoint.publish(point_msg(point, self._header()))
        self._sent['setpoints'] += 1
        return None

    def send_pressures(self, pressures: Array) -> str | None:
        """Publish `pressure_command` [Pa]; refused unless 3 n_modules finite values within [0, pressure_max]."""
        try:
            msg = pressure_msg(list(np.asarray(pressures, dtype=np.float64).reshape(-1)))
            pressures_from_msg(msg, 3 * self.p['n_modules'], self.pressure_max)
        except (BridgeError, TypeError, ValueError) as err:
            return self._refuse(str(err))
        self.pub_pressure.publish(msg)
        self._sent['pressure_commands'] += 1
        return None

    def send_wrench(self, force: Array) -> str | None:
        """Publish `external_wrench` (force [N], zero torque); refused unless finite with |F| <= force_max."""
        msg = wrench_msg(np.zeros(3), np.zeros(3), self._header())
        try:
            values = finite_values(list(np.asarray(force, dtype=np.float64).reshape(-1)), 'tip load', 3)
            msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in values)
            wrench_from_msg(msg, self.p['base_frame'], self.p['force_max'])
        except BridgeError as err:
            return self._refuse(str(err))
        self.pub_wrench.publish(msg)
        self._sent['wrenches'] += 1
        return None

    def set_mode(self, mode: str) -> str | None:
        """Set the controller's `mode` parameter (asynchronously; its refusal is shown when it answers)."""
        if mode not in MODES:
            return self._refuse(f'mode must be one of {list(MODES)}, got {mode!r}')
        request = SetParameters.Request(parameters=[Parameter('mode', value=mode).to_parameter_msg()])
        return self._call(self.param_client, request, f'controller mode {mode}',
                          lambda r: None if r.results[0].successful else r.results[0].reason)

    def reset(self) -> str | None:
        """Call the driver's ~/reset."""
        return self._call(self.reset_client, Trigger.Request(), 'driver reset',
                          lambda r: None if r.success else r.message)

    def pause(self, paused: bool) -> str | None:
        """Call the driver's ~/pause."""
        return self._call(self.pause_client, SetBool.Request(data=bool(paused)),
                          'driver pause' if paused else 'driver resume', lambda r: None if r.success else r.message)

    def _call(self, client: Any, request: Any, what: str, problem: Any) -> str | None:
        if not client.service_is_ready():
            return self._refuse(f'{what}: {client.srv_name} is not available')
        future = client.call_async(request)
        self._sent['service_calls'] += 1

        def done(f: Any) -> None:
            reason = problem(f.result()) if f.result() is not None else 'no answer'
            self.cockpit.show_status(f'{what}: ok' if reason is None else f'{what} refused: {reason}')
        future.add_done_callback(done)
        return None

    # --- rendering ------------------------------------------------------------------------------------

    def header_text(self) -> str:
        """The panel's first line: namespace, age of the data, what the page sent and refused."""
        age = time.monotonic() - self._last_tip
        data = 'no tip_pose yet' if math.isinf(age) else \
            (f'**no data for {age:.0f} s**' if age > STALE_AFTER else 'live')
        refused = self.health.counts.get('refused_page_inputs', 0)
        sent = ', '.join(f'{v} {k}' for k, v in self._sent.items() if v)
        return f'**flop_viewer** `{self.get_namespace()}` · {data} · sent: {sent or "nothing"} · refused: {refused}'

    def _render_loop(self) -> None:
        period = 1.0 / self.p['rate_hz']
        plot_period = 1.0 / self.p['plot_rate_hz']
        next_plot = next_idle = 0.0
        deadline = time.monotonic()
        while not self._stop.wait(max(0.0, deadline - time.monotonic())):
            deadline += period
            now = time.monotonic()
            if now - deadline > period:  # fell behind (a stall): skip, do not burst
                deadline = now + period
            if not self.server.get_clients():  # nobody looks: keep the scene current at IDLE_RATE only
                if now < next_idle:
                    continue
                next_idle = now + 1.0 / IDLE_RATE
            plots = now >= next_plot
            if plots:
                next_plot = now + plot_period
            try:
                self.cockpit.render(self.header_text(), plots=plots)
            except Exception as err:  # a bad frame must not end the view
                self.health.warn('render', f'render failed: {type(err).__name__}: {err}')

    def destroy_node(self) -> None:
        """Stop the render thread and the web server."""
        self._stop.set()
        self._renderer.join(timeout=2.0)
        self.server.stop()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_viewer`."""
    return run_node(ViewerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
