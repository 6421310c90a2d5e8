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
NON_FINITE = 5

RITZ = 0
GALERKIN = 1

# verdicts of `check_geometry`
GEOMETRY_OK = 0
GEOMETRY_NON_FINITE = 1
GEOMETRY_NOT_ROTATION = 2
GEOMETRY_UNREACHABLE = 3
#: Largest |R^T R - I| (max-norm) of a frame accepted as a rotation. RK4 on Eq. 2 leaves SO(3) by about
#: N theta^6/144 over N steps that each turn the frame by theta, while its frame error is about
#: N theta^5/120: a drift of 1e-4 keeps that error near 1e-4 rad, below the series' own error.
ROTATION_TOL = 1e-4


#: The braided sleeve's stretch limit (DESIGN.md section 2 deviation, docs/physical-arm.md): STIFF-FLOP's
#: chambers sit in a braided sleeve that stops the module from lengthening without bound. The softened
#: axial law E a (lambda-1)/lambda^2 peaks at E a/4 at lambda = 2 and has no equilibrium beyond; the
#: sleeve adds E a k_s (lambda - lambda_s)^2 from lambda_s on (C1: zero force and slope at lambda_s), so
#: the axial force rises monotonically for every stretch and every axial load has one equilibrium.
#: Below lambda_s (N_z < 0.222 E a, 14 N for Table I: 150 kPa on all chambers and a 5 N pull reach
#: lambda = 1.47) the law is the paper's, unchanged.
SLEEVE_STRETCH = 1.5
#: k_s: at lambda = 1.6 the sleeve carries 0.2 E a, at 1.7 0.8 E a
SLEEVE_STIFFNESS = 20.0


@njit(cache=True)
def softened_axial_force(ea, lam):  # type: ignore[no-untyped-def]
    """N(lambda) of the softened linear law with the sleeve: E a (lambda-1)/lambda^2 + E a k_s (lambda-lambda_s)_+^2."""
    n_ax = ea * (lam - 1.0) / (lam * lam)
    if lam > SLEEVE_STRETCH:
        n_ax += ea * SLEEVE_STIFFNESS * (lam - SLEEVE_STRETCH) ** 2
    return n_ax


@njit(cache=True)
def softened_axial_stiffness(ea, lam):  # type: ignore[no-untyped-def]
    """dN/dlambda of `softened_axial_force` [N]."""
    dn = ea * (2.0 - lam) / (lam * lam * lam)
    if lam > SLEEVE_STRETCH:
        dn += 2.0 * ea * SLEEVE_STIFFNESS * (lam - SLEEVE_STRETCH)
    return dn


@njit(cache=True)
def softened_stretch(n_z, ea):  # type: ignore[no-untyped-def]
    """The stretch lambda with softened_axial_force(E a, lambda) = N_z.

    Below the sleeve the closed-form root near 1, lambda = 2/(1 + sqrt(1 - 4 N_z/(E a))); above it Newton on
    the monotone law.
    """
    n_sleeve = ea * (SLEEVE_STRETCH - 1.0) / (SLEEVE_STRETCH * SLEEVE_STRETCH)
    if n_z <= n_sleeve:
        return 2.0 / (1.0 + math.sqrt(1.0 - 4.0 * n_z / ea))
    # above the sleeve the law is convex in lambda (k_s > 1/27 outweighs the softened part's curvature):
    # Newton from the right of the root converges monotonically; start where the sleeve alone carries N_z
    lam = SLEEVE_STRETCH + math.sqrt(n_z / (ea * SLEEVE_STIFFNESS))
    for _ in range(60):
        step = (softened_axial_force(ea, lam) - n_z) / softened_axial_stiffness(ea, lam)
        lam -= step
        if abs(step) <= 1e-15 * lam:
            break
    return lam


