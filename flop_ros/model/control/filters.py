"""Filters of the controllers and the observer: the reference prefilter and the state-variable filter."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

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


class StateVariableFilter:
    """Critically damped / Butterworth 2nd-order low-pass with its derivatives, per component.

    x_f'' = w^2 (x - x_f) - 2 zeta w x_f', discretised exactly for a zero-order-held input. It gives a
    consistent filtered position, velocity and acceleration of a measured signal.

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
        self._phi = np.eye(2)
        self._gam = np.zeros(2)
        self.x = np.zeros(size)
        self.v = np.zeros(size)
        self.a = np.zeros(size)
        self._init = False

    def reset(self, x: Array) -> None:
        """Start at rest at x."""
        self.x, self.v, self.a = x.astype(float).copy(), np.zeros(self.size), np.zeros(self.size)
        self._init = True

    def update(self, dt: float, x: Array) -> tuple[Array, Array, Array]:
        """Advance by dt [s] with input x (held over the step); returns (x_f, v_f, a_f)."""
        if not self._init:
            self.reset(x)
            return self.x, self.v, self.a
        if dt != self._dt:
            w, z = self.cutoff, self.damping
            a_mat = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
            big = np.zeros((3, 3))
            big[:2, :2] = a_mat * dt
            big[1, 2] = w * w * dt
            e = expm(big)
            self._phi, self._gam, self._dt = e[:2, :2], e[:2, 2], dt
        if dt > 0.0:
            xs = self._phi[0, 0] * self.x + self._phi[0, 1] * self.v + self._gam[0] * x
            vs = self._phi[1, 0] * self.x + self._phi[1, 1] * self.v + self._gam[1] * x
            self.x, self.v = xs, vs
        w, z = self.cutoff, self.damping
        self.a = w * w * (x - self.x) - 2.0 * z * w * self.v
        return self.x, self.v, self.a
