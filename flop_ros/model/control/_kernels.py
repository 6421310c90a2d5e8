"""Compiled Eq. 23 core of the controllers and the observer: input matrices, small solves, bounded LSQ.

One call per tick from Python: `input_terms` evaluates M, h and the input columns of the model at the
measured (or observer) state through the kind's `evaluate` (`_packed.evaluate_kirchhoff` or
`evaluate_sheared`), `task_solve` is the
bounded task solve of `bounded.bounded_task_solve`, `active_set` its box-constrained least-squares
solver (the primal active-set method, a port of the former numpy one). Everything works on small
dense arrays with explicit loops (no temporaries on the hot path).

Status codes: the `_dynamics_kernels` ones for the EOM, plus `NOT_CONVERGED` (the active set cycled:
the caller falls back to scipy's bounded-variable least squares) and `NOT_DEFINITE` (a matrix that
must be symmetric positive definite is not).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from flop_ros.model import _dynamics_kernels as _k
from flop_ros.model import _packed

OK = _k.OK
NOT_CONVERGED = -1
NOT_DEFINITE = -2


@njit(cache=True)
def cholesky(a, low):  # type: ignore[no-untyped-def]
    """The lower Cholesky factor of the SPD matrix a into `low`; False when a is not positive definite."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= low[j, k] * low[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        low[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / d
        for i in range(j):
            low[i, j] = 0.0
    return True


@njit(cache=True)
def cholesky_solve(low, b):  # type: ignore[no-untyped-def]
    """Solve L L^T x = b in place for every column of b (shape (n, k)) with the factor of `cholesky`."""
    n = low.shape[0]
    for c in range(b.shape[1]):
        for i in range(n):
            s = b[i, c]
            for k in range(i):
                s -= low[i, k] * b[k, c]
            b[i, c] = s / low[i, i]
        for i in range(n - 1, -1, -1):
            s = b[i, c]
            for k in range(i + 1, n):
                s -= low[k, i] * b[k, c]
            b[i, c] = s / low[i, i]


@register_jitable
def input_terms(evaluate, model, q, v, loads, columns, mass, h, b_cols):  # type: ignore[no-untyped-def]
    """M(q) into `mass`, h = Q(q, v, loads) into `h`, dQ/dloads[j] for j in `columns` into `b_cols`.

    Q is linear in the loads vector, so column k is Q(q, v, loads + e_j) - h exactly (rounding
    aside): 1 + len(columns) evaluations of the EOM by `evaluate`, the model kind's. Returns the EOM's status.
    """
    n_mod, n_g, softening, law = _packed.dimensions(model)
    n_q = q.shape[0]
    scratch = np.empty((n_q, n_q))
    status = evaluate(model, n_mod, n_g, q, v, loads, softening, law, _k.MASS, mass, h, scratch)
    if status != _k.OK:
        return status
    work = loads.copy()
    f_j = np.empty(n_q)
    for k in range(columns.shape[0]):
        j = columns[k]
        work[j] = loads[j] + 1.0
        status = evaluate(model, n_mod, n_g, q, v, work, softening, law, _k.FORCE_ONLY, scratch, f_j, scratch)
        work[j] = loads[j]
        if status != _k.OK:
            return status
        for i in range(n_q):
            b_cols[i, k] = f_j[i] - h[i]
    for i in range(n_q):
        if not math.isfinite(h[i]):
            return _k.NON_FINITE
    return _k.OK


@njit(cache=True)
def _free_solve(hess, grad0, state, lo, hi, x, trial, low):  # type: ignore[no-untyped-def]
    """Trial = x on the free set solving the reduced normal equations, the bounds elsewhere; False if singular."""
    n = x.shape[0]
    free = np.empty(n, dtype=np.int64)
    n_free = 0
    for i in range(n):
        if state[i] < 0:
            trial[i] = lo[i]
        elif state[i] > 0:
            trial[i] = hi[i]
        else:
            free[n_free] = i
            n_free += 1
    if n_free == 0:
        return True
    sub = np.empty((n_free, n_free))
    rhs = np.empty((n_free, 1))
    for a in range(n_free):
        i = free[a]
        s = grad0[i]
        for j in range(n):
            if state[j] != 0:
                s -= hess[i, j] * trial[j]
        rhs[a, 0] = s
        for b in range(n_free):
            sub[a, b] = hess[i, free[b]]
    fac = low[:n_free, :n_free]
    if not cholesky(sub, fac):
        return False
    cholesky_solve(fac, rhs)
    for a in range(n_free):
        trial[free[a]] = rhs[a, 0]
    return True


