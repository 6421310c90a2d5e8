"""The Ritz EOM linearised at rest for a task, and the task's transmission zeros (minimum phase or not)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import eig

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TaskLinearisation:
    """The Ritz EOM linearised at rest, M dq_dd = K dq + D dq_d + C_p P db, for a task's input directions.

    Attributes:
        q: the equilibrium, shape (n_q,) [m].
        mass: M, shape (n_q, n_q) [kg]; stiffness: K = dQ/dq [N/m]; damping: D = dQ/dq_dot = -C [N s/m].
        pressure: C_p, shape (n_q, n_in) [N/Pa].
        directions: P, the pressure change per unit task acceleration, shape (n_in, n_task) [Pa s^2/m].
    """

    q: Array
    mass: Array
    stiffness: Array
    damping: Array
    pressure: Array
    directions: Array

    def static_gain(self, rows: Array) -> Array:
        """The static change of `rows` q per unit task input, rows K^-1 C_p P, shape (n_rows, n_task)."""
        out: Array = rows @ np.linalg.solve(-self.stiffness, self.pressure @ self.directions)
        return out


def transmission_zeros(lin: TaskLinearisation, rows: ArrayLike) -> NDArray[np.complex128]:
    """Transmission zeros [rad/s] from the task inputs (`TaskLinearisation.directions`) to `rows` q.

    The finite generalised eigenvalues s of the Rosenbrock pencil [[A - s I, B], [C, 0]] with the
    state (q, q_dot), A = [[0, I], [M^-1 K, M^-1 D]], B = [0; M^-1 C_p P], C = [rows, 0]. Exact
    inversion of the task (Eq. 23) makes them closed-loop poles of the free coordinates, so the
    task must have none in the right half-plane. Largest real part first.
    """
    c_rows = np.atleast_2d(np.asarray(rows, dtype=float))
    n = lin.q.shape[0]
    m_inv = np.linalg.inv(lin.mass)
    b_in = m_inv @ lin.pressure @ lin.directions
    n_u, n_y = b_in.shape[1], c_rows.shape[0]
    pencil = np.zeros((2 * n + n_y, 2 * n + n_u))
    pencil[:n, n:2 * n] = np.eye(n)
    pencil[n:2 * n, :n], pencil[n:2 * n, n:2 * n] = m_inv @ lin.stiffness, m_inv @ lin.damping
    pencil[n:2 * n, 2 * n:] = b_in
    pencil[2 * n:, :n] = c_rows
    weight = np.zeros_like(pencil)
    weight[:2 * n, :2 * n] = np.eye(2 * n)
    vals = eig(pencil, weight, right=False)
    vals = vals[np.isfinite(vals)]
    out: NDArray[np.complex128] = vals[np.argsort(-vals.real)]
    return out
