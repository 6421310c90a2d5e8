"""What the tip task knows about its command path: the actuator lag, the command delay and a disturbance.

`CommandPath` is the part of `TipController`'s law that sits around the Eq. 23 solve (docs/control.md):

- the pressures behind the actuator's first-order lag (time constant tau, the driver's
  `actuator_time_constant`) are states of the law: p_e, the applied pressure at the instant the next
  command takes effect, is propagated from the commands sent, exactly over each period T
  (p <- p + (1 - e^(-T/tau)) (u - p));
- the command delay d (0 in lockstep, about one period otherwise) is bridged by prediction: the state
  measured at t is stepped with the law's own model to t + d under the pressures in flight, and Eq. 23
  is solved at that predicted state;
- the lag is inverted: Eq. 23 gives the pressures p* the task needs, and the command is the one that
  moves the lagged pressure the fraction `lag_compensation` of the way to p* within the period,
  u = p_e + lag_compensation (p* - p_e) / (1 - e^(-T/tau)), clipped to the bounds (so the pressure
  state always follows what the chambers can do: anti-windup of the lag inversion);
- the tip-force disturbance estimate f_d (a disturbance observer on the tip task): every tick the
  model predicts the tip velocity one period ahead with f_d in its loads; the measured tip velocity's
  deviation from that prediction is the impulse of the unmodelled force, f_d += L G^-1 (v_tip - v_pred)
  with G = the tip-velocity response to a unit tip force over the period. f_d is fed forward to Eq. 23 as
  a known tip force; it absorbs model error too (the model's E scale), which is what a disturbance
  estimate is for.

Units: SI throughout (m, s, N, Pa); positions in `flop_base`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flop_ros.model.dynamics import DynamicsError, RitzDynamics, RitzSystem

Array = NDArray[np.float64]

#: a tick whose period differs from the last one by more than this fraction skips the disturbance update
PERIOD_TOLERANCE = 0.25
#: the lag compensation is scaled by this while Eq. 23 holds a chamber on a bound (the task then acts through
#: the others alone, coupled to the axial mode: deadbeat there rings at ~35 Hz, 0.6 of it is quiet)
SATURATED_COMPENSATION = 0.6
#: per tick, the assumed hold time of a command relaxes by this factor toward the current period (~50 ticks)
HOLD_RELAXATION = 0.98
#: bound on the disturbance estimate [N] per component (the driver's force_max is 2 N)
DISTURBANCE_LIMIT = 2.0


class CommandPath:
    """The lagged pressures, the delay prediction and the tip disturbance estimate of one controller.

    Args:
        system: the law's model (its robot, form and damping are stepped for the predictions).
        lower, upper: the command bounds [Pa], shape (n_in,).
        time_constant: the actuator's first-order lag tau [s] (0: none).
        delay: the command delay d [s] from a state's instant to its command taking effect.
        lag_compensation: fraction of the way to the Eq. 23 pressures the lagged pressure is moved
            within one period (0: no compensation, the command is the Eq. 23 pressure; 1: deadbeat).
        disturbance_gain: L of the disturbance update per tick (0: no estimate; 1: deadbeat).
        tip: slice of q of the tip.

    Attributes:
        pressure: the applied pressure estimate at the instant of the latest state [Pa].
        pressure_effect: ... at the instant the next command takes effect [Pa].
        disturbance: the tip force estimate f_d [N], shape (3,).
    """

    def __init__(self, system: RitzSystem, lower: Array, upper: Array, time_constant: float, delay: float,
                 lag_compensation: float, disturbance_gain: float, tip: slice) -> None:
        self.system = system
        self.lower, self.upper = lower, upper
        self.time_constant = time_constant
        self.delay = delay
        self.lag_compensation = lag_compensation
        self.disturbance_gain = disturbance_gain
        self.tip = tip
        # one (L-stable) step per prediction: a tick must stay well inside the control period
        self.dynamics = RitzDynamics(system.robot, system.points_per_module, shear=system.shear,
                                     damping=system.damping, max_substep=None)
        self._gain_inverse: Array | None = None
        self._gain_period = 0.0
        self.reset(0.5 * (lower + upper))

    def reset(self, pressures: Array) -> None:
        """Start from rest at `pressures` [Pa] (applied, as the command), no disturbance, no prediction."""
        self.pressure = np.clip(pressures, self.lower, self.upper).astype(float)
        self.pressure_effect = self.pressure.copy()
        self.disturbance = np.zeros(3)
        self._command: Array | None = None
        self._predicted_v: Array | None = None
        self._period: float | None = None
        self._hold: float | None = None

    def restore(self, pressure: Array, pressure_effect: Array, disturbance: Array, period: float | None) -> None:
        """Undo `before_solve` of a tick that was held (its command was not sent)."""
        self.pressure, self.pressure_effect, self.disturbance, self._period = pressure, pressure_effect, \
            disturbance, period

    @property
    def last_command(self) -> Array | None:
        """The last command committed [Pa] (None since the reset)."""
        return self._command

    @property
    def period(self) -> float | None:
        """The last measured period [s] (None before the second tick)."""
        return self._period

    def _lag(self, interval: float) -> float:
        """The fraction of the way to the command the lagged pressure moves in `interval` [s]."""
        if self.time_constant <= 0.0:
            return 1.0
        return -math.expm1(-max(interval, 0.0) / self.time_constant)

    def _step(self, q: Array, v: Array, interval: float, pressures: Array) -> tuple[Array, Array] | None:
        """The law's model from (q, v) over `interval` [s] under `pressures` and the disturbance (None: failed)."""
        dyn = self.dynamics
        try:
            dyn.reset(q, v)
            dyn.step(interval, pressures, self.disturbance)
        except DynamicsError:
            return None
        if dyn.status == 'failed':
            return None
        return dyn.q.copy(), dyn.v.copy()

    def before_solve(self, dt: float, q: Array, v: Array) -> tuple[Array, Array]:
        """A new state dt [s] after the last tick's: propagate the pressures, update f_d, predict the state.

        Returns:
            The state at the instant this tick's command takes effect (the measured one without delay).
        """
        if self._command is not None and dt > 0.0:
            u, p_eff = self._command, self.pressure_effect
            d = min(self.delay, dt)
            # the last command acts from its effect instant on: the state now came dt - d after it
            self.pressure = p_eff + self._lag(dt - d) * (u - p_eff)
            self.pressure_effect = p_eff + self._lag(dt) * (u - p_eff)
            if self._predicted_v is not None and self._period is not None and \
                    abs(dt - self._period) <= PERIOD_TOLERANCE * self._period:
                g_inv = self._response_inverse(q, dt)
                if g_inv is not None:
                    innovation = v[self.tip] - self._predicted_v
                    self.disturbance = np.clip(self.disturbance + self.disturbance_gain * (g_inv @ innovation),
                                               -DISTURBANCE_LIMIT, DISTURBANCE_LIMIT)
            self._period = dt
            # how long a command may stay in force: the longest recent period, relaxing toward the current
            # one (missed periods hold a command for several; the lead must not overdrive it then)
            self._hold = dt if self._hold is None else max(dt, HOLD_RELAXATION * self._hold)
        self._predicted_v = None
        if self.delay <= 0.0:
            return q, v
        # over the delay the pressure moves from its value now to its value at the effect instant
        predicted = self._step(q, v, self.delay, 0.5 * (self.pressure + self.pressure_effect))
        if predicted is None:
            return q, v
        if self._period is not None and self.delay >= self._period:
            # the next state comes before this command acts: the delay prediction is the next tip velocity's
            self._predicted_v = predicted[1][self.tip].copy()
        return predicted

    def command(self, target: Array) -> Array:
        """The command [Pa] that moves the lagged pressure toward the Eq. 23 pressures `target` within a period."""
        period = self._hold
        if self.time_constant <= 0.0 or self.lag_compensation <= 0.0 or period is None:
            return np.clip(target, self.lower, self.upper)
        span = self.upper - self.lower
        inside = (target > self.lower + 1e-6 * span) & (target < self.upper - 1e-6 * span)
        # a chamber Eq. 23 holds on a bound is commanded the bound (the lag takes it there without a lead);
        # with one on a bound the task acts through fewer chambers, and the others' lead is softened
        compensation = self.lag_compensation * (1.0 if inside.all() else SATURATED_COMPENSATION)
        gain = np.where(inside, max(compensation / self._lag(period), 1.0), 1.0)
        out: Array = np.clip(self.pressure_effect + gain * (target - self.pressure_effect), self.lower, self.upper)
        return out

    def after_solve(self, q: Array, v: Array, command: Array) -> None:
        """Commit the command sent for the state (q, v) and predict the tip velocity one period ahead."""
        self._command = command.copy()
        period = self._period
        if self.disturbance_gain <= 0.0 or period is None or self.delay >= period:
            return  # (a delay of a period or more: `before_solve` predicted the next tip velocity)
        d = min(self.delay, period)
        p_now, p_eff = self.pressure, self.pressure_effect
        p_next = p_eff + self._lag(period - d) * (command - p_eff)
        # the mean applied pressure over the period: in flight until the effect instant, then toward the command
        mean = (d * 0.5 * (p_now + p_eff) + (period - d) * 0.5 * (p_eff + p_next)) / period
        predicted = self._step(q, v, period, mean)
        self._predicted_v = None if predicted is None else predicted[1][self.tip].copy()

    def _response_inverse(self, q: Array, period: float) -> Array | None:
        """G^-1: G the tip-velocity change per unit tip force over `period` (from the model at q, kept)."""
        if self._gain_inverse is not None and abs(period - self._gain_period) <= PERIOD_TOLERANCE * period:
            return self._gain_inverse
        zero = np.zeros_like(q)
        base = self.system.evaluate(q, zero, self.system.loads(self.pressure))
        columns = []
        for c in range(3):
            force = np.zeros(3)
            force[c] = 1.0
            shifted = self.system.evaluate(q, zero, self.system.loads(self.pressure, force))
            columns.append(np.linalg.solve(base.mass, shifted.force - base.force)[self.tip])
        gain = np.column_stack(columns) * period
        try:
            self._gain_inverse = np.asarray(np.linalg.inv(gain), dtype=np.float64)
        except np.linalg.LinAlgError:
            return None
        self._gain_period = period
        return self._gain_inverse
