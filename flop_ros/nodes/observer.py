"""`flop_observer`: shape-based tip-force estimation (Eq. 23 with the tip force unknown, `ForceObserver`).

Subscribes the measured tip (`tip_pose` PoseStamped, noisy like a sensor, or the tip entries of
`state`, parameter `tip_source`) and `applied_pressure` (Float64MultiArray [Pa], the pressures the
arm actually gets); publishes `estimated_wrench` (WrenchStamped in the base frame, stamped with the
measurement) and `diagnostics`.

What to trust: the lateral components force.x, force.y. The axial component force.z is weakly
observable from the shape (the axial tip stiffness is ~14 times the lateral one, so a 10 % stiffness
error reads as ~0.1 N); it is slow-filtered and clamped to +-axial_limit, and in the default axial
mode 'stiffness' the stretch under the known pressures identifies E instead (an axial load then reads
as stiffness). The torque is not estimated and is published as zero. The diagnostics carry
`trusted_components`, the identified `youngs_scale` and the per-axis `stiffness_sensitivity_*`.

The observer's model runs in steps of at most `max_step` per measurement (its explicit model step is
stable only for short steps), so a 250 Hz tip stream costs four model ticks per message. A measurement
stamped before the previous one or more than MAX_GAP after it restarts the estimate (counted in `resets`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model import ConfigError
from flop_ros.model.control import ForceObserver, ObserverParams
from flop_ros.model.dynamics import DynamicsError
from flop_ros.nodes.common import (
    BASE_FRAME,
    Health,
    Param,
    RollingStats,
    declare_model_parameters,
    declare_parameters,
    run_node,
)
from msg_bridges import (
    BridgeError,
    StateReader,
    diagnostic_array,
    diagnostic_status,
    fill_wrench,
    finite_values,
    stamp_ns,
    tip_from_pose,
)
from msg_bridges.diagnostics import OK, WARN

NAME = 'flop_observer'
#: a measurement this long after the previous one [s] (or before it) restarts the estimate
MAX_GAP = 0.5
TRUSTED = 'force.x force.y (lateral); force.z is weakly observable (slow-filtered, clamped), torque not estimated'
_D = ObserverParams()
PARAMS = [
    BASE_FRAME,
    Param('tip_source', 'tip_pose', "the measured tip: 'tip_pose' (the noisy pose, as a sensor gives it) or "
          "'state' (the tip entries of the state)", read_only=True, choices=('tip_pose', 'state')),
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
    Param('diagnostics_period', 1.0, 'period of the diagnostics (wall clock)', 's', 0.01, 60.0, read_only=True),
]
REJECT_COUNTERS = ('rejected_tips', 'rejected_pressures')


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
        params = ObserverParams(cutoff=values['cutoff_hz'], axial=values['axial'], axial_prior=values['axial_prior'],
                                axial_limit=values['axial_limit'], force_filter=values['force_filter'],
                                max_step=self.max_step)
        self.observer = ForceObserver(self.model.manipulator(), params, self.model.points_per_module,
                                      shear=self.model.shear)
        # one tick at start loads (or compiles) the observer's kernels: the first measurement is answered at once
        self.observer.update(0.0, self.observer.q_hat[self.observer.tip], np.zeros(self.model.n_inputs))
        self.observer.reset()
        self.health = Health(self)
        self.update_us = RollingStats(1000)
        self.stats = {'estimates': 0, 'held_ticks': 0, 'waiting_for_pressure': 0, 'resets': 0, 'model_failures': 0}
        self._pressures: np.ndarray | None = None
        self._t_ns: int | None = None
        self._origin_ns = 0  # the observer's time 0 (epoch seconds in a float would lose precision)
        self._estimate = WrenchStamped()
        self._estimate.header.frame_id = self.base_frame
        self._sensitivity = np.zeros(3)
        self._zero = np.zeros(3)

        self.pub = self.create_publisher(WrenchStamped, 'estimated_wrench', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        # depth 1: the newest measurement and pressure (a backlog would only delay the estimate)
        self.create_subscription(Float64MultiArray, 'applied_pressure', self._on_pressure, 1)
        if values['tip_source'] == 'state':
            tip_names = [f'm{self.model.n_modules - 1}_tip_{c}' for c in 'xyz']
            self.reader = StateReader(tip_names)
            self.create_subscription(JointState, 'state', self._on_state, 1)
        else:
            self.create_subscription(PoseStamped, 'tip_pose', self._on_pose, 1)
        self.create_timer(values['diagnostics_period'], self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'tip from {values["tip_source"]}, axial mode {params.axial}; trust {TRUSTED}')

    def _on_pressure(self, msg: Float64MultiArray) -> None:
        try:
            self._pressures = finite_values(msg.data, 'applied pressure', self.model.n_inputs)
        except BridgeError as err:
            self.health.reject('rejected_pressures', str(err))

    def _on_pose(self, msg: PoseStamped) -> None:
        try:
            tip = tip_from_pose(msg, self.base_frame)[0]
        except BridgeError as err:
            self.health.reject('rejected_tips', str(err))
            return
        self._observe(stamp_ns(msg.header.stamp), tip)

    def _on_state(self, msg: JointState) -> None:
        try:
            tip = self.reader.read(msg)[0]
        except BridgeError as err:
            self.health.reject('rejected_tips', str(err))
            return
        self._observe(stamp_ns(msg.header.stamp), tip)

    def _observe(self, t_ns: int, tip: np.ndarray) -> None:
        """Advance the observer to t_ns with the measured tip [m] and the latest applied pressures."""
        p = self._pressures
        if p is None:
            self.stats['waiting_for_pressure'] += 1
            return
        obs = self.observer
        start = time.perf_counter()
        try:
            if self._t_ns is None or not 0 <= t_ns - self._t_ns <= MAX_GAP * 1e9:  # first, a reset or a gap
                self.stats['resets'] += self._t_ns is not None
                self._origin_ns = t_ns
                obs.reset(pressures=p)
                out = obs.update(0.0, tip, p)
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
        msg = self._estimate
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        fill_wrench(msg, out.force, self._zero)
        self.pub.publish(msg)
        self.stats['estimates'] += 1

    def diagnostics_values(self) -> dict[str, object]:
        """The KeyValues of the diagnostics status (also read by tests)."""
        f, s = self.observer.force, self._sensitivity
        return {'trusted_components': TRUSTED, **self.stats, **self.health.values(*REJECT_COUNTERS),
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
