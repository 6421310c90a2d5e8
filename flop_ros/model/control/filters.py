"""Filters of the controllers and the observer: the reference prefilter and the state-variable filter."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flop_ros.model.control._validation import check_positive

Array = NDArray[np.float64]


def prefilter(state: Array | None, dt: float, setpoint: Array, velocity: Array | None, acceleration: Array | None,
              tau: float) -> tuple[Array | None, Array, Array, Array]:
    """The reference (state, x, v, a) of a setpoint.

    Its own derivatives when given (or tau = 0), else the critically damped 2nd-order prefilter
    x'' = w^2 (s - x) - 2 w x' (w = 1/tau [1/s]) with the setpoint held over dt, discretised exactly
    (`_kernels.prefilter_step`: stable at any tick interval); state = the prefilter's (x, v), None = unset.
    """
    if velocity is not None or tau <= 0.0:
        v = np.zeros_like(setpoint) if velocity is None else velocity
        a = np.zeros_like(setpoint) if acceleration is None else acceleration
        return None, setpoint, v, a
    if state is None:
        return np.array([setpoint, np.zeros_like(setpoint)]), setpoint, np.zeros_like(setpoint), np.zeros_like(setpoint)
    w = 1.0 / tau
    x_r, v_r = state
    y = x_r - setpoint
    c = v_r + w * y
    decay = math.exp(-w * dt)
    y_new, v_new = (y + c * dt) * decay, (v_r - w * c * dt) * decay
    x_new = setpoint + y_new
    return np.array([x_new, v_new]), x_new, v_new, -w * w * y_new - 2.0 * w * v_new


def second_order_transition(w: float, zeta: float, dt: float) -> tuple[float, float, float, float]:
    """exp(A dt) of A = [[0, 1], [-w^2, -2 zeta w]] in closed form (under-, critically or over-damped)."""
    sigma = zeta * w
    decay = math.exp(-sigma * dt)
    disc = zeta * zeta - 1.0
    if abs(disc) < 1e-12:
        c, s_over = 1.0, dt  # the limits cos -> 1, sin(w_d t)/w_d -> t
    elif disc < 0.0:
        w_d = w * math.sqrt(-disc)
        c, s_over = math.cos(w_d * dt), math.sin(w_d * dt) / w_d
    else:
        w_d = w * math.sqrt(disc)
        c, s_over = math.cosh(w_d * dt), math.sinh(w_d * dt) / w_d
    return (decay * (c + sigma * s_over), decay * s_over, -decay * w * w * s_over, decay * (c - sigma * s_over))


class StateVariableFilter:
    """Critically damped / Butterworth 2nd-order low-pass with its derivatives, per component.

    x_f'' = w^2 (x - x_f) - 2 zeta w x_f', discretised exactly for a zero-order-held input
    (`second_order_transition`): stable and exact at any step. It gives a consistent filtered
    position, velocity and acceleration of a measured signal. `update` advances; `preview` computes
    the step without keeping it, `commit` keeps the last preview (a caller that may reject the tick).

    Args:
        cutoff: natural frequency w [rad/s].
        damping: zeta (1/sqrt(2): Butterworth).
        size: number of components.
    """

    def __init__(self, cutoff: float, damping: float = 1.0 / math.sqrt(2.0), size: int = 3) -> None:
        check_positive('cutoff', cutoff, allow_zero=False)
        check_positive('damping', damping, allow_zero=False)
        self.cutoff, self.damping, self.size = float(cutoff), float(damping), size
        self._dt = -1.0
        self._phi = (1.0, 0.0, 0.0, 1.0)
        self.x = np.zeros(size)
        self.v = np.zeros(size)
        self.a = np.zeros(size)
        self._init = False
        self._pending: tuple[Array, Array, Array] | None = None

    def reset(self, x: Array) -> None:
        """Start at rest at x."""
        self.x, self.v, self.a = x.astype(float).copy(), np.zeros(self.size), np.zeros(self.size)
        self._init = True

    def preview(self, dt: float, x: Array, restart: bool = False) -> tuple[Array, Array, Array]:
        """(x_f, v_f, a_f) after dt [s] with input x held over the step (restart: at rest at x), not kept."""
        if not self._init or restart:
            zero = np.zeros(self.size)
            self._pending = (np.array(x, dtype=float), zero, zero.copy())
            return self._pending
        w, z = self.cutoff, self.damping
        xs, vs = self.x, self.v
        if dt > 0.0:
            if dt != self._dt:
                self._phi, self._dt = second_order_transition(w, z, dt), dt
            p11, p12, p21, p22 = self._phi
            y = self.x - x
            xs = p11 * y
            xs += x
            xs += p12 * self.v
            vs = p21 * y
            vs += p22 * self.v
        acc = x - xs
        acc *= w * w
        acc -= (2.0 * z * w) * vs
        self._pending = (xs, vs, acc)
        return self._pending

    def commit(self) -> None:
        """Keep the last `preview`."""
        if self._pending is not None:
            self.x, self.v, self.a = self._pending
            self._init = True
            self._pending = None

    def update(self, dt: float, x: Array) -> tuple[Array, Array, Array]:
        """Advance by dt [s] with input x (held over the step); returns (x_f, v_f, a_f)."""
        out = self.preview(dt, x)
        self.commit()
        return out