@njit(cache=True)
def strain_from_load(f0, f1, f2, m0, m1, m2, kv0, kv1, kv2, ku0, ku1, ku2, softening):  # type: ignore[no-untyped-def]
    """Local strains v, u from the local section load (constitutive law, DESIGN.md section 2).

    K_v,d (v - e_z) = f and K_u,d u = m, with K_v,d = K_v/lambda^2 and K_u,d = K_u/lambda^3 when
    stretch softening is on (lambda = v_z: the root of the softened axial law with the sleeve,
    `softened_stretch`). kv*, ku* are the diagonals of K_v and K_u. Returns (ok, v0, v1, v2, u0, u1, u2);
    ok is False only for a non-finite load.
    """
    if softening:
        if not math.isfinite(f2):
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        lam = softened_stretch(f2, kv2)
        lam2 = lam * lam
        lam3 = lam2 * lam
        return (True, lam2 * f0 / kv0, lam2 * f1 / kv1, lam,
                lam3 * m0 / ku0, lam3 * m1 / ku1, lam3 * m2 / ku2)
    return True, f0 / kv0, f1 / kv1, 1.0 + f2 / kv2, m0 / ku0, m1 / ku1, m2 / ku2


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
def forward_pass(n_half, m_half, kv, ku, fp, tp, steps, softening, points, frames, tangents):  # type: ignore[no-untyped-def]
    """Integrate Eq. 1-2 from the base with RK4 on the grid; loads given at the half-grid points.

    Args:
        n_half, m_half: section force and moment, shape (n_mod, 2M+1, 3) [N], [N m].
        kv, ku, fp, tp: per-module stiffness diagonals and local pressure loads, shape (n_mod, 3).
        steps: grid step per module, shape (n_mod,) [m].
        points, frames, tangents: outputs, shapes (n_mod, M+1, 3), (n_mod, M+1, 3, 3), (n_mod, M+1, 3).

    Returns:
        OK, or SOFTENING_LIMIT when a section's load is non-finite (no stretch root).
    """
    n_mod = n_half.shape[0]
    n_seg = (n_half.shape[1] - 1) // 2
    p = np.zeros(3)
    rot = np.eye(3)
    rs = np.empty((3, 3))
    dp = np.empty((4, 3))
    dr = np.empty((4, 3, 3))
    for k in range(n_mod):
        h = steps[k]
        for i in range(n_seg + 1):
            for stage in range(4):
                if stage == 0:
                    j = 2 * i
                    for a in range(3):
                        points[k, i, a] = p[a]
                        for b in range(3):
                            rs[a, b] = rot[a, b]
                            frames[k, i, a, b] = rot[a, b]
                else:
                    frac = 0.5 * h if stage < 3 else h
                    j = 2 * i + (1 if stage < 3 else 2)
                    for a in range(3):
                        for b in range(3):
                            rs[a, b] = rot[a, b] + frac * dr[stage - 1, a, b]
                # Eq. 7 with the integrated frame: the section load is R^T (n, m) plus the pressure load
                n0, n1, n2 = n_half[k, j, 0], n_half[k, j, 1], n_half[k, j, 2]
                m0, m1, m2 = m_half[k, j, 0], m_half[k, j, 1], m_half[k, j, 2]
                ok, v0, v1, v2, u0, u1, u2 = strain_from_load(
                    rs[0, 0] * n0 + rs[1, 0] * n1 + rs[2, 0] * n2 + fp[k, 0],
                    rs[0, 1] * n0 + rs[1, 1] * n1 + rs[2, 1] * n2 + fp[k, 1],
                    rs[0, 2] * n0 + rs[1, 2] * n1 + rs[2, 2] * n2 + fp[k, 2],
                    rs[0, 0] * m0 + rs[1, 0] * m1 + rs[2, 0] * m2 + tp[k, 0],
                    rs[0, 1] * m0 + rs[1, 1] * m1 + rs[2, 1] * m2 + tp[k, 1],
                    rs[0, 2] * m0 + rs[1, 2] * m1 + rs[2, 2] * m2 + tp[k, 2],
                    kv[k, 0], kv[k, 1], kv[k, 2], ku[k, 0], ku[k, 1], ku[k, 2], softening)
                if not ok:
                    return SOFTENING_LIMIT
                for a in range(3):
                    dp[stage, a] = rs[a, 0] * v0 + rs[a, 1] * v1 + rs[a, 2] * v2
                    # R [u]x, column b is R (u x e_b)
                    dr[stage, a, 0] = rs[a, 1] * u2 - rs[a, 2] * u1
                    dr[stage, a, 1] = rs[a, 2] * u0 - rs[a, 0] * u2
                    dr[stage, a, 2] = rs[a, 0] * u1 - rs[a, 1] * u0
                if stage == 0:
                    for a in range(3):
                        tangents[k, i, a] = dp[0, a]
                    if i == n_seg:
                        break
            if i == n_seg:
                break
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
        n_q = q.shape[0]
        for a in range(n_q):
            acc = 0.0
            for b in range(n_q):
                acc += galerkin_matrix[a, b] * q[b]
            out[a] = acc
        n_grid = points.shape[1]
        for k in range(n_mod):
            for i in range(n_grid):
                w = weights[k, i]
                for c in range(3):
                    t = w * tangents[k, i, c]
                    for a in range(n_q):
                        out[a] -= psi_grid[k, i, c, a] * t
    for a in range(out.shape[0]):
        if not math.isfinite(out[a]):
            return NON_FINITE
    return OK