@njit(cache=True)
def active_set(hess, grad0, lo, hi, x0, use_x0, max_iter, x):  # type: ignore[no-untyped-def]
    """Minimise x^T H x / 2 - g^T x subject to lo <= x <= hi (H SPD), the primal active-set method.

    The normal-equation form of min |A x - b|^2 (H = A^T A, g = A^T b). The unconstrained minimiser
    first (returns 0 when it is inside the bounds); otherwise from x0 (use_x0) or the clipped
    minimiser, adding the blocking bound of each step and releasing the bound whose multiplier has
    the wrong sign. Returns the iterations, NOT_CONVERGED when the active set cycled for `max_iter`
    iterations or NOT_DEFINITE when H is not positive definite; the solution is written into x.
    """
    n = x.shape[0]
    low = np.empty((n, n))
    state = np.zeros(n, dtype=np.int8)  # -1 on the lower bound, +1 on the upper one, 0 free
    trial = np.empty(n)
    if not _free_solve(hess, grad0, state, lo, hi, x, trial, low):
        return NOT_DEFINITE
    inside = True
    for i in range(n):
        if not (trial[i] >= lo[i] and trial[i] <= hi[i]):
            inside = False
    if inside:
        x[:] = trial
        return 0
    width_max, diag_max, grad_max = 0.0, 0.0, 0.0
    width = np.empty(n)
    for i in range(n):
        start = x0[i] if use_x0 else trial[i]
        x[i] = min(max(start, lo[i]), hi[i])
        width[i] = max(hi[i] - lo[i], 1e-300)
        width_max = max(width_max, width[i])
        diag_max = max(diag_max, abs(hess[i, i]))
        grad_max = max(grad_max, abs(grad0[i]))
        if x[i] <= lo[i]:
            state[i] = -1
        elif x[i] >= hi[i]:
            state[i] = 1
    scale = diag_max * width_max + grad_max + 1e-300
    for it in range(1, max_iter + 1):
        if not _free_solve(hess, grad0, state, lo, hi, x, trial, low):
            return NOT_DEFINITE
        inside = True
        for i in range(n):
            if not (trial[i] >= lo[i] - 1e-12 * width[i] and trial[i] <= hi[i] + 1e-12 * width[i]):
                inside = False
        if inside:
            for i in range(n):
                x[i] = min(max(trial[i], lo[i]), hi[i])
            # KKT: on the lower bound the gradient H x - g must be >= 0, on the upper one <= 0
            j_worst, worst = 0, -math.inf
            for i in range(n):
                g = -grad0[i]
                for j in range(n):
                    g += hess[i, j] * x[j]
                wrong = -g if state[i] < 0 else (g if state[i] > 0 else 0.0)
                if wrong > worst:
                    j_worst, worst = i, wrong
            if worst <= 1e-12 * scale:
                return it
            state[j_worst] = 0
        else:
            j_block, step_min = 0, math.inf
            for i in range(n):
                if state[i] != 0:
                    continue
                d = trial[i] - x[i]
                if d < 0.0:
                    s = (lo[i] - x[i]) / d
                elif d > 0.0:
                    s = (hi[i] - x[i]) / d
                else:
                    s = math.inf
                if s < step_min:
                    j_block, step_min = i, s
            alpha = min(1.0, max(0.0, step_min))
            d_block = trial[j_block] - x[j_block]
            for i in range(n):
                x[i] = min(max(x[i] + alpha * (trial[i] - x[i]), lo[i]), hi[i])
            if d_block < 0.0:
                state[j_block], x[j_block] = -1, lo[j_block]
            else:
                state[j_block], x[j_block] = 1, hi[j_block]
    return NOT_CONVERGED


@njit(cache=True)
def task_solve(mass, h, b_in, a1, b, lo, hi, extra, extra_rhs, extra_weight, tikhonov, u_ref, u0, use_u0,  # type: ignore[no-untyped-def]
               u, qdd, task_res, hess, grad0, sol, gain, target):
    """The bounded Eq. 23 task solve (`bounded.bounded_task_solve`) into u, qdd, task_res.

    sol = M^-1 [B, h], gain = A1 sol = [G, A1 M^-1 h] and target r = b - A1 M^-1 h (buffers of shapes
    (n_q, n_u + 1), (n_t, n_u + 1), (n_t,)); each task row scaled to unit norm, the normal equations
    of min |N (G u - r)|^2 + w^2 |E u - e|^2 + tikhonov^2 |u - u_ref|^2 go into hess, grad0, then
    `active_set`. Returns its status (iterations >= 0 on success); on NOT_CONVERGED the caller
    solves (hess, grad0) itself and finishes with `finish_task`.
    """
    n_q, n_u = b_in.shape
    n_t = a1.shape[0]
    for i in range(n_q):
        for j in range(n_u):
            sol[i, j] = b_in[i, j]
        sol[i, n_u] = h[i]
    low = np.empty((n_q, n_q))
    if not cholesky(mass, low):
        return NOT_DEFINITE
    cholesky_solve(low, sol)
    for r in range(n_t):
        for j in range(n_u + 1):
            acc = 0.0
            for i in range(n_q):
                acc += a1[r, i] * sol[i, j]
            gain[r, j] = acc
    for r in range(n_t):
        target[r] = b[r] - gain[r, n_u]
    t2 = tikhonov * tikhonov
    w2 = extra_weight * extra_weight
    for i in range(n_u):
        grad0[i] = t2 * u_ref[i]
        for j in range(n_u):
            hess[i, j] = t2 if i == j else 0.0
    for r in range(n_t):
        nrm2 = 0.0
        for j in range(n_u):
            nrm2 += gain[r, j] * gain[r, j]
        inv = 1.0 / nrm2 if nrm2 > 0.0 else 1.0
        for i in range(n_u):
            grad0[i] += inv * gain[r, i] * target[r]
            for j in range(n_u):
                hess[i, j] += inv * gain[r, i] * gain[r, j]
    for r in range(extra.shape[0]):
        for i in range(n_u):
            grad0[i] += w2 * extra[r, i] * extra_rhs[r]
            for j in range(n_u):
                hess[i, j] += w2 * extra[r, i] * extra[r, j]
    status = active_set(hess, grad0, lo, hi, u0, use_u0, 100, u)
    if status < 0:
        return status
    finish_task(sol, gain, target, u, qdd, task_res)
    return status


@njit(cache=True)
def finish_task(sol, gain, target, u, qdd, task_res):  # type: ignore[no-untyped-def]
    """Qdd = M^-1 (h + B u) and the task residual G u - r from the solve's intermediate products."""
    n_q = sol.shape[0]
    n_u = u.shape[0]
    for i in range(n_q):
        s = sol[i, n_u]
        for j in range(n_u):
            s += sol[i, j] * u[j]
        qdd[i] = s
    for r in range(gain.shape[0]):
        s = -target[r]
        for j in range(n_u):
            s += gain[r, j] * u[j]
        task_res[r] = s


# --- the tip controller's tick (`tip.TipController.update`) -------------------------------------------

