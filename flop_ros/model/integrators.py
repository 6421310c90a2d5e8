"""Time integrators of the Ritz dynamics M(q) q_ddot = Q(q, q_dot, inputs) on y = (q, v).

- `implicit_euler_step`: the linearly implicit Euler (a first-order Rosenbrock-W
  method) (I - h J) dy = h f(y) with J = [[0, I], [M^-1 K, -M^-1 C]]: K = dQ/dq by forward
  differences, refreshed every `every` steps or when a node has moved by more than `move_tol`
  since, and M and the damping matrix C exact each step (a stale C destabilises the stiff damped
  modes that bending brings: 5 points, distributed damping). The block system is solved without M^-1:
  (M + h C - h^2 K) dv = h (Q + h K v), then v += dv, q += h v. The method is first order for
  any K (a stale K only costs accuracy in the stiff modes, never consistency) and L-stable with the
  exact K. Explicit schemes are out of reach at 1 ms: Eq. 18 read literally (damping='distributed')
  puts a bending mode near -9300 1/s, and with 5 points per module even the lumped reading has one
  near -7500 1/s (one module, see bench/dynamics.py).
- `rosenbrock2_step` (production): the two-stage Rosenbrock-W method ROS2 (Verwer et al. 1999) with
  the same iteration matrix: second order for any K (a W-method), so it keeps the lightly damped
  46 Hz axial mode that implicit Euler damps out at 1 ms (time constant ~25 ms instead of ~34 s)
  while the stiff modes stay stable. Its stability function has R(inf) = (2 g^2 - 4 g + 1)/(2 g^2),
  zero (L-stable) for both roots g = 1 +- 1/sqrt 2, and it is A-stable for g >= 1/4. Verwer et al.
  take 1 + 1/sqrt 2 for positivity; we take g = 1 - 1/sqrt 2, whose error constant is smaller.
  Driver-grade accuracy comes from substeps (`substepped`): the simulator splits a step of dt into
  ceil(dt / max_substep) equal steps; the default max_substep, 0.5 ms positions-only (DRIVER_MAX_SUBSTEP)
  and 1/3 ms sheared (DRIVER_MAX_SUBSTEP_SHEARED), keeps the peak tip deviation from fine RK4 after a
  100 kPa step at 1 ms within 0.15 mm (one module, 3 points: positions-only 0.35 mm with one ROS2 step,
  0.14 mm with two; sheared 0.37 / 0.154 / 0.077 mm with one / two / three; bench/core_speed.py prints the table).
- `rk4_step`: classical fixed-step RK4, for reference (stable for dt <~ 2.7 ms at 3 points and
  lumped damping, 0.3 ms with distributed damping, one module; less with more points or modules).

The compiled entry points (`compiled_stepper`: one per method and model kind, e.g.
`rosenbrock2_kirchhoff`) take (sim, h, pressures): the simulator buffer (`simulator_buffer`,
`sim_views`) holds the state, the tip load, the Jacobian state, the substep length, scratch (no
allocation per step) and the packed model. Inputs are held constant over a step (zero-order hold, as
the driver does). A step that fails (status != OK) leaves y untouched. The steppers themselves are
kind-generic: they take the kind's `evaluate` (`flop_ros.model._packed`) as their first argument and
are specialised inside each entry point, so an entry point contains one kernel only.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit
from numba.extending import register_jitable
from numpy.typing import NDArray

from flop_ros.model import _cache
from flop_ros.model._dynamics_kernels import (
    BAD_INPUT,
    MASS,
    MASS_AND_DAMPING,
    MASS_NOT_DEFINITE,
    NON_FINITE,
    OK,
    SINGULAR_MATRIX,
    assemble_loads,
    cholesky_solve,
    lu_factor,
    lu_solve,
    solve_in_place,
    view2,
    view3,
)
from flop_ros.model._packed import (
    KIRCHHOFF,
    SHEARED,
    coefficients,
    dimensions,
    evaluate_kirchhoff,
    evaluate_sheared,
    forward_difference_stiffness,
    node_count,
    prepare_kernel,
)

Array = NDArray[np.float64]


#: the simulator buffer `sim`, the array a stepper takes besides h and the pressures (each array
#: argument costs ~0.2 us of numba dispatch):
#: [n_q, n_in, max_substep, y (2 n_q), force (3), torque (3), work, scratch, model]
SIM_HEADER = 3
#: the substep length the driver uses [s] (see the module docstring): positions-only form ...
DRIVER_MAX_SUBSTEP = 5e-4
#: ... and sheared form (its fast shear modes need three substeps per 1 ms period for 0.15 mm)
DRIVER_MAX_SUBSTEP_SHEARED = 1e-3 / 3
#: the most substeps one step may take (a longer dt is refused: every step ends in bounded time)
MAX_SUBSTEPS = 10_000
#: a failed (sub)step is retried in 2, 4, ... 2^RETRY_DEPTH equal pieces before it counts as failed
RETRY_DEPTH = 4
#: every stepper's one compiled signature, (sim, h, pressures) -> status (see `compiled_stepper`)
STEP_SIGNATURE = 'int64(float64[::1], float64, float64[::1])'


def work_size(n_q: int) -> int:
    """Length of the implicit steppers' state in `sim` (see `stepper_work`)."""
    return 4 + n_q + n_q * n_q


