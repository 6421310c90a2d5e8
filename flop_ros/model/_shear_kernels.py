"""Compiled kernel of the sheared virtual-work dynamics: the Ritz backbone plus shear and twist (numba, cached).

The arrays are built and validated by `flop_ros.model.dynamics.RitzSystem(shear=True)`; nothing here
checks them. n_q coordinates: the series nodes, module 0's lateral base slope (2), then per module
k the shear nodes g_k,i (2 each, i = 1..n_s) and the twist coefficients theta_k,i (i = 1..n_t).

Kinematics at reference arc length s of module k (base frame R_b, the section frame at module k-1's
tip; I for k = 0):
    a = rho' = D1 q, b = rho'' = D2 q (the Ritz series, dense maps);
    director d = a + Gamma, Gamma = R_b (gamma_x, gamma_y, 0), gamma(s) = sum_i L_i(s/l) gamma_i with
        gamma_0 = -(R_b^T a(0))_xy (so that d(0) is R_b's axis: the section is continuous at the junction
        and clamped at the base) and gamma_i = g_k,i (Lagrange basis on n_s + 1 equispaced nodes);
    section normal d^ = d/|d|, section frame R = R_b SA(w) Rz(phi), w = R_b^T d^ (SA: shortest arc
        e_z -> w), twist phi(s) = sum_i theta_k,i (s/l)^i;
    strains (DESIGN.md section 2): stretch v_z = a . d^, shear |v_perp|^2 = |a|^2 - v_z^2, bending
        u_perp = R^T (d^ x d^'), torsion u_z = phi' + (w_y w_x' - w_x w_y')/(1 + w_z) (the twist rate
        of the shortest-arc frame).
Virtual work per Gauss point (Eq. 8-15 with the Cosserat section laws, softened as the statics):
    -(N - f_pz) dv_z - (G a/lambda^2)/2 d|v_perp|^2 - (E J/lambda^3) kappa . dkappa
    - (G J_p/lambda^3) u_z du_z + (R tau_p) . dkappa + ((R tau_p x kappa) . d^) dpsi,
with kappa = d^ x d^' (flop_base) and dpsi = dtheta . d^ the virtual twist of the section: the
pressure moment is fixed in the section, so it also works on the section's spin. Virtual rotations
are carried as Jacobians Theta (3, n_q) from module to module (dtheta_b = Theta_b dq).
Inertia: the constant translational M_t, the rotary inertia of the backbone tangent t = a/|a| (as in
the Kirchhoff model, with its velocity terms) and constant rotary inertia blocks of the shear and
twist coordinates (precomputed into `mass`). Damping on the strain rates (Eq. 18 extended, or
Kelvin-Voigt): c_v on the rate of v_z, c_s on v_perp, c_u on kappa, c_t on u_z.
Tip force: Psi_tip^T F; tip torque Theta_tip^T M (exact).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from flop_ros.model._dynamics_kernels import (
    A1,
    A2,
    A3,
    A4,
    CU,
    CV,
    EA,
    EJ,
    FRAME_SINGULAR,
    LINEAR,
    N_COEF,
    NON_FINITE,
    OK,
    SJ,
    SOFTENING_LIMIT,
)
from flop_ros.model._kernels import softened_axial_force

#: the one signature `eom` is compiled for (`flop_ros.model._packed.prepare_kernel`)
EOM_SIGNATURE = types.int64(A1, A1, A1, A4, A4, A3, A4, A4, A2, A2, A2, A1, A2, types.boolean, types.int64,
                            types.boolean, A2, A1, A2, A3, A1)

GA = N_COEF  #: G a_c [N]
GJ = N_COEF + 1  #: G J_polar [N m^2]
CS = N_COEF + 2  #: distributed shear damping c_s (c_v in the readings of Eq. 18, tau G a Kelvin-Voigt) [N s]
CT = N_COEF + 3  #: distributed torsion damping c_t (c_u in the readings of Eq. 18, tau G J Kelvin-Voigt) [N m^2 s]
N_COEF_SHEAR = N_COEF + 4

#: 1 + w_z below which a section has turned back on its module's base axis
_FRAME_EPS = 1e-9

# rows of the per-point Jacobian scratch
_LAM, _S2, _K0, _UZ, _PSI, _V0, _T0, _W0 = 0, 1, 2, 5, 6, 7, 10, 13
_N_ROWS = 16
# the 3-vectors of a module's base and of a point: a(0), gamma_0 (2), a, b, a_dot, Gamma, Gamma', d, d', d^,
# d^', kappa, w, w', t, R tau_p
_A0, _GAM0, _A, _B, _AD, _GAM, _GAMP, _D, _DP, _DH, _DHP, _KAP, _W, _WP, _T, _RT = range(16)
_N_VEC = 16


@njit(cache=True)
def eom(q, v, loads, d1, d2, d1_base, shear_basis, twist_basis, weights, coef, mass, gravity, tip_map,  # type: ignore[no-untyped-def]
        softening, law, want_matrices, m_out, q_out, c_out, kin, out):
    """M(q), Q(q, q_dot) and C(q) of M q_ddot = Q for the sheared model (see the module docstring).

    Args:
        d1, d2: dPsi/ds, d2Psi/ds2 at the Gauss points and the module tip, (n_mod, n_g + 1, 3, n_q).
        d1_base: dPsi/ds at each module's base, (n_mod, 3, n_q).
        shear_basis: L_i and dL_i/ds, (n_mod, n_g + 1, 2, n_s + 1); twist_basis: (s/l)^i and its
            s-derivative, (n_mod, n_g + 1, 2, n_t).
        weights: (n_mod, n_g) [m]; coef: (n_mod, N_COEF_SHEAR); mass: constant part (n_q, n_q);
        gravity: (n_q,); tip_map: Psi at the arm's tip, (3, n_q).
        kin: (n_mod, n_g, 6) output if its first dimension is n_mod: v_z, kappa (3), |v_perp|, u_z.
        out: (11,) output: elastic and pressure energy of the hyperelastic model [J], then the tip
            section frame R(L) row by row.

    Returns:
        OK, NON_FINITE, SOFTENING_LIMIT or FRAME_SINGULAR as the Kirchhoff kernel.
    """
    n_mod = d1.shape[0]
    n_g = d1.shape[1] - 1
    n_q = q.shape[0]
    n_s = shear_basis.shape[3] - 1
    n_t = twist_basis.shape[3]
    per_mod = 2 * n_s + n_t
    first_extra = n_q - per_mod * n_mod
    nodes_per_mod = (first_extra - 2) // n_mod  # node coordinates of one module
    want_kin = kin.shape[0] == n_mod
    for i in range(n_q):
        q_out[i] = gravity[i] + tip_map[0, i] * loads[0] + tip_map[1, i] * loads[1] + tip_map[2, i] * loads[2]
    if want_matrices:
        for i in range(n_q):
            for j in range(n_q):
                m_out[i, j] = mass[i, j]
                c_out[i, j] = 0.0
    rb = np.eye(3)
    theta = np.zeros((3, n_q))  # virtual rotation of the base frame, dtheta_b = theta dq
    cols = np.empty(n_q, np.int64)  # the active columns of a module, ascending
    jg0 = np.empty((2, n_q))
    rows = np.empty((_N_ROWS, n_q))  # per column of `cols`
    cc = np.empty((n_q, n_q))  # C and M of one module on its active columns (lower triangle)
    mc = np.empty((n_q, n_q))
    rn = np.empty((3, 3))
    sa = np.empty((3, 3))
    vec = np.empty((_N_VEC, 3))  # the 3-vectors, views below (allocated once per call)
    a0, gam0 = vec[_A0], vec[_GAM0]
    a, b, ad, gam, gamp, d, dp = vec[_A], vec[_B], vec[_AD], vec[_GAM], vec[_GAMP], vec[_D], vec[_DP]
    dh, dhp, kap, w, wp, t, rt = vec[_DH], vec[_DHP], vec[_KAP], vec[_W], vec[_WP], vec[_T], vec[_RT]
    elastic = 0.0
    pressure = 0.0
    for k in range(n_mod):
        ea = coef[k, EA]
        ej = coef[k, EJ]
        cv = coef[k, CV]
        cu = coef[k, CU]
        cs = coef[k, CS]
        ct = coef[k, CT]
        sj = coef[k, SJ]
        ga = coef[k, GA]
        gj = coef[k, GJ]
        fpz = loads[6 + 3 * k]
        tpx = loads[7 + 3 * k]
        tpy = loads[8 + 3 * k]
        ext = first_extra + per_mod * k
        # module k depends only on the nodes of modules 0..k, the base slope and the extras of modules 0..k
        # (the other columns of d1[k], d2[k], d1_base[k] and theta are zero): its n_act active columns, the
        # module's own extras last (from `own` on)
        n_act = 0
        for j in range(nodes_per_mod * (k + 1)):
            cols[n_act] = j
            n_act += 1
        for j in range(first_extra - 2, ext + per_mod):
            cols[n_act] = j
            n_act += 1
        own = n_act - per_mod
        if want_matrices:
            for ii in range(n_act):
                for jj in range(ii + 1):
                    cc[ii, jj] = 0.0
                    mc[ii, jj] = 0.0
        # gamma_0 = -(e_1 . a(0), e_2 . a(0)) and its Jacobian
        for c in range(3):
            acc = 0.0
            for jj in range(n_act):
                acc += d1_base[k, c, cols[jj]] * q[cols[jj]]
            a0[c] = acc
        for e in range(2):
            ex, ey, ez = rb[0, e], rb[1, e], rb[2, e]
            gam0[e] = -(ex * a0[0] + ey * a0[1] + ez * a0[2])
            cx = ey * a0[2] - ez * a0[1]  # e x a0
            cy = ez * a0[0] - ex * a0[2]
            cz = ex * a0[1] - ey * a0[0]
            for jj in range(n_act):
                j = cols[jj]
                jg0[e, jj] = -(ex * d1_base[k, 0, j] + ey * d1_base[k, 1, j] + ez * d1_base[k, 2, j]
                               + cx * theta[0, j] + cy * theta[1, j] + cz * theta[2, j])
        for g in range(n_g + 1):
            for c in range(3):
                acc_a = 0.0
                acc_b = 0.0
                acc_d = 0.0
                for jj in range(n_act):
                    j = cols[jj]
                    acc_a += d1[k, g, c, j] * q[j]
                    acc_b += d2[k, g, c, j] * q[j]
                    acc_d += d1[k, g, c, j] * v[j]
                a[c] = acc_a
                b[c] = acc_b
                ad[c] = acc_d
            sv = shear_basis[k, g, 0]
            sd = shear_basis[k, g, 1]
            gx = sv[0] * gam0[0]
            gy = sv[0] * gam0[1]
            gpx = sd[0] * gam0[0]
            gpy = sd[0] * gam0[1]
            for i in range(1, n_s + 1):
                gx += sv[i] * q[ext + 2 * (i - 1)]
                gy += sv[i] * q[ext + 2 * (i - 1) + 1]
                gpx += sd[i] * q[ext + 2 * (i - 1)]
                gpy += sd[i] * q[ext + 2 * (i - 1) + 1]
            phi = 0.0
            phip = 0.0
            for i in range(n_t):
                phi += twist_basis[k, g, 0, i] * q[ext + 2 * n_s + i]
                phip += twist_basis[k, g, 1, i] * q[ext + 2 * n_s + i]
            for c in range(3):
                gam[c] = rb[c, 0] * gx + rb[c, 1] * gy
                gamp[c] = rb[c, 0] * gpx + rb[c, 1] * gpy
                d[c] = a[c] + gam[c]
                dp[c] = b[c] + gamp[c]
            nd = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            ra = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
            if not (nd > 0.0 and ra > 0.0 and math.isfinite(nd) and math.isfinite(ra)):
                return NON_FINITE
            for c in range(3):
                dh[c] = d[c] / nd
            cdp = dh[0] * dp[0] + dh[1] * dp[1] + dh[2] * dp[2]
            for c in range(3):
                dhp[c] = (dp[c] - dh[c] * cdp) / nd
            kap[0] = dh[1] * dhp[2] - dh[2] * dhp[1]
            kap[1] = dh[2] * dhp[0] - dh[0] * dhp[2]
            kap[2] = dh[0] * dhp[1] - dh[1] * dhp[0]
            lam = a[0] * dh[0] + a[1] * dh[1] + a[2] * dh[2]
            for c in range(3):
                w[c] = rb[0, c] * dh[0] + rb[1, c] * dh[1] + rb[2, c] * dh[2]
                wp[c] = rb[0, c] * dhp[0] + rb[1, c] * dhp[1] + rb[2, c] * dhp[2]
                t[c] = a[c] / ra
            opc = 1.0 + w[2]
            if opc < _FRAME_EPS:
                return FRAME_SINGULAR
            gtw = (w[1] * wp[0] - w[0] * wp[1]) / opc
            uz = phip + gtw
            # Jacobian rows, column by column (every chain is linear in the column)
            inv_nd = 1.0 / nd
            inv_ra = 1.0 / ra
            inv_opc = 1.0 / opc
            for jj in range(n_act):
                j = cols[jj]
                dg0 = sv[0] * jg0[0, jj]
                dg1 = sv[0] * jg0[1, jj]
                dgp0 = sd[0] * jg0[0, jj]
                dgp1 = sd[0] * jg0[1, jj]
                dphi = 0.0
                dphip = 0.0
                rel = jj - own
                if 0 <= rel < 2 * n_s:
                    i = rel // 2 + 1
                    if rel % 2 == 0:
                        dg0 += sv[i]
                        dgp0 += sd[i]
                    else:
                        dg1 += sv[i]
                        dgp1 += sd[i]
                elif 2 * n_s <= rel:
                    dphi = twist_basis[k, g, 0, rel - 2 * n_s]
                    dphip = twist_basis[k, g, 1, rel - 2 * n_s]
                th0, th1, th2 = theta[0, j], theta[1, j], theta[2, j]
                da0, da1, da2 = d1[k, g, 0, j], d1[k, g, 1, j], d1[k, g, 2, j]
                # dd = da + R_b (dgamma, 0) + dtheta_b x Gamma; likewise dd'
                dd0 = da0 + rb[0, 0] * dg0 + rb[0, 1] * dg1 + th1 * gam[2] - th2 * gam[1]
                dd1 = da1 + rb[1, 0] * dg0 + rb[1, 1] * dg1 + th2 * gam[0] - th0 * gam[2]
                dd2 = da2 + rb[2, 0] * dg0 + rb[2, 1] * dg1 + th0 * gam[1] - th1 * gam[0]
                dq0 = d2[k, g, 0, j] + rb[0, 0] * dgp0 + rb[0, 1] * dgp1 + th1 * gamp[2] - th2 * gamp[1]
                dq1 = d2[k, g, 1, j] + rb[1, 0] * dgp0 + rb[1, 1] * dgp1 + th2 * gamp[0] - th0 * gamp[2]
                dq2 = d2[k, g, 2, j] + rb[2, 0] * dgp0 + rb[2, 1] * dgp1 + th0 * gamp[1] - th1 * gamp[0]
                dnd = dh[0] * dd0 + dh[1] * dd1 + dh[2] * dd2
                e0 = (dd0 - dh[0] * dnd) * inv_nd  # d(d^)
                e1 = (dd1 - dh[1] * dnd) * inv_nd
                e2 = (dd2 - dh[2] * dnd) * inv_nd
                dc = e0 * dp[0] + e1 * dp[1] + e2 * dp[2] + dh[0] * dq0 + dh[1] * dq1 + dh[2] * dq2
                f0 = (dq0 - e0 * cdp - dh[0] * dc - dhp[0] * dnd) * inv_nd  # d(d^')
                f1 = (dq1 - e1 * cdp - dh[1] * dc - dhp[1] * dnd) * inv_nd
                f2 = (dq2 - e2 * cdp - dh[2] * dc - dhp[2] * dnd) * inv_nd
                dlam = dh[0] * da0 + dh[1] * da1 + dh[2] * da2 + a[0] * e0 + a[1] * e1 + a[2] * e2
                rows[_LAM, jj] = dlam
                rows[_S2, jj] = 2.0 * (a[0] * da0 + a[1] * da1 + a[2] * da2) - 2.0 * lam * dlam
                rows[_K0, jj] = e1 * dhp[2] - e2 * dhp[1] + dh[1] * f2 - dh[2] * f1
                rows[_K0 + 1, jj] = e2 * dhp[0] - e0 * dhp[2] + dh[2] * f0 - dh[0] * f2
                rows[_K0 + 2, jj] = e0 * dhp[1] - e1 * dhp[0] + dh[0] * f1 - dh[1] * f0
                rows[_V0, jj] = da0 - dh[0] * dlam - lam * e0
                rows[_V0 + 1, jj] = da1 - dh[1] * dlam - lam * e1
                rows[_V0 + 2, jj] = da2 - dh[2] * dlam - lam * e2
                tda = t[0] * da0 + t[1] * da1 + t[2] * da2
                rows[_T0, jj] = (da0 - t[0] * tda) * inv_ra
                rows[_T0 + 1, jj] = (da1 - t[1] * tda) * inv_ra
                rows[_T0 + 2, jj] = (da2 - t[2] * tda) * inv_ra
                # dw = R_b^T (d(d^) + d^ x dtheta_b), dw' = R_b^T (d(d^') + d^' x dtheta_b)
                x0 = e0 + dh[1] * th2 - dh[2] * th1
                x1 = e1 + dh[2] * th0 - dh[0] * th2
                x2 = e2 + dh[0] * th1 - dh[1] * th0
                y0 = f0 + dhp[1] * th2 - dhp[2] * th1
                y1 = f1 + dhp[2] * th0 - dhp[0] * th2
                y2 = f2 + dhp[0] * th1 - dhp[1] * th0
                dw0 = rb[0, 0] * x0 + rb[1, 0] * x1 + rb[2, 0] * x2
                dw1 = rb[0, 1] * x0 + rb[1, 1] * x1 + rb[2, 1] * x2
                dw2 = rb[0, 2] * x0 + rb[1, 2] * x1 + rb[2, 2] * x2
                dwp0 = rb[0, 0] * y0 + rb[1, 0] * y1 + rb[2, 0] * y2
                dwp1 = rb[0, 1] * y0 + rb[1, 1] * y1 + rb[2, 1] * y2
                rows[_W0, jj] = dw0
                rows[_W0 + 1, jj] = dw1
                rows[_W0 + 2, jj] = dw2
                dgtw = (dw1 * wp[0] + w[1] * dwp0 - dw0 * wp[1] - w[0] * dwp1 - gtw * dw2) * inv_opc
                rows[_UZ, jj] = dphip + dgtw
                rows[_PSI, jj] = dh[0] * th0 + dh[1] * th1 + dh[2] * th2 + (w[1] * dw0 - w[0] * dw1) * inv_opc + dphi
            # the section frame R = R_b SA(w) Rz(phi)
            sa[0, 0] = 1.0 - w[0] * w[0] / opc
            sa[0, 1] = -w[0] * w[1] / opc
            sa[0, 2] = w[0]
            sa[1, 0] = -w[0] * w[1] / opc
            sa[1, 1] = 1.0 - w[1] * w[1] / opc
            sa[1, 2] = w[1]
            sa[2, 0] = -w[0]
            sa[2, 1] = -w[1]
            sa[2, 2] = w[2]
            cph = math.cos(phi)
            sph = math.sin(phi)
            if g == n_g:
                # the next base frame's virtual rotation: theta += R_b (w x dw) + d^ (twist of SA + dphi) ...
                for jj in range(n_act):
                    j = cols[jj]
                    dw0, dw1, dw2 = rows[_W0, jj], rows[_W0 + 1, jj], rows[_W0 + 2, jj]
                    c0 = w[1] * dw2 - w[2] * dw1
                    c1 = w[2] * dw0 - w[0] * dw2
                    c2 = w[0] * dw1 - w[1] * dw0
                    spin = rows[_PSI, jj] - (dh[0] * theta[0, j] + dh[1] * theta[1, j] + dh[2] * theta[2, j])
                    for c in range(3):
                        theta[c, j] += rb[c, 0] * c0 + rb[c, 1] * c1 + rb[c, 2] * c2 + dh[c] * spin
                # ... and the frame itself, R(l) = R_b SA(w) Rz(phi)
                for c in range(3):
                    for e in range(3):
                        rn[c, e] = rb[c, 0] * sa[0, e] + rb[c, 1] * sa[1, e] + rb[c, 2] * sa[2, e]
                for c in range(3):
                    rb[c, 0] = rn[c, 0] * cph + rn[c, 1] * sph
                    rb[c, 1] = -rn[c, 0] * sph + rn[c, 1] * cph
                    rb[c, 2] = rn[c, 2]
                if k == n_mod - 1:
                    for j in range(n_q):  # tip torque, Theta_tip^T M
                        q_out[j] += loads[3] * theta[0, j] + loads[4] * theta[1, j] + loads[5] * theta[2, j]
                continue
            # section laws (DESIGN.md section 2, Eq. 11-13), softened as the statics
            if law == LINEAR:
                if softening:
                    if not 0.0 < lam < 2.0:  # turned over, or a stretch the sleeve needs 5.25 E a for
                        return SOFTENING_LIMIT
                    n_ax = softened_axial_force(ea, lam)
                else:
                    n_ax = ea * (lam - 1.0)
            else:
                n_ax = ea / 3.0 * (lam - 1.0 / (lam * lam))
            soft2 = 1.0 / (lam * lam) if softening else 1.0
            soft3 = soft2 / lam if softening else 1.0
            # pressure moment in flop_base, R tau_p = R_b SA(w) Rz(phi) (tau_px, tau_py, 0) (Eq. 10)
            tl0 = cph * tpx - sph * tpy
            tl1 = sph * tpx + cph * tpy
            for c in range(3):
                acc = 0.0
                for i in range(3):
                    acc += rb[c, i] * (sa[i, 0] * tl0 + sa[i, 1] * tl1)
                rt[c] = acc
            p_tw = ((rt[1] * kap[2] - rt[2] * kap[1]) * dh[0] + (rt[2] * kap[0] - rt[0] * kap[2]) * dh[1]
                    + (rt[0] * kap[1] - rt[1] * kap[0]) * dh[2])
            s2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2] - lam * lam
            # strain rates (rows . v) for the damping, and the tangent rate for the rotary terms
            ldot = 0.0
            uzdot = 0.0
            kd0 = kd1 = kd2 = vd0 = vd1 = vd2 = 0.0
            for jj in range(n_act):
                vj = v[cols[jj]]
                ldot += rows[_LAM, jj] * vj
                uzdot += rows[_UZ, jj] * vj
                kd0 += rows[_K0, jj] * vj
                kd1 += rows[_K0 + 1, jj] * vj
                kd2 += rows[_K0 + 2, jj] * vj
                vd0 += rows[_V0, jj] * vj
                vd1 += rows[_V0 + 1, jj] * vj
                vd2 += rows[_V0 + 2, jj] * vj
            rdot = t[0] * ad[0] + t[1] * ad[1] + t[2] * ad[2]
            wt = weights[k, g]
            c_lam = wt * (fpz - n_ax - cv * ldot)
            c_s2 = -0.5 * wt * ga * soft2
            c_k0 = wt * (rt[0] - ej * soft3 * kap[0] - cu * kd0)
            c_k1 = wt * (rt[1] - ej * soft3 * kap[1] - cu * kd1)
            c_k2 = wt * (rt[2] - ej * soft3 * kap[2] - cu * kd2)
            c_uz = -wt * (gj * soft3 * uz + ct * uzdot)
            c_psi = wt * p_tw
            c_v0 = -wt * cs * vd0
            c_v1 = -wt * cs * vd1
            c_v2 = -wt * cs * vd2
            # rotary inertia velocity term (Eq. 17), c_t t_dot with the tangent rate t_dot = (a_dot - t rdot)/|a|
            c_t = wt * sj * 2.0 * rdot / ra
            c_t0 = c_t * ((ad[0] - t[0] * rdot) / ra)
            c_t1 = c_t * ((ad[1] - t[1] * rdot) / ra)
            c_t2 = c_t * ((ad[2] - t[2] * rdot) / ra)
            for jj in range(n_act):
                q_out[cols[jj]] += (c_lam * rows[_LAM, jj] + c_s2 * rows[_S2, jj] + c_uz * rows[_UZ, jj]
                                    + c_psi * rows[_PSI, jj]
                                    + c_k0 * rows[_K0, jj] + c_k1 * rows[_K0 + 1, jj] + c_k2 * rows[_K0 + 2, jj]
                                    + c_v0 * rows[_V0, jj] + c_v1 * rows[_V0 + 1, jj] + c_v2 * rows[_V0 + 2, jj]
                                    + c_t0 * rows[_T0, jj] + c_t1 * rows[_T0 + 1, jj] + c_t2 * rows[_T0 + 2, jj])
            if law == LINEAR:
                axial = 0.5 * ea * (lam - 1.0) ** 2
            else:
                axial = ea / 6.0 * (lam * lam + 2.0 / lam - 3.0)
            elastic += wt * (axial + 0.5 * ga * s2 + 0.5 * ej * (kap[0] ** 2 + kap[1] ** 2 + kap[2] ** 2)
                             + 0.5 * gj * uz * uz)
            pressure -= wt * (fpz * lam + rt[0] * kap[0] + rt[1] * kap[1] + rt[2] * kap[2])
            if want_kin:
                kin[k, g, 0] = lam
                kin[k, g, 1] = kap[0]
                kin[k, g, 2] = kap[1]
                kin[k, g, 3] = kap[2]
                kin[k, g, 4] = math.sqrt(max(s2, 0.0))
                kin[k, g, 5] = uz
            if want_matrices:
                wv = wt * cv
                wu = wt * cu
                ws = wt * cs
                wj = wt * sj
                for ii in range(n_act):
                    li = wv * rows[_LAM, ii]
                    ui = wt * ct * rows[_UZ, ii]
                    k0, k1, k2 = wu * rows[_K0, ii], wu * rows[_K0 + 1, ii], wu * rows[_K0 + 2, ii]
                    v0, v1, v2 = ws * rows[_V0, ii], ws * rows[_V0 + 1, ii], ws * rows[_V0 + 2, ii]
                    t0, t1, t2 = wj * rows[_T0, ii], wj * rows[_T0 + 1, ii], wj * rows[_T0 + 2, ii]
                    for jj in range(ii + 1):  # the lower triangle (the compiler vectorises this loop)
                        cc[ii, jj] += (li * rows[_LAM, jj] + v0 * rows[_V0, jj] + v1 * rows[_V0 + 1, jj]
                                       + v2 * rows[_V0 + 2, jj] + ui * rows[_UZ, jj] + k0 * rows[_K0, jj]
                                       + k1 * rows[_K0 + 1, jj] + k2 * rows[_K0 + 2, jj])
                        mc[ii, jj] += t0 * rows[_T0, jj] + t1 * rows[_T0 + 1, jj] + t2 * rows[_T0 + 2, jj]
        if want_matrices:  # the module's share of C and M, on its active columns
            for ii in range(n_act):
                i = cols[ii]
                for jj in range(ii + 1):
                    c_out[i, cols[jj]] += cc[ii, jj]
                    m_out[i, cols[jj]] += mc[ii, jj]
    if want_matrices:
        for i in range(n_q):
            for j in range(i + 1, n_q):
                m_out[i, j] = m_out[j, i]
                c_out[i, j] = c_out[j, i]
    out[0] = elastic
    out[1] = pressure
    for c in range(3):
        for e in range(3):
            out[2 + 3 * c + e] = rb[c, e]
    for i in range(n_q):
        if not math.isfinite(q_out[i]):
            return NON_FINITE
    return OK