@njit(cache=True)
def solve_newton(method, q0, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,  # type: ignore[no-untyped-def]
                 galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening, tol, max_iter, fd_step,
                 jac, jac_valid, points, frames, tangents):
    """Quasi-Newton (Broyden) solve of the Ritz / Ritz-Galerkin residual.

    The Jacobian starts as `jac` when `jac_valid` (a warm start reuses the previous solve's) or as a
    finite-difference one; full steps that reduce the residual update it by Broyden's rank-one
    formula, a step that does not refreshes it by finite differences, then backtracks.

    Returns:
        (q, status, iterations, residual max-norm [m]); `jac` holds the last Jacobian and
        points/frames/tangents the forward integration at the returned q.
    """
    n_q = q0.shape[0]
    n_mod, n_pts = mu_half.shape
    n_half = np.empty((n_mod, n_pts, 3))
    m_half = np.empty((n_mod, n_pts, 3))
    q = q0.copy()
    r = np.empty(n_q)
    r_trial = np.empty(n_q)
    q_trial = np.empty(n_q)
    step = np.empty(n_q)
    lu = np.empty((n_q, n_q))
    status = _residual(method, q, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,
                       galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                       n_half, m_half, points, frames, tangents, r)
    if status != OK:
        return q, status, 0, np.inf
    norm = _max_abs(r)
    have_jac = jac_valid
    fresh = False
    it = 0
    while not norm <= tol:  # written so that a NaN norm can never pass
        if it >= max_iter:
            return q, MAX_ITERATIONS, it, norm
        it += 1
        if not have_jac:
            st = _fd_jacobian(method, q, r, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid,
                              weights, galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening, fd_step,
                              n_half, m_half, points, frames, tangents, r_trial, jac)
            if st != OK:
                return q, st, it, norm
            have_jac = True
            fresh = True
        for a in range(n_q):
            for c in range(n_q):
                if not math.isfinite(jac[a, c]):
                    return q, NON_FINITE, it, norm
        if not _solve_linear(jac, r, lu, step):
            return q, SINGULAR, it, norm
        alpha = 1.0
        accepted = False
        for _ in range(12):
            for a in range(n_q):
                q_trial[a] = q[a] + alpha * step[a]
            st = _residual(method, q_trial, force, torque, gravity, mu_half, ptip_half, pgrav_half,
                           psi_grid, weights, galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                           n_half, m_half, points, frames, tangents, r_trial)
            if st == OK and _max_abs(r_trial) < norm:
                accepted = True
                break
            if not fresh:
                break  # a stale Jacobian: refresh it before backtracking
            alpha *= 0.5
        if accepted:
            if alpha == 1.0:
                _broyden_update(jac, step, r_trial, r)
                fresh = False
            q[:] = q_trial
            r[:] = r_trial
            norm = _max_abs(r)
            continue
        # rejected: put the geometry back at q
        _residual(method, q, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,
                  galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                  n_half, m_half, points, frames, tangents, r)
        if fresh:
            return q, NO_DESCENT, it, norm
        have_jac = False
    return q, OK, it, norm


@njit(cache=True)
def _fd_jacobian(method, q, r, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid, weights,  # type: ignore[no-untyped-def]
                 galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening, fd_step,
                 n_half, m_half, points, frames, tangents, r_work, jac):
    """Forward-difference Jacobian of the residual at q (r is the residual there); fills `jac`."""
    n_q = q.shape[0]
    for c in range(n_q):
        q_c = q[c]
        q[c] = q_c + fd_step
        st = _residual(method, q, force, torque, gravity, mu_half, ptip_half, pgrav_half, psi_grid,
                       weights, galerkin_matrix, node_grid, kv, ku, fp, tp, steps, softening,
                       n_half, m_half, points, frames, tangents, r_work)
        q[c] = q_c
        if st != OK:
            return st
        for a in range(n_q):
            jac[a, c] = (r_work[a] - r[a]) / fd_step
    return OK


@njit(cache=True)
def _max_abs(v):  # type: ignore[no-untyped-def]
    """Max-norm of v; NaN when any entry is NaN (so that `not norm <= tol` catches it)."""
    out = 0.0
    for a in range(v.shape[0]):
        x = abs(v[a])
        if math.isnan(x):
            return x
        if x > out:
            out = x
    return out


