"""Compiled kernels of the static model (numba, cached): constitutive law, forward integration, Newton.

Arrays come in validated and contiguous; nothing here checks its inputs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

OK = 0
MAX_ITERATIONS = 1
SOFTENING_LIMIT = 2
SINGULAR = 3
NO_DESCENT = 4

RITZ = 0
GALERKIN = 1


@njit(cache=True)
def strain_from_load(load_f, load_m, kv, ku, softening, v, u):  # type: ignore[no-untyped-def]
    """Local strains v, u from the local section load (constitutive law, DESIGN.md section 2).

    K_v,d (v - e_z) = load_f and K_u,d u = load_m, with K_v,d = K_v/lambda^2 and K_u,d = K_u/lambda^3
    when stretch softening is on (lambda = v_z: the root near 1 of E a (lambda-1)/lambda^2 = N_z).
    Writes v and u (shape (3,)); returns False when N_z > E a/4 leaves no root.
    """
    if softening:
        c = load_f[2] / kv[2]
        disc = 1.0 - 4.0 * c
        if disc < 0.0:
            return False
        lam = 2.0 / (1.0 + math.sqrt(disc))
        lam2 = lam * lam
        lam3 = lam2 * lam
        v[0] = lam2 * load_f[0] / kv[0]
        v[1] = lam2 * load_f[1] / kv[1]
        v[2] = lam
        for i in range(3):
            u[i] = lam3 * load_m[i] / ku[i]
    else:
        for i in range(3):
            v[i] = load_f[i] / kv[i]
            u[i] = load_m[i] / ku[i]
        v[2] += 1.0
    return True


@njit(cache=True)
def section_loads(q, force, torque, gravity, mu_half, ptip_half, pgrav_half, n_half, m_half):  # type: ignore[no-untyped-def]
    """Internal force n and moment m (base frame) at the half-grid points, from the series geometry.

    n(s) = F + mu(s) g and m(s) = M + (Psi_tip - Psi(s)) q x F + P_grav(s) q x g: the dead loads of
    Eq. 7 (tip load, end caps, body weight) with moment arms taken from rho* = Psi q.
    """
    n_mod, n_pts = mu_half.shape
    n_q = q.shape[0]
    for k in range(n_mod):
        for j in range(n_pts):
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            b0 = 0.0
            b1 = 0.0
            b2 = 0.0
            for c in range(n_q):
                qc = q[c]
                a0 += ptip_half[k, j, 0, c] * qc
                a1 += ptip_half[k, j, 1, c] * qc
                a2 += ptip_half[k, j, 2, c] * qc
                b0 += pgrav_half[k, j, 0, c] * qc
                b1 += pgrav_half[k, j, 1, c] * qc
                b2 += pgrav_half[k, j, 2, c] * qc
            mu = mu_half[k, j]
            n_half[k, j, 0] = force[0] + mu * gravity[0]
            n_half[k, j, 1] = force[1] + mu * gravity[1]
            n_half[k, j, 2] = force[2] + mu * gravity[2]
            m_half[k, j, 0] = torque[0] + a1 * force[2] - a2 * force[1] + b1 * gravity[2] - b2 * gravity[1]
            m_half[k, j, 1] = torque[1] + a2 * force[0] - a0 * force[2] + b2 * gravity[0] - b0 * gravity[2]
            m_half[k, j, 2] = torque[2] + a0 * force[1] - a1 * force[0] + b0 * gravity[1] - b1 * gravity[0]


@njit(cache=True)
def _derivatives(rot, n, m, kv, ku, fp, tp, softening, dp, drot, v, u, lf, lm):  # type: ignore[no-untyped-def]
    """dp/ds = R v (Eq. 1) and dR/ds = R [u]x (Eq. 2), with v, u from the load transformed by R."""
    for i in range(3):
        lf[i] = rot[0, i] * n[0] + rot[1, i] * n[1] + rot[2, i] * n[2] + fp[i]
        lm[i] = rot[0, i] * m[0] + rot[1, i] * m[1] + rot[2, i] * m[2] + tp[i]
    if not strain_from_load(lf, lm, kv, ku, softening, v, u):
        return False
    for i in range(3):
        dp[i] = rot[i, 0] * v[0] + rot[i, 1] * v[1] + rot[i, 2] * v[2]
        # R [u]x, columns: R (u x e_j)
        drot[i, 0] = rot[i, 1] * u[2] - rot[i, 2] * u[1]
        drot[i, 1] = rot[i, 2] * u[0] - rot[i, 0] * u[2]
        drot[i, 2] = rot[i, 0] * u[1] - rot[i, 1] * u[0]
    return True


@njit(cache=True)
def forward_pass(n_half, m_half, kv, ku, fp, tp, steps, softening, points, frames, tangents):  # type: ignore[no-untyped-def]
    """Integrate Eq. 1-2 from the base with RK4 on the grid; loads given at the half-grid points.

    Args:
        n_half, m_half: section force and moment, shape (n_mod, 2M+1, 3) [N], [N m].
        kv, ku, fp, tp: per-module stiffness diagonals and local pressure loads, shape (n_mod, 3).
        steps: grid step per module, shape (n_mod,) [m].
        points, frames, tangents: outputs, shapes (n_mod, M+1, 3), (n_mod, M+1, 3, 3), (n_mod, M+1, 3).

    Returns:
        OK, or SOFTENING_LIMIT when a section's axial load has no stretch root.
    """
    n_mod = n_half.shape[0]
    n_seg = (n_half.shape[1] - 1) // 2
    p = np.zeros(3)
    rot = np.eye(3)
    rs = np.empty((3, 3))
    dp = np.empty((4, 3))
    dr = np.empty((4, 3, 3))
    v = np.empty(3)
    u = np.empty(3)
    lf = np.empty(3)
    lm = np.empty(3)
    for k in range(n_mod):
        h = steps[k]
        for i in range(n_seg + 1):
            points[k, i] = p
            frames[k, i] = rot
            ok = _derivatives(rot, n_half[k, 2 * i], m_half[k, 2 * i], kv[k], ku[k], fp[k], tp[k],
                              softening, dp[0], dr[0], v, u, lf, lm)
            if not ok:
                return SOFTENING_LIMIT
            tangents[k, i] = dp[0]
            if i == n_seg:
                break
            for stage in range(1, 4):
                frac = 0.5 * h if stage < 3 else h
                for a in range(3):
                    for b in range(3):
                        rs[a, b] = rot[a, b] + frac * dr[stage - 1, a, b]
                j = 2 * i + (1 if stage < 3 else 2)
                ok = _derivatives(rs, n_half[k, j], m_half[k, j], kv[k], ku[k], fp[k], tp[k],
                                  softening, dp[stage], dr[stage], v, u, lf, lm)
                if not ok:
                    return SOFTENING_LIMIT
            for a in range(3):
                p[a] += h / 6.0 * (dp[0, a] + 2.0 * dp[1, a] + 2.0 * dp[2, a] + dp[3, a])
                for b in range(3):
                    rot[a, b] += h / 6.0 * (dr[0, a, b] + 2.0 * dr[1, a, b] + 2.0 * dr[2, a, b] + dr[3, a, b])
    return OK


@njit(cache=True)
def _residual(method, q, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,  # type: ignore[no-untyped-def]
              galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
              n_half, m_half, points, frames, tangents, out):
    """Residual of the Ritz (direct shooting) or Ritz-Galerkin (Eq. 21) equations, in metres."""
    section_loads(q, force, torque, gravity, mu_half, ptip_half, pgrav_half, n_half, m_half)
    status = forward_pass(n_half, m_half, kv, ku, fp, tp, steps, softening, points, frames, tangents)
    if status != OK:
        return status
    n_mod = points.shape[0]
    n_nodes = node_grid.shape[0]
    if method == RITZ:
        # integrated geometry must match the series at its nodes
        for k in range(n_mod):
            for j in range(n_nodes):
                for c in range(3):
                    idx = 3 * (n_nodes * k + j) + c
                    out[idx] = points[k, node_grid[j], c] - q[idx]
    else:
        # Eq. 21: int Psi^T (rho*' - R v) ds = 0, each coordinate weighted by its own shape function
        out[:] = galerkin_matrix @ q
        n_q = q.shape[0]
        n_grid = points.shape[1]
        for k in range(n_mod):
            for i in range(n_grid):
                w = weights[k, i]
                for c in range(3):
                    t = w * tangents[k, i, c]
                    for a in range(n_q):
                        out[a] -= psi_grid[k, i, c, a] * t
    return OK


@njit(cache=True)
def solve_newton(method, q0, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,  # type: ignore[no-untyped-def]
                 galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening, tol, max_iter, fd_step,
                 points, frames, tangents):
    """Damped Newton on the Ritz / Ritz-Galerkin residual with a finite-difference Jacobian.

    Returns:
        (q, status, iterations, residual max-norm [m]); points/frames/tangents hold the forward
        integration at the returned q.
    """
    n_q = q0.shape[0]
    n_mod, n_pts = mu_half.shape
    n_half = np.empty((n_mod, n_pts, 3))
    m_half = np.empty((n_mod, n_pts, 3))
    q = q0.copy()
    r = np.empty(n_q)
    r_trial = np.empty(n_q)
    jac = np.empty((n_q, n_q))
    status = _residual(method, q, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,
                       galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                       n_half, m_half, points, frames, tangents, r)
    if status != OK:
        return q, status, 0, np.inf
    norm = np.max(np.abs(r))
    it = 0
    while norm > tol:
        if it >= max_iter:
            return q, MAX_ITERATIONS, it, norm
        it += 1
        for c in range(n_q):
            q_c = q[c]
            q[c] = q_c + fd_step
            st = _residual(method, q, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid,
                           weights, galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                           n_half, m_half, points, frames, tangents, r_trial)
            q[c] = q_c
            if st != OK:
                return q, st, it, norm
            for a in range(n_q):
                jac[a, c] = (r_trial[a] - r[a]) / fd_step
        step = np.linalg.solve(jac, -r)
        if not np.all(np.isfinite(step)):
            return q, SINGULAR, it, norm
        alpha = 1.0
        accepted = False
        for _ in range(12):
            q_trial = q + alpha * step
            st = _residual(method, q_trial, force, torque, gravity, mu_half, ptip_half, pgrav_half,
                           psi_grid, weights, galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                           n_half, m_half, points, frames, tangents, r_trial)
            if st == OK:
                trial_norm = np.max(np.abs(r_trial))
                if trial_norm < norm or trial_norm <= tol:
                    q = q_trial
                    r[:] = r_trial
                    norm = trial_norm
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            _residual(method, q, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,
                      galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                      n_half, m_half, points, frames, tangents, r)
            return q, NO_DESCENT, it, norm
    return q, OK, it, norm