#: `cfg` entries of `tip_tick`
KP, KD, KI, VELOCITY_FILTER, REFERENCE_FILTER, ANTI_WINDUP, TRACKING_TIME, INTEGRAL_LIMIT, FEASIBILITY_TOL, \
    EXTRA_WEIGHT, TIKHONOV, FORCE_MODE, FORCE_KP, FORCE_KI, CONTACT_KP, CONTACT_KD, AXIAL_DAMPING = range(17)
N_CFG = 17
#: anti-windup codes (`cfg[ANTI_WINDUP]`)
FREEZE, BACK_CALCULATION, NO_ANTI_WINDUP = 0, 1, 2


@njit(cache=True)
def prefilter_step(x, v, setpoint, dt, w):  # type: ignore[no-untyped-def]
    """The critically damped 2nd-order prefilter x'' = w^2 (s - x) - 2 w x', exact for a held s over dt.

    Returns (x, v, a) at the end of the step: stable and exact at any dt >= 0.
    """
    y = x - setpoint
    c = v + w * y
    e = math.exp(-w * dt)
    y_new = (y + c * dt) * e
    v_new = (v - w * c * dt) * e
    return setpoint + y_new, v_new, -w * w * y_new - 2.0 * w * v_new


@njit(cache=True)
def state_variable_step(x, v, u, dt, phi, w, zeta):  # type: ignore[no-untyped-def]
    """One step of x'' = w^2 (u - x) - 2 zeta w x' with u held: (x, v, a) after dt, phi = exp(A dt) row-major.

    `filters.second_order_transition` gives phi; dt = 0 keeps (x, v). Exact at any dt.
    """
    if dt > 0.0:
        y = x - u
        x, v = u + phi[0] * y + phi[1] * v, phi[2] * y + phi[3] * v
    return x, v, w * w * (u - x) - 2.0 * zeta * w * v


@njit(cache=True)
def tip_offsets(n_t, n_in, n_q):  # type: ignore[no-untyped-def]
    """Offsets into `tip_tick`'s state and out arrays, and their sizes (see `tip_tick`)."""
    # state: integral, v_filt, ref_x, ref_v, force_integral, p_prev, the two flags
    s_int, s_vf, s_rx, s_rv, s_fi = 0, n_t, 2 * n_t, 3 * n_t, 4 * n_t
    s_pp = s_fi + 3
    s_flags = s_pp + n_in
    # out: p, error, demand, force command, residual, iterations, qdd, task residual, hess, grad0,
    # sol, gain, target, then this tick's v_filt, ref_x, ref_v
    o_err, o_dem, o_fc = n_in, n_in + n_t, n_in + 2 * n_t
    o_res = o_fc + 3
    o_qdd = o_res + 2
    o_tr = o_qdd + n_q
    o_h = o_tr + n_t
    o_g = o_h + n_in * n_in
    o_sol = o_g + n_in
    o_gain = o_sol + n_q * (n_in + 1)
    o_tg = o_gain + n_t * (n_in + 1)
    o_new = o_tg + n_t
    return (s_int, s_vf, s_rx, s_rv, s_fi, s_pp, s_flags, s_flags + 2,
            o_err, o_dem, o_fc, o_res, o_qdd, o_tr, o_h, o_g, o_sol, o_gain, o_tg, o_new, o_new + 3 * n_t)


