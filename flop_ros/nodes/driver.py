"""`stiff_flop_driver`: the simulated STIFF-FLOP arm as a managed (lifecycle) node.

It integrates the suite's model (`ModelConfig.dynamics()`) at `dt` behind a first-order pressure lag
and publishes what a real arm's drivers would: `tip_pose`, `state`, `applied_pressure`,
`applied_wrench` every control period (1/`rate_hz`; applied_pressure is tagged with its period's
stamp, read by msg_bridges.applied_pressure_stamp), `backbone` and `markers` at `visual_rate_hz`,
`diagnostics` at 1 Hz (wall clock), and `/clock` when it owns time. Outputs other than applied_pressure
are kept serialized and refilled in place (common.SerializedMessage: the bytes rclpy would send, without its per-field
conversion); tip_pose and the visuals are computed only while someone subscribes to them.

Time (one integer step counter k, sim time k dt; stamps are exact nanoseconds):
- real time (default): a thread of its own ticks at rate_hz on a steady-clock grid (common.RealTimeLoop,
  absolute deadlines, as ros2_control's update loop), independent of the executor, whose callbacks
  (commands, wrenches, services, parameters) take the same lock as a tick. The period due at steady
  time T is stepped to k = k_anchor + floor((T - anchor) / dt) in whole steps at T - lead (lead =
  REALTIME_LEAD_NS, at most a quarter period; the commands in force then apply) and published at T, so
  the outputs leave on their deadlines whatever the steps cost; a period that ran late is followed at
  once by the next due one, so every period is published and jitter never accumulates (the targets come
  from the clock grid, not from counting ticks); a backlog above MAX_CATCH_UP [s] is dropped (counted as
  `dropped_steps`, a gap in the stamps). Stamps follow the system clock.
- sim time (`publish_clock`): sim time starts at 0 and is published on /clock once per control period,
  before that period's outputs (in lockstep just after its state); `realtime_factor` r > 0 paces it at
  r x wall clock, r = 0 runs as fast as it computes (one control period per executor turn). Consumers'
  sim-time timers should not be faster than rate_hz (timers skip missed periods).
- lockstep (`lockstep`, with `publish_clock`): after publishing the outputs of period k (stamp t_k)
  the driver waits for the command of that period: a `pressure_command` tagged `lockstep:<t_k ns>`
  (msg_bridges.lockstep_label), or the next untagged command. That command is applied and the model
  advances one control period at once, inside the command's callback. Commands tagged with another
  stamp are stale: ignored and counted (`stale_commands`). With no command within `lockstep_timeout`
  [s, wall] the period advances on the last command and counts in `missed_periods`. Until the first
  command arrives the driver re-publishes period 0 every lockstep_timeout without advancing (so a
  controller that is still discovering the topics misses nothing and runs stay bit-identical).

Tip loads (`external_wrench`) apply by their header stamp, in the driver's time base (sim time with
publish_clock, the system clock in real time): a wrench stamped t takes effect from the first control
period that starts at or after t (a stamp already past applies from the next period), and stamp 0
means at once. Stamped wrenches wait in a queue of at most WRENCH_QUEUE entries, in stamp order; one
that does not fit, or is stamped more than WRENCH_HORIZON ahead of the driver's time, is rejected.
So a load step sent ahead of its time lands on the same period in every lockstep run; in lockstep a
wrench that arrives after its period started is counted in `late_wrenches` (it lands one period or
more later, depending on arrival order).

Inputs are validated at the edge (msg_bridges): a command with NaN/inf, the wrong length or a pressure
outside [0, pressure_max] is rejected, not clamped; a wrench with NaN/inf, in a frame other than
base_frame (an empty frame means base_frame) or above force_max/torque_max is rejected. Each is counted
(`rejected_commands`, `rejected_wrenches`), warned about (throttled) and leaves the node's state unchanged.
Contact (`contact_*` parameters, run time, off by default; flop_ros.model.contact): the tip presses
against a plane with normal stiffness, damping and stick-slip Coulomb friction. The plane's force is
computed from each step's starting state and held over the step; it is published on `contact_wrench`
while the contact is on, included in `applied_wrench` (the total tip load: external plus contact) and
drawn in `markers` (namespace `<arm>/contact`).

The model does not fail on inputs inside these bounds (the sleeve's stretch limit, material damping and a
stepper that retries a failed step smaller: docs/physical-arm.md). Should a step still fail, the driver
recovers by itself: the arm goes back to the state it had at the start of that control period, at rest
(to the rest state of the applied inputs if it fails again at once), the recovery is counted
(`model_recoveries`) and warned about, and publishing goes on: nothing non-finite is ever published.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from flop_ros.model import ConfigError, DynamicsError, RitzDynamics
from flop_ros.model.contact import TipContact
from flop_ros.nodes.common import (
    BASE_FRAME,
    CONTACT_PARAMS,
    Health,
    Param,
    ParameterGuard,
    RealTimeLoop,
    RollingStats,
    SerializedMessage,
    contact_plane,
    declare_model_parameters,
    declare_parameters,
    quiet_publisher_events,
    run_node,
)
from msg_bridges import (
    BridgeError,
    backbone_markers,
    contact_plane_marker,
    diagnostic_array,
    diagnostic_status,
    fill_backbone_markers,
    fill_joint_state,
    fill_path,
    fill_pose,
    fill_pressure_msg,
    fill_wrench,
    joint_state,
    lockstep_stamp,
    path_from_points,
    pose_from_tip,
    pressure_msg,
    pressures_from_msg,
    set_stamp,
    stamp_ns,
    wrench_from_msg,
    wrench_msg,
)
from msg_bridges.diagnostics import OK, WARN

NODE_NAME = 'stiff_flop_driver'
MAX_CATCH_UP = 0.1  # [s] of backlog a real-time tick still steps through; more is dropped (re-anchored)
DIAGNOSTICS_PERIOD_NS = 1_000_000_000  # diagnostics at 1 Hz of wall time
#: [ns] real time: a period is stepped this long before its deadline (at most a quarter period), published on it
REALTIME_LEAD_NS = 1_000_000
MAX_PERIODS_PER_TICK = 10  # sim time with realtime_factor > 0: periods one tick may catch up; more are dropped
DEPTH = 10  # subscriptions
PUBLISHER_DEPTH = 100  # history kept for reliable delivery through a stalled reader
WRENCH_QUEUE = 16  # stamped external wrenches waiting for their period
WRENCH_HORIZON = 600.0  # [s] a wrench stamped further ahead of the driver's time is rejected
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])  # quaternion (x, y, z, w)

PARAMS = [
    BASE_FRAME,
    Param('dt', 0.001, 'internal integration step of the dynamics', 's', 1e-5, 0.01, read_only=True),
    Param('rate_hz', 250.0, 'rate of tip_pose, state, applied_pressure, applied_wrench (and /clock); '
          '1/(rate_hz dt) must be a whole number', 'Hz', 1.0, 2000.0, read_only=True),
    Param('visual_rate_hz', 30.0, 'rate of backbone and markers (sim time); 0 = off', 'Hz', 0.0, 200.0,
          read_only=True),
    Param('backbone_points', 21, 'points of the published backbone', '', 2, 200, read_only=True),
    Param('realtime_priority', 50, 'real time: SCHED_FIFO priority of the thread that steps and publishes (as '
          "ros2_control's thread_priority; needs root or an rtprio limit, else it runs at normal priority and "
          'diagnostics say so); 0 = normal priority', '', 0, 99, read_only=True),
    Param('autostart', True, 'configure and activate at start (false: wait for lifecycle transitions)',
          read_only=True),
    Param('publish_clock', False, 'own time: publish /clock from sim time 0 (others use use_sim_time)',
          read_only=True),
    Param('realtime_factor', 1.0, 'sim time pace against the wall clock with publish_clock; 0 = as fast as it '
          'computes; ignored in lockstep (the loop sets the pace)', '', 0.0, 1000.0),
    Param('lockstep', False, 'advance one control period per command of that period (needs publish_clock)',
          read_only=True),
    Param('lockstep_timeout', 1.0, 'lockstep: wall time to wait for a period\'s command before advancing on the '
          'last one (counted in missed_periods)', 's', 0.001, 60.0),
    Param('actuator_time_constant', 0.01, 'first-order lag of every chamber pressure; 0 = none', 's', 0.0, 10.0),
    Param('initial_pressure', 0.0, 'every chamber\'s pressure at start and after ~/reset: the arm starts at rest '
          'under it (e.g. the controller\'s common_mode, so a closed loop starts without a step)', 'Pa', 0.0, 1e6,
          read_only=True),
    Param('pressure_max', 150000.0, 'upper pressure bound: commands above are rejected, applied ones clipped',
          'Pa', 1.0, 1e6),
    # the range the model holds (docs/physical-arm.md): the paper's largest test load, 1 N (a quarter of a module's
    # Euler buckling load); 0.02 N m alone bends a module by 17 degrees. A step of either swings it past 90 degrees.
    Param('force_max', 1.0, 'largest accepted external_wrench force', 'N', 0.0, 100.0),
    Param('torque_max', 0.02, 'largest accepted external_wrench torque', 'N m', 0.0, 10.0),
    Param('noise_std', 0.0, 'standard deviation of the Gaussian noise on each tip_pose position component '
          '(state is exact)',
          'm', 0.0, 0.01),
    Param('seed', 0, 'seed of the noise and message-drop random numbers', '', 0, 2**31 - 1, read_only=True),
    Param('fault_stuck_input', -1, 'fault: this input (index into the flattened pressures, 0 = m0_p1) holds '
          'the pressure it had when the fault was set; -1 = none', '', -1, 29),
    Param('fault_leak_input', -1, 'fault: this input leaks, reaching only (1 - fault_leak_fraction) of its '
          'command; -1 = none', '', -1, 29),
    Param('fault_leak_fraction', 0.5, 'fault: fraction of the command the leaking input loses at steady state',
          '', 0.0, 1.0),
    Param('fault_freeze_output', False, 'fault: tip_pose, state and backbone repeat the values they had when '
          'set (stamps go on)'),
    *CONTACT_PARAMS,
    Param('fault_drop_rate', 0.0, 'fault: probability that a control period\'s outputs are not published', '',
          0.0, 1.0),
]


class StiffFlopDriver(LifecycleNode):
    """The simulated arm (module docstring). kwargs go to rclpy's Node (context, namespace, overrides...)."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.model_config = declare_model_parameters(self)
        self.p = declare_parameters(self, PARAMS)
        reason = self._check_parameters(self.p)
        if reason is not None:
            raise ConfigError(reason)
        ParameterGuard(self, PARAMS, check=self._check_parameters, apply=self._apply_parameters)
        self.health = Health(self)
        self.dt_ns = round(self.p['dt'] * 1e9)
        self.steps_per_period = round(1.0 / (self.p['rate_hz'] * self.p['dt']))
        self.step_time = RollingStats(1000)  # one dt of the model [us]
        self.tick_time = RollingStats(1000)  # one control period's work: steps and publishing [us]
        self.dyn: RitzDynamics | None = None
        self._own_timers: list[Any] = []
        self._own_subscriptions: list[Any] = []
        self._own_services: list[Any] = []
        self._pump: Any = None  # the timer that drives time in sim time and lockstep
        self._lock = threading.Lock()  # the model and its inputs: the real-time thread against the executor
        period_ns = round(1e9 / self.p['rate_hz'])
        self._realtime = RealTimeLoop(f'{node_name} real time', period_ns, self.realtime_publish, self._lock,
                                      max_lag_ns=round(MAX_CATCH_UP * 1e9), priority=self.p['realtime_priority'],
                                      prepare=self.realtime_prepare, lead_ns=min(period_ns // 4, REALTIME_LEAD_NS))
        self.active = False
        if self.p['autostart']:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                msg = 'the driver could not configure its model (see the log)'
                raise ConfigError(msg)
            self.trigger_activate()

    # --- parameters ------------------------------------------------------------------------------
    def _check_parameters(self, v: dict[str, Any]) -> str | None:
        if v['initial_pressure'] > v['pressure_max']:
            return (f'`initial_pressure` ({v["initial_pressure"]:g} Pa) must not exceed `pressure_max` '
                    f'({v["pressure_max"]:g} Pa)')
        ratio = 1.0 / (v['rate_hz'] * v['dt'])
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            return (f'`rate_hz` ({v["rate_hz"]:g} Hz) must divide 1/dt ({1.0 / v["dt"]:g} Hz) into a whole number '
                    'of steps per control period')
        if abs(v['dt'] * 1e9 - round(v['dt'] * 1e9)) > 1e-6:
            return f'`dt` ({v["dt"]!r} s) must be a whole number of nanoseconds'
        if v['lockstep'] and not v['publish_clock']:
            return '`lockstep: true` needs `publish_clock: true` (the driver owns time in lockstep)'
        if v['realtime_factor'] != 1.0 and not v['publish_clock']:
            return '`realtime_factor` other than 1.0 needs `publish_clock: true` (in real time stamps follow the wall)'
        try:
            contact_plane(v)
        except ConfigError as err:
            return str(err)
        n_inputs = self.model_config.n_inputs
        for name in ('fault_stuck_input', 'fault_leak_input'):
            if v[name] >= n_inputs:
                return f'`{name}` must be -1 (none) or an input index in [0, {n_inputs - 1}], got {v[name]}'
        return None

    def _apply_parameters(self, changed: dict[str, Any]) -> None:
        with self._lock:
            self._apply_locked(changed)
        if ('realtime_factor' in changed or 'lockstep_timeout' in changed) and self.active:
            self._start_pump()

    def _apply_locked(self, changed: dict[str, Any]) -> None:
        self.p.update(changed)
        if not hasattr(self, 'applied'):
            return  # not configured yet: on_configure reads self.p
        if 'actuator_time_constant' in changed:
            self._update_lag()
        if 'pressure_max' in changed:
            np.clip(self.applied, 0.0, self.p['pressure_max'], out=self.applied)
            np.clip(self.command, 0.0, self.p['pressure_max'], out=self.command)
        if 'fault_stuck_input' in changed and changed['fault_stuck_input'] >= 0:
            self._stuck_value = float(self.applied[changed['fault_stuck_input']])
        if 'fault_freeze_output' in changed:
            self._frozen = None
        if any(name.startswith('contact_') for name in changed):
            self.contact = self._tip_contact()
            if self.contact is None:
                self.contact_force = np.zeros(3)
                self.raw_wrench.fill(self.force, self.torque)
                self._publish_contact_marker()

    def _update_lag(self) -> None:
        tau = self.p['actuator_time_constant']
        self._lag = 1.0 if tau == 0.0 else -math.expm1(-self.p['dt'] / tau)

    # --- lifecycle -------------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the model at rest (gravity, initial_pressure), the messages, publishers, subscriptions and services."""
        n = self.model_config.n_inputs
        self.initial = np.full(n, self.p['initial_pressure'])
        try:
            self.dyn = self.model_config.dynamics()
            rest = self.dyn.equilibrium(self.initial)
        except (ConfigError, DynamicsError) as err:
            self.get_logger().error(f'cannot build the model: {err}')
            return TransitionCallbackReturn.FAILURE
        if not rest.converged:
            self.get_logger().error(f'no rest state of the model: {rest.message}')
            return TransitionCallbackReturn.FAILURE
        self.rest_q = rest.q
        self.state_names = self.model_config.state_names()
        self.rng = np.random.default_rng(self.p['seed'])
        self.command = self.initial.copy()
        self.applied = self.initial.copy()
        self._target = np.zeros(n)
        self._delta = np.zeros(n)
        self.force = np.zeros(3)
        self.torque = np.zeros(3)
        self._wrench_queue: list[tuple[int, int, np.ndarray, np.ndarray]] = []  # (stamp, arrival, force, torque)
        self._wrench_arrivals = 0
        self._stuck_value = self.p['initial_pressure']
        self._update_lag()
        self.k = 0
        self.t0_ns = 0
        self._reset_counters()
        self.paused = False
        self.contact = self._tip_contact()
        self.contact_force = np.zeros(3)
        self.last_recovery = ''
        self._recovered_at_k = -1
        self._good_q = self.rest_q.copy()
        self._frozen: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        # load every kernel a period uses now, not in the first tick: the first step of a process reads its
        # compiled code from the numba cache (~0.3-0.5 s), which would start real time that far behind
        self.dyn.step(self.p['dt'], self.applied)
        self.dyn.tip_orientation  # noqa: B018 (evaluated for its kernel)
        self.dyn.backbone(self.p['backbone_points'])
        self.dyn.reset(self.rest_q)

        # every output is kept serialized and refilled in place (SerializedMessage: no rclpy conversion)
        frame = self.p['base_frame']
        header = Header(frame_id=frame)
        zeros_q = np.zeros(len(self.state_names))
        self.raw_state = SerializedMessage(joint_state(self.state_names, zeros_q, zeros_q, header), fill_joint_state,
                                           (zeros_q, zeros_q), header.stamp)
        self.raw_pose = SerializedMessage(pose_from_tip(np.zeros(3), IDENTITY, header), fill_pose,
                                          (np.zeros(3), IDENTITY), header.stamp)
        self.applied_msg = pressure_msg(np.zeros(n), lockstep_ns=0)  # its label changes length: not kept serialized
        self.raw_wrench = SerializedMessage(wrench_msg(self.force, self.torque, header), fill_wrench,
                                            (self.force, self.torque), header.stamp)
        self.raw_contact = SerializedMessage(wrench_msg(self.contact_force, np.zeros(3), header), fill_wrench,
                                             (self.contact_force, np.zeros(3)), header.stamp)
        self._tip_slice = self.dyn.system.tip_slice
        clock = ClockMsg()
        self.raw_clock = SerializedMessage(clock, stamp=clock.clock)
        visual_header = Header(frame_id=frame)  # shared by the path, its poses and the markers
        blank = np.zeros((self.p['backbone_points'], 3))
        self.raw_backbone = SerializedMessage(path_from_points(blank, visual_header), fill_path, (blank,),
                                              visual_header.stamp)
        markers = backbone_markers(blank, visual_header, namespace=self.get_namespace().strip('/') or 'stiff_flop',
                                   radius=self.model_config.module.outer_radius)
        self.raw_markers = SerializedMessage(markers, fill_backbone_markers, (blank,), visual_header.stamp)

        def pub(msg_type: Any, topic: str) -> Any:
            return self.create_lifecycle_publisher(msg_type, topic, PUBLISHER_DEPTH,
                                                   event_callbacks=quiet_publisher_events())

        self.pub_pose = pub(PoseStamped, 'tip_pose')
        self.pub_state = pub(JointState, 'state')
        self.pub_pressure = pub(Float64MultiArray, 'applied_pressure')
        self.pub_wrench = pub(WrenchStamped, 'applied_wrench')
        self.pub_contact = pub(WrenchStamped, 'contact_wrench')
        self.pub_backbone = pub(Path, 'backbone')
        self.pub_markers = pub(MarkerArray, 'markers')
        self.pub_diagnostics = pub(DiagnosticArray, 'diagnostics')
        self.pub_clock = pub(ClockMsg, '/clock') if self.p['publish_clock'] else None
        self.awaiting_ns = self.sim_time_ns
        self._own_subscriptions = [
            self.create_subscription(Float64MultiArray, 'pressure_command', self.command_callback, DEPTH),
            self.create_subscription(WrenchStamped, 'external_wrench', self.wrench_callback, DEPTH),
        ]
        self._own_services = [
            self.create_service(Trigger, '~/reset', self.reset_callback),
            self.create_service(SetBool, '~/pause', self.pause_callback),
        ]
        form = 'sheared' if self.model_config.shear else 'positions-only'
        self.get_logger().info(
            f'model: {self.model_config.n_modules} module(s), {form} form, '
            f'{self.model_config.points_per_module} points, {len(self.state_names)} states; '
            f'{self._mode()} at {self.p["rate_hz"]:g} Hz, dt {self.p["dt"] * 1e3:g} ms')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Enable the publishers and start the clock (time resumes where it stopped)."""
        result = super().on_activate(state)
        self.active = True
        self._start_pump()
        if self.p['publish_clock']:  # in real time the real-time thread publishes them (realtime_publish)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self._own_timers.append(self.create_timer(1.0, self.diagnostics_callback, clock=steady))
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the clock and the publishers (the model state is kept)."""
        self.active = False
        self._stop_timers()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the model, publishers, subscriptions and services."""
        self._destroy_entities()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop everything."""
        self.active = False
        self._stop_timers()
        self._destroy_entities()
        return TransitionCallbackReturn.SUCCESS

    def _destroy_entities(self) -> None:
        for subscription in self._own_subscriptions:
            self.destroy_subscription(subscription)
        for service in self._own_services:
            self.destroy_service(service)
        self._own_subscriptions, self._own_services = [], []
        for name in ('pub_pose', 'pub_state', 'pub_pressure', 'pub_wrench', 'pub_backbone', 'pub_markers',
                     'pub_diagnostics', 'pub_clock'):
            publisher = getattr(self, name, None)
            if publisher is not None:
                self.destroy_lifecycle_publisher(publisher)
                setattr(self, name, None)
        self.dyn = None

    def _stop_timers(self) -> None:
        self._realtime.stop()
        for timer in self._own_timers:
            self.destroy_timer(timer)
        self._own_timers = []
        self._pump = None

    def _stop_pump(self) -> None:
        self._realtime.stop()
        if self._pump is not None:
            self.destroy_timer(self._pump)
            self._own_timers.remove(self._pump)
            self._pump = None

    def destroy_node(self) -> None:
        """Stop the real-time thread before the node's entities go."""
        self._realtime.stop()
        super().destroy_node()

    # --- time ------------------------------------------------------------------------------------
    def _mode(self) -> str:
        if self.p['lockstep']:
            return 'lockstep'
        return 'sim time' if self.p['publish_clock'] else 'real time'

    def _reset_counters(self) -> None:
        self.health.counts.clear()
        self.missed_periods = 0
        self.lockstep_started = False
        self.published_periods = 0
        self._diag_last = (time.monotonic_ns(), 0)

    def _anchor(self) -> None:
        """Tie the step counter to the clock now (at activation, on resume, on a change of pace)."""
        self.anchor_wall_ns = time.monotonic_ns()
        self.anchor_k = self.k
        if not self.p['publish_clock']:
            self.t0_ns = time.time_ns() - self.k * self.dt_ns  # real-time stamps follow the system clock

    def _start_pump(self) -> None:
        """(Re)start what drives time for the current mode: the real-time thread or a timer. Not under the lock."""
        self._stop_pump()
        with self._lock:
            self._anchor()
            if not self.p['publish_clock']:
                self._realtime.start(self.anchor_wall_ns)
                if self._realtime.scheduling.startswith('normal ('):
                    self.get_logger().warning(f'real-time thread: {self._realtime.scheduling}', once=True)
                return
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            period = 1.0 / self.p['rate_hz']
            if self.p['lockstep']:
                self._pump = self.create_timer(self.p['lockstep_timeout'], self.lockstep_timeout_callback,
                                               clock=steady)
                self._publish_period()
            elif self.p['realtime_factor'] == 0.0:
                self._pump = self.create_timer(0.0, self.fast_callback, clock=steady)
            else:
                self._pump = self.create_timer(max(period / self.p['realtime_factor'], 1e-3), self.paced_callback,
                                               clock=steady)
            self._own_timers.append(self._pump)

    def _target_k(self) -> int:
        factor = 1.0 if not self.p['publish_clock'] else self.p['realtime_factor']
        return self.anchor_k + int((time.monotonic_ns() - self.anchor_wall_ns) * factor) // self.dt_ns

    @property
    def sim_time_ns(self) -> int:
        """Time of the current state [ns] (sim time, or the system clock in real time)."""
        return self.t0_ns + self.k * self.dt_ns

    def _running(self) -> bool:
        return self.active and not self.paused

    def realtime_prepare(self, due_ns: int) -> None:
        """Real time, REALTIME_LEAD_NS before the period due at due_ns (under the lock): step to it in whole steps.

        The period's outputs leave at due_ns (realtime_publish), so their timing does not depend on how
        long the steps take; a command that arrives after this applies from the next period on.
        """
        self._stepped_for = None
        if not self._running():
            return
        start = time.perf_counter_ns()
        behind = self.anchor_k + (due_ns - self.anchor_wall_ns) // self.dt_ns - self.k
        if behind <= 0:
            return  # re-anchored (reset, resume) within this period: nothing new to publish
        limit = int(MAX_CATCH_UP * 1e9) // self.dt_ns
        if behind > limit:
            self.health.count('dropped_steps', behind - limit)
            self.anchor_k -= behind - limit  # the excess is forgiven, not stepped;
            self.t0_ns += (behind - limit) * self.dt_ns  # the stamps stay on the system clock (a gap shows it)
            behind = limit
        self._apply_due_wrenches()
        for _ in range(behind):
            self._step()
        self._stepped_for = due_ns
        self._prepare_ns = time.perf_counter_ns() - start

    def realtime_publish(self, due_ns: int) -> None:
        """Real time, at due_ns (under the lock): publish the period realtime_prepare stepped to.

        A period that was prepared late is published at once; the loop runs the next one at once. Once a
        second, after the period's outputs, the diagnostics go out from here too: built on the executor's
        thread, their ~1 ms of Python would hold the GIL against this thread.
        """
        if self._stepped_for == due_ns:
            start = time.perf_counter_ns()
            self._publish_period()
            self.tick_time.add((self._prepare_ns + time.perf_counter_ns() - start) * 1e-3)
        if due_ns >= self._diagnostics_due_ns:
            self._diagnostics_due_ns = due_ns + DIAGNOSTICS_PERIOD_NS
            self.diagnostics_callback()

    _stepped_for: int | None = None  # the period realtime_prepare stepped to (None: nothing to publish)
    _prepare_ns = 0
    _diagnostics_due_ns = 0  # real time: the steady-clock time of the next diagnostics

    def paced_callback(self) -> None:
        """Sim time at realtime_factor > 0: advance the control periods that are due."""
        with self._lock:
            self._paced_locked()

    def _paced_locked(self) -> None:
        if not self._running():
            return
        due = (self._target_k() - self.k) // self.steps_per_period
        if due > MAX_PERIODS_PER_TICK:
            self.health.count('dropped_steps', (due - MAX_PERIODS_PER_TICK) * self.steps_per_period)
            self.anchor_k -= (due - MAX_PERIODS_PER_TICK) * self.steps_per_period
            due = MAX_PERIODS_PER_TICK
        for _ in range(due):
            self._advance_period()

    def fast_callback(self) -> None:
        """Sim time at realtime_factor 0: one control period per executor turn."""
        with self._lock:
            if self._running():
                self._advance_period()

    def lockstep_timeout_callback(self) -> None:
        """Lockstep: no command for this period within lockstep_timeout."""
        with self._lock:
            self._lockstep_timeout_locked()

    def _lockstep_timeout_locked(self) -> None:
        if not self._running():
            return
        if not self.lockstep_started:
            self._publish_period()  # nobody answered period 0 yet: say it again
            return
        self.missed_periods += 1
        self.health.warn('missed_periods', f'lockstep: no command for t = {self.sim_time_ns * 1e-9:.6f} s within '
                         f'{self.p["lockstep_timeout"]:g} s; advancing on the last command '
                         f'({self.missed_periods} missed)')
        self._advance_period()

    def _advance_period(self) -> None:
        """Step one control period and publish its outputs."""
        start = time.perf_counter_ns()
        self._apply_due_wrenches()
        for _ in range(self.steps_per_period):
            self._step()
        self._publish_period()
        self.tick_time.add((time.perf_counter_ns() - start) * 1e-3)

    # --- the model -------------------------------------------------------------------------------
    def _step(self) -> None:
        """One dt: actuator lag towards the (fault-modified) command, then the dynamics (recovered if it fails)."""
        p = self.p
        applied, delta = self.applied, self._delta
        leak = p['fault_leak_input']
        if leak >= 0:
            target = self._target
            target[:] = self.command
            target[leak] *= 1.0 - p['fault_leak_fraction']
            np.subtract(target, applied, out=delta)
        else:
            np.subtract(self.command, applied, out=delta)
        delta *= self._lag
        applied += delta
        stuck = p['fault_stuck_input']
        if stuck >= 0:
            applied[stuck] = self._stuck_value
        dyn = self.dyn
        assert dyn is not None
        if self.k % self.steps_per_period == 0:
            self._good_q = dyn.q  # the state a failed step of this period goes back to
        start = time.perf_counter_ns()
        if self.contact is not None:  # the plane's force from the step's starting state, held over the step
            self.contact_force = self.contact.force(dyn.tip_position, dyn.v[self._tip_slice])
            dyn.step(p['dt'], applied, self.force + self.contact_force, self.torque)
        elif self._loaded:
            dyn.step(p['dt'], applied, self.force, self.torque)
        else:
            dyn.step(p['dt'], applied)
        self.step_time.add((time.perf_counter_ns() - start) * 1e-3)
        self.k += 1
        if dyn.status == 'failed':
            self._recover(dyn)

    def _recover(self, dyn: RitzDynamics) -> None:
        """A step failed: back to the period's starting state at rest, or to the inputs' rest state if it fails again.

        Counted in `model_recoveries`, the reason kept for diagnostics (`last_recovery`) and warned about.
        """
        reason = dyn.message
        again = self._recovered_at_k >= 0 and self.k - self._recovered_at_k <= self.steps_per_period
        q = self._good_q
        where = 'the state at the start of the period, at rest'
        if again:
            q, where = self.rest_q, 'the rest state under initial_pressure'
            try:
                rest = dyn.equilibrium(self.applied, self.force, self.torque)
            except (ConfigError, DynamicsError):
                rest = None
            if rest is not None and rest.converged:
                q, where = rest.q, 'the rest state of the applied inputs'
        dyn.reset(q, t=self.k * self.dt_ns * 1e-9)
        self._good_q = q
        self._recovered_at_k = self.k
        self.last_recovery = f'{reason} -> recovered to {where}'
        self.health.count('model_recoveries')
        self.health.warn('model_recoveries', f'model step failed at t = {self.k * self.dt_ns * 1e-9:.6f} s '
                         f'({self.last_recovery}); {self.health.counts["model_recoveries"]} recoveries so far')

    _loaded = False  # a nonzero external wrench is applied

    # --- outputs ---------------------------------------------------------------------------------
    def _publish_period(self) -> None:
        """/clock, then state, tip_pose, applied_pressure, applied_wrench of the current state; visuals when due.

        In lockstep /clock follows the state instead: the controller answers the state at once (the
        state carries the period's time) and the clock reaches the other sim-time nodes meanwhile.
        tip_pose (its orientation is the costly part, a kinematics evaluation), applied_pressure,
        applied_wrench and the visuals are only made and published while someone subscribes: a message
        nobody has matched is never delivered (volatile QoS).
        """
        t_ns = self.sim_time_ns
        self.awaiting_ns = t_ns
        clock_first = not self.p['lockstep']
        if clock_first:
            self._publish_clock(t_ns)
        self._publish_outputs(t_ns)
        if not clock_first:
            self._publish_clock(t_ns)

    def _publish_clock(self, t_ns: int) -> None:
        if self.pub_clock is not None:
            self.raw_clock.set_stamp(t_ns)
            self.pub_clock.publish(self.raw_clock.data)

    def _publish_outputs(self, t_ns: int) -> None:
        drop = self.p['fault_drop_rate']
        if drop > 0.0 and self.rng.random() < drop:
            self.health.count('dropped_outputs')
            return
        dyn = self.dyn
        assert dyn is not None
        frozen = self._frozen
        if self.p['fault_freeze_output'] and frozen is None:
            frozen = self._frozen = (dyn.tip_position, dyn.tip_orientation, dyn.q, dyn.v,
                                     dyn.backbone(self.p['backbone_points']))
        raw = self.raw_state
        raw.set_stamp(t_ns)
        if frozen is None:
            raw.fill(dyn.q, dyn.v)
        else:
            raw.fill(frozen[2], frozen[3])
        self.pub_state.publish(raw.data)  # first: in lockstep the controller answers it
        if self.pub_pose.get_subscription_count():
            raw = self.raw_pose
            raw.set_stamp(t_ns)
            if frozen is None:
                position = dyn.tip_position
                if self.p['noise_std'] > 0.0:
                    position += self.rng.normal(0.0, self.p['noise_std'], 3)
                raw.fill(position, dyn.tip_orientation)
            else:
                raw.fill(frozen[0], frozen[1])
            self.pub_pose.publish(raw.data)
        if self.pub_pressure.get_subscription_count():
            fill_pressure_msg(self.applied_msg, self.applied, t_ns)
            self.pub_pressure.publish(self.applied_msg)
        if self.pub_wrench.get_subscription_count():
            if self.contact is not None:  # the total tip load of the period's last step
                self.raw_wrench.fill(self.force + self.contact_force, self.torque)
            self.raw_wrench.set_stamp(t_ns)
            self.pub_wrench.publish(self.raw_wrench.data)
        if self.contact is not None and self.pub_contact.get_subscription_count():
            self.raw_contact.set_stamp(t_ns)
            self.raw_contact.fill(self.contact_force, np.zeros(3))
            self.pub_contact.publish(self.raw_contact.data)
        self.published_periods += 1
        visual = self.p['visual_rate_hz']
        if visual > 0.0:
            slot = (self.k * self.dt_ns * visual) // 1e9
            if slot != self._visual_slot:
                self._visual_slot = slot
                self._publish_visuals()

    _visual_slot = -1.0  # the visual period last published

    def _publish_visuals(self) -> None:
        if not (self.pub_backbone.get_subscription_count() or self.pub_markers.get_subscription_count()):
            return
        dyn = self.dyn
        assert dyn is not None
        points = self._frozen[4] if self._frozen is not None else dyn.backbone(self.p['backbone_points'])
        t_ns = self.sim_time_ns
        for raw, publisher in ((self.raw_backbone, self.pub_backbone), (self.raw_markers, self.pub_markers)):
            raw.set_stamp(t_ns)
            raw.fill(points)
            publisher.publish(raw.data)
        if self.contact is not None and self.pub_markers.get_subscription_count():
            self._publish_contact_marker()

    def _publish_contact_marker(self) -> None:
        """The contact plane in `markers` (namespace <arm>/contact); a DELETE once the contact is off."""
        header = Header(frame_id=self.p['base_frame'])
        set_stamp(header.stamp, self.sim_time_ns)
        namespace = self.get_namespace().strip('/') or 'stiff_flop'
        plane = None if self.contact is None else self.contact.plane
        self.pub_markers.publish(contact_plane_marker(None if plane is None else np.asarray(plane.point),
                                                      None if plane is None else np.asarray(plane.normal),
                                                      header, namespace))

    def diagnostics_callback(self) -> None:
        """1 Hz (wall clock): counters, timing and model status.

        In real time the real-time thread calls it after a period's outputs (realtime_publish); otherwise
        an executor timer does, without the lock: it only reads counters.
        """
        now = time.monotonic_ns()
        last_wall, last_k = self._diag_last
        self._diag_last = (now, self.k)
        wall = (now - last_wall) * 1e-9
        achieved = (self.k - last_k) * self.dt_ns * 1e-9 / wall if wall > 0 else math.nan
        if self.paused:
            level, message, status = OK, 'paused', 'paused'
        elif self.missed_periods or self.health.counts:
            level, message, status = WARN, 'running; inputs rejected, periods missed or the model recovered', 'running'
        else:
            level, message, status = OK, 'running', 'running'
        values = {
            'status': status,
            'mode': self._mode(),
            'sim_time': self.k * self.dt_ns * 1e-9,
            'realtime_factor': achieved,
            'realtime_factor_target': self._realtime_factor_target(),
            'pressure_max': self.p['pressure_max'],
            'steps': self.k,
            'published_periods': self.published_periods,
            'missed_periods': self.missed_periods,
            **self.health.values('rejected_commands', 'rejected_wrenches', 'stale_commands', 'late_wrenches',
                                 'dropped_steps', 'dropped_outputs', 'model_recoveries'),
            'last_recovery': self.last_recovery,
            'queued_wrenches': len(self._wrench_queue),
            'step_time_us_p50': self.step_time.percentile(50),
            'step_time_us_p99': self.step_time.percentile(99),
            'tick_time_us_p50': self.tick_time.percentile(50),
            'tick_time_us_p99': self.tick_time.percentile(99),
            'faults': self._faults_text(),
        }
        if not self.p['publish_clock']:
            values['realtime_scheduling'] = self._realtime.scheduling
        header = Header(frame_id=self.p['base_frame'])
        set_stamp(header.stamp, self.sim_time_ns)
        name = f'{self.get_fully_qualified_name().lstrip("/")}: simulation'
        self.pub_diagnostics.publish(diagnostic_array(header, [diagnostic_status(name, level, message, values,
                                                                                 hardware_id='simulated')]))

    def _realtime_factor_target(self) -> float:
        """1 in real time, realtime_factor in sim time, 0 (as fast as the loop answers) in lockstep."""
        if self.p['lockstep']:
            return 0.0
        return float(self.p['realtime_factor']) if self.p['publish_clock'] else 1.0

    def _faults_text(self) -> str:
        faults = []
        if self.p['fault_stuck_input'] >= 0:
            faults.append(f'stuck input {self.p["fault_stuck_input"]}')
        if self.p['fault_leak_input'] >= 0:
            faults.append(f'leaking input {self.p["fault_leak_input"]} ({self.p["fault_leak_fraction"]:g})')
        if self.p['fault_freeze_output']:
            faults.append('frozen output')
        if self.p['fault_drop_rate'] > 0.0:
            faults.append(f'dropping {self.p["fault_drop_rate"]:g} of outputs')
        return ', '.join(faults) or 'none'

    # --- inputs ----------------------------------------------------------------------------------
    def command_callback(self, msg: Float64MultiArray) -> None:
        """pressure_command: validate, store; in lockstep, the period's command advances time."""
        try:
            pressures = pressures_from_msg(msg, self.model_config.n_inputs, self.p['pressure_max'])
            tag = lockstep_stamp(msg)
        except BridgeError as err:
            with self._lock:
                self.health.reject('rejected_commands', str(err))
            return
        with self._lock:
            self._command_locked(pressures, tag)

    def _command_locked(self, pressures: np.ndarray, tag: int | None) -> None:
        if not self.p['lockstep']:
            self.command = pressures
            return
        if tag is not None and tag != self.awaiting_ns:
            self.health.reject('stale_commands', f'command tagged t = {tag * 1e-9:.6f} s while waiting for '
                               f't = {self.awaiting_ns * 1e-9:.6f} s')
            return
        self.command = pressures
        if self._running():
            self.lockstep_started = True
            self._advance_period()
            if self._pump is not None:
                self._pump.reset()

    def wrench_callback(self, msg: WrenchStamped) -> None:
        """external_wrench: validate; apply at once (stamp 0) or queue it for its period (module docstring)."""
        with self._lock:
            try:
                force, torque = wrench_from_msg(msg, self.p['base_frame'], self.p['force_max'], self.p['torque_max'])
            except BridgeError as err:
                self.health.reject('rejected_wrenches', str(err))
                return
            self._wrench_locked(force, torque, stamp_ns(msg.header.stamp))

    def _wrench_locked(self, force: np.ndarray, torque: np.ndarray, t_ns: int) -> None:
        if t_ns == 0:
            self._apply_wrench(force, torque)
            return
        now_ns = self.sim_time_ns
        if t_ns - now_ns > WRENCH_HORIZON * 1e9:
            self.health.reject('rejected_wrenches', f'wrench stamped t = {t_ns * 1e-9:.6f} s, more than '
                               f'{WRENCH_HORIZON:g} s ahead of the driver\'s time {now_ns * 1e-9:.6f} s (stamp it '
                               'in the driver\'s time base, or 0 for at once)')
            return
        if len(self._wrench_queue) >= WRENCH_QUEUE:
            self.health.reject('rejected_wrenches', f'{WRENCH_QUEUE} stamped wrenches already wait for their '
                               f'periods; wrench stamped t = {t_ns * 1e-9:.6f} s dropped')
            return
        if self.p['lockstep'] and t_ns < now_ns:
            self.health.count('late_wrenches')
        self._wrench_arrivals += 1
        bisect.insort(self._wrench_queue, (t_ns, self._wrench_arrivals, force, torque), key=lambda e: e[:2])

    def _apply_due_wrenches(self) -> None:
        """At the start of a control period: apply the queued wrenches stamped at or before it (the last wins)."""
        queue = self._wrench_queue
        if not queue or queue[0][0] > self.sim_time_ns:
            return
        due = bisect.bisect_right(queue, self.sim_time_ns, key=lambda e: e[0])
        _, _, force, torque = queue[due - 1]
        del queue[:due]
        self._apply_wrench(force, torque)

    def _apply_wrench(self, force: np.ndarray, torque: np.ndarray) -> None:
        """The external tip load from the next step on (applied_wrench echoes it plus the contact force)."""
        self.force, self.torque = force, torque
        self._loaded = bool(np.any(force) or np.any(torque))
        self.raw_wrench.fill(force + self.contact_force, torque)

    def _tip_contact(self) -> TipContact | None:
        """The tip's contact with the plane the contact_* parameters describe (None: off); a new one starts unstuck."""
        plane = contact_plane(self.p)
        return None if plane is None else TipContact(plane)

    def reset_callback(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """~/reset: rest under initial_pressure, no load (queued ones dropped), counters cleared."""
        if self.dyn is None:
            response.success, response.message = False, 'not configured'
            return response
        self._stop_pump()
        with self._lock:
            self._reset_locked()
        if self.active:
            self._start_pump()
        response.success = True
        response.message = f'reset to rest at t = {self.k * self.dt_ns * 1e-9:.6f} s'
        self.get_logger().info(response.message)
        return response

    def _reset_locked(self) -> None:
        assert self.dyn is not None
        self.dyn.reset(self.rest_q, t=self.k * self.dt_ns * 1e-9)
        self.command = self.initial.copy()
        self.applied[:] = self.initial
        self._stuck_value = self.p['initial_pressure']
        self._wrench_queue.clear()
        self._apply_wrench(np.zeros(3), np.zeros(3))
        self.last_recovery = ''
        self._recovered_at_k = -1
        self._good_q = self.rest_q.copy()
        self.contact = self._tip_contact()
        self.contact_force = np.zeros(3)
        self._frozen = None
        self._reset_counters()
        self.step_time.clear()
        self.tick_time.clear()

    def pause_callback(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """~/pause: true stops time (and publishing), false resumes without catching up."""
        with self._lock:
            was = self.paused
            self.paused = bool(request.data)
        if was and not self.paused and self.active:
            self._start_pump()
        response.success = True
        response.message = 'paused' if self.paused else 'running'
        return response


def main(args: list[str] | None = None) -> int:
    """Console script `stiff_flop_driver`."""
    return run_node(StiffFlopDriver, args)


if __name__ == '__main__':
    raise SystemExit(main())
