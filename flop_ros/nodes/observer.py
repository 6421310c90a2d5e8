"""`flop_observer`: shape-based tip-force estimation (Eq. 23 with the tip force unknown, `ForceObserver`).

Subscribes the measured tip (`tip_pose` PoseStamped, noisy like a sensor) or the full state (`state`,
q and q_dot; parameter `tip_source`) and `applied_pressure` (Float64MultiArray [Pa], the pressures the
arm actually gets); publishes `estimated_wrench` (WrenchStamped in the base frame, stamped with the
measurement) and `diagnostics`. The estimate is the generalized-momentum observer (`estimator`
'momentum', gain `momentum_gain`; docs/observer.md): from the tip, on the observer's own model driven
by the filtered tip (`ForceObserver.update`); from the state, on the measured state itself
(`ForceObserver.update_state`, one tick per state message).

What to trust: the lateral components force.x, force.y. The axial component force.z is weakly
observable from the shape (the axial tip stiffness is ~14 times the lateral one, so a 10 % stiffness
error reads as ~0.1 N); it is slow-filtered and clamped to +-axial_limit, and in the default axial
mode 'stiffness' the stretch under the known pressures identifies E instead (an axial load then reads
as stiffness). The torque is not estimated and is published as zero. The diagnostics carry
`trusted_components`, the identified `youngs_scale` and the per-axis `stiffness_sensitivity_*`.

One estimate per measurement, none dropped: every tip is estimated (the observer's model integrates
them all), with the applied pressure of its own control period (`PressurePairing`: the driver tags
applied_pressure with its period's stamp), so in lockstep the estimates are one per control period and
the same in every run. The inputs queue up to INPUT_DEPTH messages, so when lockstep runs faster than the
observer computes (3-4x real time), the estimates come late rather than not at all. A measurement with
the stamp of the previous one (the driver re-publishing lockstep period 0 until the loop starts) is not
estimated again (`repeated_tips`).
The inputs are read from their serialized bytes (raw subscriptions, msg_bridges.cdr) and the estimate
is published serialized (`SerializedMessage`): rclpy's per-field message conversion would cost more
than the numbers are worth at 250 Hz and faster.

The observer's model runs in steps of at most `max_step` per measurement (its explicit model step is
stable only for short steps), so a 250 Hz tip stream costs four model ticks per message. A measurement
stamped before the previous one or more than MAX_GAP after it restarts the estimate (counted in `resets`).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from numpy.typing import NDArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model import ConfigError
from flop_ros.model.control import ForceObserver, ObserverOutput, ObserverParams
from flop_ros.model.dynamics import DynamicsError
from flop_ros.nodes.common import (
    BASE_FRAME,
    Health,
    Param,
    RollingStats,
    SerializedMessage,
    declare_model_parameters,
    declare_parameters,
    quiet_publisher_events,
    run_node,
)
from msg_bridges import (
    BridgeError,
    StateReader,
    diagnostic_array,
    diagnostic_status,
    fill_wrench,
    stamp_ns,
    wrench_msg,
)
from msg_bridges.cdr import pressures_from_cdr, tip_from_pose_cdr
from msg_bridges.diagnostics import OK, WARN

Array = NDArray[np.float64]
NAME = 'flop_observer'
#: queue depth of the measured tip, of applied_pressure and of estimated_wrench: a backlog of this many
#: messages (40 s at 250 Hz; memory is taken only as a backlog grows) is worked off, not dropped. In lockstep
#: the loop can outrun the observer on 2 cores (measured: the observer at ~2/3 of an 840 periods/s loop), and
#: a 1000-deep queue overflowed within 12 s of sim time
INPUT_DEPTH = 10000
#: a tip waits for the applied pressure of its stamp while at most this many newer tips wait behind it
PAIR_WINDOW = 25
#: a measurement this long after the previous one [s] (or before it) restarts the estimate
MAX_GAP = 0.5
TRUSTED = 'force.x force.y (lateral); force.z is weakly observable (slow-filtered, clamped), torque not estimated'
_D = ObserverParams()
PARAMS = [
    BASE_FRAME,
    Param('tip_source', 'tip_pose', "the measured tip: 'tip_pose' (the noisy pose, as a sensor gives it) or "
          "'state' (the tip entries of the state)", read_only=True, choices=('tip_pose', 'state')),
    Param('estimator', _D.estimator, "'momentum' (the generalized-momentum observer: sees through the arm's ring) "
          "or 'split' (the former estimate, which reads the ring as force)", read_only=True,
          choices=('momentum', 'split')),
    Param('momentum_gain', _D.momentum_gain, "gain K_O of the momentum observer: the estimate follows the force "
          'as K_O / (s + K_O)', '1/s', 1.0, 1000.0, read_only=True, positive=True),
    Param('cutoff_hz', _D.cutoff, 'cutoff of the Butterworth filter of the measured tip (the delay of the '
          'estimate against its noise)', 'Hz', 0.1, 500.0, read_only=True, positive=True),
    Param('axial', _D.axial, "axial channel: 'stiffness' (the stretch identifies E), 'internal', 'decoupled' or "
          "'coupled' (the paper's form)", read_only=True, choices=('stiffness', 'internal', 'decoupled', 'coupled')),
    Param('axial_prior', _D.axial_prior, 'known axial tip force', 'N', -100.0, 100.0, read_only=True),
    Param('axial_limit', _D.axial_limit, 'clamp of the reported axial component', 'N', 0.0, 100.0, read_only=True),
    Param('force_filter', _D.force_filter, 'low-pass of the quasi-static part of the estimate', 's', 0.0, 10.0,
          read_only=True),
    Param('max_step', 1e-3, "longest step of the observer's model per tick (a measurement spanning more is "
          'split)', 's', 1e-5, 0.01, read_only=True, positive=True),
    Param('pressure_max', 150000.0, "applied pressures outside [0, pressure_max] are rejected and counted (keep "
          "it the driver's pressure_max)", 'Pa', 1.0, 1e6, read_only=True),
    Param('diagnostics_period', 1.0, 'period of the diagnostics (wall clock)', 's', 0.01, 60.0, read_only=True),
]
REJECT_COUNTERS = ('rejected_tips', 'rejected_pressures')


class PressurePairing:
    """Each measured tip with the applied pressure of its control period.

    The suite's driver tags `applied_pressure` with the stamp of its period and publishes it just after
    that period's tip_pose and state; the two arrive on two topics, in either order. A tip is paired
    with the pressure tagged with its stamp, whichever comes first waiting for the other, so every run
    pairs the same way whatever the arrival order (lockstep stays deterministic). A tip whose pressure
    does not come (a lost message) takes the latest pressure stamped before it once a pressure stamped
    at or after it arrives, or once `window` newer tips wait behind it (counted in `unpaired`). An
    untagged pressure (another publisher, a real arm's pressure sensors) is a reading that holds for
    every tip until the next one. Pressure stamps that go back (the driver was reset) forget the old ones.
    Tips that arrive before any pressure wait too; those pushed out of the window are not estimated
    (counted in `without_pressure`).

    Args:
        window: how many tips may wait for their pressure, and how many tagged pressures are kept.
    """

    def __init__(self, window: int = PAIR_WINDOW) -> None:
        self.window = window
        self.unpaired = 0
        self.without_pressure = 0
        self._tagged: dict[int, Array] = {}  # recent tagged pressures by stamp, in stamp order
        self._reading: Array | None = None  # the latest untagged pressure, while the latest was untagged
        self._waiting: deque[tuple[int, Array]] = deque()

    def add_pressure(self, t_ns: int | None, pressures: Array) -> list[tuple[int, Array, Array]]:
        """A new applied pressure (t_ns: its period's stamp, None untagged); the (stamp, tip, pressures) now ready."""
        if t_ns is None:
            self._reading = pressures
            ready = [(t, tip, pressures) for t, tip in self._waiting]
            self.unpaired += len(ready)
            self._waiting.clear()
            return ready
        self._reading = None
        if self._tagged and t_ns < next(reversed(self._tagged)):
            self._tagged.clear()
        self._tagged[t_ns] = pressures
        if len(self._tagged) > self.window:
            del self._tagged[next(iter(self._tagged))]
        last = max((i for i, (t, _) in enumerate(self._waiting) if t <= t_ns), default=-1)
        return [self._pair(*self._waiting.popleft()) for _ in range(last + 1)]

    def add_tip(self, t_ns: int, tip: Array) -> list[tuple[int, Array, Array]]:
        """A new measured tip stamped t_ns [ns]; the (stamp, tip, pressures) now ready (none before any pressure)."""
        if self._reading is not None:
            return [(t_ns, tip, self._reading)]
        pressures = self._tagged.get(t_ns)
        if pressures is not None and not self._waiting:
            return [(t_ns, tip, pressures)]
        self._waiting.append((t_ns, tip))
        ready = []
        while len(self._waiting) > self.window:
            t, old = self._waiting.popleft()
            if self._tagged:
                ready.append(self._pair(t, old))
            else:
                self.without_pressure += 1
        return ready

    def _pair(self, t_ns: int, tip: Array) -> tuple[int, Array, Array]:
        """The tip with the pressure tagged t_ns, else the latest stamped before it (else the oldest kept)."""
        pressures = self._tagged.get(t_ns)
        if pressures is None:
            self.unpaired += 1
            earlier = [t for t in self._tagged if t < t_ns]
            pressures = self._tagged[earlier[-1] if earlier else next(iter(self._tagged))]
        return t_ns, tip, pressures

    @property
    def waiting(self) -> int:
        """Tips waiting for their pressure."""
        return len(self._waiting)

    @property
    def has_pressure(self) -> bool:
        """Whether a pressure has arrived (tips can be estimated)."""
        return self._reading is not None or bool(self._tagged)


class ObserverNode(Node):
    """The observer (see the module docstring). kwargs go to rclpy's Node (context, parameter_overrides ...).

    Raises:
        ConfigError: a bad parameter at start (named).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        self.model = declare_model_parameters(self)
        values = declare_parameters(self, PARAMS)
        self.base_frame: str = values['base_frame']
        self.max_step: float = values['max_step']
        self.pressure_max: float = values['pressure_max']
        params = ObserverParams(estimator=values['estimator'], momentum_gain=values['momentum_gain'],
                                cutoff=values['cutoff_hz'], axial=values['axial'], axial_prior=values['axial_prior'],
                                axial_limit=values['axial_limit'], force_filter=values['force_filter'],
                                max_step=self.max_step)
        self.from_state = values['tip_source'] == 'state'
        if self.from_state and params.axial == 'decoupled':
            msg = "tip_source 'state' needs an axial mode other than 'decoupled'"
            raise ConfigError(msg)
        self.observer = ForceObserver(self.model.manipulator(), params, self.model.points_per_module,
                                      damping=self.model.damping, shear=self.model.shear)  # type: ignore[arg-type]
        # one tick at start loads (or compiles) the observer's kernels: the first measurement is answered at once
        self.observer.update(0.0, self.observer.q_hat[self.observer.tip], np.zeros(self.model.n_inputs))
        self.observer.reset()
        self.health = Health(self)
        self.update_us = RollingStats(1000)
        self.stats = {'estimates': 0, 'held_ticks': 0, 'repeated_tips': 0, 'resets': 0, 'model_failures': 0}
        self.pairing = PressurePairing()
        self._t_ns: int | None = None
        self._origin_ns = 0  # the observer's time 0 (epoch seconds in a float would lose precision)
        self._sensitivity = self._zero = np.zeros(3)
        header = Header(frame_id=self.base_frame)
        self._estimate = SerializedMessage(wrench_msg(self._zero, self._zero, header), fill_wrench,
                                           (self._zero, self._zero), header.stamp)

        # no QoS-event handlers: each is a waitable the SingleThreadedExecutor re-adds on every wake-up
        # as deep as the inputs: a backlog worked off is published in a burst, which a slow reader must not lose
        self.pub = self.create_publisher(WrenchStamped, 'estimated_wrench', INPUT_DEPTH,
                                         event_callbacks=quiet_publisher_events())
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10,
                                              event_callbacks=quiet_publisher_events())
        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        self.create_subscription(Float64MultiArray, 'applied_pressure', self._on_pressure, INPUT_DEPTH, raw=True,
                                 event_callbacks=quiet)
        if self.from_state:
            self.reader = StateReader(self.model.state_names())
            self.create_subscription(JointState, 'state', self._on_state, INPUT_DEPTH, event_callbacks=quiet)
        else:
            self.create_subscription(PoseStamped, 'tip_pose', self._on_pose, INPUT_DEPTH, raw=True,
                                     event_callbacks=quiet)
        self.create_timer(values['diagnostics_period'], self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'tip from {values["tip_source"]}, axial mode {params.axial}; trust {TRUSTED}')

    def _on_pressure(self, data: bytes) -> None:
        try:
            t_ns, pressures = pressures_from_cdr(data, 'applied pressure', self.model.n_inputs, self.pressure_max)
        except BridgeError as err:
            self.health.reject('rejected_pressures', str(err))
            return
        for ready in self.pairing.add_pressure(t_ns, pressures):
            self._observe(*ready)

    def _on_pose(self, data: bytes) -> None:
        try:
            t_ns, tip = tip_from_pose_cdr(data, self.base_frame)
        except BridgeError as err:
            self.health.reject('rejected_tips', str(err))
            return
        self._on_tip(t_ns, tip)

    def _on_state(self, msg: JointState) -> None:
        try:
            q, v = self.reader.read(msg)
        except BridgeError as err:
            self.health.reject('rejected_tips', str(err))
            return
        self._on_tip(stamp_ns(msg.header.stamp), np.concatenate([q, v]))

    def _on_tip(self, t_ns: int, tip: Array) -> None:
        for ready in self.pairing.add_tip(t_ns, tip):
            self._observe(*ready)

    def _observe(self, t_ns: int, tip: Array, p: Array) -> None:
        """Advance the observer to t_ns with the measurement and the applied pressures p [Pa]; publish.

        The measurement: the tip [m], or with tip_source 'state' q and q_dot concatenated (one tick).
        """
        if t_ns == self._t_ns:
            self.stats['repeated_tips'] += 1
            return
        obs = self.observer
        start = time.perf_counter()
        try:
            if self._t_ns is None or not 0 <= t_ns - self._t_ns <= MAX_GAP * 1e9:  # first, a reset or a gap
                self.stats['resets'] += self._t_ns is not None
                self._origin_ns = t_ns
                obs.reset(pressures=p)
                out = self._tick(0.0, tip, p)
            elif self.from_state:
                out = self._tick((t_ns - self._origin_ns) * 1e-9, tip, p)
            else:
                span_ns = t_ns - self._t_ns
                n_sub = max(1, math.ceil(span_ns * 1e-9 / self.max_step - 1e-9))
                for k in range(1, n_sub + 1):
                    out = obs.update((self._t_ns - self._origin_ns + span_ns * k // n_sub) * 1e-9, tip, p)
        except (DynamicsError, ConfigError) as err:
            self.stats['model_failures'] += 1
            self.health.warn('model_failures', f'observer model failed, restarting it: {err}')
            obs.reset(pressures=p)
            self._t_ns = None
            return
        self._t_ns = t_ns
        self.update_us.add((time.perf_counter() - start) * 1e6)
        if out.held:  # an outlier or a measurement beyond reach: the previous estimate is repeated
            self.stats['held_ticks'] += 1
            self.health.warn('held_ticks', f'observer tick held: {out.message}')
        self._sensitivity = out.stiffness_sensitivity
        estimate = self._estimate
        estimate.set_stamp(t_ns)
        estimate.fill(out.force, self._zero)
        self.pub.publish(estimate.data)
        self.stats['estimates'] += 1

    def _tick(self, t: float, measured: Array, p: Array) -> ObserverOutput:
        """One observer tick at t [s] (observer time) on the measured tip, or on the state (q, q_dot)."""
        if self.from_state:
            n_q = measured.shape[0] // 2
            return self.observer.update_state(t, measured[:n_q], measured[n_q:], p)
        return self.observer.update(t, measured, p)

    def diagnostics_values(self) -> dict[str, object]:
        """The KeyValues of the diagnostics status (also read by tests)."""
        f, s = self.observer.force, self._sensitivity
        pairing = self.pairing
        return {'trusted_components': TRUSTED, **self.stats, 'unpaired_tips': pairing.unpaired,
                'waiting_tips': pairing.waiting, 'tips_without_pressure': pairing.without_pressure,
                **self.health.values(*REJECT_COUNTERS),
                'force_x': float(f[0]), 'force_y': float(f[1]), 'force_z': float(f[2]),
                'youngs_scale': self.observer.youngs_scale,
                'stiffness_sensitivity_x': float(s[0]), 'stiffness_sensitivity_y': float(s[1]),
                'stiffness_sensitivity_z': float(s[2]),
                'update_time_us_p50': self.update_us.percentile(50),
                'update_time_us_p99': self.update_us.percentile(99)}

    def _publish_diagnostics(self) -> None:
        waiting = self.stats['estimates'] == 0
        level, text = (WARN, 'no estimate yet (needs tip and applied_pressure)') if waiting else \
            (OK, 'lateral force trustworthy; axial weakly observable')
        header = Header(stamp=self.get_clock().now().to_msg())
        status = diagnostic_status(f'{self.get_fully_qualified_name().lstrip("/")}: observer', level, text,
                                   self.diagnostics_values())
        self.diag_pub.publish(diagnostic_array(header, [status]))


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_observer`."""
    return run_node(ObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
