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

from flop_ros.model.control import _kernels as _kn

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
    lo = np.ascontiguousarray(lower, dtype=float)
    hi = np.ascontiguousarray(upper, dtype=float)
    n = a_mat.shape[1]
    start = np.zeros(n) if x0 is None else np.ascontiguousarray(x0, dtype=float)
    x = np.empty(n)
    iterations = _kn.active_set(np.ascontiguousarray(a_mat.T @ a_mat), np.ascontiguousarray(a_mat.T @ rhs), lo, hi,
                                start, x0 is not None, max_iter, x)
    if iterations >= 0:
        return x, int(iterations)
    res = lsq_linear(a_mat, rhs, bounds=(lo, hi), method='bvls')
    return np.clip(np.asarray(res.x, dtype=float), lo, hi), max_iter


def normal_equations_bvls(hess: Array, grad: Array, lower: Array, upper: Array) -> Array | None:
    """The cycling fallback: min x^T H x / 2 - g^T x in the box by scipy BVLS on R x = R^-T g (H = R^T R).

    Returns None when H is not positive definite.
    """
    try:
        r_mat = np.linalg.cholesky(hess).T
    except np.linalg.LinAlgError:
        return None
    res = lsq_linear(r_mat, np.linalg.solve(r_mat.T, grad), bounds=(lower, upper), method='bvls')
    out: Array = np.clip(np.asarray(res.x, dtype=float), lower, upper)
    return out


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

    Raises:
        numpy.linalg.LinAlgError: M or the regularised normal equations are not positive definite.
    """
    m_arr, h_arr = np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(h, dtype=float)
    b_in = np.ascontiguousarray(B_inputs, dtype=float)
    a1 = np.ascontiguousarray(np.atleast_2d(np.asarray(A1, dtype=float)))
    rhs = np.ascontiguousarray(np.atleast_1d(np.asarray(b, dtype=float)))
    lo, hi = np.ascontiguousarray(lower, dtype=float), np.ascontiguousarray(upper, dtype=float)
    n_q, n_u = b_in.shape
    n_t = a1.shape[0]
    if extra_rows is not None:
        e_rows = np.ascontiguousarray(np.atleast_2d(np.asarray(extra_rows, dtype=float)))
        e_rhs = np.ascontiguousarray(np.atleast_1d(np.asarray(extra_rhs, dtype=float)))
        weights = np.ones(e_rows.shape[0]) if extra_weights is None else np.broadcast_to(
            np.asarray(extra_weights, dtype=float), (e_rows.shape[0],))
        w_rows, w_rhs = weights[:, None] * e_rows, weights * e_rhs  # the weights folded into the rows
    else:
        e_rows, e_rhs = np.zeros((0, n_u)), np.zeros(0)
        w_rows, w_rhs = e_rows, e_rhs
    ref = 0.5 * (lo + hi) if u_ref is None else np.ascontiguousarray(u_ref, dtype=float)
    start = np.zeros(n_u) if u0 is None else np.ascontiguousarray(u0, dtype=float)
    u, qdd, task_res = np.empty(n_u), np.empty(n_q), np.empty(n_t)
    hess, grad = np.empty((n_u, n_u)), np.empty(n_u)
    sol, gain, target = np.empty((n_q, n_u + 1)), np.empty((n_t, n_u + 1)), np.empty(n_t)
    iterations = _kn.task_solve(m_arr, h_arr, b_in, a1, rhs, lo, hi, np.ascontiguousarray(w_rows),
                                np.ascontiguousarray(w_rhs), 1.0, float(tikhonov), ref, start, u0 is not None, u, qdd,
                                task_res, hess, grad, sol, gain, target)
    if iterations == _kn.NOT_CONVERGED:
        fallback = normal_equations_bvls(hess, grad, lo, hi)
        if fallback is not None:
            u = fallback
            _kn.finish_task(sol, gain, target, u, qdd, task_res)
            iterations = 100
    if iterations < 0:
        raise np.linalg.LinAlgError('bounded_task_solve: the mass matrix or the task normal equations are not '
                                    'positive definite')
    residual = float(np.linalg.norm(task_res))
    span = np.maximum(hi - lo, 1e-300)
    at_lo, at_hi = u <= lo + 1e-9 * span, u >= hi - 1e-9 * span
    return BoundedSolution(inputs=u, acceleration=qdd, task_residual=task_res, residual=residual,
                           extra_residual=e_rows @ u - e_rhs, at_lower=at_lo, at_upper=at_hi,
                           saturated=bool(np.any(at_lo | at_hi)), feasible=residual <= feasibility_tol,
                           iterations=int(iterations))
