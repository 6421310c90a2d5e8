"""The cockpit on a viser server: the 3D scene, the panel and the plots, fed by a Telemetry (no rclpy here).

`Cockpit(server, telemetry, actions)` builds the scene and the GUI once; `render()` (called by the
owner's throttled loop) pushes what changed since the last call. With `actions` (the live node) the
panel has the controls (setpoint handle, controller mode, pressure and tip-load sliders, driver reset
and pause); without (a bag), it only shows. Every control goes through an `Actions` method, which
validates and returns the reason for a refusal (shown in the panel) or None.

Display convention: `flop_base` as it is, with the view's up direction -z, so the arm (its backbone
along +z, gravity +z) hangs down on the screen as on the bench.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from flop_ros.viewer import geometry
from flop_ros.viewer.state import Array, Snapshot, Telemetry

if TYPE_CHECKING:  # viser is needed by the viewers only (pip, no rosdep key): imported by whoever builds the server
    import viser

MODES = ('off', 'position', 'configuration', 'force')
TUBE_SIDES = 16
TRAIL_SECONDS = 3.0
#: scale of the force arrows [m/N]
FORCE_SCALE = 0.02
#: colours, RGB 0-255
APPLIED_COLOR = (230, 120, 20)
ESTIMATED_COLOR = (30, 150, 60)
GHOST_COLOR = (150, 150, 220)
PLANE_COLOR = (128, 128, 128)
#: the contact plane's slab [m], as RViz draws it from `markers` (msg_bridges.markers.PLANE_SIZE, PLANE_THICKNESS)
PLANE_SIZE, PLANE_THICKNESS = 0.08, 0.001
TRAIL_COLOR = np.array([0.1, 0.4, 0.9])
PLOT_COLORS = ('#d62728', '#2ca02c', '#1f77b4', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf')
#: the plots' x axis: seconds before the newest data, not a date
PLOT_SCALES: dict[str, Any] = {'x': {'time': False}}
#: diagnostics values the panel names first (the rest follow)
KEY_VALUES = ('status', 'mode', 'missed_periods', 'realtime_factor', 'saturated', 'saturated_ticks', 'feasible',
              'infeasible_ticks', 'tracking_error_mm', 'rejected_commands', 'rejected_setpoints', 'last_converged')
#: a user drag holds the handle this long against setpoints from elsewhere [s]
DRAG_HOLD = 1.0


class Actions(Protocol):
    """What the panel's controls do; each returns the reason for a refusal, or None when sent."""

    def set_setpoint(self, position: Array) -> str | None:
        """Publish a tip setpoint [m] in flop_base."""

    def send_pressures(self, pressures: Array) -> str | None:
        """Publish a pressure command [Pa], flattened per module."""

    def send_wrench(self, force: Array) -> str | None:
        """Publish a tip load [N] in flop_base (zero torque)."""

    def set_mode(self, mode: str) -> str | None:
        """Set the controller's `mode` parameter."""

    def reset(self) -> str | None:
        """Call the driver's ~/reset."""

    def pause(self, paused: bool) -> str | None:
        """Call the driver's ~/pause."""