@register_jitable
def tip_tick(evaluate, model, cfg, task_q, is_force, p_cols, load_map, per_p, lo, hi, u_ref, extra, extra_rhs, extra_vz,  # type: ignore[no-untyped-def]
             q, v, sp, sp_v, sp_a, has_derivatives, forces, dt, state, out):
    """One `TipController` tick: reference, PID, the model at (q, v), the bounded solve and the state update.

    evaluate: the model kind's (compiled per kind: `tip_tick_kirchhoff`, `tip_tick_sheared`).

    Task row r controls q[task_q[r]]; sp, sp_v, sp_a are its reference components (the derivatives
    are used when has_derivatives, else the prefilter makes them); forces = [f_known, tau, f_sp,
    f_meas, has_f_meas] (13,); is_force: per task row, then per component x, y, z, 1 on a
    force-controlled axis. extra_vz: per extra row the q index of its module tip's z (-1: none): a
    common-mode row's target is lowered by cfg[AXIAL_DAMPING] times that axial velocity (damping of
    the axial mode, which the lateral task leaves free). Layouts of state and out: `tip_offsets`.
    The state is written only when the tick succeeds (status >= 0, `tip_commit`): a failed model
    evaluation (-100 - EOM status) or solve (NOT_DEFINITE; NOT_CONVERGED: the caller solves hess,
    grad0 and commits) leaves it unchanged.
    """
    n_t, n_q, n_in = task_q.shape[0], q.shape[0], lo.shape[0]
    (s_int, s_vf, s_rx, s_rv, s_fi, s_pp, s_flags, _, o_err, o_dem, o_fc, o_res, o_qdd, o_tr, o_h, o_g, o_sol,
     o_gain, o_tg, o_new, _) = tip_offsets(n_t, n_in, n_q)
    # the reference and the velocity filter (into out; committed with the state)
    tau_v, tau_r = cfg[VELOCITY_FILTER], cfg[REFERENCE_FILTER]
    force_mode = cfg[FORCE_MODE] != 0.0
    for r in range(n_t):
        v_r = v[task_q[r]]
        if tau_v > 0.0 and state[s_flags] != 0.0 and dt > 0.0:
            v_f = state[s_vf + r] + (1.0 - math.exp(-dt / tau_v)) * (v_r - state[s_vf + r])
        else:
            v_f = v_r
        if has_derivatives or tau_r <= 0.0:
            x_r = sp[r]
            v_ref = sp_v[r] if has_derivatives else 0.0
            a_r = sp_a[r] if has_derivatives else 0.0
        elif state[s_flags + 1] == 0.0:
            x_r, v_ref, a_r = sp[r], 0.0, 0.0
        else:
            x_r, v_ref, a_r = prefilter_step(state[s_rx + r], state[s_rv + r], sp[r], dt, 1.0 / tau_r)
        out[o_new + r], out[o_new + n_t + r], out[o_new + 2 * n_t + r] = v_f, x_r, v_ref
        e = x_r - q[task_q[r]]
        e_dot = v_ref - v_f
        out[o_err + r] = e
        if force_mode and is_force[r] != 0:
            out[o_dem + r] = a_r + cfg[CONTACT_KP] * e + cfg[CONTACT_KD] * e_dot
        else:
            out[o_dem + r] = a_r + cfg[KP] * e + cfg[KD] * e_dot + cfg[KI] * state[s_int + r]
    has_meas = forces[12] != 0.0
    for c in range(3):
        f_cmd = forces[c]
        if force_mode and is_force[n_t + c] != 0:
            f_err = forces[6 + c] - forces[9 + c] if has_meas else 0.0
            f_cmd = forces[6 + c] + cfg[FORCE_KP] * f_err + cfg[FORCE_KI] * state[s_fi + c]
        out[o_fc + c] = f_cmd
    # the model at the measured state: M, h with the known loads, C_p by exact differences
    n_loads = load_map.shape[0]
    loads = np.empty(n_loads)
    for i in range(n_loads):
        acc = 0.0
        for c in range(3):
            acc += load_map[i, c] * out[o_fc + c] + load_map[i, 3 + c] * forces[3 + c]
        loads[i] = acc
    mass, h = np.empty((n_q, n_q)), np.empty(n_q)
    b_cols = np.empty((n_q, p_cols.shape[0]))
    status = input_terms(evaluate, model, q, v, loads, p_cols, mass, h, b_cols)  # type: ignore[no-untyped-call]
    if status != _k.OK:
        return -100 - status
    c_p = b_cols @ per_p
    e_rhs = extra_rhs.copy()
    for r in range(e_rhs.shape[0]):
        if extra_vz[r] >= 0:
            e_rhs[r] -= cfg[AXIAL_DAMPING] * v[extra_vz[r]]
    a1 = np.zeros((n_t, n_q))
    for r in range(n_t):
        a1[r, task_q[r]] = 1.0
    status = task_solve(mass, h, c_p, a1, out[o_dem:o_dem + n_t], lo, hi, extra, e_rhs, cfg[EXTRA_WEIGHT],
                        cfg[TIKHONOV], u_ref, state[s_pp:s_pp + n_in], True, out[:n_in], out[o_qdd:o_tr],
                        out[o_tr:o_h], out[o_h:o_g].reshape((n_in, n_in)), out[o_g:o_sol],
                        out[o_sol:o_gain].reshape((n_q, n_in + 1)), out[o_gain:o_tg].reshape((n_t, n_in + 1)),
                        out[o_tg:o_new])
    if status < 0:
        return status
    out[o_res + 1] = status
    tip_commit(cfg, is_force, dt, n_q, state, out, forces)
    return status


@njit(cache=True)
def tip_commit(cfg, is_force, dt, n_q, state, out, forces):  # type: ignore[no-untyped-def]
    """The state update of a successful `tip_tick`: residual, filters, warm start, anti-windup integrals."""
    n_t = is_force.shape[0] - 3
    n_in = state.shape[0] - 4 * n_t - 5
    (s_int, s_vf, s_rx, s_rv, s_fi, s_pp, s_flags, _, o_err, _, _, o_res, _, o_tr, _, _, _, _, _, o_new,
     _) = tip_offsets(n_t, n_in, n_q)
    res2 = 0.0
    for r in range(n_t):
        res2 += out[o_tr + r] * out[o_tr + r]
    out[o_res] = math.sqrt(res2)
    feasible = out[o_res] <= cfg[FEASIBILITY_TOL]
    for r in range(n_t):
        state[s_vf + r], state[s_rx + r], state[s_rv + r] = out[o_new + r], out[o_new + n_t + r], \
            out[o_new + 2 * n_t + r]
    state[s_flags], state[s_flags + 1] = 1.0, 1.0
    for i in range(n_in):
        state[s_pp + i] = out[i]
    if dt <= 0.0:
        return
    mode, ki = cfg[ANTI_WINDUP], cfg[KI]
    force_mode = cfg[FORCE_MODE] != 0.0
    lim = cfg[INTEGRAL_LIMIT] / ki if ki > 0.0 else math.inf
    for r in range(n_t):
        if feasible or mode == NO_ANTI_WINDUP:
            state[s_int + r] += dt * out[o_err + r]
        elif mode == BACK_CALCULATION and ki > 0.0:
            # the unmet acceleration A1 q_ddot - b is the task residual (unscaled rows)
            state[s_int + r] += dt * out[o_tr + r] / (ki * cfg[TRACKING_TIME])
        state[s_int + r] = min(max(state[s_int + r], -lim), lim)
        if force_mode and is_force[r] != 0:
            state[s_int + r] = 0.0
    if force_mode and forces[12] != 0.0 and feasible:
        for c in range(3):
            state[s_fi + c] += dt * (forces[6 + c] - forces[9 + c])


# --- the force observer's model step (`observer.ForceObserver.update`) ----------------------------

