"""`flop_controller`: Eq. 23 tip / configuration / tip-force control of the simulated arm.

Subscribes `state` (sensor_msgs/JointState, entries picked by name), `tip_setpoint`
(geometry_msgs/PointStamped, base frame), `wrench_setpoint` (WrenchStamped: the tip force of force
mode) and `estimated_wrench` (the observer's tip force, force mode's feedback); publishes
`pressure_command` (Float64MultiArray [Pa]) and `diagnostics`. With `tip_source: tip_pose` it also
subscribes `tip_pose` (the measured tip, the driver's `noise_std` included, as a tip tracker gives it):
the tip entries of each state are replaced by the tip_pose of the same stamp before the law acts, and a
state is answered once both have arrived (in either order). In lockstep force mode a state is answered
once the observer's `estimated_wrench` of the same stamp has arrived too (the feedback of that period,
so runs are deterministic; with no observer the driver's lockstep timeout advances and counts missed
periods).

A state that is rejected (wrong names, NaN) is not answered: in lockstep the driver's lockstep_timeout
then advances the period on the last command and counts it missed. In mode 'off' nothing is answered.

Setpoints apply from their header stamp on (stamp 0: at once), so a trajectory can be sent ahead and a
lockstep run stays deterministic; one stamped more than `setpoint_horizon` ahead is rejected.

Timing: with `lockstep: true` every `state` is answered at once by exactly one command tagged with
that state's stamp (msg_bridges.pressure, README 'Time'), so the driver advances a period per answer and a closed loop
is deterministic. In real time the controller runs at `rate_hz` on the latest state, phase-locked to
the state stream: periods are due on a grid of 1/rate_hz stamps, the first state within half a period
of a due stamp is answered at once (untagged) and the others of that period are skipped, a due stamp
passed without a state counts in `missed_periods`, and a state older than `state_timeout` (ROS time; a
backlog) is not acted on. A free-running timer would add up to a period of delay between the state
and the driver's next step; answering the state keeps it at about a period at most, which the law
bridges by prediction (`command_delay`, automatically one period outside lockstep; docs/control.md).

The law, the modes and what happens to a setpoint's z: `flop_ros.nodes.control_loop`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model import ConfigError
from flop_ros.model.dynamics import DynamicsError
from flop_ros.nodes.common import (
    BASE_FRAME,
    Health,
    Param,
    ParameterGuard,
    RollingStats,
    declare_model_parameters,
    declare_parameters,
    run_node,
)
from flop_ros.nodes.control_loop import (
    MODES,
    ControlLoop,
    ControlSettings,
    Law,
    SetpointSchedule,
    Tick,
)
from msg_bridges import (
    BridgeError,
    StateReader,
    diagnostic_array,
    diagnostic_status,
    fill_pressure_msg,
    point_from_msg,
    set_lockstep_tag,
    stamp_ns,
    tip_from_pose,
    wrench_from_msg,
)
from msg_bridges.diagnostics import ERROR, OK, WARN

NAME = 'flop_controller'
_D = ControlSettings()

#: the parameters of the law (run-time: a change rebuilds the law, a refused one names the reason)
LAW_PARAMS = [
    Param('mode', _D.mode, 'control mode: off (no command), position (tip), configuration '
          '(configuration_node), force (tip force along force_axes)', choices=MODES),
    Param('axes', _D.axes, "commanded components: 'xy' with the common-mode row holding the height (a setpoint's "
          "z is not commanded), or 'xyz' without it", choices=('xy', 'xyz')),
    Param('kp', _D.kp, 'proportional gain on the point error', '1/s^2', 0.0, 1e6),
    Param('kd', _D.kd, 'derivative gain', '1/s', 0.0, 1e4),
    Param('ki', _D.ki, 'integral gain (frozen while the setpoint is unreachable)', '1/s^3', 0.0, 1e8),
    Param('pressure_min', _D.pressure_min, 'lowest commanded pressure', 'Pa', 0.0, 1e6),
    Param('pressure_max', _D.pressure_max, 'highest commanded pressure (keep <= the driver\'s pressure_max)',
          'Pa', 0.0, 1e6, positive=True),
    Param('common_mode', _D.common_mode, "mean chamber pressure per module held with axes 'xy'", 'Pa', 0.0, 1e6),
    Param('reference_filter', _D.reference_filter, 'time constant of the setpoint prefilter (0: setpoints pass '
          'as given, best for streamed trajectories; ~0.05 smooths steps)', 's', 0.0, 10.0),
    Param('axial_damping', _D.axial_damping, "with axes 'xy': the common-mode target is lowered by this times the "
          "tip's axial velocity (extra damping of the axial mode; 0 by default: the arm's material damping and "
          'the lag-aware law hold it)', 'Pa s/m', 0.0, 1e6),
    Param('actuator_time_constant', _D.actuator_time_constant, "the actuator's first-order pressure lag the law "
          "inverts (keep = the driver's actuator_time_constant; 0: none)", 's', 0.0, 10.0),
    Param('command_delay', -1.0, 'time from a state to its command taking effect, bridged by predicting the state '
          'with the model (negative: automatic, 0 in lockstep and one period otherwise)', 's', -1.0, 1.0),
    Param('lag_compensation', _D.lag_compensation, 'fraction of the way to the pressures Eq. 23 asks for that the '
          'lagged pressure is driven within one period (1: deadbeat, 0: no lag inversion)', '', 0.0, 1.0),
    Param('disturbance_gain', _D.disturbance_gain, "gain per period of the law's tip-force disturbance estimate, "
          'fed forward to Eq. 23 (0: off, 1: deadbeat)', '', 0.0, 1.0),
    Param('error_limit', _D.error_limit, 'the position error the law acts on is clipped to this per axis, so an '
          'unreachable setpoint is held at the edge steadily (0: off)', 'm', 0.0, 1.0),
    Param('model_youngs_scale', _D.model_youngs_scale, "the controller model's E over the arm's (below 1 keeps a "
          'stiffness error on the safe side)', '', 0.1, 10.0, positive=True),
    Param('configuration_node', _D.configuration_node, "the point of configuration mode, a node of the state "
          "('m0_mid', 'm0_tip', 'm1_mid', ...)"),
    Param('outer_gain', _D.outer_gain, 'configuration mode: integral gain on the node error (0: automatic, '
          'a fifteenth of its slowest right-half-plane zero, at most 10)', '1/s', 0.0, 100.0),
    Param('force_axes', _D.force_axes, 'force mode: force-controlled tip components (a subset of axes)',
          choices=('x', 'y', 'xy')),
    Param('force_ki', _D.force_ki, 'force mode: integral gain on the force error', '1/s', 0.0, 1e4),
    Param('contact_kd', _D.contact_kd, 'force mode: damping injected on the force axes', '1/s', 0.0, 1e5),
]
NODE_PARAMS = [
    BASE_FRAME,
    Param('tip_source', 'state', "the measured tip the law acts on: 'state' (the state's tip entries) or "
          "'tip_pose' (the tip_pose of the state's stamp, its noise included, as a tip tracker gives it)",
          read_only=True, choices=('state', 'tip_pose')),
    Param('lockstep', False, 'answer every state at once with one command tagged with its stamp (the driver\'s '
          'lockstep); false: tick at rate_hz on the latest state', read_only=True),
    Param('rate_hz', 250.0, 'control rate without lockstep, phase-locked to the state stream (one state per '
          'period is answered)', 'Hz', 1.0, 2000.0, read_only=True),
    Param('state_timeout', 0.1, 'without lockstep: a state older than this (ROS time) is not acted on', 's', 0.0,
          10.0, positive=True),
    Param('setpoint_horizon', 600.0, 'a setpoint stamped further ahead of the node\'s time is rejected (another '
          'clock\'s stamp)', 's', 0.0, 1e6, positive=True),
    Param('diagnostics_period', 1.0, 'period of the diagnostics (wall clock)', 's', 0.01, 60.0, read_only=True),
]
#: queue depth of tip_setpoint: a trajectory can be sent ahead in one burst (4 s at 250 Hz)
SETPOINT_DEPTH = 1000
#: setpoints that may wait for their stamps (10 min of a 250 Hz trajectory); more are rejected and counted
SCHEDULE_LIMIT = 150_000
#: queue depth of state in real time (states, i.e. control periods, that may wait while one is answered)
REALTIME_STATE_DEPTH = 4
REJECT_COUNTERS = ('rejected_states', 'rejected_setpoints', 'rejected_wrench_setpoints', 'rejected_estimates',
                   'rejected_tips')
#: tip poses and estimates kept for pairing with their states (the oldest go first); their queue depths
PAIRING = 100


def _keep(pending: dict[int, np.ndarray], t_ns: int, value: np.ndarray) -> None:
    """Keep value for the state stamped t_ns; at most PAIRING values wait (the oldest is dropped)."""
    pending[t_ns] = value
    while len(pending) > PAIRING:
        del pending[min(pending)]


def settings_from(values: dict[str, Any]) -> ControlSettings:
    """ControlSettings from parameter values by name (a negative `command_delay` resolved for the timing mode)."""
    law = {p.name: values[p.name] for p in LAW_PARAMS}
    if law['command_delay'] < 0.0:
        law['command_delay'] = 0.0 if values['lockstep'] else 1.0 / values['rate_hz']
    return ControlSettings(**law)


class ControllerNode(Node):
    """The controller (see the module docstring). kwargs go to rclpy's Node (context, parameter_overrides ...).

    Raises:
        ConfigError: a bad parameter at start (named).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        # `-p mode:=off` and `mode: off` in a params file are YAML's false: read them as the mode 'off'
        # (at run time, quote it: ros2 param set /flop_controller mode "'off'")
        override = self._parameter_overrides.get('mode')
        if override is not None and override.value is False:
            self._parameter_overrides['mode'] = Parameter('mode', value='off')
        self.model = declare_model_parameters(self)
        values = declare_parameters(self, LAW_PARAMS + NODE_PARAMS)
        self.base_frame: str = values['base_frame']
        self.lockstep: bool = values['lockstep']
        self._tip_source: str = values['tip_source']
        self.period = 1.0 / values['rate_hz']
        self.state_timeout: float = values['state_timeout']
        self.setpoint_horizon: float = values['setpoint_horizon']
        self.schedule = SetpointSchedule()
        self.loop = ControlLoop(settings_from(values), self.model.system())
        self._pending: tuple[ControlSettings, Law | None] | None = None
        ParameterGuard(self, LAW_PARAMS + NODE_PARAMS, check=self._check_parameters, apply=self._apply_parameters)

        self.health = Health(self)
        self.reader = StateReader(self.model.state_names())
        self.update_us = RollingStats(1000)
        self.stats = {'ticks': 0, 'commands': 0, 'saturated_ticks': 0, 'infeasible_ticks': 0, 'missed_periods': 0,
                      'stale_states': 0, 'held_ticks': 0, 'law_failures': 0, 'resets': 0}
        self.last_tick: Tick | None = None
        self._due_ns: int | None = None  # real time: the stamp the next control period is due at
        self._last_t_ns: int | None = None
        self._origin_ns: int | None = None  # the law's time 0 (epoch seconds in a float would lose precision)
        self._command = Float64MultiArray()

        self.pub = self.create_publisher(Float64MultiArray, 'pressure_command', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        # lockstep has one state in flight; real time keeps REALTIME_STATE_DEPTH, so the two states a late driver
        # tick and its catch-up publish back to back are both answered (each is a period), and a longer backlog
        # is dropped rather than acted on late
        self.create_subscription(JointState, 'state', self._on_state, 10 if self.lockstep else REALTIME_STATE_DEPTH)
        self.create_subscription(PointStamped, 'tip_setpoint', self._on_setpoint, SETPOINT_DEPTH)
        self.create_subscription(WrenchStamped, 'wrench_setpoint', self._on_wrench_setpoint, 10)
        self.create_subscription(WrenchStamped, 'estimated_wrench', self._on_estimate, PAIRING)
        self._tips: dict[int, np.ndarray] = {}  # tip_source 'tip_pose': measured tip by stamp
        self._estimates: dict[int, np.ndarray] = {}  # lockstep: the observer's tip force by stamp
        self._waiting: tuple[int, np.ndarray, np.ndarray] | None = None  # a state waiting for its tip or estimate
        names = self.model.state_names()
        self._tip_index = np.array([names.index(f'm{self.model.n_modules - 1}_tip_{c}') for c in 'xyz'])
        if values['tip_source'] == 'tip_pose':
            self.create_subscription(PoseStamped, 'tip_pose', self._on_tip_pose, PAIRING)
        self.create_timer(values['diagnostics_period'], self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'mode {self.loop.settings.mode}, {"lockstep" if self.lockstep else "real time at "}'
                               f'{"" if self.lockstep else f"{1.0 / self.period:g} Hz"}, model '
                               f'{"sheared" if self.model.shear else "positions-only"}, '
                               f'{self.model.points_per_module} points per module')

    # --- parameters ---------------------------------------------------------------------------------

    def _check_parameters(self, proposed: dict[str, Any]) -> str | None:
        settings = settings_from(proposed)
        self._pending = None
        if settings == self.loop.settings:
            return None
        try:
            self._pending = (settings, self.loop.check(settings))
        except ConfigError as err:
            return str(err)
        return None

    def _apply_parameters(self, changed: dict[str, Any]) -> None:
        if 'state_timeout' in changed:
            self.state_timeout = float(changed['state_timeout'])
        if 'setpoint_horizon' in changed:
            self.setpoint_horizon = float(changed['setpoint_horizon'])
        if self._pending is not None:
            old = self.loop.settings.mode
            self.loop.use(*self._pending)
            self._pending = None
            if self.loop.settings.mode != old:
                self.get_logger().info(f'mode {old} -> {self.loop.settings.mode}')

    # --- inputs -------------------------------------------------------------------------------------

    def _on_state(self, msg: JointState) -> None:
        try:
            q, v = self.reader.read(msg)
        except BridgeError as err:
            self.health.reject('rejected_states', str(err))
            return
        t_ns = stamp_ns(msg.header.stamp)
        if self._last_t_ns is not None and t_ns < self._last_t_ns:  # the driver was reset: start the law afresh
            self.stats['resets'] += 1
            self._origin_ns = self._due_ns = None
            self._tips = {stamp: tip for stamp, tip in self._tips.items() if stamp <= t_ns}
            self._estimates = {stamp: f for stamp, f in self._estimates.items() if stamp <= t_ns}
            if self.loop.law is not None:
                self.loop.law.reset(self.loop.last_pressures)
        self._last_t_ns = t_ns
        self._waiting = (t_ns, q, v)
        self._pair()

    def _act(self, t_ns: int, q: np.ndarray, v: np.ndarray) -> None:
        if self.lockstep:
            self._tick(t_ns, q, v)
        else:
            self._real_time_period(t_ns, q, v)

    def _on_tip_pose(self, msg: PoseStamped) -> None:
        """tip_source 'tip_pose': keep the measured tip by stamp; answer the state that waits for it."""
        try:
            position, _ = tip_from_pose(msg, self.base_frame)
        except BridgeError as err:
            self.health.reject('rejected_tips', str(err))
            return
        _keep(self._tips, stamp_ns(msg.header.stamp), position)
        self._pair()

    def _pair(self) -> None:
        """Act on the waiting state once what it waits for has arrived with its stamp.

        That is the tip with tip_source 'tip_pose' (the state's tip entries are replaced by it) and, in
        lockstep force mode, the observer's estimate (the feedback), so a force-mode run is deterministic.
        """
        if self._waiting is None:
            return
        t_ns, q, v = self._waiting
        wants_tip = self._tip_source == 'tip_pose'
        wants_estimate = self.lockstep and self.loop.settings.mode == 'force'
        if (wants_tip and t_ns not in self._tips) or (wants_estimate and t_ns not in self._estimates):
            return
        self._waiting = None
        if wants_tip:
            q = q.copy()
            q[self._tip_index] = self._tips[t_ns]
        if wants_estimate:
            self.loop.measured_force = self._estimates[t_ns]
        for pending in (self._tips, self._estimates):
            for stamp in [s for s in pending if s <= t_ns]:
                del pending[stamp]
        self._act(t_ns, q, v)

    def _on_setpoint(self, msg: PointStamped) -> None:
        """A setpoint stamped 0 applies at once (and drops queued ones); otherwise it applies from its stamp on."""
        try:
            point = point_from_msg(msg, self.base_frame)
        except BridgeError as err:
            self.health.reject('rejected_setpoints', str(err))
            return
        t_ns = stamp_ns(msg.header.stamp)
        if t_ns == 0:
            self.schedule.clear()
            self.loop.setpoint = point
            return
        now_ns = max(self.get_clock().now().nanoseconds, self._last_t_ns or 0)
        if (t_ns - now_ns) * 1e-9 > self.setpoint_horizon:
            self.health.reject('rejected_setpoints', f'setpoint stamped {(t_ns - now_ns) * 1e-9:.3g} s ahead of the '
                               f'node\'s time (setpoint_horizon {self.setpoint_horizon:g} s): another clock?')
            return
        if len(self.schedule) >= SCHEDULE_LIMIT:
            self.health.reject('rejected_setpoints', f'{SCHEDULE_LIMIT} setpoints already wait for their stamps; '
                               f'setpoint stamped t = {t_ns * 1e-9:.6f} s dropped')
            return
        self.schedule.add(t_ns, point)

    def _on_wrench_setpoint(self, msg: WrenchStamped) -> None:
        try:
            self.loop.force_setpoint = wrench_from_msg(msg, self.base_frame)[0]
        except BridgeError as err:
            self.health.reject('rejected_wrench_setpoints', str(err))

    def _on_estimate(self, msg: WrenchStamped) -> None:
        """The observer's tip force: force mode's feedback (in lockstep kept by stamp for its state)."""
        if not self.lockstep and self.loop.settings.mode != 'force':
            return
        try:
            force = wrench_from_msg(msg, self.base_frame)[0]
        except BridgeError as err:
            self.health.reject('rejected_estimates', str(err))
            return
        if self.lockstep:
            _keep(self._estimates, stamp_ns(msg.header.stamp), force)
            self._pair()
        else:
            self.loop.measured_force = force

    # --- control ------------------------------------------------------------------------------------

    def _real_time_period(self, t_ns: int, q: np.ndarray, v: np.ndarray) -> None:
        """Real time: start a control period on this state if one is due (see the module docstring)."""
        period_ns, due = round(self.period * 1e9), self._due_ns
        if due is not None and t_ns < due - period_ns // 2:
            return  # the period this state belongs to has been acted on
        if (self.get_clock().now().nanoseconds - t_ns) * 1e-9 > self.state_timeout:
            self.stats['stale_states'] += 1
            return
        if due is None:
            due = t_ns
        missed = max(0, (t_ns - due + period_ns // 2) // period_ns)  # whole periods passed without a state
        self.stats['missed_periods'] += missed
        self._due_ns = due + (missed + 1) * period_ns
        self._tick(t_ns, q, v, tag=False)

    def _tick(self, t_ns: int, q: np.ndarray, v: np.ndarray, tag: bool = True) -> None:
        """One control period at t_ns; publishes the command (tagged with t_ns in lockstep)."""
        if self.loop.law is None:
            return
        due = self.schedule.due(t_ns)
        if due is not None:
            self.loop.setpoint = due
        if self._origin_ns is None:
            self._origin_ns = t_ns
        start = time.perf_counter()
        try:
            tick = self.loop.tick((t_ns - self._origin_ns) * 1e-9, q, v)
        except (DynamicsError, ConfigError) as err:
            self.stats['law_failures'] += 1
            self.health.warn('law_failures', f'control law failed, holding the last command: {err}')
            tick = None
        self.update_us.add((time.perf_counter() - start) * 1e6)
        pressures = tick.pressures if tick is not None else self.loop.last_pressures
        if pressures is None:
            return
        self.stats['ticks'] += 1
        if tick is not None:
            self.last_tick = tick
            if tick.output.held:  # the model could not compute this tick: the previous pressures again
                self.stats['held_ticks'] += 1
                self.health.warn('held_ticks', f'control tick held: {tick.output.message}')
            self.stats['saturated_ticks'] += tick.output.saturated
            self.stats['infeasible_ticks'] += not tick.output.feasible
        fill_pressure_msg(self._command, pressures)
        if tag and self.lockstep:
            set_lockstep_tag(self._command, t_ns)
        self.pub.publish(self._command)
        self.stats['commands'] += 1

    # --- diagnostics --------------------------------------------------------------------------------

    def diagnostics_values(self) -> dict[str, object]:
        """The KeyValues of the diagnostics status (also read by tests)."""
        tick = self.last_tick
        values: dict[str, object] = {'mode': self.loop.settings.mode, 'lockstep': self.lockstep, **self.stats,
                                     'queued_setpoints': len(self.schedule),
                                     **self.health.values(*REJECT_COUNTERS),
                                     'update_time_us_p50': self.update_us.percentile(50),
                                     'update_time_us_p99': self.update_us.percentile(99)}
        if tick is not None:
            out = tick.output
            values.update({'saturated': out.saturated, 'feasible': out.feasible, 'task_residual': out.residual,
                           'tracking_error_mm': tick.error_norm * 1e3,
                           'setpoint_z_offset_mm': tick.z_offset * 1e3,
                           'z_commanded': self.loop.settings.axes == 'xyz',
                           'pressures_kpa': ' '.join(f'{p * 1e-3:.2f}' for p in tick.pressures),
                           'disturbance_n': ' '.join(f'{f:.4f}' for f in out.disturbance),
                           'command_delay_ms': self.loop.settings.command_delay * 1e3})
        return values

    def _publish_diagnostics(self) -> None:
        values = self.diagnostics_values()
        tick = self.last_tick
        if self.stats['law_failures'] and tick is None:
            level, text = ERROR, 'control law failing'
        elif tick is not None and not tick.output.feasible:
            level, text = WARN, 'setpoint unreachable: pressures saturated within bounds'
        else:
            level, text = OK, f'mode {self.loop.settings.mode}'
        header = Header(stamp=self.get_clock().now().to_msg())
        status = diagnostic_status(f'{self.get_fully_qualified_name().lstrip("/")}: control', level, text, values)
        self.diag_pub.publish(diagnostic_array(header, [status]))


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_controller`."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