class Cockpit:
    """The scene, panel and plots of one viser server.

    Args:
        server: the viser server (its scene and GUI are shared by every browser tab).
        telemetry: where the values come from.
        actions: the live controls; None for a read-only view (a bag).
        pressure_max: upper pressure bound [Pa] (colours, sliders, the bound line of the plot).
        force_max: tip-load slider range [N].
        n_modules: modules of the arm (the sliders; the scene follows the data).
        outer_radius / chamber_offset: drawn tube radius and chamber radius [m].
        title: the panel's heading.
    """

    def __init__(self, server: viser.ViserServer, telemetry: Telemetry, actions: Actions | None = None, *,
                 pressure_max: float = 150e3, force_max: float = 1.0, n_modules: int = 1,
                 outer_radius: float = 0.0125, chamber_offset: float = 0.0075, title: str = 'flop_ros') -> None:
        self.server, self.telemetry, self.actions = server, telemetry, actions
        self.pressure_max, self.force_max, self.n_modules = pressure_max, force_max, n_modules
        self.radius, self.chamber_offset = outer_radius, chamber_offset
        self._lock = threading.Lock()
        self._rendered_version = -1
        self._last_drag = -math.inf
        self._status_text = ''
        self.frames = 0
        self._tube_handles: list[Any] = []
        self._ghost_handle: Any = None
        self._ghost_shape: tuple[int, ...] = ()
        self._drawn: dict[str, tuple[object, ...]] = {}  # what each part last drew: unchanged parts are not resent
        self._build_scene()
        self._build_panel(title)

    # --- construction -------------------------------------------------------------------------------

    def _build_scene(self) -> None:
        scene = self.server.scene
        scene.set_up_direction('-z')
        scene.add_frame('/base', axes_length=0.02, axes_radius=0.0008)
        scene.add_grid('/grid', width=0.3, height=0.3, cell_size=0.01, section_size=0.05, plane='xy')
        length = 0.045 * self.n_modules  # about the arm's length [m]
        self.server.initial_camera.position = (1.5 * length + 0.03, -1.5 * length - 0.03, -0.5 * length)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.6 * length)
        self._chambers = scene.add_line_segments('/arm/chambers', np.zeros((1, 2, 3)), (0, 0, 0), thickness=0.0015,
                                                 visible=False)
        self._rings = scene.add_line_segments('/arm/rings', np.zeros((1, 2, 3)), (40, 40, 40), thickness=0.0012,
                                              visible=False)
        self._trail = scene.add_line_segments('/trail', np.zeros((1, 2, 3)), (0, 0, 0), thickness=0.001,
                                              visible=False)
        self._tip = scene.add_icosphere('/tip', radius=0.003, color=(30, 100, 230), visible=False)
        self._applied = scene.add_line_segments('/forces/applied', np.zeros((3, 2, 3)), APPLIED_COLOR,
                                                thickness=0.0015, visible=False)
        self._estimated = scene.add_line_segments('/forces/estimated', np.zeros((3, 2, 3)), ESTIMATED_COLOR,
                                                  thickness=0.0015, visible=False)
        if self.actions is not None:
            self._setpoint: Any = scene.add_transform_controls('/setpoint', scale=0.03, disable_rotations=True,
                                                               depth_test=False, visible=False)
            self._setpoint.on_update(self._on_drag)
        else:
            self._setpoint = scene.add_icosphere('/setpoint', radius=0.0025, color=(220, 30, 30), visible=False)
        self._setpoint_dot = scene.add_icosphere('/setpoint_dot', radius=0.002, color=(220, 30, 30), visible=False)
        self._plane = scene.add_box('/contact_plane', PLANE_COLOR, (PLANE_SIZE, PLANE_SIZE, PLANE_THICKNESS),
                                    opacity=0.5, visible=False)

    def _build_panel(self, title: str) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width='large')
        self.status = gui.add_markdown(f'**{title}**')
        self.stamp: Any = gui.add_text('newest stamp [s]', '', disabled=True,
                                       hint='header stamp of the newest data shown (sim or wall time)')
        if self.actions is not None:
            self._build_controls()
        empty = np.zeros(1)
        with gui.add_folder('Plots'):
            self.plot_tip = gui.add_uplot(
                (empty,) * 7, self._series('t [s]', ['tip x', 'tip y', 'tip z', 'set x', 'set y', 'set z'], dashed=3),
                title='tip and setpoint [mm]', aspect=1.6, scales=PLOT_SCALES)
            n = 3 * self.n_modules
            self.plot_pressure = gui.add_uplot(
                (empty,) * (n + 2), self._series('t [s]', [f'p{i + 1}' for i in range(n)] + ['max'], dashed=1),
                title='applied pressure and bound [kPa]', aspect=1.6, scales=PLOT_SCALES)
            self.plot_force = gui.add_uplot(
                (empty,) * 7, self._series('t [s]', ['applied x', 'applied y', 'applied z', 'est. x', 'est. y',
                                                     'est. z'], dashed=3), title='tip force [N]', aspect=1.6,
                scales=PLOT_SCALES)
        with gui.add_folder('Diagnostics', expand_by_default=False):
            self.diagnostics = gui.add_markdown('*no diagnostics yet*')

    @staticmethod
    def _series(x_label: str, labels: list[str], dashed: int) -> tuple[Any, ...]:
        """UPlot series: x, then labels (the last `dashed` of them dashed), colours paired solid/dashed."""
        solid = len(labels) - dashed
        out: list[Any] = [{'label': x_label}]  # viser.uplot.Series dictionaries
        for i, label in enumerate(labels):
            colour = PLOT_COLORS[(i if i < solid else i - solid) % len(PLOT_COLORS)]
            series: dict[str, Any] = {'label': label, 'stroke': colour, 'width': 1.5}
            if i >= solid:
                series['dash'] = (6.0, 4.0)
            out.append(series)
        return tuple(out)

    def _build_controls(self) -> None:
        gui = self.server.gui
        with gui.add_folder('Controller'):
            self.mode: Any = gui.add_dropdown('mode', MODES, initial_value='position',
                                         hint="the controller's `mode` parameter")
            self.mode.on_update(_from_page(lambda: self._act(lambda a: a.set_mode(str(self.mode.value)))))
            self.setpoint_mm: Any = gui.add_vector3('setpoint [mm]', (0.0, 0.0, 0.0), step=0.1,
                                               hint='tip_setpoint in flop_base (or drag the handle in the scene)')
            self.setpoint_mm.on_update(_from_page(self._on_setpoint_fields))
        with gui.add_folder('Pressures [kPa]'):
            self.pressure_sliders: list[Any] = [gui.add_slider(f'm{k} p{i + 1}', 0.0, self.pressure_max / 1e3, 1.0, 0.0,
                                                    hint='pressure_command; controller mode off first')
                                     for k in range(self.n_modules) for i in range(3)]
            for slider in self.pressure_sliders:
                slider.on_update(_from_page(self._send_pressures))
            gui.add_button('zero pressures').on_click(lambda _: self._zero(self.pressure_sliders, self._send_pressures))
        with gui.add_folder('Tip load [N]'):
            self.load_sliders: list[Any] = [gui.add_slider(f'F{axis}', -self.force_max, self.force_max, 0.05, 0.0,
                                                hint='external_wrench in flop_base') for axis in 'xyz']
            for slider in self.load_sliders:
                slider.on_update(_from_page(self._send_load))
            gui.add_button('clear load').on_click(lambda _: self._zero(self.load_sliders, self._send_load))
        with gui.add_folder('Driver'):
            gui.add_button('reset').on_click(lambda _: self._act(lambda a: a.reset()))
            self.paused: Any = gui.add_checkbox('paused', False)
            self.paused.on_update(_from_page(lambda: self._act(lambda a: a.pause(bool(self.paused.value)))))

    # --- controls -----------------------------------------------------------------------------------

    def _act(self, action: Callable[[Actions], str | None]) -> None:
        assert self.actions is not None
        reason = action(self.actions)
        self.show_status('' if reason is None else f'refused: {reason}')

    def _send_pressures(self) -> None:
        values = np.array([float(s.value) for s in self.pressure_sliders]) * 1e3
        self._act(lambda a: a.send_pressures(values))

    def _send_load(self) -> None:
        force = np.array([float(s.value) for s in self.load_sliders])
        self._act(lambda a: a.send_wrench(force))

    def _zero(self, sliders: list[Any], send: Callable[[], None]) -> None:
        with self.server.atomic():
            for slider in sliders:
                slider.value = 0.0
        send()

    def _on_drag(self, _: Any) -> None:
        self._last_drag = time.monotonic()
        position = np.asarray(self._setpoint.position, dtype=np.float64)
        self._act(lambda a: a.set_setpoint(position))

    def _on_setpoint_fields(self) -> None:
        self._last_drag = time.monotonic()
        position = np.asarray(self.setpoint_mm.value, dtype=np.float64) / 1e3
        self._act(lambda a: a.set_setpoint(position))

    def show_status(self, text: str) -> None:
        """A line under the title (a refusal, a service's answer); '' clears it."""
        self._status_text = text

    def set_pressure_max(self, bound: float) -> None:
        """A new upper pressure bound [Pa] (the driver's): slider ranges, colours and the plot's bound line."""
        self.pressure_max = bound
        if self.actions is not None:
            for slider in self.pressure_sliders:
                slider.max = bound / 1e3
                slider.value = min(float(slider.value), bound / 1e3)

    def set_mode_shown(self, mode: str) -> None:
        """Show the controller's mode as read from it (no parameter is set)."""
        if self.actions is not None and mode in MODES and self.mode.value != mode:
            self.mode.value = mode

    # --- rendering ----------------------------------------------------------------------------------

    def render(self, header: str = '', plots: bool = True) -> bool:
        """Push the telemetry's current state to every client; False (and nothing sent) when nothing changed."""
        with self._lock:
            version = self.telemetry.version
            text = f'{header}\n\n{self._status_text}' if self._status_text else header
            if version == self._rendered_version and text == self.status.content:
                return False
            self._rendered_version = version
            snap = self.telemetry.snapshot()
            with self.server.atomic():
                if text != self.status.content:
                    self.status.content = text
                if math.isfinite(snap.t):
                    self.stamp.value = f'{snap.t:.3f}'
                self._render_arm(snap)
                self._render_markers(snap, trail=plots)
                self._render_plane(snap)
                if self._changed('diagnostics', snap.diagnostics):
                    self.diagnostics.content = diagnostics_markdown(snap.diagnostics)
                if plots:
                    self._render_plots(snap)
            self.frames += 1
            return True

    def _changed(self, part: str, *values: object) -> bool:
        """Whether the values of a part are other objects than when it was last drawn (and remember them)."""
        last = self._drawn.get(part)
        if last is not None and len(last) == len(values) and all(a is b for a, b in zip(last, values, strict=True)):
            return False
        self._drawn[part] = values
        return True

    def _render_arm(self, snap: Snapshot) -> None:
        points = snap.backbone
        if points is None or len(points) < 2 or not self._changed('arm', points, snap.pressures):
            return
        n_modules = self._modules_of(snap)
        where = geometry.module_boundaries(len(points), n_modules)
        colours = geometry.module_colors(snap.pressures if snap.pressures is not None else np.zeros(0), n_modules,
                                         self.pressure_max)
        if len(self._tube_handles) != n_modules:
            for handle in self._tube_handles:
                handle.remove()
            self._tube_handles = []
        frames = geometry.section_frames(points)
        for k in range(n_modules):
            lo, hi = int(np.floor(where[k])), int(np.ceil(where[k + 1]))
            vertices, faces = geometry.tube_mesh(points[lo:hi + 1], self.radius, TUBE_SIDES, frames[lo:hi + 1])
            r, g, b = (int(c) for c in np.rint(255 * colours[k]))
            colour = (r, g, b)
            if k < len(self._tube_handles) and self._tube_handles[k].vertices.shape == vertices.shape:
                self._tube_handles[k].vertices = vertices.astype(np.float32)
                self._tube_handles[k].color = colour
            else:
                handle = self.server.scene.add_mesh_simple(f'/arm/tube/m{k}', vertices, faces, color=colour,
                                                           opacity=0.8, side='double')
                if k < len(self._tube_handles):
                    self._tube_handles[k] = handle
                else:
                    self._tube_handles.append(handle)
        segments, inputs = geometry.chamber_lines(points, n_modules, self.chamber_offset, frames)
        pressures = snap.pressures if snap.pressures is not None and snap.pressures.size == 3 * n_modules \
            else np.zeros(3 * n_modules)
        chamber_rgb = geometry.pressure_colors(pressures[inputs], self.pressure_max)
        self._chambers.points = segments.astype(np.float32)
        self._chambers.colors = np.repeat(np.rint(255 * chamber_rgb).astype(np.uint8)[:, None, :], 2, axis=1)
        self._chambers.visible = True
        self._rings.points = geometry.rings(points, n_modules, self.radius * 1.02, frames=frames).astype(np.float32)
        self._rings.visible = True

    def _modules_of(self, snap: Snapshot) -> int:
        if snap.pressures is not None and snap.pressures.size % 3 == 0 and snap.pressures.size:
            return int(snap.pressures.size // 3)
        return self.n_modules

    def _render_markers(self, snap: Snapshot, trail: bool) -> None:
        tip = snap.tip if snap.tip is not None else (snap.backbone[-1] if snap.backbone is not None else None)
        if tip is not None:
            self._tip.position = tuple(tip)
            self._tip.visible = True
            self._render_arrows(tip, snap)
            if trail:
                self._render_trail()

        if snap.setpoint is not None:
            self._setpoint_dot.position = tuple(snap.setpoint)
            self._setpoint_dot.visible = True
            if time.monotonic() - self._last_drag > DRAG_HOLD:
                self._setpoint.position = tuple(snap.setpoint)
                if self.actions is not None:
                    self.setpoint_mm.value = tuple(float(v) for v in np.round(1e3 * snap.setpoint, 2))
            self._setpoint.visible = True
        elif self.actions is not None and not self._setpoint.visible and tip is not None:
            self._setpoint.position = tuple(tip)  # a handle (and fields) to move from where the tip is
            self._setpoint.visible = True
            self.setpoint_mm.value = tuple(float(v) for v in np.round(1e3 * tip, 2))
        if snap.equilibrium is not None and len(snap.equilibrium) >= 2 and self._changed('ghost', snap.equilibrium):
            vertices, faces = geometry.tube_mesh(snap.equilibrium, self.radius * 0.9, TUBE_SIDES)
            if self._ghost_handle is None or self._ghost_shape != vertices.shape:
                if self._ghost_handle is not None:
                    self._ghost_handle.remove()
                self._ghost_handle = self.server.scene.add_mesh_simple('/equilibrium', vertices, faces,
                                                                       color=GHOST_COLOR, opacity=0.25,
                                                                       wireframe=True)
                self._ghost_shape = vertices.shape
            else:
                self._ghost_handle.vertices = vertices.astype(np.float32)

    def _render_plane(self, snap: Snapshot) -> None:
        """The driver's contact plane as a thin slab whose face lies on it (hidden while there is none)."""
        plane = snap.contact_plane
        if not self._changed('plane', plane):
            return
        if plane is None:
            self._plane.visible = False
            return
        point, normal = plane[:3], plane[3:] / np.linalg.norm(plane[3:])
        w = 1.0 + normal[2]  # the shortest arc e_z -> normal as (w, x, y, z); -z turns about x
        wxyz = np.array([0.0, 1.0, 0.0, 0.0]) if w < 1e-9 else np.array([w, -normal[1], normal[0], 0.0])
        self._plane.wxyz = tuple(wxyz / np.linalg.norm(wxyz))
        self._plane.position = tuple(point - normal * PLANE_THICKNESS / 2)
        self._plane.visible = True

    def _render_arrows(self, tip: Array, snap: Snapshot) -> None:
        for handle, force in ((self._applied, snap.applied_force), (self._estimated, snap.estimated_force)):
            if force is not None:
                handle.points = geometry.arrow(tip, force, FORCE_SCALE).astype(np.float32)
                handle.visible = True

    def _render_trail(self) -> None:
        times, trail = self.telemetry.plot_arrays('tip', 3)
        recent = trail[times >= times[-1] - TRAIL_SECONDS] if len(times) else trail
        if len(recent) >= 2:
            self._trail.points = np.stack([recent[:-1], recent[1:]], axis=1).astype(np.float32)
            self._trail.colors = np.rint(255 * geometry.trail_colors(len(recent), TRAIL_COLOR)).astype(np.uint8)
            self._trail.visible = True

    def _render_plots(self, snap: Snapshot) -> None:
        now = snap.t
        if not math.isfinite(now):
            return
        t_tip, tip = self.telemetry.plot_arrays('tip', 3)
        if len(t_tip) >= 2:
            t_set, setpoint = self.telemetry.plot_arrays('setpoint', 3)
            self.plot_tip.data = (t_tip - now, *(1e3 * tip.T), *(1e3 * _resampled(t_set, setpoint, t_tip).T))
        width = 3 * self._modules_of(snap)
        t_p, pressures = self.telemetry.plot_arrays('pressure', width)
        if len(t_p) >= 2 and len(self.plot_pressure.data) == width + 2:
            self.plot_pressure.data = (t_p - now, *(pressures.T / 1e3), np.full(len(t_p), self.pressure_max / 1e3))
        t_f, applied = self.telemetry.plot_arrays('applied_force', 3)
        if len(t_f) >= 2:
            t_e, estimated = self.telemetry.plot_arrays('estimated_force', 3)
            self.plot_force.data = (t_f - now, *applied.T, *_resampled(t_e, estimated, t_f).T)


def _from_page(action: Callable[[], None]) -> Callable[[Any], None]:
    """An on_update callback that runs `action` for a change made in a page, not for the server's own updates."""
    def callback(event: Any) -> None:
        if event.client is not None:
            action()
    return callback


def _resampled(times: Array, values: Array, at: Array) -> Array:
    """Values (k, w) sampled at times, linearly interpolated onto `at`; NaN where there is nothing (no samples)."""
    if len(times) == 0:
        return np.full((len(at), values.shape[1]), np.nan)
    return np.stack([np.interp(at, times, values[:, j]) for j in range(values.shape[1])], axis=1)


def diagnostics_markdown(statuses: dict[str, tuple[int, str, dict[str, str]]]) -> str:
    """The latest status of every node as markdown: level, name, message, then the key values first."""
    if not statuses:
        return '*no diagnostics yet*'
    levels = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    lines = []
    for name in sorted(statuses):
        level, message, values = statuses[name]
        keyed = [k for k in KEY_VALUES if k in values] + [k for k in values if k not in KEY_VALUES]
        shown = ', '.join(f'{k}={values[k]}' for k in keyed[:8])
        lines.append(f'- **{levels.get(level, level)}** `{name}`: {message}  \n  {shown}')
    return '\n'.join(lines)