@njit(cache=True)
def _small_inverse(a, inv):  # type: ignore[no-untyped-def]
    """Inv = a^-1 for a small square matrix by Gauss-Jordan with partial pivoting; False if singular."""
    n = a.shape[0]
    work = a.copy()
    for i in range(n):
        for j in range(n):
            inv[i, j] = 1.0 if i == j else 0.0
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(a[i, j]))
    for c in range(n):
        piv, best = c, abs(work[c, c])
        for r in range(c + 1, n):
            if abs(work[r, c]) > best:
                piv, best = r, abs(work[r, c])
        if not best > 1e-14 * scale:
            return False
        if piv != c:
            for j in range(n):
                work[c, j], work[piv, j] = work[piv, j], work[c, j]
                inv[c, j], inv[piv, j] = inv[piv, j], inv[c, j]
        d = work[c, c]
        for j in range(n):
            work[c, j] /= d
            inv[c, j] /= d
        for r in range(n):
            if r != c and work[r, c] != 0.0:
                f = work[r, c]
                for j in range(n):
                    work[r, j] -= f * work[c, j]
                    inv[r, j] -= f * inv[c, j]
    return True


@register_jitable
def _constrained(evaluate, model, q, v, loads, columns, combine, gravity, tip_q, b_tip, scale_offset, qdd, out,  # type: ignore[no-untyped-def]
                 lam):
    """Eq. 23 with the tip force unknown at (q, v): q_ddot into qdd, [u, Lambda b, Lambda A1 M^-1 internal] into out.

    Lambda into lam (n_u, n_u).

    The unknowns u = (b_cols @ combine) columns (b_cols = dQ/dloads[columns]); h = Q(q, v, loads)
    minus scale_offset times the internal force (gravity - Q(q, 0, 0), the elastic part); A1 picks
    q[tip_q]. With Lambda = (A1 M^-1 C_u)^-1: u = Lambda (b - A1 M^-1 h), q_ddot = M^-1 (h + C_u u).
    Returns the EOM status, or NOT_DEFINITE for a singular mass or tip matrix.
    """
    n_mod, n_g, softening, law = _packed.dimensions(model)
    n_q, n_u = q.shape[0], combine.shape[1]
    mass, h = np.empty((n_q, n_q)), np.empty(n_q)
    b_cols = np.empty((n_q, columns.shape[0]))
    status = input_terms(evaluate, model, q, v, loads, columns, mass, h, b_cols)  # type: ignore[no-untyped-call]
    if status != _k.OK:
        return status
    zero_v, zero_loads, q_static = np.zeros(n_q), np.zeros(loads.shape[0]), np.empty(n_q)
    status = evaluate(model, n_mod, n_g, q, zero_v, zero_loads, softening, law, _k.FORCE_ONLY, mass[:0, :0],
                      q_static, mass[:0, :0])
    if status != _k.OK:
        return status
    sol = np.empty((n_q, n_u + 2))  # M^-1 [C_u, internal, h]
    c_u = b_cols @ combine
    for i in range(n_q):
        internal = gravity[i] - q_static[i]
        for j in range(n_u):
            sol[i, j] = c_u[i, j]
        sol[i, n_u] = internal
        sol[i, n_u + 1] = h[i] - scale_offset * internal
    low = np.empty((n_q, n_q))
    if not cholesky(mass, low):
        return NOT_DEFINITE
    cholesky_solve(low, sol)
    a_tip = np.empty((n_u, n_u))
    for r in range(n_u):
        for j in range(n_u):
            a_tip[r, j] = sol[tip_q[r], j]
    if not _small_inverse(a_tip, lam):
        return NOT_DEFINITE
    for r in range(n_u):
        u, lam_b, d_s = 0.0, 0.0, 0.0
        for j in range(n_u):
            u += lam[r, j] * (b_tip[j] - sol[tip_q[j], n_u + 1])
            lam_b += lam[r, j] * b_tip[j]
            d_s += lam[r, j] * sol[tip_q[j], n_u]
        out[r], out[n_u + r], out[2 * n_u + r] = u, lam_b, d_s
    for i in range(n_q):
        acc = sol[i, n_u + 1]
        for j in range(n_u):
            acc += sol[i, j] * out[j]
        qdd[i] = acc
    return _k.OK


@register_jitable
def observer_step(evaluate, model, q, v, loads, columns, combine, gravity, tip_q, b_tip, scale_offset, dt, a_q, a_v,  # type: ignore[no-untyped-def]
                  implicit, of_step, q_new, v_new, out):
    """Eq. 23 with the tip force unknown at the observer's state (`_constrained`), then one model step.

    Semi-implicit Euler (v_new = v + dt q_ddot, q_new = q + dt v_new), or with `implicit` the
    linearly implicit Euler step (I - dt A_v - dt^2 A_q) dv = dt q_ddot + dt^2 A_q v, v_new = v + dv,
    with the constrained model's Jacobians A_q, A_v (`ForceObserver._constrained_jacobians`: stable
    on the sheared model's fast shear modes). out = [u, Lambda b, Lambda A1 M^-1 internal] (n_u
    each). u is the force at the start of the step; with `of_step` it is the force of the step,
    u + Lambda (A1 dv / dt - b): the implicit step does not move the tip with b (the stiff kp, kd
    pull is implicit too, a ~20 % correction at 1 ms), and the start-of-step force, which the model
    does not follow, reads the arm's ring as force (the momentum observer's residual is the
    model's momentum change over the step, so it takes this one). Returns the EOM status, or
    NOT_DEFINITE for a singular mass or tip matrix; q_new and v_new are written only on success.
    """
    n_q, n_u = q.shape[0], combine.shape[1]
    qdd, lam = np.empty(n_q), np.empty((n_u, n_u))
    status = _constrained(evaluate, model, q, v, loads, columns, combine, gravity, tip_q, b_tip, scale_offset, qdd,  # type: ignore[no-untyped-call]
                          out, lam)
    if status != _k.OK:
        return status
    rhs = np.empty((n_q, 1))
    for i in range(n_q):
        rhs[i, 0] = dt * qdd[i]
    if implicit:
        w_mat = np.empty((n_q, n_q))
        for i in range(n_q):
            acc = 0.0
            for j in range(n_q):
                w_mat[i, j] = (1.0 if i == j else 0.0) - dt * a_v[i, j] - dt * dt * a_q[i, j]
                acc += a_q[i, j] * v[j]
            rhs[i, 0] += dt * dt * acc
        if not _solve_in_place(w_mat, rhs):
            return NOT_DEFINITE
    for i in range(n_q):
        v_new[i] = v[i] + rhs[i, 0]
        q_new[i] = q[i] + dt * v_new[i]
    for i in range(n_q):
        if not (math.isfinite(q_new[i]) and math.isfinite(v_new[i])):
            return _k.NON_FINITE
    if implicit and of_step and dt > 0.0:  # the force of the step: the tip's acceleration over it, not b
        for r in range(n_u):
            corr = 0.0
            for j in range(n_u):
                corr += lam[r, j] * ((v_new[tip_q[j]] - v[tip_q[j]]) / dt - b_tip[j])
            out[r] += corr
            out[n_u + r] += corr
    return _k.OK