def scratch_size(n_q: int, n_in: int) -> int:
    """Length of the steppers' scratch in `sim`.

    4 matrices, 12 vectors of n_q, the loads, then the state before a retried substep and before the
    substeps (`substepped`).
    """
    return 4 * n_q * n_q + 12 * n_q + 6 + n_in + 4 * n_q


def simulator_buffer(model: Array, n_q: int, n_in: int, every: int, move_tol: float, fd_step: float,
                     max_substep: float | None) -> Array:
    """A zeroed simulator buffer for `model` with n_q coordinates and n_in pressure inputs.

    The Jacobian refresh policy of `stepper_work` (every [steps], move_tol [m], fd_step [m]) and the
    longest substep [s] (None: a step is never split) are stored in it. Read and write its parts
    through the views of `sim_views`.
    """
    sim = np.zeros(SIM_HEADER + 2 * n_q + 6 + work_size(n_q) + scratch_size(n_q, n_in) + model.shape[0])
    sim[0], sim[1], sim[2] = n_q, n_in, 0.0 if max_substep is None else max_substep
    sim[sim.shape[0] - model.shape[0]:] = model
    _, _, _, work, _, _ = sim_views(sim)
    work[:3] = every, move_tol, fd_step
    return sim


@njit(cache=True)
def sim_views(sim):  # type: ignore[no-untyped-def]
    """Views (y, force, torque, work, scratch, model) of a simulator buffer (`simulator_buffer`).

    y = (q, v) is the state, force [N] and torque [N m] the tip load held over a step.
    """
    n_q = int(sim[0])
    n_in = int(sim[1])
    o = SIM_HEADER
    y = sim[o:o + 2 * n_q]
    force = sim[o + 2 * n_q:o + 2 * n_q + 3]
    torque = sim[o + 2 * n_q + 3:o + 2 * n_q + 6]
    o += 2 * n_q + 6
    n_work = 4 + n_q + n_q * n_q
    work = sim[o:o + n_work]
    o += n_work
    n_scratch = 4 * n_q * n_q + 12 * n_q + 6 + n_in + 4 * n_q
    return y, force, torque, work, sim[o:o + n_scratch], sim[o + n_scratch:]


@njit(cache=True)
def stepper_work(work, n_q):  # type: ignore[no-untyped-def]
    """Views of the implicit steppers' state.

    work = [every, move_tol, fd_step, steps since the refresh of jac, q at that refresh (n_q), jac (n_q x n_q)]:
    refresh jac = dQ/dq [N/m] after `every` steps or when a node has moved by more than move_tol [m];
    fd_step [m] is the forward-difference step. Set work[3] >= every to force a refresh.
    Returns (jac_info = work[3:4 + n_q], jac, every, move_tol, fd_step).
    """
    jac = view2(work, 4 + n_q, n_q, n_q)
    return work[3:4 + n_q], jac, int(work[0]), work[1], work[2]


