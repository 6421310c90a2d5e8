"""Nonlinear control and observation with the unified form of Eq. 23 (Sec. IV of the paper).

Eq. 23 appends the inputs to the Ritz EOM (Eq. 19) as unknowns and closes the system with task rows,

    [ M(q)   -C_p  -C_f  -C_tau ] [ q_ddot ]   [ h(q, q_dot) ]
    [      A1           A2      ] [  p     ] = [      B      ]
                                  [  f     ]
                                  [  tau   ]

where M q_ddot = h + C_p p + C_f f + C_tau tau is the Ritz EOM (`RitzSystem.evaluate`: Q = h + C u is
linear in the loads vector, so every input matrix is an exact difference of two evaluations), p the
chamber pressures [Pa], f and tau the tip force [N] and torque [N m] in `flop_base`. The paper
integrates the augmented system twice and differentiates the inputs back out; here the algebraic
system is solved directly at every tick, which is the same thing without the two numerical
differentiations:

- forward simulation: A1 = 0, A2 = I, B = the inputs (`augmented_solve` reproduces M^-1 Q);
- tip-position control: A1 = tip-acceleration rows, B = desired tip acceleration + PID (`TipController`);
- configuration control: A1 = rows of any other node (`ControllerParams.node`) only where that is
  minimum phase (module tips); a mid point or a junction has right-half-plane zeros (one module's mid
  point +147 rad/s), so exact inversion is refused and `ConfigurationController` keeps A1 on the tip
  and maps the node setpoint onto it through the model's statics (B = the tip's reference + PID);
- tip-force control for a known position profile: position rows plus the force fixed to the
  desired force + PID on the force error (`ControllerParams.mode = 'force'`);
- shape-based tip-force estimation: p and tau known, f unknown, A1 = tip rows with B = the measured
  tip acceleration + PD stabilisation (`ForceObserver`; the axial row identifies the Young's modulus
  scale from the stretch under the known pressures).

Pneumatic chambers only push, so control solves the task rows as a bounded least-squares problem
(`bounded_task_solve`): pressures stay in [p_min, p_max], the common-mode pressure of every module
is an extra (soft) row, a small Tikhonov term keeps the problem well posed, and the task residual
tells whether the demanded acceleration was reachable ("feasible") instead of raising. Three
pressures per module leave no freedom for full 3D tip control near the rest height (the common
mode sets the height), hence the default task is x, y of the tip plus the common-mode row.

Robustness (DESIGN.md model notes): the controller inverts its nominal model at the measured state,
so a model stiffer than the plant leaves a negative stiffness (K_model - K_plant) in the loop. With
the common-mode row the stiff axial direction is not inverted at all (it is left to the plant's own
elasticity). Laterally the inversion cancels the tip node's whole generalised elastic force, which
is balanced by the pressure's (1.7 N at a 5 mm deflection: ~350 N/m, not the 73 N/m tip stiffness),
so a 10 % stiffness error leaves about 0.1 * 1.74 N / 5 mm / 13.7 g = (50 rad/s)^2 of negative
stiffness in the task: three closed-loop poles at 30 rad/s (kp = 2700 1/s^2) go unstable with the
plant 10 % softer, at 40 rad/s the circle error is 0.48 mm. The default design puts the poles at
50 rad/s (kp = 7500 1/s^2, kd = 150 1/s, ki = 125000 1/s^3): 0.24 mm with +-10 % stiffness; the
upper limit is the pressure lag: with a 20 ms lag the loop starts to ring near 66 rad/s and is
unstable at 70 rad/s, so 50 rad/s leaves ~30 % margin on both sides (bench/control.py). Evaluating
the model at the reference instead (to keep the arm's own stiffness in the loop) was tried and is
unstable with the lag: the interior node is fed back through the lagged pressures.

Units: SI throughout (m, s, N, N m, Pa); positions in `flop_base` (DESIGN.md section 2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import eig, expm
from scipy.optimize import lsq_linear

from flop_ros.model.dynamics import RitzDynamics, RitzSystem
from flop_ros.model.errors import ConfigError
from flop_ros.model.manipulator import Manipulator
from flop_ros.model.params import ModuleParams

Array = NDArray[np.float64]
AntiWindup = Literal['freeze', 'back_calculation', 'none']
ControlMode = Literal['position', 'force']
AxialMode = Literal['stiffness', 'internal', 'decoupled', 'coupled']
_AXES = 'xyz'
#: bounds of the identified Young's modulus scale E_plant / E_model (`ForceObserver`, 'stiffness' mode)
SCALE_RANGE = (0.5, 2.0)


# --- Eq. 23: the augmented core ------------------------------------------------------------------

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
class BoundedSolution:
    """Result of the bounded Eq. 23 task solve (`bounded_task_solve`).

    Attributes:
        inputs: the bounded inputs u (pressures), shape (n_u,) [Pa].
        acceleration: q_ddot of the model under u, shape (n_q,) [m/s^2].
        task_residual: A1 q_ddot - b per task row, shape (n_task,) [m/s^2].
        residual: |task_residual| (2-norm) [m/s^2].
        extra_residual: extra rows (common mode) E u - e, shape (n_extra,) [their units, Pa].
        at_lower, at_upper: which inputs sit on a bound, shape (n_u,) (bool).
        saturated: any input on a bound.
        feasible: residual <= the tolerance: the task rows were met within the bounds.
        iterations: active-set iterations (0: the unconstrained solution was inside the bounds).
    """

    inputs: Array
    acceleration: Array
    task_residual: Array
    residual: float
    extra_residual: Array
    at_lower: NDArray[np.bool_]
    at_upper: NDArray[np.bool_]
    saturated: bool
    feasible: bool
    iterations: int


def bounded_lsq(A: ArrayLike, b: ArrayLike, lower: ArrayLike, upper: ArrayLike, x0: ArrayLike | None = None,
                max_iter: int = 100) -> tuple[Array, int]:
    """Minimise |A x - b|^2 subject to lower <= x <= upper by a primal active-set method.

    Meant for the few inputs of a tick (3 per module); A must have full column rank (add Tikhonov
    rows). Warm-started from x0 (clipped), it usually needs one or two iterations. If the active
    set cycles it falls back to scipy.optimize.lsq_linear (bounded-variable least squares).

    Args:
        A: shape (m, n); b: shape (m,); lower, upper: bounds, shape (n,) (lower <= upper).
        x0: start, shape (n,); None starts from the clipped unconstrained solution.
        max_iter: active-set iterations before the fallback.

    Returns:
        (x, iterations), x of shape (n,) inside the bounds.
    """
    a_mat, rhs = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    n = a_mat.shape[1]
    hess = a_mat.T @ a_mat
    grad0 = a_mat.T @ rhs
    x_free = np.linalg.solve(hess, grad0)
    if np.all(x_free >= lo) and np.all(x_free <= hi):
        return x_free, 0  # the unconstrained minimiser is inside: the common case
    x = np.clip(x_free if x0 is None else np.asarray(x0, dtype=float), lo, hi)
    width = np.maximum(hi - lo, 1e-300)
    state = np.zeros(n, dtype=np.int8)  # -1 on the lower bound, +1 on the upper one, 0 free
    state[x <= lo] = -1
    state[x >= hi] = 1
    scale = float(np.max(np.abs(np.diag(hess)))) * float(np.max(width)) + float(np.max(np.abs(grad0))) + 1e-300
    for it in range(1, max_iter + 1):
        free = state == 0
        trial = np.where(state < 0, lo, np.where(state > 0, hi, x))
        if np.any(free):
            fixed = ~free
            rhs_f = grad0[free] - hess[np.ix_(free, fixed)] @ trial[fixed]
            trial[free] = np.linalg.solve(hess[np.ix_(free, free)], rhs_f)
        inside = (trial >= lo - 1e-12 * width) & (trial <= hi + 1e-12 * width)
        if np.all(inside):
            x = np.clip(trial, lo, hi)
            g = hess @ x - grad0  # gradient of |Ax - b|^2 / 2
            # KKT: on the lower bound the gradient must be >= 0, on the upper one <= 0
            wrong = np.where(state < 0, -g, np.where(state > 0, g, 0.0))
            j = int(np.argmax(wrong))
            if wrong[j] <= 1e-12 * scale:
                return x, it
            state[j] = 0
        else:
            d = trial - x
            with np.errstate(divide='ignore', invalid='ignore'):
                steps = np.where(d < 0, (lo - x) / d, np.where(d > 0, (hi - x) / d, np.inf))
            steps = np.where(free, steps, np.inf)
            j = int(np.argmin(steps))
            alpha = float(min(1.0, max(0.0, steps[j])))
            x = np.clip(x + alpha * d, lo, hi)
            state[j] = -1 if d[j] < 0 else 1
            x[j] = lo[j] if d[j] < 0 else hi[j]
    res = lsq_linear(a_mat, rhs, bounds=(lo, hi), method='bvls')
    return np.clip(np.asarray(res.x, dtype=float), lo, hi), max_iter


def bounded_task_solve(M: ArrayLike, h: ArrayLike, B_inputs: ArrayLike, A1: ArrayLike, b: ArrayLike,
                       lower: ArrayLike, upper: ArrayLike, extra_rows: ArrayLike | None = None,
                       extra_rhs: ArrayLike | None = None, extra_weights: ArrayLike | None = None,
                       tikhonov: float = 1e-4, u_ref: ArrayLike | None = None, u0: ArrayLike | None = None,
                       feasibility_tol: float = 0.02) -> BoundedSolution:
    """Eq. 23 for control with bounded inputs: the task rows in the least-squares sense.

    The inputs u (pressures) are the unknowns; eliminating q_ddot = M^-1 (h + B u) from the task
    rows A1 q_ddot = b gives G u = b - A1 M^-1 h with G = A1 M^-1 B. Each task row is scaled to unit
    norm (its residual then reads in input units, Pa), the extra rows (e.g. the common-mode pressure
    mean(p_k) = c_k of every module) enter with their weights, and tikhonov * (u - u_ref) makes
    the problem strictly convex:

        min |N (G u - r)|^2 + |W (E u - e)|^2 + tikhonov^2 |u - u_ref|^2   s.t.  lower <= u <= upper.

    Keep the extra weights small (0.01): the task rows win whenever the bounds force a compromise,
    and an exactly determined interior task meets every row regardless of the weights.

    Args:
        M: mass matrix, shape (n_q, n_q) [kg].
        h: EOM force without the unknown inputs, shape (n_q,) [N].
        B_inputs: input matrix of u, shape (n_q, n_u) [N/Pa].
        A1: task rows, shape (n_task, n_q); b: desired task accelerations, shape (n_task,) [m/s^2].
        lower, upper: input bounds, shape (n_u,) [Pa].
        extra_rows: E, shape (n_extra, n_u); extra_rhs: e, shape (n_extra,); extra_weights: W, shape (n_extra,).
        tikhonov: weight of the regularisation (dimensionless, on input units).
        u_ref: regularisation target, shape (n_u,); default the middle of the bounds.
        u0: warm start (the previous solution), shape (n_u,).
        feasibility_tol: largest task residual [m/s^2] still reported as feasible.

    Returns:
        The solution; an unreachable task is reported (feasible False, the residual) and never raises.
    """
    m_arr, h_arr = np.asarray(M, dtype=float), np.asarray(h, dtype=float)
    b_in, a1, rhs = np.asarray(B_inputs, dtype=float), np.atleast_2d(np.asarray(A1, dtype=float)), \
        np.atleast_1d(np.asarray(b, dtype=float))
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    n_u = b_in.shape[1]
    sol = np.linalg.solve(m_arr, np.column_stack([b_in, h_arr]))
    gain = a1 @ sol[:, :n_u]  # G = A1 M^-1 B
    drift = a1 @ sol[:, n_u]  # A1 M^-1 h
    target = rhs - drift
    norms = np.linalg.norm(gain, axis=1)
    norms = np.where(norms > 0.0, norms, 1.0)
    rows, rhs_rows = [gain / norms[:, None]], [target / norms]
    if extra_rows is not None:
        e_rows = np.atleast_2d(np.asarray(extra_rows, dtype=float))
        e_rhs = np.atleast_1d(np.asarray(extra_rhs, dtype=float))
        w = np.ones(e_rows.shape[0]) if extra_weights is None else np.broadcast_to(
            np.asarray(extra_weights, dtype=float), (e_rows.shape[0],))
        rows.append(w[:, None] * e_rows)
        rhs_rows.append(w * e_rhs)
    else:
        e_rows, e_rhs = np.zeros((0, n_u)), np.zeros(0)
    ref = 0.5 * (lo + hi) if u_ref is None else np.asarray(u_ref, dtype=float)
    rows.append(tikhonov * np.eye(n_u))
    rhs_rows.append(tikhonov * ref)
    u, iterations = bounded_lsq(np.vstack(rows), np.concatenate(rhs_rows), lo, hi, u0)
    task_res = gain @ u - target
    residual = float(np.linalg.norm(task_res))
    span = np.maximum(hi - lo, 1e-300)
    at_lo, at_hi = u <= lo + 1e-9 * span, u >= hi - 1e-9 * span
    qdd = sol[:, n_u] + sol[:, :n_u] @ u
    return BoundedSolution(inputs=u, acceleration=qdd, task_residual=task_res, residual=residual,
                           extra_residual=e_rows @ u - e_rhs, at_lower=at_lo, at_upper=at_hi,
                           saturated=bool(np.any(at_lo | at_hi)), feasible=residual <= feasibility_tol,
                           iterations=iterations)


# --- the model's input matrices ------------------------------------------------------------------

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


def _axes_indices(axes: str, name: str) -> NDArray[np.intp]:
    if not axes or any(a not in _AXES for a in axes) or len(set(axes)) != len(axes):
        msg = f'`{name}` must be a non-empty string of distinct letters from "xyz", got {axes!r}'
        raise ConfigError(msg)
    return np.array(sorted(_AXES.index(a) for a in axes), dtype=np.intp)


def _check_positive(name: str, value: float, allow_zero: bool = True) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)):
        kind = 'non-negative' if allow_zero else 'positive'
        msg = f'`{name}` must be a finite {kind} number, got {value!r}'
        raise ConfigError(msg)


# --- the tip controller --------------------------------------------------------------------------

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


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of `TipController` (SI units).

    Gains act on the task error e = x_ref - x of the controlled node in `flop_base`:
    a_des = a_ref + kd e_dot + kp e + ki int(e) dt. The defaults put the three closed-loop poles of
    the feedback-linearised error at 50 rad/s (kp = 3 w^2, kd = 3 w, ki = w^3): above the negative
    stiffness a 10 % too stiff model leaves (about (50 rad/s)^2 in the tip task, see the module
    docstring) and below the ~66 rad/s where a 20 ms pressure lag makes the loop ring.

    Attributes:
        kp: proportional gain [1/s^2].
        kd: derivative gain [1/s].
        ki: integral gain [1/s^3].
        p_min, p_max: pressure bounds [Pa] (chambers only push: p_min >= 0 by default).
        axes: commanded components of the node, e.g. 'xy' (default) or 'xyz'.
        common_mode: mean chamber pressure per module [Pa] (a float for every module or one per
            module) held by the extra rows mean(p_k) = c_k; None drops the rows (e.g. for axes 'xyz').
        common_mode_weight: weight of the common-mode rows relative to the normalised task rows.
        regularization: Tikhonov weight on p - p_ref (p_ref = the common mode, else mid-range).
        velocity_filter: time constant of a first-order low-pass on the measured node velocity [s] (0 = off).
        reference_filter: time constant of the critically damped 2nd-order prefilter [s] that makes
            a reference velocity and acceleration from a bare position setpoint (0 = steps pass through).
        anti_windup: 'freeze' (no integration while the task is infeasible) or 'back_calculation'
            (additionally bleed the integral by the unmet acceleration with time constant `tracking_time`).
        tracking_time: back-calculation time constant [s].
        integral_limit: bound on |ki int(e)| per axis [m/s^2].
        feasibility_tol: largest task residual still reported as feasible [m/s^2].
        node: (module, node) of the controlled point, node 1..points-1, or a tuple of such pairs for
            several points; None = the tip. With 3 points per module, (k, 1) is module k's mid point
            and (k, 2) its tip. The task is inverted exactly, so it must be minimum phase: the
            constructor computes the transmission zeros of the linearised task (`TipController.zeros`)
            and raises ConfigError when one lies in the right half-plane. Mid points and junctions are
            not minimum phase (Table I, 75 kPa: one module's mid point +147 rad/s; the junction of two
            modules +621 and +711 rad/s; see `ConfigurationController` for configuration control).
            The chambers of modules distal to every controlled node are held at the common mode
            (or mid-range).
        shared_bending: extra rows p_k - p_0 = c_k - c_0 chamber by chamber for every module k > 0
            (with the common mode c): every module takes module 0's differential pressures, so the arm
            bends like one module (the inner task of `ConfigurationController` for a proximal node).
        model_youngs_scale: the controller's model E relative to the robot's [-]. Exact inversion
            with a model stiffer than the plant leaves negative stiffness in the loop; a model at the
            softest expected plant leaves only positive stiffness, at some cost in tracking. Two
            modules, the 5 mm tip circle: with 1.0 an E -10 % plant limit-cycles (1.6 mm RMS,
            linearised poles +17 +- 49j 1/s); with 0.9 E -10 % gives 0.003 mm, E +10 % 0.44 mm. Default
            0.95, the middle of the +-10 % design range: one module, the 5 mm circle, with 1.0 an E -10 %
            plant bursts to 2.4 mm (83 infeasible ticks in 7 s; the lightly damped plant, integrated
            without numerical damping, shows what a damped integrator hid); with 0.95 the RMS error is
            0.12 mm nominal, 0.12 / 0.34 mm at E -/+10 % and no tick is infeasible (bench/control.py).
        mode: 'position' or 'force' (tip-force control for a known position profile, Sec. IV).
        force_axes: force-controlled components ('force' mode), a subset of `axes`.
        force_kp: proportional gain on the force error [N/N] (force mode). Default 0: the model's tip
            force f_sp + force_kp (f_sp - f) with f = -k x acts as (1 + force_kp) times the contact
            stiffness on the tip, which the pressure lag cannot damp (0.5 rang up slowly on a
            300 N/m contact behind a 20 ms lag); the integral alone makes the force exact.
        force_ki: integral gain on the force error [1/s] (force mode): the force loop's bandwidth.
        contact_kp: position gain on the force-controlled axes [1/s^2] (force mode; 0 = the paper's
            pure known-profile rows).
        contact_kd: velocity damping injected on the force-controlled axes [1/s] (force mode). The
            contact mode (tip mass on the arm's and the contact's stiffness, ~150 rad/s for 300 N/m)
            is lightly damped and sits far above the pressure bandwidth (1/lag = 50 rad/s for 20 ms),
            where only a fraction of the demanded damping arrives: 1000 1/s keeps that mode damped
            even when the contact is emulated with a held (sampled) force, whose half-step delay adds
            k dt/2 of negative damping (test_tip_force_control_known_position).
    """

    kp: float = 7500.0
    kd: float = 150.0
    ki: float = 125000.0
    p_min: float = 0.0
    p_max: float = 150e3
    axes: str = 'xy'
    common_mode: float | tuple[float, ...] | None = 75e3
    common_mode_weight: float = 0.01
    regularization: float = 1e-4
    velocity_filter: float = 0.0
    reference_filter: float = 0.05
    anti_windup: AntiWindup = 'freeze'
    tracking_time: float = 0.05
    integral_limit: float = 200.0
    feasibility_tol: float = 0.05
    node: tuple[int, int] | tuple[tuple[int, int], ...] | None = None
    mode: ControlMode = 'position'
    force_axes: str = ''
    force_kp: float = 0.0
    force_ki: float = 30.0
    contact_kp: float = 0.0
    contact_kd: float = 1000.0
    shared_bending: bool = False
    model_youngs_scale: float = 0.95

    def __post_init__(self) -> None:
        for name in ('kp', 'kd', 'ki', 'common_mode_weight', 'regularization', 'velocity_filter',
                     'reference_filter', 'tracking_time', 'integral_limit', 'feasibility_tol', 'force_kp',
                     'force_ki', 'contact_kp', 'contact_kd'):
            _check_positive(name, getattr(self, name))
        _check_positive('model_youngs_scale', self.model_youngs_scale, allow_zero=False)
        for name in ('p_min', 'p_max'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                msg = f'`{name}` must be a finite pressure [Pa], got {value!r}'
                raise ConfigError(msg)
        if not self.p_min < self.p_max:
            msg = f'`p_min` ({self.p_min}) must be below `p_max` ({self.p_max})'
            raise ConfigError(msg)
        _axes_indices(self.axes, 'axes')
        if self.anti_windup not in ('freeze', 'back_calculation', 'none'):
            msg = f"`anti_windup` must be 'freeze', 'back_calculation' or 'none', got {self.anti_windup!r}"
            raise ConfigError(msg)
        if self.mode not in ('position', 'force'):
            msg = f"`mode` must be 'position' or 'force', got {self.mode!r}"
            raise ConfigError(msg)
        if self.mode == 'force' and (not self.force_axes or not set(self.force_axes) <= set(self.axes)):
            msg = f'force mode needs `force_axes`, a non-empty subset of `axes` {self.axes!r}, got {self.force_axes!r}'
            raise ConfigError(msg)
        if self.force_axes:
            _axes_indices(self.force_axes, 'force_axes')


@dataclass(frozen=True)
class ControlOutput:
    """One tick of `TipController.update`.

    Attributes:
        pressures: commanded pressures, always inside [p_min, p_max], shape (3 n_modules,) [Pa].
        saturated: some pressure sits on a bound.
        feasible: the demanded task acceleration was met within the bounds (residual <= tolerance).
        residual: task residual |A1 q_ddot - b| [m/s^2].
        error: position error x_ref - x on the commanded axes, node by node, shape (n_nodes n_axes,) [m].
        demand: demanded task acceleration b, shape (n_nodes n_axes,) [m/s^2].
        integral: the error integral, shape (n_nodes n_axes,) [m s].
        force_command: tip force used by the model ('force' mode: setpoint + PI), shape (3,) [N].
        common_mode_error: mean(p_k) - c_k per module, shape (n_modules,) [Pa] (empty without the rows).
    """

    pressures: Array
    saturated: bool
    feasible: bool
    residual: float
    error: Array
    demand: Array
    integral: Array
    force_command: Array
    common_mode_error: Array


class TipController:
    """Eq. 23 tip-position / configuration / tip-force control with bounded pressures.

    Every tick (`update`) evaluates the nominal model (its own `RitzSystem`) at the measured state,
    M(q), h(q, v) and C_p(q) by exact differences, builds the desired acceleration of the controlled
    node a_des = a_ref + kd e_dot + kp e + ki int(e) (feedback linearisation plus PID, the paper's
    B = rho_tip,tt + pid) and solves the task rows with bounded pressures (`bounded_task_solve`):
    x, y of the node plus the common-mode rows by default. The integral is frozen while the task is
    infeasible (anti-windup), so a setpoint outside the workspace leaves no wound-up integral behind.

    Args:
        robot: the nominal arm (the controller's model).
        params: gains, bounds and options.
        points_per_module: series points per module of the model (3, 4 or 5).
        damping: damping reading of the model ('lumped' default).

    Attributes:
        system: the nominal `RitzSystem`.
        params: the parameters.
        nodes: slices of q of the controlled nodes.
        linearisation: the model linearised at the equilibrium of the reference pressures
            (`TaskLinearisation`; None if that equilibrium did not converge).
        zeros: transmission zeros of the linearised task [rad/s], largest real part first
            (`transmission_zeros`); all in the left half-plane (else the constructor raised).
    """

    def __init__(self, robot: Manipulator, params: ControllerParams | None = None, points_per_module: int = 3,
                 damping: Literal['lumped', 'distributed'] = 'lumped') -> None:
        self.params = ControllerParams() if params is None else params
        scale = self.params.model_youngs_scale
        model = robot if scale == 1.0 else Manipulator(
            [replace(m, youngs_modulus=m.youngs_modulus * scale) for m in robot.modules], gravity=robot.gravity,
            stretch_softening=robot.stretch_softening)
        self.system = RitzSystem(model, points_per_module, damping=damping)
        self.terms = ModelTerms(self.system)
        par, system = self.params, self.system
        n_mod = system.n_modules
        pairs: list[tuple[int, int]]
        if par.node is None:
            pairs = [(n_mod - 1, points_per_module - 1)]
        elif len(par.node) == 2 and all(isinstance(x, (int, np.integer)) for x in par.node):
            pairs = [(int(par.node[0]), int(par.node[1]))]  # type: ignore[arg-type]
        else:
            pairs = [(int(m), int(n)) for m, n in par.node]  # type: ignore[misc]
        for module, node in pairs:
            if not (0 <= module < n_mod and 1 <= node <= points_per_module - 1):
                msg = (f'`node` must be (module in [0, {n_mod - 1}], node in [1, {points_per_module - 1}]) or a '
                       f'tuple of such pairs, got {par.node}')
                raise ConfigError(msg)
        self.nodes = [system.series.node_index(m, n) for m, n in pairs]
        self._axes = _axes_indices(par.axes, 'axes')
        if par.mode == 'force' and self.nodes != [self.terms.tip]:
            msg = 'force mode controls the tip: leave `node` at None (the tip)'
            raise ConfigError(msg)
        self._force_axes = _axes_indices(par.force_axes, 'force_axes') if par.mode == 'force' else \
            np.zeros(0, dtype=np.intp)
        self._is_force_axis = np.tile(np.isin(self._axes, self._force_axes), len(self.nodes))
        n_in = 3 * n_mod
        task_index = np.array([sl.start + a for sl in self.nodes for a in self._axes], dtype=np.intp)
        self._task_rows = np.zeros((len(task_index), system.n_q))
        self._task_rows[np.arange(len(task_index)), task_index] = 1.0
        self._lower, self._upper = np.full(n_in, par.p_min), np.full(n_in, par.p_max)
        if par.common_mode is None:
            self._cm_rows, self._cm = None, None
            self._p_ref = 0.5 * (self._lower + self._upper)
        else:
            cm = np.broadcast_to(np.asarray(par.common_mode, dtype=float), (n_mod,)).copy()
            if np.any(cm < par.p_min) or np.any(cm > par.p_max):
                msg = f'`common_mode` {cm.tolist()} must lie in [p_min, p_max]'
                raise ConfigError(msg)
            self._cm = cm
            self._cm_rows = np.kron(np.eye(n_mod), np.full((1, 3), 1.0 / 3.0))
            self._p_ref = np.repeat(cm, 3)
        # the extra rows of the solve: the common mode, and with shared bending p_k - p_0 = p_ref,k - p_ref,0
        extra = [] if self._cm_rows is None else [self._cm_rows]
        if par.shared_bending and n_mod > 1:
            extra.append(np.hstack([np.tile(-np.eye(3), (n_mod - 1, 1)), np.eye(3 * (n_mod - 1))]))
        self._extra_rows = np.vstack(extra) if extra else None
        self._extra_rhs = None if self._extra_rows is None else self._extra_rows @ self._p_ref
        # the chambers of modules distal to every controlled node are held at the reference: they
        # cannot move a proximal node statically, only push it about through the reactions
        last = max(m for m, _ in pairs)
        held = np.arange(n_in) >= 3 * (last + 1)
        self._lower = np.where(held, self._p_ref, self._lower)
        self._upper = np.where(held, self._p_ref, self._upper)
        self.linearisation = self._linearise()
        self.zeros = np.zeros(0, dtype=complex) if self.linearisation is None else \
            transmission_zeros(self.linearisation, self._task_rows)
        unstable = self.zeros[self.zeros.real > 1e-3 * np.abs(self.zeros)]
        if unstable.size:
            listed = ', '.join(f'{z.real:+.0f}{z.imag:+.0f}j' for z in unstable)
            msg = (f'the task is non-minimum phase: transmission zeros {listed} rad/s in the right half-plane. '
                   'Exact inversion (Eq. 23) places closed-loop poles on them, so the free nodes diverge and '
                   'the pressure bounds turn that into a limit cycle. Mid points and junctions are (the '
                   'generalised pressure force pushes a mid point against its static deflection); control '
                   'module tips, or a mid point quasi-statically with ConfigurationController')
            raise ConfigError(msg)
        self.reset()

    def _linearise(self) -> TaskLinearisation | None:
        """The model at rest in the equilibrium of the reference pressures, and the task's input directions.

        The directions P are those the task solve uses for unit task accelerations (task rows plus
        the extra rows, held chambers fixed; least norm when the task leaves freedom): dp = P b to
        first order.
        """
        system = self.system
        dyn = RitzDynamics(system.robot, system.points_per_module, damping=system.damping)
        eq = dyn.equilibrium(self._p_ref)
        if not eq.converged:
            return None
        zero = np.zeros(system.n_q)
        loads = system.loads(self._p_ref)
        terms = self.terms.at(eq.q, zero, want_pressure=True)
        assert terms.pressure is not None
        held = self._lower == self._upper
        c_p = np.where(held[None, :], 0.0, terms.pressure)
        gain = self._task_rows @ np.linalg.solve(terms.mass, c_p)
        rows, rhs = [gain], [np.eye(gain.shape[0])]
        if self._extra_rows is not None:
            rows.append(self._extra_rows * float(np.linalg.norm(gain)))
            rhs.append(np.zeros((self._extra_rows.shape[0], gain.shape[0])))
        rows.append(np.diag(held.astype(float)) * float(np.linalg.norm(gain)))
        rhs.append(np.zeros((held.shape[0], gain.shape[0])))
        directions = np.linalg.lstsq(np.vstack(rows), np.vstack(rhs), rcond=None)[0]
        # Eq. 18: the damping force is -C(q) q_dot
        return TaskLinearisation(q=eq.q, mass=terms.mass, stiffness=system.stiffness(eq.q, zero, loads),
                                 damping=-system.evaluate(eq.q, zero, loads).damping, pressure=terms.pressure,
                                 directions=directions)

    def reset(self, pressures: ArrayLike | None = None) -> None:
        """Clear the integrals, filters and the warm start (optionally seeding it with `pressures` [Pa])."""
        self._integral = np.zeros(self._task_rows.shape[0])
        self._force_integral = np.zeros(3)
        self._t: float | None = None
        self._v_filt: Array | None = None
        self._ref_state: Array | None = None  # (x, v) of the reference prefilter, shape (2, n_nodes, 3)
        self._p_prev = self._p_ref.copy() if pressures is None else self.system.pressures_vector(pressures)

    def _reference(self, dt: float, setpoint: Array, velocity: Array | None,
                   acceleration: Array | None) -> tuple[Array, Array, Array]:
        """Reference position, velocity, acceleration of the node (prefiltered when derivatives are absent)."""
        self._ref_state, x, v, a = _prefilter(self._ref_state, dt, setpoint, velocity, acceleration,
                                              self.params.reference_filter)
        return x, v, a

    def update(self, t: float, q: ArrayLike, v: ArrayLike, setpoint: ArrayLike,
               setpoint_velocity: ArrayLike | None = None, setpoint_acceleration: ArrayLike | None = None, *,
               tip_force: ArrayLike | None = None, tip_torque: ArrayLike | None = None,
               force_setpoint: ArrayLike | None = None, measured_force: ArrayLike | None = None) -> ControlOutput:
        """One control tick at time t [s] with the measured state.

        Args:
            t: time [s] (the integrals use the difference to the previous call).
            q, v: measured state, shape (n_q,) [m], [m/s].
            setpoint: desired position of the controlled node in `flop_base`, shape (3,) [m], or
                (n_nodes, 3) for several nodes (components not in `axes` are ignored).
            setpoint_velocity, setpoint_acceleration: its derivatives, same shape [m/s], [m/s^2];
                without them the reference prefilter makes them.
            tip_force: known (or estimated) external tip force the model compensates, shape (3,) [N].
            tip_torque: known external tip torque, shape (3,) [N m].
            force_setpoint: desired external tip force on the arm in `flop_base` ('force' mode), shape (3,) [N].
            measured_force: measured (or observed) external tip force ('force' mode), shape (3,) [N].

        Returns:
            The pressures and the solve's status.

        Raises:
            ConfigError: a malformed argument (the controller state is unchanged).
            DynamicsError: the model is undefined at q.
        """
        par, system = self.params, self.system
        q_arr, v_arr = system.validated_state(q, 'q'), system.validated_state(v, 'v')
        sp = self._node_array(setpoint, 'setpoint')
        sp_v = None if setpoint_velocity is None else self._node_array(setpoint_velocity, 'setpoint_velocity')
        sp_a = None if setpoint_acceleration is None else self._node_array(setpoint_acceleration,
                                                                             'setpoint_acceleration')
        f_known = np.zeros(3) if tip_force is None else _vec3(tip_force, 'tip_force')
        tau = np.zeros(3) if tip_torque is None else _vec3(tip_torque, 'tip_torque')
        f_sp = np.zeros(3) if force_setpoint is None else _vec3(force_setpoint, 'force_setpoint')
        f_meas = None if measured_force is None else _vec3(measured_force, 'measured_force')
        t = float(t)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t

        x_node = np.array([q_arr[sl] for sl in self.nodes])
        v_node = np.array([v_arr[sl] for sl in self.nodes])
        if par.velocity_filter > 0.0 and self._v_filt is not None and dt > 0.0:
            alpha = 1.0 - math.exp(-dt / par.velocity_filter)
            self._v_filt = self._v_filt + alpha * (v_node - self._v_filt)
        else:
            self._v_filt = v_node.copy()
        x_ref, v_ref, a_ref = self._reference(dt, sp, sp_v, sp_a)
        ax = self._axes
        e, e_dot = (x_ref - x_node)[:, ax].ravel(), (v_ref - self._v_filt)[:, ax].ravel()
        a_task = a_ref[:, ax].ravel()
        pid = par.kp * e + par.kd * e_dot + par.ki * self._integral
        demand = a_task + pid
        f_cmd = f_known.copy()
        if par.mode == 'force':
            fa, contact = self._force_axes, self._is_force_axis
            demand[contact] = (a_task + par.contact_kp * e + par.contact_kd * e_dot)[contact]
            f_err = np.zeros(3) if f_meas is None else (f_sp - f_meas)
            f_cmd[fa] = (f_sp + par.force_kp * f_err + par.force_ki * self._force_integral)[fa]

        terms = self.terms.at(q_arr, v_arr, None, f_cmd, tau, want_pressure=True)
        assert terms.pressure is not None
        cm_rows = self._cm_rows
        sol = bounded_task_solve(terms.mass, terms.h, terms.pressure, self._task_rows, demand, self._lower,
                                 self._upper, self._extra_rows, self._extra_rhs, par.common_mode_weight,
                                 par.regularization, self._p_ref, self._p_prev, par.feasibility_tol)
        p = sol.inputs
        self._p_prev = p.copy()

        # anti-windup: integrate only while the task is met; back-calculation also bleeds off the unmet part
        if dt > 0.0:
            if sol.feasible or par.anti_windup == 'none':
                self._integral = self._integral + dt * e
            elif par.anti_windup == 'back_calculation' and par.ki > 0.0:
                achieved = self._task_rows @ sol.acceleration
                self._integral = self._integral + dt * (achieved - demand) / (par.ki * par.tracking_time)
            if par.mode == 'force' and f_meas is not None and sol.feasible:
                self._force_integral = self._force_integral + dt * (f_sp - f_meas)
            if par.ki > 0.0:
                lim = par.integral_limit / par.ki
                self._integral = np.clip(self._integral, -lim, lim)
            if par.mode == 'force':
                self._integral[self._is_force_axis] = 0.0
        cm_err = np.zeros(0) if cm_rows is None or self._cm is None else cm_rows @ p - self._cm
        return ControlOutput(pressures=p.copy(), saturated=sol.saturated, feasible=sol.feasible,
                             residual=sol.residual, error=e, demand=demand, integral=self._integral.copy(),
                             force_command=f_cmd, common_mode_error=cm_err)


    def _node_array(self, value: ArrayLike, name: str) -> Array:
        """A per-node array of shape (n_nodes, 3) from (3,) (one node) or (n_nodes, 3), or ConfigError."""
        n_nodes = len(self.nodes)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            msg = f'`{name}` must be an array of numbers, got {value!r}'
            raise ConfigError(msg) from None
        if arr.shape == (3,) and n_nodes == 1:
            arr = arr[None, :]
        if arr.shape != (n_nodes, 3) or not np.all(np.isfinite(arr)):
            msg = f'`{name}` must be a finite array of shape (3,) or ({n_nodes}, 3), got shape {arr.shape}'
            raise ConfigError(msg)
        return arr


@dataclass(frozen=True)
class ConfigurationParams:
    """Parameters of `ConfigurationController` (SI units).

    Attributes:
        node: (module, node) of the controlled point, as `ControllerParams.node` (default (0, 1), the
            first module's mid point; (0, 2) is the junction of a two-module arm).
        outer_gain: bandwidth of the integral on the node error [1/s]: well below the inner task's
            poles (50 rad/s) and the node's smallest right-half-plane zero z (the constructor refuses
            more than z / 10). None: min(10, z / 15) (one module's mid point 9.4 1/s, the first mid
            point of two modules 1.9 1/s; 6.2 1/s there was measured to ring up).
        inner: the inner tip task's parameters (`TipController`, `node` None, position mode). Its
            axes are the node's commanded axes, its reference filter the node setpoint's prefilter.
            None: `ControllerParams()` (model at E 0.95) for a node of the last module, else
            `ControllerParams(model_youngs_scale=0.8)`; shared bending is forced on for a node
            proximal to the last module (see `ConfigurationController`).
    """

    node: tuple[int, int] = (0, 1)
    outer_gain: float | None = None
    inner: ControllerParams | None = None

    def __post_init__(self) -> None:
        if self.outer_gain is not None:
            _check_positive('outer_gain', self.outer_gain, allow_zero=False)
        if self.inner is not None and (self.inner.node is not None or self.inner.mode != 'position'):
            msg = 'the inner task of configuration control is the tip: leave `inner.node` None, mode position'
            raise ConfigError(msg)


class ConfigurationController:
    """Configuration control (Sec. IV: "changing A1 to control ... any other intermediate point"), quasi-static.

    Exact inversion of a mid point is impossible: the generalised pressure force on a mid node points
    against its static deflection (Eq. 22 shape functions: a module's uniform pressure moment loads
    its mid node with -8/l and its tip with +4/l per unit moment, while statically the mid point
    moves a quarter of the tip's way), so the task has a real right-half-plane zero and Eq. 23
    with A1 = the node's rows makes the free coordinates diverge (Table I, 75 kPa common mode: one
    module's mid point +147 rad/s, i.e. e^(147 t); two modules: the first mid point +58 rad/s, the
    junction +621 and +711 rad/s per axis, a real pair, so the static gain keeps its sign;
    `TipController` refuses them all). A zero at z bounds the bandwidth of any controller of that
    point to about z / 2, not the positions it can reach: statically each mid point in the
    workspace belongs to one shape of its module.

    So the task rows of Eq. 23 go on the tip, a minimum-phase output y that fixes the node
    statically, and the node setpoint is mapped onto y through the model's static gain at the reference
    equilibrium, S = (C_y K^-1 C_p P)(C_node K^-1 C_p P)^-1 (`TaskLinearisation.static_gain`, P the
    inner task's pressure directions), with an integral on the node error for the model mismatch
    and the nonlinearity of the map:

        y_ref = y_eq + S (x_ref - x_eq + outer_gain int(x_ref - x_node) dt),

    S x_ref_dot and S x_ref_ddot being y's reference derivatives. The node error then decays at
    `outer_gain` and a slow path is tracked quasi-statically. The inner task:

    - a node of the last module: the tip (x, y plus the common mode; S = 4.04 I for one module's
      mid point: it moves a quarter of the tip's way), the inner model at E * 0.95 by default: with
      the nominal model an E -10 % plant bursts into the bounds after ~5 s of the circle (1.3 mm, as
      the tip task's own bench row, 2.4 mm), with 0.95 it stays at 0.012 mm RMS; the 20 ms lag
      rows are unaffected (with 0.9 the lag's 71 rad/s pair crosses to +0.4 1/s, linearised);
    - a node of a proximal module: the tip with shared bending (`ControllerParams.shared_bending`:
      every module takes module 0's differential pressures), which makes module 0 bend (the least
      norm split of the plain tip task bends the last module: S = 2760 for the first mid point, and
      a zero at +1.8 rad/s). Two modules: S = 18.4 for the first mid point, 4.41 for the junction;
      slowest node zeros +28.1 / +37.8 rad/s, so the outer gain defaults to 1.9 / 2.5 1/s. The inner model
      is E * 0.8 by default: a model stiffer than the plant leaves negative stiffness (the plain tip
      task with the nominal model against an E -10 % plant: closed-loop poles +17 +- 49j 1/s,
      linearised, a 1.6 mm limit cycle on the 5 mm circle), and with a matched model the junction
      drifted by 0.7 mm over seconds after a 1 mm step; E * 0.8 settled for plants at E 0.9-1.1.
      No two-module tip task survives a 20 ms pressure lag at the 50 rad/s gains (the arm's first
      lateral mode, 23 rad/s and nearly undamped, goes unstable: +5 +- 28j 1/s, linearised).

    Args:
        robot: the nominal arm (the inner controller's model, with its `model_youngs_scale`).
        params: the node, the outer gain and the inner task.
        points_per_module: series points per module of the model.
        damping: damping reading of the model.

    Attributes:
        inner: the inner tip controller.
        system: its model.
        nodes: [slice of q of the controlled node].
        static_map: S, shape (n_axes, n_axes) [m/m].
        outer_gain: the outer integral's gain in use [1/s].
        node_zeros: transmission zeros of the node's own task [rad/s], largest real part first.

    Raises:
        ConfigError: bad parameters, a node the inner task cannot move statically, or an outer gain
            above a tenth of the node's smallest right-half-plane zero.
    """

    def __init__(self, robot: Manipulator, params: ConfigurationParams | None = None, points_per_module: int = 3,
                 damping: Literal['lumped', 'distributed'] = 'lumped') -> None:
        self.params = ConfigurationParams() if params is None else params
        module, node = self.params.node
        n_mod = len(robot.modules)
        if not (0 <= module < n_mod and 1 <= node <= points_per_module - 1):
            msg = (f'`node` must be (module in [0, {n_mod - 1}], node in [1, {points_per_module - 1}]), '
                   f'got {self.params.node}')
            raise ConfigError(msg)
        inner = self.params.inner
        if module < n_mod - 1:
            inner = replace(ControllerParams(model_youngs_scale=0.8) if inner is None else inner, shared_bending=True)
        elif inner is None:
            inner = ControllerParams()
        self.inner = TipController(robot, inner, points_per_module, damping)
        self.system = self.inner.system
        lin = self.inner.linearisation
        if lin is None:
            msg = 'no equilibrium for the reference pressures: cannot map the node onto the inner task'
            raise ConfigError(msg)
        self.nodes = [self.system.series.node_index(module, node)]
        self._axes = self.inner._axes
        rows = np.zeros((len(self._axes), self.system.n_q))
        rows[np.arange(len(self._axes)), self.nodes[0].start + self._axes] = 1.0
        g_node, g_inner = lin.static_gain(rows), lin.static_gain(self.inner._task_rows)
        if np.linalg.cond(g_node) > 1e6:
            msg = f'node {self.params.node} does not move statically under the inner task\'s pressures'
            raise ConfigError(msg)
        self.static_map = g_inner @ np.linalg.inv(g_node)
        self.node_zeros = transmission_zeros(lin, rows)
        rhp = self.node_zeros.real[self.node_zeros.real > 1e-3 * np.abs(self.node_zeros)]
        slowest = float(np.min(rhp)) if rhp.size else math.inf
        self.outer_gain = min(10.0, slowest / 15.0) if self.params.outer_gain is None else self.params.outer_gain
        if self.outer_gain > 0.1 * slowest:
            msg = (f'`outer_gain` {self.outer_gain:g} 1/s must stay below a tenth of the node\'s '
                   f'right-half-plane zero {slowest:.3g} rad/s')
            raise ConfigError(msg)
        self._x_eq = lin.q[self.nodes[0]][self._axes]
        self._y_eq = self.inner._task_rows @ lin.q
        self._p_ref = self.inner._p_ref
        self.reset()

    def reset(self, pressures: ArrayLike | None = None) -> None:
        """Clear the node integral, the prefilter and the inner controller (seeded with `pressures` [Pa])."""
        self.inner.reset(pressures)
        self._integral = np.zeros(len(self._axes))
        self._t: float | None = None
        self._ref_state: Array | None = None

    def update(self, t: float, q: ArrayLike, v: ArrayLike, setpoint: ArrayLike,
               setpoint_velocity: ArrayLike | None = None, setpoint_acceleration: ArrayLike | None = None, *,
               tip_force: ArrayLike | None = None, tip_torque: ArrayLike | None = None) -> ControlOutput:
        """One tick: the node setpoint [m] (shape (3,), axes not commanded ignored) and its derivatives.

        Returns:
            The inner tick's output with `error` and `integral` of the node (shape (n_axes,)).

        Raises:
            ConfigError: a malformed argument. DynamicsError: the model is undefined at q.
        """
        q_arr = self.system.validated_state(q, 'q')
        sp = _vec3(setpoint, 'setpoint')
        sp_v = None if setpoint_velocity is None else _vec3(setpoint_velocity, 'setpoint_velocity')
        sp_a = None if setpoint_acceleration is None else _vec3(setpoint_acceleration, 'setpoint_acceleration')
        t = float(t)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._ref_state, x_r, v_r, a_r = _prefilter(self._ref_state, dt, sp, sp_v, sp_a,
                                                    self.inner.params.reference_filter)
        ax, s_map = self._axes, self.static_map
        e = x_r[ax] - q_arr[self.nodes[0]][ax]
        y_ref, y_v, y_a = np.zeros(3), np.zeros(3), np.zeros(3)
        y_ref[ax] = self._y_eq + s_map @ (x_r[ax] - self._x_eq + self.outer_gain * self._integral)
        y_v[ax], y_a[ax] = s_map @ v_r[ax], s_map @ a_r[ax]
        out = self.inner.update(t, q_arr, v, y_ref, y_v, y_a, tip_force=tip_force, tip_torque=tip_torque)
        self._t = t
        if dt > 0.0 and out.feasible:  # anti-windup as the inner task: frozen while infeasible
            self._integral = self._integral + dt * e
        return replace(out, error=e, integral=self._integral.copy())


def _prefilter(state: Array | None, dt: float, setpoint: Array, velocity: Array | None, acceleration: Array | None,
               tau: float) -> tuple[Array | None, Array, Array, Array]:
    """The reference (state, x, v, a) of a setpoint.

    Its own derivatives when given (or tau = 0), else a critically damped 2nd-order prefilter with
    time constant tau [s]; state = the prefilter's (x, v), None = unset.
    """
    if velocity is not None or tau <= 0.0:
        v = np.zeros_like(setpoint) if velocity is None else velocity
        a = np.zeros_like(setpoint) if acceleration is None else acceleration
        return None, setpoint, v, a
    if state is None:
        state = np.array([setpoint, np.zeros_like(setpoint)])
    w = 1.0 / tau
    x_r, v_r = state
    # critically damped 2nd order, semi-implicit Euler (stable for dt w < 2)
    a_r = w * w * (setpoint - x_r) - 2.0 * w * v_r
    v_new = v_r + dt * a_r
    x_new = x_r + dt * v_new
    return np.array([x_new, v_new]), x_new, v_new, a_r


def _vec3(value: ArrayLike, name: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        msg = f'`{name}` must be an array of 3 numbers, got {value!r}'
        raise ConfigError(msg) from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        msg = f'`{name}` must be a finite array of shape (3,), got {arr!r}'
        raise ConfigError(msg)
    return arr


# --- the force observer ---------------------------------------------------------------------------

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
        _check_positive('cutoff', cutoff, allow_zero=False)
        _check_positive('damping', damping, allow_zero=False)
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


@dataclass(frozen=True)
class ObserverParams:
    """Parameters of `ForceObserver` (SI units).

    Attributes:
        cutoff: cutoff of the 2nd-order Butterworth filter of the measured tip [Hz]; it sets the
            estimate's delay (about 1.41/(2 pi cutoff)) against its noise.
        acceleration_filter: extra first-order low-pass on the filtered tip acceleration [s].
        kp, kd: stabilisation of the constraint (the paper's "PID for numerical error compensation"):
            the model tip follows the filtered tip with these gains [1/s^2], [1/s] (default: a
            critically damped 200 rad/s; above ~1000 rad/s the explicit 1 ms model step is unstable).
        force_filter: first-order low-pass on the quasi-static part of the estimate [s].
        inertial_filter: first-order low-pass on the inertial part Lambda b_tip [s] (noisy, small at
            low frequency).
        axial: 'stiffness' (default: as 'internal', with the internal axial force read as the
            Young's modulus scale of the plant, the axial tip force being `axial_prior`), 'internal'
            (the lateral tip force and a uniform internal axial force are the unknowns of the three
            tip rows), 'decoupled' (lateral tip rows only, the model's tip runs free axially, the axial
            component estimated quasi-statically) or 'coupled' (the tip force alone, all three tip
            rows, as in the paper); see `ForceObserver`.
        axial_prior: known axial tip force [N] applied to the model in 'stiffness' and 'decoupled' mode
            and added to the axial estimate.
        axial_damping: damping [N s/m] of the model's free axial tip motion toward the filtered tip
            velocity ('decoupled' mode; the model's first axial mode is almost undamped).
        axial_filter: first-order low-pass on the reported axial component [s].
        axial_limit: clamp of the reported axial component [N].
        stiffness_every: ticks between refreshes of the model's axial tip stiffness ('decoupled').
        stiffness_uncertainty: relative stiffness error for `ObserverOutput.stiffness_sensitivity`.
        scale_filter: time constant of the identification of the Young's modulus scale ('stiffness' mode) [s].
        scale_prior_force: weight of the nominal scale s = 1 in that identification, as an axial
            force [N]: the model's axial elastic force at which the stretch reading and the nominal
            E count equally (the axial force uncertainty over the prior uncertainty of s, e.g.
            0.05 N / 0.1); see `ForceObserver`.
    """

    cutoff: float = 30.0
    acceleration_filter: float = 0.02
    kp: float = 4e4
    kd: float = 400.0
    force_filter: float = 0.002
    inertial_filter: float = 0.05
    axial: AxialMode = 'stiffness'
    axial_prior: float = 0.0
    axial_damping: float = 4.0
    axial_filter: float = 0.05
    axial_limit: float = 2.0
    stiffness_every: int = 200
    stiffness_uncertainty: float = 0.1
    scale_filter: float = 0.1
    scale_prior_force: float = 0.5

    def __post_init__(self) -> None:
        _check_positive('cutoff', self.cutoff, allow_zero=False)
        for name in ('acceleration_filter', 'kp', 'kd', 'force_filter', 'inertial_filter', 'axial_damping',
                     'axial_filter', 'axial_limit', 'stiffness_uncertainty', 'scale_filter',
                     'scale_prior_force'):
            _check_positive(name, getattr(self, name))
        if not (isinstance(self.axial_prior, (int, float)) and math.isfinite(self.axial_prior)):
            msg = f'`axial_prior` must be a finite force [N], got {self.axial_prior!r}'
            raise ConfigError(msg)
        if self.axial not in ('stiffness', 'internal', 'decoupled', 'coupled'):
            msg = f"`axial` must be 'stiffness', 'internal', 'decoupled' or 'coupled', got {self.axial!r}"
            raise ConfigError(msg)
        if not (isinstance(self.stiffness_every, int) and self.stiffness_every >= 1):
            msg = f'`stiffness_every` must be a positive integer, got {self.stiffness_every!r}'
            raise ConfigError(msg)


@dataclass(frozen=True)
class ObserverOutput:
    """One tick of `ForceObserver.update`.

    Attributes:
        force: filtered tip-force estimate in `flop_base` [N], shape (3,); the axial component is
            slow-filtered and clamped to +-axial_limit (see `ForceObserver`).
        raw_force: this tick's unfiltered estimate [N], shape (3,) (the Eq. 23 solution laterally).
        tip_filtered: filtered measured tip position [m], shape (3,).
        tip_model: the model's tip x_hat [m], shape (3,).
        stiffness_sensitivity: first-order change of the model's estimate for a relative stiffness
            error of `stiffness_uncertainty` at the current configuration [N], shape (3,): the
            conditioning per axis (before the 'stiffness' mode's correction).
        youngs_scale: identified E_plant / E_model ('stiffness' mode; 1 in the other modes).
    """

    force: Array
    raw_force: Array
    tip_filtered: Array
    tip_model: Array
    stiffness_sensitivity: Array
    youngs_scale: float = 1.0


class ForceObserver:
    """Shape-based tip-force estimation: Eq. 23 with the tip force unknown.

    The observer keeps its own model state (q_hat, v_hat). Each tick it filters the measured tip
    with a 2nd-order state-variable filter (x_f, v_f, a_f; Butterworth at `cutoff`), then solves

        [ M(q_hat)  -C_f ] [ q_ddot ]   [ h(q_hat, v_hat) + C_p p + C_tau tau             ]
        [ A1          0  ] [ f      ] = [ a_f + kd (v_f - A1 v_hat) + kp (x_f - A1 q_hat) ]

    (A1 selects the tip components, C_f the matching columns), integrates q_hat, v_hat with q_ddot
    (semi-implicit Euler, one step per tick) and reports f in `flop_base`. f is linear in the
    tip rows' right-hand side b: f = Lambda b + f_s with the effective tip mass
    Lambda = (A1 M^-1 C_f)^-1. The inertial part Lambda b carries the noise of the measurement's second
    derivative and is filtered with `inertial_filter`; the quasi-static part f_s (elastic, pressure,
    weight, damping, the mid point's inertia through the model) only with `force_filter`, so at low
    frequency the estimate is delayed by the tip filter alone.

    Axial conditioning (DESIGN.md model notes): the axial tip stiffness (~1440 N/m unpressurised)
    is ~14 times the lateral one, so the same relative stiffness error (or position noise) reads
    ~14 times larger axially: a 10 % error on the axial elastic force that balances 50 kPa of
    common-mode pressure (~3 N) reads as ~0.3 N. With all three tip rows and the tip force as the
    only unknown (axial 'coupled', the paper's form) that spurious axial force also leaks into the
    lateral estimate through the tilt of the tip tangent (a 0.2 N lateral force tilts the tip by
    ~0.1 rad): measured (bench/control.py), a 10 % softer plant gave 18-23 % lateral error coupled.
    Four modes:

    - 'internal': all three tip rows, and the unknowns are the lateral tip force and a uniform
      internal axial force N added to every module's axial pressure force (a common-mode pressure /
      axial stiffness correction). The model then takes the measured stretch, so stretch softening
      and the lever arms match the plant, and the axial mismatch is absorbed along the tangent
      instead of leaking laterally. What is left is the stiffness-based estimate's own error: the
      lateral force balances the elastic force (proportional to E, Eq. 11, 13) plus a small
      E-independent part (weight and the pressure forces on the bent backbone, ~5 % of the elastic
      one at 50 kPa), so a plant with E scaled by s reads f (1 + g)/(s + g), g ~ 0.05: +10.5 % at
      s = 0.9, -8.7 % at s = 1.1 (noise-free, straight arm). An external axial tip force and N cannot
      be told apart from the tip alone (one module, both stretch it), so the reported axial
      component is N read as the equivalent tip force: right for the matched model, off by ~eps
      times the axial elastic force under a stiffness error eps (0.35 N at 50 kPa, eps = -10 %).
    - 'stiffness' (default): as 'internal', but the axial channel identifies E instead of an axial
      force. The pressures are known, so the stretch they cause measures the axial stiffness E a:
      with the axial tip force known (`axial_prior`), the N that the model needs to take the
      measured stretch is the model's stiffness error, N = (1/s - 1) times the pressure force. The
      model's elastic forces are scaled by an identified s (Eq. 11, 13 with E -> s E: h gains
      (s - 1) (Q(q_hat, 0, 0) - gravity)), and s is driven to zero the quasi-static N (the estimate
      minus Lambda b; N is linear in s with slope d, the model's axial elastic force read at the tip)
      through a low-pass `scale_filter`, blended with the nominal s = 1 by d^2 / (d^2 + d0^2),
      d0 = `scale_prior_force`: at 50 kPa (d ~ 3.1 N) s moves 97.5 % of the way, at 0 kPa (the
      weight alone, d ~ 0.1 N) it stays near 1 and the estimate is the 'internal' one. As the scale
      is in the model (not a correction of the output), the interior nodes settle where the plant's
      are, which a pressure bending moment needs (80/20/50 kPa: an output-only correction read 25 %
      off). Measured against +-10 % E at 50 kPa: lateral error 0.6-0.8 %, s within 0.3 % of the truth.
      The price: an unknown axial tip force F_z is read as stiffness, s off by -F_z / d (0.1 N at
      50 kPa: 3 %, lateral error ~6 % where 'internal' gives 3-14.5 % with +-10 % E), and the
      axial component reported is axial_prior plus the residual N (an axial force faster than
      `scale_filter` shows in it transiently). A uniform E error only: a wrong cross-section would
      scale E a and E J differently.
    - 'decoupled': lateral tip rows only; the model's tip runs free axially under the known axial
      load `axial_prior` (plus a damping `axial_damping` toward the filtered measured axial velocity,
      which adds no stiffness), and the axial component is f_z = axial_prior + k_ax (z_f - z_hat)
      with the model's axial tip stiffness k_ax (Schur complement of dQ/dq, refreshed every
      `stiffness_every` ticks), never fed back into the model. The model's stretch is then its own
      (a 10 % softer plant: ~14 % lateral error through stretch softening and the arm length).
    - 'coupled': the paper's form, for comparison.

    In every mode the axial component is reported through a slow filter (`axial_filter`) and
    clamped to +-`axial_limit`. Each output also carries `stiffness_sensitivity`, the estimate's
    first-order change for a relative stiffness error `stiffness_uncertainty` at the current
    configuration: the quasi-static part scales with the elastic force, so it is
    eps Lambda A1 M^-1 (gravity - Q(q_hat, 0, 0)) (one more evaluation; axially 0 in 'decoupled'),
    the conditioning of the model's estimate whether or not 'stiffness' mode identifies E.

    Args:
        robot: the nominal arm (the observer's model).
        params: filters and gains.
        points_per_module: series points per module of the model.
        damping: damping reading of the model.

    Attributes:
        system: the model.
        q_hat, v_hat: the model state, shape (n_q,).
        axial_stiffness: k_ax [N/m] ('decoupled' mode).
        youngs_scale: identified s = E_plant / E_model ('stiffness' mode; 1 otherwise).
    """

    def __init__(self, robot: Manipulator, params: ObserverParams | None = None, points_per_module: int = 3,
                 damping: Literal['lumped', 'distributed'] = 'lumped') -> None:
        self.params = ObserverParams() if params is None else params
        self.system = RitzSystem(robot, points_per_module, damping=damping)
        self.terms = ModelTerms(self.system)
        self._dyn = RitzDynamics(robot, points_per_module, damping=damping)
        self.tip = self.terms.tip
        n_q = self.system.n_q
        self._rows3 = np.zeros((3, n_q))
        self._rows3[:, self.tip] = np.eye(3)
        self._axes = np.arange(2) if self.params.axial == 'decoupled' else np.arange(3)
        self._rows = self._rows3[self._axes]
        self.q_hat = self.system.straight_q()
        self.v_hat = np.zeros(n_q)
        self.axial_stiffness = math.nan
        self.reset()

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None,
              pressures: ArrayLike | None = None, tip_torque: ArrayLike | None = None) -> None:
        """Restart the model (default: at rest in the equilibrium for `pressures` and the axial prior) and the filters.

        Raises:
            ConfigError: a malformed argument.
        """
        system, par = self.system, self.params
        p = np.zeros(3 * system.n_modules) if pressures is None else system.pressures_vector(pressures)
        tau = np.zeros(3) if tip_torque is None else _vec3(tip_torque, 'tip_torque')
        prior = np.array([0.0, 0.0, par.axial_prior if par.axial in ('stiffness', 'decoupled') else 0.0])
        if q0 is None:
            eq = self._dyn.equilibrium(p, prior, tau)
            self.q_hat = eq.q.copy() if eq.converged else system.straight_q()
        else:
            self.q_hat = system.validated_state(q0, 'q0').copy()
        self.v_hat = np.zeros(system.n_q) if v0 is None else system.validated_state(v0, 'v0').copy()
        self.filter = StateVariableFilter(2.0 * math.pi * par.cutoff)
        self._a_filt: Array | None = None
        self._f_static: Array | None = None
        self._f_inertial = np.zeros(3)
        self._f_axial: float | None = None
        self._d_bar: float | None = None  # low-passed d = dN_s/ds, 'stiffness' mode
        self.youngs_scale = 1.0
        self._t: float | None = None
        self._ticks = 0
        self._p_last, self._tau_last = p, tau
        self.axial_stiffness = math.nan
        if par.axial == 'decoupled':
            self._refresh_axial_stiffness(p, prior, tau)
        self.force = np.zeros(3)

    def _refresh_axial_stiffness(self, p: Array, f: Array, tau: Array) -> None:
        """k_ax = 1 / (K^-1)_zz at the tip, K = -dQ/dq at (q_hat, 0) with the current inputs."""
        system = self.system
        k_mat = -system.stiffness(self.q_hat, np.zeros(system.n_q), self.terms.loads(p, f, tau))
        iz = self.tip.start + 2
        try:
            compliance = float(np.linalg.solve(k_mat, np.eye(system.n_q)[iz])[iz])
        except np.linalg.LinAlgError:
            return
        if compliance > 0.0 and math.isfinite(compliance):
            self.axial_stiffness = 1.0 / compliance

    def update(self, t: float, tip_measured: ArrayLike, pressures: ArrayLike,
               tip_torque: ArrayLike | None = None) -> ObserverOutput:
        """One observer tick at time t [s].

        Args:
            t: time [s]; the first call only initialises the filters.
            tip_measured: measured tip position in `flop_base`, shape (3,) [m] (noisy).
            pressures: applied pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_torque: known tip torque, shape (3,) [N m].

        Returns:
            The estimate.

        Raises:
            ConfigError: a malformed argument (the observer state is unchanged).
            DynamicsError: the model became undefined (q_hat degenerate).
        """
        par, system = self.params, self.system
        x_m = _vec3(tip_measured, 'tip_measured')
        p = system.pressures_vector(pressures)
        tau = np.zeros(3) if tip_torque is None else _vec3(tip_torque, 'tip_torque')
        t = float(t)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        x_f, v_f, a_f = self.filter.update(dt, x_m)
        if self._a_filt is None or par.acceleration_filter <= 0.0 or dt <= 0.0:
            self._a_filt = a_f.copy()
        else:
            self._a_filt = self._a_filt + (1.0 - math.exp(-dt / par.acceleration_filter)) * (a_f - self._a_filt)
        tip = self.tip
        ax, n_ax = self._axes, len(self._axes)
        decoupled, identify = par.axial == 'decoupled', par.axial == 'stiffness'
        f_known = np.zeros(3)
        if decoupled:
            f_known[2] = par.axial_prior + par.axial_damping * (v_f[2] - self.v_hat[tip.start + 2])
        elif identify:
            f_known[2] = par.axial_prior
        terms = self.terms.at(self.q_hat, self.v_hat, p, f_known, tau, want_force=True)
        assert terms.force is not None
        h = terms.h + terms.force @ f_known  # the known axial load, not estimated
        if par.axial in ('internal', 'stiffness'):  # lateral tip force and a uniform internal axial force
            assert terms.inputs is not None
            c_u = np.column_stack([terms.force[:, :2], terms.inputs[:, self.terms.axial_load_rows].sum(axis=1)])
        else:
            c_u = terms.force[:, ax]
        # -(elastic force): Q(q, 0, 0) = gravity + elastic, the elastic part proportional to E (Eq. 11, 13)
        zero = np.zeros(system.n_q)
        internal = system.gravity_force - system.evaluate(self.q_hat, zero, self.terms.loads(
            np.zeros_like(p), np.zeros(3), np.zeros(3))).force
        if identify:
            h = h - (self.youngs_scale - 1.0) * internal  # the model's elastic forces scaled by s
        b_tip = (self._a_filt + par.kd * (v_f - self.v_hat[tip]) + par.kp * (x_f - self.q_hat[tip]))[ax]
        qdd, u = augmented_solve(terms.mass, h, c_u, self._rows, np.zeros((n_ax, n_ax)), b_tip)
        # the split u = Lambda b + u_s (u is linear in b) and d = du/ds (u is linear in h)
        sol = np.linalg.solve(terms.mass, np.column_stack([c_u, internal]))
        lam = np.linalg.inv(self._rows @ sol[:, :n_ax])
        lam_b = np.zeros(3)
        lam_b[ax] = lam @ b_tip
        f_raw = np.zeros(3)
        f_raw[ax] = u
        d_scale = lam @ (self._rows @ sol[:, n_ax])
        if identify:
            self._identify_scale(dt, float(u[2] - (lam @ b_tip)[2]), float(d_scale[2]))
            f_raw[2] += par.axial_prior
        sens = np.zeros(3)
        sens[ax] = d_scale
        if not decoupled:
            lam_b[2] = 0.0  # the axial reading is slow-filtered as a whole below
        sens = par.stiffness_uncertainty * np.abs(sens)
        # integrate the model (semi-implicit Euler)
        if dt > 0.0:
            self.v_hat = self.v_hat + dt * qdd
            self.q_hat = self.q_hat + dt * self.v_hat
        if decoupled:
            self._ticks += 1
            if self._ticks % par.stiffness_every == 0 or not math.isfinite(self.axial_stiffness):
                self._refresh_axial_stiffness(p, np.array([0.0, 0.0, par.axial_prior]), tau)
            f_raw[2] = par.axial_prior + self.axial_stiffness * (x_f[2] - self.q_hat[tip.start + 2])
        f_stat = f_raw - lam_b
        # output filters
        if self._f_static is None or dt <= 0.0:
            self._f_static, self._f_inertial = f_stat.copy(), np.zeros(3)
        else:
            a_s = 1.0 - math.exp(-dt / par.force_filter) if par.force_filter > 0.0 else 1.0
            a_i = 1.0 - math.exp(-dt / par.inertial_filter) if par.inertial_filter > 0.0 else 1.0
            self._f_static = self._f_static + a_s * (f_stat - self._f_static)
            self._f_inertial = self._f_inertial + a_i * (lam_b - self._f_inertial)
        est = self._f_static + self._f_inertial
        if self._f_axial is None or dt <= 0.0:
            self._f_axial = float(f_raw[2])
        else:
            a_z = 1.0 - math.exp(-dt / par.axial_filter) if par.axial_filter > 0.0 else 1.0
            self._f_axial += a_z * (float(f_raw[2]) - self._f_axial)
        est[2] = float(np.clip(self._f_axial, -par.axial_limit, par.axial_limit))
        self.force = est
        return ObserverOutput(force=est.copy(), raw_force=f_raw, tip_filtered=x_f.copy(),
                              tip_model=self.q_hat[tip].copy(), stiffness_sensitivity=sens,
                              youngs_scale=self.youngs_scale)

    def _identify_scale(self, dt: float, n_static: float, d_n: float) -> None:
        """Move s = E_plant / E_model toward the scale that zeroes the quasi-static internal axial force.

        N_s is linear in s at the current state with slope d (the model's axial elastic force read at
        the tip), so s - N_s / d zeroes it (a Newton step). The step is blended with the nominal s = 1
        by w = d_bar^2 / (d_bar^2 + scale_prior_force^2) (d_bar: d low-passed), which weighs the
        stretch reading against the prior by its conditioning, and s follows the blend through a
        first-order low-pass (`scale_filter`); clamped to `SCALE_RANGE`.
        """
        par = self.params
        a = 1.0 - math.exp(-dt / par.scale_filter) if (par.scale_filter > 0.0 and dt > 0.0) else 1.0
        self._d_bar = d_n if self._d_bar is None else self._d_bar + a * (d_n - self._d_bar)
        if dt <= 0.0:
            return
        d_bar = self._d_bar
        w = d_bar * d_bar / (d_bar * d_bar + par.scale_prior_force**2) if d_bar != 0.0 else 0.0
        target = w * (self.youngs_scale - n_static / d_bar) + (1.0 - w) if w > 0.0 else 1.0
        lo, hi = SCALE_RANGE
        self.youngs_scale = float(np.clip(self.youngs_scale + a * (target - self.youngs_scale), lo, hi))


# --- plants and scenarios for tests and benchmarks ------------------------------------------------

class LaggedPlant:
    """The Ritz dynamics (production ROS2 stepper) behind a first-order pressure lag: the test plant.

    p_applied' = (p_command - p_applied) / lag, discretised exactly over each step (lag 0: no lag).

    Args:
        robot: the plant's arm (possibly off-nominal, see `make_plant`).
        pressure_lag: time constant of the pressure lag [s].
        points_per_module: series points per module.

    Attributes:
        dynamics: the `RitzDynamics` stepper.
        applied: pressures applied to the arm now, shape (3 n_modules,) [Pa].
    """

    def __init__(self, robot: Manipulator, pressure_lag: float = 0.0, points_per_module: int = 3) -> None:
        _check_positive('pressure_lag', pressure_lag)
        self.robot = robot
        self.pressure_lag = float(pressure_lag)
        self.dynamics = RitzDynamics(robot, points_per_module)
        system = self.dynamics.system
        self._tip = system.series.node_index(system.n_modules - 1, system.points_per_module - 1)
        self.applied = np.zeros(3 * system.n_modules)

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.dynamics.t

    @property
    def q(self) -> Array:
        """Generalised coordinates, shape (n_q,) [m]."""
        return self.dynamics.q

    @property
    def v(self) -> Array:
        """Their rates, shape (n_q,) [m/s]."""
        return self.dynamics.v

    @property
    def tip_position(self) -> Array:
        """Tip node (`Series.node_index` of the last module's last node), shape (3,) [m]."""
        return self.dynamics.q[self._tip]

    def settle(self, pressures: ArrayLike, tip_force: ArrayLike = (0.0, 0.0, 0.0),
               tip_torque: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Put the arm at rest in the equilibrium for constant inputs (applied pressures = `pressures`).

        Raises:
            DynamicsError: the equilibrium did not converge.
        """
        from flop_ros.model.dynamics import DynamicsError

        eq = self.dynamics.equilibrium(pressures, tip_force, tip_torque)
        if not eq.converged:
            msg = f'no equilibrium for the initial inputs: {eq.message}'
            raise DynamicsError(msg)
        self.dynamics.reset(eq.q)
        self.applied = self.dynamics.system.pressures_vector(pressures).copy()

    def step(self, dt: float, pressures: ArrayLike, tip_force: ArrayLike = (0.0, 0.0, 0.0),
             tip_torque: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Advance by dt [s]: the lag moves the applied pressures toward the command, then the arm steps."""
        cmd = self.dynamics.system.pressures_vector(pressures)
        if self.pressure_lag > 0.0:
            self.applied = self.applied + (1.0 - math.exp(-dt / self.pressure_lag)) * (cmd - self.applied)
        else:
            self.applied = cmd.copy()
        self.dynamics.step(dt, self.applied, tip_force, tip_torque)


def off_nominal_robot(module: ModuleParams | None = None, n_modules: int = 1, youngs_scale: float = 1.0,
                      tip_mass_scale: float = 1.0, gravity: ArrayLike = (0.0, 0.0, 9.81)) -> Manipulator:
    """An arm of `n_modules` copies of `module` (Table I default) with E and the tip mass scaled."""
    base = ModuleParams.stiff_flop() if module is None else module
    mod = replace(base, youngs_modulus=base.youngs_modulus * youngs_scale, tip_mass=base.tip_mass * tip_mass_scale)
    return Manipulator([mod] * n_modules, gravity=gravity)


def make_plant(youngs_scale: float = 1.0, tip_mass_scale: float = 1.0, pressure_lag: float = 0.0,
               module: ModuleParams | None = None, n_modules: int = 1) -> LaggedPlant:
    """A test plant: E * youngs_scale, tip_mass * tip_mass_scale and a pressure lag [s]."""
    return LaggedPlant(off_nominal_robot(module, n_modules, youngs_scale, tip_mass_scale), pressure_lag)


@dataclass(frozen=True)
class CircleReference:
    """A horizontal circle x = c + r(t) (cos w t, sin w t, 0), the radius ramped in smoothly.

    r(t) = radius * s(t / ramp) with the quintic smoothstep s (zero velocity and acceleration at both
    ends), so the reference starts at the centre at rest and has exact derivatives.

    Attributes:
        center: centre in `flop_base` [m], shape (3,) (z is ignored when z is not commanded).
        radius: [m].
        period: [s].
        ramp: duration of the radius ramp [s].
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 5e-3
    period: float = 3.0
    ramp: float = 1.0

    def __call__(self, t: float) -> tuple[Array, Array, Array]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at time t [s], each shape (3,)."""
        w = 2.0 * math.pi / self.period
        if self.ramp > 0.0 and t < self.ramp:
            s = max(t, 0.0) / self.ramp
            r = self.radius * (10 * s**3 - 15 * s**4 + 6 * s**5)
            dr = self.radius * (30 * s**2 - 60 * s**3 + 30 * s**4) / self.ramp
            ddr = self.radius * (60 * s - 180 * s**2 + 120 * s**3) / self.ramp**2
        else:
            r, dr, ddr = self.radius, 0.0, 0.0
        c, s_ = math.cos(w * t), math.sin(w * t)
        u, u_perp = np.array([c, s_, 0.0]), np.array([-s_, c, 0.0])
        pos = np.asarray(self.center, dtype=float) + r * u
        vel = dr * u + r * w * u_perp
        acc = ddr * u + 2.0 * dr * w * u_perp - r * w * w * u
        return pos, vel, acc


@dataclass
class ClosedLoopRun:
    """Samples of a closed-loop run (`run_tip_tracking`), one per tick.

    Attributes:
        t: [s], shape (T,); tip: plant tip [m], shape (T, 3); reference: [m], shape (T, 3);
        command: commanded pressures [Pa], shape (T, n_in); feasible, saturated: per tick (bool);
        tick_time: wall time of each controller update [s], shape (T,); status: 'finished' or the failure.
    """

    t: Array
    tip: Array
    reference: Array
    command: Array
    feasible: NDArray[np.bool_]
    saturated: NDArray[np.bool_]
    tick_time: Array
    status: str = 'finished'
    extra: dict[str, Array] = field(default_factory=dict)


def run_tip_tracking(plant: LaggedPlant, controller: TipController | ConfigurationController,
                     reference: Callable[[float], tuple[Array, Array | None, Array | None]], duration: float,
                     dt: float = 1e-3, initial_pressures: ArrayLike | None = None,
                     tip_force: Callable[[float], ArrayLike] | None = None) -> ClosedLoopRun:
    """Run the controller at 1/dt against the plant, both from rest in the equilibrium of `initial_pressures`.

    Args:
        plant: the plant (its state is reset to the equilibrium).
        controller: the controller (reset here).
        reference: t -> (position, velocity or None, acceleration or None) of the controlled node
            (the first node of a multi-node task: the reference of each sample).
        duration: [s].
        dt: controller period = plant step [s].
        initial_pressures: start pressures [Pa] (default: the controller's common mode or mid-range).
        tip_force: t -> external tip force on the plant [N] (unknown to the controller).

    Returns:
        The samples, with the plant's controlled nodes in extra['nodes'], shape (T, n_nodes, 3) [m];
        a plant failure ends the run early with status set.
    """
    import time

    from flop_ros.model.dynamics import DynamicsError

    n_steps = int(round(duration / dt))
    p0 = controller._p_ref.copy() if initial_pressures is None else controller.system.pressures_vector(
        initial_pressures)
    f0 = np.zeros(3) if tip_force is None else np.asarray(tip_force(0.0), dtype=float)
    plant.settle(p0, f0)
    controller.reset(p0)
    n_in = p0.shape[0]
    ts, tips, refs = np.zeros(n_steps), np.zeros((n_steps, 3)), np.zeros((n_steps, 3))
    cmds, feas, sat, tick = np.zeros((n_steps, n_in)), np.zeros(n_steps, bool), np.zeros(n_steps, bool), \
        np.zeros(n_steps)
    nodes = np.zeros((n_steps, len(controller.nodes), 3))
    status, done = 'finished', 0
    for i in range(n_steps):
        t = i * dt
        pos, vel, acc = reference(t)
        c0 = time.perf_counter()
        try:
            out = controller.update(t, plant.q, plant.v, pos, vel, acc)
        except DynamicsError as err:
            status = f'controller failed at t = {t:.3f} s: {err}'
            break
        tick[i] = time.perf_counter() - c0
        ts[i], tips[i], refs[i], cmds[i], feas[i], sat[i] = t, plant.tip_position, pos, out.pressures, \
            out.feasible, out.saturated
        q_now = plant.q
        nodes[i] = [q_now[sl] for sl in controller.nodes]
        done = i + 1
        plant.step(dt, out.pressures, (0.0, 0.0, 0.0) if tip_force is None else tip_force(t))
        if plant.dynamics.status == 'failed' or not np.all(np.abs(plant.q) < 1.0):
            status = f'plant failed at t = {t:.3f} s: {plant.dynamics.message or "diverged"}'
            break
    return ClosedLoopRun(t=ts[:done], tip=tips[:done], reference=refs[:done], command=cmds[:done],
                         feasible=feas[:done], saturated=sat[:done], tick_time=tick[:done], status=status,
                         extra={'nodes': nodes[:done]})


__all__ = ['BoundedSolution', 'CircleReference', 'ClosedLoopRun', 'ConfigurationController', 'ConfigurationParams',
           'ControlOutput', 'ControllerParams',
           'ForceObserver', 'InputTerms', 'LaggedPlant', 'ModelTerms', 'ObserverOutput', 'ObserverParams',
           'SCALE_RANGE', 'StateVariableFilter', 'TaskLinearisation', 'TipController', 'augmented_solve',
           'bounded_lsq', 'bounded_task_solve', 'make_plant', 'off_nominal_robot', 'run_tip_tracking',
           'transmission_zeros']