@njit(cache=True)
def _solve_in_place(a, b):  # type: ignore[no-untyped-def]
    """Solve a x = b (b of shape (n, k)) into b by Gaussian elimination with partial pivoting (a is overwritten)."""
    n = a.shape[0]
    for c in range(n):
        piv, best = c, abs(a[c, c])
        for r in range(c + 1, n):
            if abs(a[r, c]) > best:
                piv, best = r, abs(a[r, c])
        if not best > 0.0:
            return False
        if piv != c:
            for j in range(n):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            for j in range(b.shape[1]):
                b[c, j], b[piv, j] = b[piv, j], b[c, j]
        for r in range(c + 1, n):
            f = a[r, c] / a[c, c]
            if f != 0.0:
                for j in range(c, n):
                    a[r, j] -= f * a[c, j]
                for j in range(b.shape[1]):
                    b[r, j] -= f * b[c, j]
    for c in range(b.shape[1]):
        for i in range(n - 1, -1, -1):
            acc = b[i, c]
            for j in range(i + 1, n):
                acc -= a[i, j] * b[j, c]
            b[i, c] = acc / a[i, i]
    return True


#: `cfg` entries of `observer_tick`
(OBS_KP, OBS_KD, OBS_CUTOFF, OBS_ZETA, OBS_ACCEL_FILTER, OBS_FORCE_FILTER, OBS_INERTIAL_FILTER, OBS_AXIAL_FILTER,
 OBS_AXIAL_LIMIT, OBS_AXIAL_PRIOR, OBS_AXIAL_DAMPING, OBS_MODE, OBS_SCALE_FILTER, OBS_SCALE_PRIOR, OBS_UNCERTAINTY,
 OBS_SCALE_LO, OBS_SCALE_HI, OBS_MAX_STEP, OBS_IMPLICIT, OBS_ESTIMATOR, OBS_MOMENTUM_GAIN) = range(21)
N_OBS_CFG = 21
#: observer modes (`cfg[OBS_MODE]`)
STIFFNESS, INTERNAL, DECOUPLED, COUPLED = 0, 1, 2, 3
#: estimators (`cfg[OBS_ESTIMATOR]`): the momentum observer, or the former split filtering
MOMENTUM, SPLIT = 0, 1
#: `observer_tick` state: filtered tip x, v, a; low-passed a; static and inertial force; then scalars
(S_XF, S_VF, S_AF, S_AFILT, S_FSTAT, S_FINER) = (0, 3, 6, 9, 12, 15)
S_FAXIAL, S_DBAR, S_SCALE, S_KAX, S_FILTER_SET, S_AFILT_SET, S_FSTAT_SET, S_FAXIAL_SET, S_DBAR_SET = range(18, 27)
S_Q = 27  #: then q_hat (n_q), v_hat (n_q), the filtered pressures and their rates (n_in each)
#: `observer_tick` out: force, raw force, stiffness sensitivity (3 each), then the model step's scratch
O_FORCE, O_RAW, O_SENS, O_CORE = 0, 3, 6, 9


@njit(cache=True)
def _low_pass_gain(dt, tau):  # type: ignore[no-untyped-def]
    """The exact first-order low-pass gain 1 - exp(-dt / tau) (1 for tau = 0)."""
    return 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0


