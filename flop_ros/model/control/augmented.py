"""The Eq. 23 core: the model's input matrices and the augmented solve.

    [ M(q)   -C_p  -C_f  -C_tau ] [ q_ddot; p; f; tau ] = [ h(q, q_dot); B ]
    [      A1           A2      ]

M q_ddot = h + C_p p + C_f f + C_tau tau is the Ritz EOM (Eq. 19, `RitzSystem.evaluate`); Q is linear in
the loads vector, so every input matrix is exact (`ModelTerms`). `augmented_solve` solves the square
system; `bounded` solves the task rows with bounded inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.dynamics import RitzSystem
from flop_ros.model.errors import ConfigError

Array = NDArray[np.float64]


def augmented_solve(M: ArrayLike, h: ArrayLike, B_inputs: ArrayLike, A1: ArrayLike, A2: ArrayLike,
                    b: ArrayLike) -> tuple[Array, Array]:
    """Solve the square augmented system of Eq. 23 for the accelerations and the inputs.

    [[M, -B_inputs], [A1, A2]] [q_ddot; u] = [h; b], i.e. M q_ddot = h + B_inputs u together with
    the task rows A1 q_ddot + A2 u = b.

    Args:
        M: mass matrix M(q), shape (n_q, n_q) [kg].
        h: the EOM's force without the inputs in `u`, shape (n_q,) [N].
        B_inputs: input matrix [C_p C_f C_tau] (or the columns of the unknown inputs only),
            shape (n_q, n_u) [N per input unit].
        A1: task rows on q_ddot, shape (n_u, n_q).
        A2: task rows on the inputs, shape (n_u, n_u).
        b: desired / known values, shape (n_u,).

    Returns:
        (q_ddot, u), shapes (n_q,) [m/s^2] and (n_u,).

    Raises:
        ConfigError: inconsistent shapes.
        numpy.linalg.LinAlgError: the augmented matrix is singular (the task does not determine u).

    Examples:
        Forward simulation: A1 = 0, A2 = I, b = u gives q_ddot = M^-1 (h + B u). Estimation of the
        tip force with p, tau known (moved into h): B_inputs = C_f, A1 = tip rows, A2 = 0,
        b = the tip acceleration.
    """
    m_arr, h_arr = np.asarray(M, dtype=float), np.asarray(h, dtype=float)
    b_in, a1 = np.asarray(B_inputs, dtype=float), np.asarray(A1, dtype=float)
    a2, rhs_b = np.asarray(A2, dtype=float), np.asarray(b, dtype=float)
    n_q = h_arr.shape[0]
    n_u = rhs_b.shape[0]
    if (m_arr.shape != (n_q, n_q) or b_in.shape != (n_q, n_u) or a1.shape != (n_u, n_q)
            or a2.shape != (n_u, n_u) or h_arr.ndim != 1 or rhs_b.ndim != 1):
        msg = (f'augmented_solve: inconsistent shapes M {m_arr.shape}, h {h_arr.shape}, B_inputs {b_in.shape}, '
               f'A1 {a1.shape}, A2 {a2.shape}, b {rhs_b.shape}')
        raise ConfigError(msg)
    lhs = np.block([[m_arr, -b_in], [a1, a2]])
    sol = np.linalg.solve(lhs, np.concatenate([h_arr, rhs_b]))
    return sol[:n_q], sol[n_q:]


@dataclass(frozen=True)
class InputTerms:
    """M, h and the input matrices of Eq. 23 at one state (`ModelTerms.at`).

    Attributes:
        mass: M(q), shape (n_q, n_q) [kg].
        h: Q(q, v, known loads) without the inputs of the requested matrices, shape (n_q,) [N].
        pressure: C_p = dQ/dp, shape (n_q, 3 n_modules) [N/Pa] (None when not requested).
        force: C_f = dQ/df_tip, shape (n_q, 3) [N/N] (None when not requested).
        loads: the loads vector h was evaluated with, shape (n_loads,).
        zero_load_force: Q(q, v) with every load zero (weight and internal forces only), shape (n_q,) [N].
        inputs: B = dQ/dloads (`RitzSystem.force_and_inputs`), shape (n_q, n_loads).
    """

    mass: Array
    h: Array
    pressure: Array | None
    force: Array | None
    loads: Array
    zero_load_force: Array | None = None
    inputs: Array | None = None


class ModelTerms:
    """The nominal model's M, h, C_p and C_f, by exact differences of `RitzSystem.evaluate`.

    Q(q, v, loads) is linear in the loads vector (DESIGN.md; `RitzSystem.loads`), and the loads
    vector is linear in (p, f, tau). Both maps are read once from `RitzSystem.loads`, so this class
    does not assume the layout of the loads vector. `at` takes M, Q at zero loads and B = dQ/dloads
    from one compiled pass (`RitzSystem.force_and_inputs`, no Gauss-point gradients), then
    h = Q0 + B loads(known inputs), C_p = B dloads/dp, C_f = B dloads/df (~25 us per tick for one
    module instead of 1 + 3 n_modules full evaluations).

    Args:
        system: the nominal model.

    Attributes:
        system: the model.
        tip: slice of q holding the tip node (`Series.node_index` of the last module's last node).
        n_inputs: 3 n_modules.
    """

    def __init__(self, system: RitzSystem) -> None:
        self.system = system
        self.n_inputs = 3 * system.n_modules
        self.tip = system.series.node_index(system.n_modules - 1, system.points_per_module - 1)
        zero_p, z3 = np.zeros(self.n_inputs), np.zeros(3)
        base = system.loads(zero_p, z3, z3)
        if np.any(base != 0.0):
            msg = 'RitzSystem.loads(0, 0, 0) is not zero: the loads vector is not linear in the inputs'
            raise ConfigError(msg)
        eye_p, eye3 = np.eye(self.n_inputs), np.eye(3)
        self.per_pressure = np.column_stack([system.loads(eye_p[i], z3, z3) for i in range(self.n_inputs)])
        self.per_force = np.column_stack([system.loads(zero_p, eye3[i], z3) for i in range(3)])
        self.per_torque = np.column_stack([system.loads(zero_p, z3, eye3[i]) for i in range(3)])
        self._p_rows = np.flatnonzero(np.any(self.per_pressure != 0.0, axis=1))
        self._f_rows = np.flatnonzero(np.any(self.per_force != 0.0, axis=1))
        # the loads entry of each module's axial pressure force: all three chambers load it equally
        axial = []
        for k in range(system.n_modules):
            block = self.per_pressure[:, 3 * k:3 * k + 3]
            hits = np.flatnonzero((block[:, 0] > 0.0) & np.all(block == block[:, :1], axis=1))
            if hits.shape[0] != 1:
                msg = f'cannot identify the axial pressure-force entry of module {k} in RitzSystem.loads'
                raise ConfigError(msg)
            axial.append(int(hits[0]))
        self.axial_load_rows = np.array(axial, dtype=np.intp)

    def loads(self, pressures: Array, tip_force: Array, tip_torque: Array) -> Array:
        """The loads vector of `RitzSystem.loads` from (p [Pa], f [N], tau [N m]), by the linear maps."""
        out: Array = self.per_pressure @ pressures + self.per_force @ tip_force + self.per_torque @ tip_torque
        return out

    def at(self, q: Array, v: Array, pressures: Array | None = None, tip_force: Array | None = None,
           tip_torque: Array | None = None, want_pressure: bool = False, want_force: bool = False) -> InputTerms:
        """M, h and the requested input matrices at (q, v).

        Args:
            q, v: state, shape (n_q,) [m], [m/s].
            pressures, tip_force, tip_torque: known inputs included in h (None = 0).
            want_pressure: also C_p (then the pressures are not included in h).
            want_force: also C_f (then the tip force is not included in h).

        Returns:
            The terms.

        Raises:
            DynamicsError: the EOM is undefined at q.
        """
        p = np.zeros(self.n_inputs) if (pressures is None or want_pressure) else pressures
        f = np.zeros(3) if (tip_force is None or want_force) else tip_force
        tau = np.zeros(3) if tip_torque is None else tip_torque
        base = self.loads(p, f, tau)
        # one compiled pass: M, Q at zero loads and B = dQ/dloads (Q is linear in the loads vector)
        mass, q0, b_loads = self.system.force_and_inputs(q, v)
        h = q0 + b_loads @ base
        c_p = b_loads[:, self._p_rows] @ self.per_pressure[self._p_rows] if want_pressure else None
        c_f = b_loads[:, self._f_rows] @ self.per_force[self._f_rows] if want_force else None
        return InputTerms(mass=mass, h=h, pressure=c_p, force=c_f, loads=base, zero_load_force=q0, inputs=b_loads)