@njit(cache=True)
def _begin_step(sim, h, pressures, n_mats, n_vecs):  # type: ignore[no-untyped-def]
    """What every stepper does first: check h and the pressures, carve the scratch, assemble the loads.

    Returns (status, y, work, model, n_mod, n_g, softening, law, mats, vecs, loads): status is
    BAD_INPUT unless h is positive and finite and the pressures have the buffer's length and are,
    with the tip load, finite (`assemble_loads`); mats are n_mats scratch matrices (n_q, n_q), vecs
    n_vecs scratch vectors (n_q,) (see `scratch_size`).
    """
    y, force, torque, work, scratch, model = sim_views(sim)
    n_q = y.shape[0] // 2
    n_mod, n_g, softening, law = dimensions(model)
    o = n_mats * n_q * n_q
    o2 = o + n_vecs * n_q
    mats = view3(scratch, 0, n_mats, n_q, n_q)
    vecs = view2(scratch, o, n_vecs, n_q)
    loads = scratch[o2:o2 + 6 + 3 * n_mod]
    status = BAD_INPUT
    if h > 0.0 and math.isfinite(h) and pressures.shape[0] == int(sim[1]):
        status = assemble_loads(pressures, force, torque, coefficients(model, n_mod), loads)
    return status, y, work, model, n_mod, n_g, softening, law, mats, vecs, loads


@njit(cache=True)
def _accept(q, v, q_new, v_new, jac_info):  # type: ignore[no-untyped-def]
    """Copy the new state into (q, v) if it is finite; returns a status."""
    n_q = q.shape[0]
    for i in range(n_q):
        if not (math.isfinite(q_new[i]) and math.isfinite(v_new[i])):
            return NON_FINITE
    for i in range(n_q):
        q[i] = q_new[i]
        v[i] = v_new[i]
    jac_info[0] += 1.0
    return OK


@register_jitable
def _eom_and_stiffness(evaluate, model, n_mod, n_g, q, v, loads, softening, law, m, f, c, jac, jac_info, every,  # type: ignore[no-untyped-def]
                       move_tol, fd_step):
    """M, Q, C at the start of a step (into m, f, c) and a refreshed K = dQ/dq (into jac).

    K is refreshed by forward differences when it is `every` steps old or a node has moved by more
    than move_tol [m] since (the shear and twist coordinates are angles: they count by age only).
    """
    status = evaluate(model, n_mod, n_g, q, v, loads, softening, law, MASS_AND_DAMPING, m, f, c)
    if status != OK:
        return status
    n_q = q.shape[0]
    refresh = jac_info[0] >= every
    if not refresh:
        for i in range(node_count(model, n_mod, n_q)):
            if abs(q[i] - jac_info[1 + i]) > move_tol:
                refresh = True
                break
    if not refresh:
        return OK
    status = forward_difference_stiffness(evaluate, model, n_mod, n_g, q, v, loads, softening, law, f,  # type: ignore[no-untyped-call]
                                          fd_step, jac)
    if status != OK:
        return status
    jac_info[0] = 0.0
    for i in range(n_q):
        jac_info[1 + i] = q[i]
    return OK


@njit(cache=True)
def _w_factor(m, c, jac, g, a, piv):  # type: ignore[no-untyped-def]
    """Factor the iteration matrix M + g C - g^2 K of (I - g W) into (a, piv); False if singular."""
    n_q = m.shape[0]
    for i in range(n_q):
        for j in range(n_q):
            a[i, j] = m[i, j] + g * c[i, j] - g * g * jac[i, j]
    return lu_factor(a, piv)


@njit(cache=True)
def _w_solve(a, piv, jac, g, rq, rv, out_q, out_v):  # type: ignore[no-untyped-def]
    """Solve (I - g W) (kq, kv) = (rq, M^-1 Mrv) with W = [[0, I], [M^-1 K, -M^-1 C]], (a, piv) from `_w_factor`.

    `rv` is passed premultiplied by M; eliminating kq = rq + g kv leaves
    (M + g C - g^2 K) kv = M rv + g K rq.
    """
    n_q = rq.shape[0]
    for i in range(n_q):
        acc = rv[i]
        for j in range(n_q):
            acc += g * jac[i, j] * rq[j]
        out_v[i] = acc
    lu_solve(a, piv, out_v)
    for i in range(n_q):
        out_q[i] = rq[i] + g * out_v[i]


ROS2_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


@register_jitable
def _acceleration(evaluate, model, n_mod, n_g, q, v, loads, softening, law, m, c, out):  # type: ignore[no-untyped-def]
    """Set out = M(q)^-1 Q(q, v) (m and c are scratch); returns a status code."""
    status = evaluate(model, n_mod, n_g, q, v, loads, softening, law, MASS, m, out, c)
    if status != OK:
        return status
    if not cholesky_solve(m, out):  # M is symmetric positive definite
        return MASS_NOT_DEFINITE
    return OK