@register_jitable
def observer_tick(evaluate, model, cfg, columns, combine, gravity, tip_q, load_map, x_m, q_m, v_m, use_state, p, tau,  # type: ignore[no-untyped-def]
                  dt, restart, phi, a_q, a_v, state, out):
    """One `ForceObserver` tick: the tip filter, Eq. 23 with the tip force unknown, the model step, the outputs.

    evaluate: the model kind's (compiled per kind: `observer_tick_kirchhoff`, `observer_tick_sheared`).

    tip_q: q indices of the tip's x, y, z; the first n_u (= combine's columns) are the task rows.
    phi: exp(A dt) of the tip filter (`filters.second_order_transition`). Layouts: the S_* and O_*
    offsets. The state is written only when the tick succeeds (returns OK); else it is unchanged.
    use_state: the measured state (q_m, v_m) replaces the model's (no tip filter, no model step): the
    tip rows' acceleration is the measured velocity's change over dt, and the momentum estimator is
    then the generalized-momentum observer on the measured state (`ForceObserver.update_state`).
    cfg[OBS_ESTIMATOR] MOMENTUM: the whole lateral constraint force through one first-order filter of
    gain cfg[OBS_MOMENTUM_GAIN] (the momentum observer's residual); SPLIT: its quasi-static and
    inertial parts through `force_filter` and `inertial_filter`.
    """
    n_in = p.shape[0]
    n_q = (state.shape[0] - S_Q - 2 * n_in) // 2
    n_ax = combine.shape[1]
    new = state.copy()
    mode = cfg[OBS_MODE]
    decoupled, identify = mode == DECOUPLED, mode == STIFFNESS
    w, z = cfg[OBS_CUTOFF], cfg[OBS_ZETA]
    q_hat, v_hat = state[S_Q:S_Q + n_q], state[S_Q + n_q:S_Q + 2 * n_q]
    for c in range(3):
        if use_state:
            first_state = state[S_FILTER_SET] == 0.0 or restart or dt <= 0.0
            new[S_XF + c], new[S_VF + c] = q_m[tip_q[c]], v_m[tip_q[c]]
            a_f = 0.0 if first_state else (v_m[tip_q[c]] - v_hat[tip_q[c]]) / dt
            new[S_AF + c], new[S_AFILT + c] = a_f, a_f
            continue
        if state[S_FILTER_SET] == 0.0 or restart:
            new[S_XF + c], new[S_VF + c], a_f = x_m[c], 0.0, 0.0
        else:
            new[S_XF + c], new[S_VF + c], a_f = state_variable_step(state[S_XF + c], state[S_VF + c], x_m[c], dt,
                                                                    phi, w, z)
        new[S_AF + c] = a_f
        if state[S_AFILT_SET] == 0.0 or cfg[OBS_ACCEL_FILTER] <= 0.0 or dt <= 0.0 or restart:
            new[S_AFILT + c] = a_f
        else:
            new[S_AFILT + c] += _low_pass_gain(dt, cfg[OBS_ACCEL_FILTER]) * (a_f - state[S_AFILT + c])
    known = np.zeros(load_map.shape[1])  # [p, f_known, tau]
    # the pressures through the tip's filter (momentum): the model takes both with the same delay, else a
    # pressure change acts on it ~1/(2 pi cutoff) before the tip it moves shows, and the difference reads as force
    s_p = S_Q + 2 * n_q
    raw_p = use_state or cfg[OBS_ESTIMATOR] != MOMENTUM
    for i in range(n_in):
        if raw_p or state[S_FILTER_SET] == 0.0 or restart:
            new[s_p + i], new[s_p + n_in + i] = p[i], 0.0
        else:
            new[s_p + i], new[s_p + n_in + i], _ = state_variable_step(state[s_p + i], state[s_p + n_in + i], p[i],
                                                                       dt, phi, w, z)
        known[i] = new[s_p + i]
    new[S_FILTER_SET], new[S_AFILT_SET] = 1.0, 1.0
    if decoupled:
        known[n_in + 2] = cfg[OBS_AXIAL_PRIOR] + cfg[OBS_AXIAL_DAMPING] * (new[S_VF + 2] - v_hat[tip_q[2]])
    elif identify:
        known[n_in + 2] = cfg[OBS_AXIAL_PRIOR]
    for c in range(3):
        known[n_in + 3 + c] = tau[c]
    loads = load_map @ known
    b_tip = np.empty(n_ax)
    for r in range(n_ax):
        b_tip[r] = new[S_AFILT + r]
        if not use_state:
            b_tip[r] += cfg[OBS_KD] * (new[S_VF + r] - v_hat[tip_q[r]]) + \
                cfg[OBS_KP] * (new[S_XF + r] - q_hat[tip_q[r]])
    core = out[O_CORE:O_CORE + 3 * n_ax]
    q_at, v_at = (q_m, v_m) if use_state else (q_hat, v_hat)
    status = observer_step(evaluate, model, q_at, v_at, loads, columns, combine, gravity, tip_q[:n_ax], b_tip,  # type: ignore[no-untyped-call]
                           state[S_SCALE] - 1.0 if identify else 0.0, 0.0 if use_state else min(dt, cfg[OBS_MAX_STEP]),
                           a_q, a_v, cfg[OBS_IMPLICIT] != 0.0, cfg[OBS_ESTIMATOR] == MOMENTUM, new[S_Q:S_Q + n_q],
                           new[S_Q + n_q:S_Q + 2 * n_q], core)
    if status != _k.OK:
        return status
    f_raw, lam_b, sens = np.zeros(3), np.zeros(3), np.zeros(3)
    for r in range(n_ax):
        f_raw[r], lam_b[r] = core[r], core[n_ax + r]
        sens[r] = cfg[OBS_UNCERTAINTY] * abs(core[2 * n_ax + r])
    if identify:
        _identify_scale(cfg, dt, core[2] - core[n_ax + 2], core[2 * n_ax + 2], new)
        f_raw[2] += cfg[OBS_AXIAL_PRIOR]
    if not decoupled:
        lam_b[2] = 0.0  # the axial reading is slow-filtered as a whole below
    if decoupled:
        f_raw[2] = cfg[OBS_AXIAL_PRIOR] + state[S_KAX] * (new[S_XF + 2] - new[S_Q + tip_q[2]])
    first = state[S_FSTAT_SET] == 0.0 or dt <= 0.0
    if cfg[OBS_ESTIMATOR] == MOMENTUM:  # one filter for the whole force: the momentum observer's residual
        a_s = a_i = 1.0 - math.exp(-dt * cfg[OBS_MOMENTUM_GAIN])
    else:
        a_s, a_i = _low_pass_gain(dt, cfg[OBS_FORCE_FILTER]), _low_pass_gain(dt, cfg[OBS_INERTIAL_FILTER])
    for c in range(3):
        f_stat = f_raw[c] - lam_b[c]
        if first:
            new[S_FSTAT + c], new[S_FINER + c] = f_stat, 0.0
        else:
            new[S_FSTAT + c] += a_s * (f_stat - state[S_FSTAT + c])
            new[S_FINER + c] += a_i * (lam_b[c] - state[S_FINER + c])
        out[O_FORCE + c] = new[S_FSTAT + c] + new[S_FINER + c]
        out[O_RAW + c], out[O_SENS + c] = f_raw[c], sens[c]
    new[S_FSTAT_SET] = 1.0
    if state[S_FAXIAL_SET] == 0.0 or dt <= 0.0:
        new[S_FAXIAL] = f_raw[2]
    else:
        new[S_FAXIAL] += _low_pass_gain(dt, cfg[OBS_AXIAL_FILTER]) * (f_raw[2] - state[S_FAXIAL])
    new[S_FAXIAL_SET] = 1.0
    out[O_FORCE + 2] = min(max(new[S_FAXIAL], -cfg[OBS_AXIAL_LIMIT]), cfg[OBS_AXIAL_LIMIT])
    if dt <= 0.0 and not use_state:  # no model step on a repeated time: the state stays where it was
        for i in range(2 * n_q):
            new[S_Q + i] = state[S_Q + i]
    elif use_state:  # the measured state is the next tick's previous one
        for i in range(n_q):
            new[S_Q + i], new[S_Q + n_q + i] = q_m[i], v_m[i]
    for i in range(new.shape[0]):
        if i != S_KAX and not math.isfinite(new[i]):  # k_ax is nan outside 'decoupled' mode
            return _k.NON_FINITE
    state[:] = new
    return _k.OK