@njit(cache=True)
def _solve_linear(jac, r, lu, step):  # type: ignore[no-untyped-def]
    """Solve jac step = -r by Gaussian elimination with partial pivoting (jac is left unchanged).

    Written out rather than np.linalg.solve: LAPACK's binding costs seconds of compilation and raises
    on a singular matrix. Returns False when a pivot vanishes or the step is not finite.
    """
    n = r.shape[0]
    for a in range(n):
        step[a] = -r[a]
        for b in range(n):
            lu[a, b] = jac[a, b]
    for col in range(n):
        pivot = col
        for a in range(col + 1, n):
            if abs(lu[a, col]) > abs(lu[pivot, col]):
                pivot = a
        if not abs(lu[pivot, col]) > 0.0:
            return False
        if pivot != col:
            for b in range(n):
                lu[col, b], lu[pivot, b] = lu[pivot, b], lu[col, b]
            step[col], step[pivot] = step[pivot], step[col]
        for a in range(col + 1, n):
            factor = lu[a, col] / lu[col, col]
            for b in range(col, n):
                lu[a, b] -= factor * lu[col, b]
            step[a] -= factor * step[col]
    for a in range(n - 1, -1, -1):
        acc = step[a]
        for b in range(a + 1, n):
            acc -= lu[a, b] * step[b]
        step[a] = acc / lu[a, a]
        if not math.isfinite(step[a]):
            return False
    return True


@njit(cache=True)
def _broyden_update(jac, step, r_new, r_old):  # type: ignore[no-untyped-def]
    """Broyden's rank-one update J += ((r+ - r) - J s) s^T / (s^T s), in place."""
    n = step.shape[0]
    ss = 0.0
    for a in range(n):
        ss += step[a] * step[a]
    if not ss > 0.0:
        return
    for a in range(n):
        js = 0.0
        for b in range(n):
            js += jac[a, b] * step[b]
        y = (r_new[a] - r_old[a] - js) / ss
        for b in range(n):
            jac[a, b] += y * step[b]


@njit(cache=True)
def check_geometry(q, points, tangents, frames, bounds):  # type: ignore[no-untyped-def]
    """Whether a solve's geometry is one a rod can take (the checks of `statics.invalid_answer`).

    Args:
        q: coordinates, shape (n_q,); points, tangents: backbone samples, shape (n_mod, n_s, 3).
        frames: section frames to check, shape (n_f, 3, 3); bounds: longest backbone per module, (n_mod,).

    Returns:
        (GEOMETRY_OK, 0, -1), (GEOMETRY_NON_FINITE, 0, -1), (GEOMETRY_NOT_ROTATION, max |R^T R - I|, -1)
        or (GEOMETRY_UNREACHABLE, polyline length [m], module).
    """
    for a in range(q.shape[0]):
        if not math.isfinite(q[a]):
            return GEOMETRY_NON_FINITE, 0.0, -1
    n_mod, n_s = points.shape[0], points.shape[1]
    for k in range(n_mod):
        for i in range(n_s):
            for c in range(3):
                if not (math.isfinite(points[k, i, c]) and math.isfinite(tangents[k, i, c])):
                    return GEOMETRY_NON_FINITE, 0.0, -1
    defect = 0.0
    for f in range(frames.shape[0]):
        for a in range(3):
            for b in range(3):
                g = frames[f, 0, a] * frames[f, 0, b] + frames[f, 1, a] * frames[f, 1, b] \
                    + frames[f, 2, a] * frames[f, 2, b] - (1.0 if a == b else 0.0)
                if not abs(g) <= defect:
                    defect = abs(g)  # a NaN entry makes the defect NaN, and the check below fails
        r = frames[f]
        det = (r[0, 0] * (r[1, 1] * r[2, 2] - r[1, 2] * r[2, 1]) - r[0, 1] * (r[1, 0] * r[2, 2] - r[1, 2] * r[2, 0])
               + r[0, 2] * (r[1, 0] * r[2, 1] - r[1, 1] * r[2, 0]))
        if not det > 0.0:
            return GEOMETRY_NOT_ROTATION, defect, -1
    if not defect <= ROTATION_TOL:
        return GEOMETRY_NOT_ROTATION, defect, -1
    for k in range(n_mod):
        length = 0.0
        for i in range(n_s - 1):
            d0 = points[k, i + 1, 0] - points[k, i, 0]
            d1 = points[k, i + 1, 1] - points[k, i, 1]
            d2 = points[k, i + 1, 2] - points[k, i, 2]
            length += math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not length <= bounds[k]:
            return GEOMETRY_UNREACHABLE, length, k
    return GEOMETRY_OK, 0.0, -1