@register_jitable
def implicit_euler_step(evaluate, sim, h, pressures):  # type: ignore[no-untyped-def]
    """One linearly implicit Euler step of size h [s] on the state of `sim`, in place.

    Args:
        sim: the simulator buffer (`simulator_buffer`): state, tip load, Jacobian state, scratch, model.
        h: step [s], positive and finite.
        pressures: (n_in,) [Pa], finite.

    Returns:
        Status code of `flop_ros.model._dynamics_kernels` (OK, BAD_INPUT, NON_FINITE, SOFTENING_LIMIT,
        FRAME_SINGULAR, SINGULAR_MATRIX, MASS_NOT_DEFINITE); the state changes only on OK.
    """
    status, y, work, model, n_mod, n_g, softening, law, mats, vecs, loads = _begin_step(sim, h, pressures, 3, 4)
    if status != OK:
        return status
    n_q = y.shape[0] // 2
    jac_info, jac, every, move_tol, fd_step = stepper_work(work, n_q)
    m, c, a = mats[0], mats[1], mats[2]
    f, rhs, q_new, piv = vecs[0], vecs[1], vecs[2], vecs[3]
    q = y[:n_q]
    v = y[n_q:]
    status = _eom_and_stiffness(evaluate, model, n_mod, n_g, q, v, loads, softening, law, m, f, c, jac, jac_info,  # type: ignore[no-untyped-call]
                                every, move_tol, fd_step)
    if status != OK:
        return status
    # (M + h C - h^2 K) dv = h (Q + h K v)
    h2 = h * h
    for i in range(n_q):
        kv = 0.0
        for j in range(n_q):
            a[i, j] = m[i, j] + h * c[i, j] - h2 * jac[i, j]
            kv += jac[i, j] * v[j]
        rhs[i] = h * (f[i] + h * kv)
    if not solve_in_place(a, rhs, piv):
        return SINGULAR_MATRIX
    for i in range(n_q):
        rhs[i] += v[i]  # v_new
        q_new[i] = q[i] + h * rhs[i]
    return _accept(q, v, q_new, rhs, jac_info)


@register_jitable
def rosenbrock2_step(evaluate, sim, h, pressures):  # type: ignore[no-untyped-def]
    """One ROS2 (Rosenbrock-W, order 2) step of size h [s] on the state of `sim`, in place.

    (I - gamma h W) k1 = F(y_n);  (I - gamma h W) k2 = F(y_n + h k1) - 2 k1;
    y_n+1 = y_n + h (3 k1 + k2)/2, with W built from M, C at y_n and the refreshed K.
    Arguments and return value as for `implicit_euler_step`.
    """
    status, y, work, model, n_mod, n_g, softening, law, mats, vecs, loads = _begin_step(sim, h, pressures, 4, 11)
    if status != OK:
        return status
    n_q = y.shape[0] // 2
    jac_info, jac, every, move_tol, fd_step = stepper_work(work, n_q)
    m, c, m2, lu = mats[0], mats[1], mats[2], mats[3]
    f, k1q, k1v, q_s, v_s, a_s = vecs[0], vecs[1], vecs[2], vecs[3], vecs[4], vecs[5]
    rq, rv, k2q, k2v, piv = vecs[6], vecs[7], vecs[8], vecs[9], vecs[10]
    q = y[:n_q]
    v = y[n_q:]
    status = _eom_and_stiffness(evaluate, model, n_mod, n_g, q, v, loads, softening, law, m, f, c, jac, jac_info,  # type: ignore[no-untyped-call]
                                every, move_tol, fd_step)
    if status != OK:
        return status
    g = ROS2_GAMMA * h
    if not _w_factor(m, c, jac, g, lu, piv):
        return SINGULAR_MATRIX
    _w_solve(lu, piv, jac, g, v, f, k1q, k1v)
    for i in range(n_q):
        q_s[i] = q[i] + h * k1q[i]
        v_s[i] = v[i] + h * k1v[i]
    # (a stage stretch beyond the softening limit fails in the EOM itself: no separate check)
    status = _acceleration(evaluate, model, n_mod, n_g, q_s, v_s, loads, softening, law, m2, c, a_s)  # type: ignore[no-untyped-call]
    if status != OK:
        return status
    # second right-hand side F(y*) - 2 k1, its v part premultiplied by M(y_n)
    for i in range(n_q):
        rq[i] = v_s[i] - 2.0 * k1q[i]
    for i in range(n_q):
        acc = 0.0
        for j in range(n_q):
            acc += m[i, j] * (a_s[j] - 2.0 * k1v[j])
        rv[i] = acc
    _w_solve(lu, piv, jac, g, rq, rv, k2q, k2v)
    for i in range(n_q):
        q_s[i] = q[i] + 0.5 * h * (3.0 * k1q[i] + k2q[i])
        v_s[i] = v[i] + 0.5 * h * (3.0 * k1v[i] + k2v[i])
    return _accept(q, v, q_s, v_s, jac_info)


