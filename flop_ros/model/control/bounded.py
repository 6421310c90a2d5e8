"""Eq. 23 with bounded inputs: the task rows as a box-constrained least-squares problem.

Pneumatic chambers only push: `bounded_task_solve` keeps the pressures in [p_min, p_max], adds the
common-mode rows and a Tikhonov term, and reports whether the task was reachable (`BoundedSolution`);
`bounded_lsq` is its small active-set solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import lsq_linear

Array = NDArray[np.float64]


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