@njit(cache=True)
def _identify_scale(cfg, dt, n_static, d_n, new):  # type: ignore[no-untyped-def]
    """Move s = E_plant / E_model toward the scale that zeroes the quasi-static internal axial force.

    N_s is linear in s at the current state with slope d (the model's axial elastic force read at
    the tip), so s - N_s / d zeroes it (a Newton step). The step is blended with the nominal s = 1
    by w = d_bar^2 / (d_bar^2 + scale_prior_force^2) (d_bar: d low-passed), which weighs the
    stretch reading against the prior by its conditioning, and s follows the blend through a
    first-order low-pass (`scale_filter`); clamped to [scale_lo, scale_hi].
    """
    sf = cfg[OBS_SCALE_FILTER]
    a = 1.0 - math.exp(-dt / sf) if (sf > 0.0 and dt > 0.0) else 1.0
    if new[S_DBAR_SET] == 0.0:
        new[S_DBAR] = d_n
    else:
        new[S_DBAR] += a * (d_n - new[S_DBAR])
    new[S_DBAR_SET] = 1.0
    if dt <= 0.0:
        return
    d_bar = new[S_DBAR]
    w = d_bar * d_bar / (d_bar * d_bar + cfg[OBS_SCALE_PRIOR] ** 2) if d_bar != 0.0 else 0.0
    s = new[S_SCALE]
    target = w * (s - n_static / d_bar) + (1.0 - w) if w > 0.0 else 1.0
    new[S_SCALE] = min(max(s + a * (target - s), cfg[OBS_SCALE_LO]), cfg[OBS_SCALE_HI])


# the compiled ticks, one per model kind: a configuration compiles (and links) only its own EOM kernel

@njit(cache=True)
def tip_tick_kirchhoff(model, cfg, task_q, is_force, p_cols, load_map, per_p, lo, hi, u_ref, extra, extra_rhs,  # type: ignore[no-untyped-def]
                       extra_vz, q, v, sp, sp_v, sp_a, has_derivatives, forces, dt, state, out):
    """`tip_tick` of a KIRCHHOFF model."""
    return tip_tick(_packed.evaluate_kirchhoff, model, cfg, task_q, is_force, p_cols, load_map, per_p, lo, hi,  # type: ignore[no-untyped-call]
                    u_ref, extra, extra_rhs, extra_vz, q, v, sp, sp_v, sp_a, has_derivatives, forces, dt, state, out)


@njit(cache=True)
def tip_tick_sheared(model, cfg, task_q, is_force, p_cols, load_map, per_p, lo, hi, u_ref, extra, extra_rhs,  # type: ignore[no-untyped-def]
                     extra_vz, q, v, sp, sp_v, sp_a, has_derivatives, forces, dt, state, out):
    """`tip_tick` of a SHEARED model."""
    return tip_tick(_packed.evaluate_sheared, model, cfg, task_q, is_force, p_cols, load_map, per_p, lo, hi,  # type: ignore[no-untyped-call]
                    u_ref, extra, extra_rhs, extra_vz, q, v, sp, sp_v, sp_a, has_derivatives, forces, dt, state, out)


@njit(cache=True)
def observer_tick_kirchhoff(model, cfg, columns, combine, gravity, tip_q, load_map, x_m, q_m, v_m, use_state, p,  # type: ignore[no-untyped-def]
                            tau, dt, restart, phi, a_q, a_v, state, out):
    """`observer_tick` of a KIRCHHOFF model."""
    return observer_tick(_packed.evaluate_kirchhoff, model, cfg, columns, combine, gravity, tip_q, load_map,  # type: ignore[no-untyped-call]
                         x_m, q_m, v_m, use_state, p, tau, dt, restart, phi, a_q, a_v, state, out)


@njit(cache=True)
def observer_tick_sheared(model, cfg, columns, combine, gravity, tip_q, load_map, x_m, q_m, v_m, use_state, p,  # type: ignore[no-untyped-def]
                          tau, dt, restart, phi, a_q, a_v, state, out):
    """`observer_tick` of a SHEARED model."""
    return observer_tick(_packed.evaluate_sheared, model, cfg, columns, combine, gravity, tip_q, load_map,  # type: ignore[no-untyped-call]
                         x_m, q_m, v_m, use_state, p, tau, dt, restart, phi, a_q, a_v, state, out)


#: per model kind (`_packed.KIRCHHOFF`, `_packed.SHEARED`): its compiled controller and observer ticks
TIP_TICKS = {_packed.KIRCHHOFF: tip_tick_kirchhoff, _packed.SHEARED: tip_tick_sheared}
OBSERVER_TICKS = {_packed.KIRCHHOFF: observer_tick_kirchhoff, _packed.SHEARED: observer_tick_sheared}