@register_jitable
def rk4_step(evaluate, sim, h, pressures):  # type: ignore[no-untyped-def]
    """One classical RK4 step of size h [s] on the state of `sim`, in place; returns a status.

    Arguments as for `implicit_euler_step` (the Jacobian state is not used).
    """
    status, y, _, model, n_mod, n_g, softening, law, mats, vecs, loads = _begin_step(sim, h, pressures, 2, 12)
    if status != OK:
        return status
    n_q = y.shape[0] // 2
    m, c = mats[0], mats[1]
    dq, dv = vecs[0:4], vecs[4:8]
    qs, vs, q_new, v_new = vecs[8], vecs[9], vecs[10], vecs[11]
    for stage in range(4):
        for i in range(n_q):
            qs[i] = y[i]
            vs[i] = y[n_q + i]
        if stage > 0:
            frac = 0.5 * h if stage < 3 else h
            for i in range(n_q):
                qs[i] += frac * dq[stage - 1, i]
                vs[i] += frac * dv[stage - 1, i]
        status = _acceleration(evaluate, model, n_mod, n_g, qs, vs, loads, softening, law, m, c, dv[stage])  # type: ignore[no-untyped-call]
        if status != OK:
            return status
        for i in range(n_q):
            dq[stage, i] = vs[i]
    for i in range(n_q):
        q_new[i] = y[i] + h / 6.0 * (dq[0, i] + 2.0 * dq[1, i] + 2.0 * dq[2, i] + dq[3, i])
        v_new[i] = y[n_q + i] + h / 6.0 * (dv[0, i] + 2.0 * dv[1, i] + 2.0 * dv[2, i] + dv[3, i])
        if not (math.isfinite(q_new[i]) and math.isfinite(v_new[i])):
            return NON_FINITE
    for i in range(n_q):
        y[i] = q_new[i]
        y[n_q + i] = v_new[i]
    return OK


@register_jitable
def _retried(step, evaluate, sim, h, pressures, y, saved, work):  # type: ignore[no-untyped-def]
    """step(h); if it fails, the same interval again from the same state in 2, 4, ... 2^RETRY_DEPTH equal steps.

    Each retry starts from `saved` (the state before the first try) with a fresh Jacobian (a stale dQ/dq
    after a large motion is the usual cause of a failed implicit step). Returns the first OK, else the
    status of the finest try (y restored to `saved`).
    """
    n_y = y.shape[0]
    for i in range(n_y):
        saved[i] = y[i]
    status = step(evaluate, sim, h, pressures)
    pieces = 1
    for _ in range(RETRY_DEPTH):
        if status == OK or status == BAD_INPUT:
            return status
        pieces *= 2
        for i in range(n_y):
            y[i] = saved[i]
        work[3] = work[0]  # refresh dQ/dq
        status = OK
        for _ in range(pieces):
            status = step(evaluate, sim, h / pieces, pressures)
            if status != OK:
                break
    if status != OK:
        for i in range(n_y):
            y[i] = saved[i]
    return status


@register_jitable
def substepped(step, evaluate, sim, h, pressures):  # type: ignore[no-untyped-def]
    """step(evaluate, sim, h / n, pressures) n = ceil(h / max_substep) times (once without a max_substep).

    A substep that fails is retried smaller (`_retried`: halved up to RETRY_DEPTH times); one that still
    fails restores the state before the first substep and returns its status; a step of more than
    MAX_SUBSTEPS substeps (or a non-finite h) is BAD_INPUT.
    """
    max_substep = sim[2]
    n_sub = 1
    if max_substep > 0.0 and h > max_substep:
        if not h <= MAX_SUBSTEPS * max_substep:
            return BAD_INPUT
        n_sub = int(math.ceil(h / max_substep * (1.0 - 1e-12)))
    y, _, _, work, scratch, _ = sim_views(sim)
    n_y = y.shape[0]
    start = scratch[scratch.shape[0] - n_y:]
    saved = scratch[scratch.shape[0] - 2 * n_y:scratch.shape[0] - n_y]
    if n_sub == 1:
        return _retried(step, evaluate, sim, h, pressures, y, saved, work)  # type: ignore[no-untyped-call]
    for i in range(n_y):
        start[i] = y[i]
    h_sub = h / n_sub
    for _ in range(n_sub):
        status = _retried(step, evaluate, sim, h_sub, pressures, y, saved, work)  # type: ignore[no-untyped-call]
        if status != OK:
            for i in range(n_y):
                y[i] = start[i]
            return status
    return OK


# the entry points: one per method and model kind, each compiled for STEP_SIGNATURE only
@njit(cache=True)
def rosenbrock2_kirchhoff(sim, h, pressures):  # type: ignore[no-untyped-def]
    """One ROS2 step of h [s] (substeps) on a positions-only model; returns a status."""
    return substepped(rosenbrock2_step, evaluate_kirchhoff, sim, h, pressures)  # type: ignore[no-untyped-call]


@njit(cache=True)
def rosenbrock2_sheared(sim, h, pressures):  # type: ignore[no-untyped-def]
    """One ROS2 step of h [s] (substeps) on a sheared model; returns a status."""
    return substepped(rosenbrock2_step, evaluate_sheared, sim, h, pressures)  # type: ignore[no-untyped-call]


@njit(cache=True)
def implicit_euler_kirchhoff(sim, h, pressures):  # type: ignore[no-untyped-def]
    """One linearly implicit Euler step of h [s] (substeps) on a positions-only model; returns a status."""
    return substepped(implicit_euler_step, evaluate_kirchhoff, sim, h, pressures)  # type: ignore[no-untyped-call]


@njit(cache=True)
def implicit_euler_sheared(sim, h, pressures):  # type: ignore[no-untyped-def]
    """One linearly implicit Euler step of h [s] (substeps) on a sheared model; returns a status."""
    return substepped(implicit_euler_step, evaluate_sheared, sim, h, pressures)  # type: ignore[no-untyped-call]


@njit(cache=True)
def rk4_kirchhoff(sim, h, pressures):  # type: ignore[no-untyped-def]
    """One RK4 step of h [s] (substeps) on a positions-only model; returns a status."""
    return substepped(rk4_step, evaluate_kirchhoff, sim, h, pressures)  # type: ignore[no-untyped-call]


@njit(cache=True)
def rk4_sheared(sim, h, pressures):  # type: ignore[no-untyped-def]
    """One RK4 step of h [s] (substeps) on a sheared model; returns a status."""
    return substepped(rk4_step, evaluate_sheared, sim, h, pressures)  # type: ignore[no-untyped-call]


_STEPPERS = {
    ('rosenbrock2', KIRCHHOFF): rosenbrock2_kirchhoff, ('rosenbrock2', SHEARED): rosenbrock2_sheared,
    ('implicit_euler', KIRCHHOFF): implicit_euler_kirchhoff, ('implicit_euler', SHEARED): implicit_euler_sheared,
    ('rk4', KIRCHHOFF): rk4_kirchhoff, ('rk4', SHEARED): rk4_sheared,
}


def compiled_stepper(method: str, kind: int) -> Callable[..., int]:
    """The entry point of `method` ('rosenbrock2', 'implicit_euler', 'rk4') for a model of `kind`.

    Compiled (or loaded from numba's cache) for STEP_SIGNATURE on first use, after the kind's kernel
    (`prepare_kernel`); further compilation is then disabled, so that arguments of any other type
    raise TypeError at once instead of compiling a new version (`RitzDynamics.step` converts every
    input form to this signature before the call).
    """
    stepper = _STEPPERS[method, kind]
    if not stepper.signatures:
        prepare_kernel(kind)
        with _cache.compiling(f'the {method} stepper', 'about 10-20 s on 2 cores'):
            stepper.compile(STEP_SIGNATURE)
        stepper.disable_compile()
    return stepper
