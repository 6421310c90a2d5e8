"""Compiled kernels of the positions-only virtual-work ("Ritz") dynamics (numba, cached).

The arrays are built and validated by `flop_ros.model.dynamics.RitzSystem`; nothing here checks them.

Layout (n_mod modules, n_g Gauss points per module, n_q generalised coordinates):
    basis: (n_mod, n_g + 1, 2, n_q); the series is component-wise (coordinate j = 3 node + c only
        enters component c of rho*), so D1 = dPsi/ds and D2 = d2Psi/ds2 at Gauss point g of module k
        are stored by their nonzero entries basis[k, g, 0, j] = D1[j % 3, j] and basis[k, g, 1, j] =
        D2[j % 3, j]: a_c = rho'_c = sum over j with j % 3 = c of basis[k, g, 0, j] q_j, likewise b = rho'';
        index n_g holds the module's distal end (only D1 is used there).
    weights: (n_mod, n_g) Gauss weights times the half-length of the module [m].
    coef: (n_mod, N_COEF) module constants, see the column indices below.
    mass: (n_q, n_q) constant translational mass matrix M_t [kg]; gravity: (n_q,) the constant
        generalised weight [N]; both precomputed exactly.
    loads: (6 + 3 n_mod,) F_tip [N] (3), M_tip [N m] (3), then per module f_pz [N], tau_px, tau_py [N m].
    The steppers take these arrays packed into one (`flop_ros.model._packed`).
    kin: (n_mod, n_g, 4) output: stretch lambda and curvature kappa_b (3) at the Gauss points.
    grad: (n_mod, n_g, 7, n_q) output: dlambda/dq (row 0), dkappa_b/dq (rows 1-3), dt/dq (rows 4-6);
        module k depends on the first 3 N (k + 1) coordinates only, the other columns are not written.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numpy.lib.stride_tricks import as_strided

from flop_ros.model._kernels import softened_axial_force

# status codes
OK = 0
NON_FINITE = 1
SOFTENING_LIMIT = 2
FRAME_SINGULAR = 3
SINGULAR_MATRIX = 4
BAD_INPUT = 5
MASS_NOT_DEFINITE = 6

# what `eom` computes besides Q (its want_matrices argument)
FORCE_ONLY = 0
MASS = 1
MASS_AND_DAMPING = 2

# axial laws
LINEAR = 0
NEO_HOOKEAN = 1

# columns of `coef`
EA = 0  #: E a_c [N]
EJ = 1  #: E J_bend [N m^2]
CV = 2  #: distributed axial damping c_v (mu_v l, mu_v per metre, or tau E a) [N s]
CU = 3  #: distributed bending damping c_u (mu_u l, mu_u per metre, or tau E J) [N m^2 s]
SJ = 4  #: rotary inertia per reference length sigma J_bend [kg m]
FZ = 5  #: 3 columns: d f_pz / d p_i [m^2]
TX = 8  #: 3 columns: d tau_px / d p_i [m^3]
TY = 11  #: 3 columns: d tau_py / d p_i [m^3]
N_COEF = 14

#: 1 + t_z below which a module's tangent has turned back on its base axis (shortest arc undefined)
_FRAME_EPS = 1e-9

#: float64 arrays of any layout (C arrays and the strided views of the steppers both convert to them)
A1, A2, A3, A4 = (types.Array(types.float64, ndim, 'A') for ndim in (1, 2, 3, 4))
#: the one signature `eom` is compiled for (`flop_ros.model._packed.prepare_kernel`)
EOM_SIGNATURE = types.int64(A1, A1, A1, A4, A2, A2, A2, A1, types.boolean, types.int64, types.int64, types.boolean,
                            A2, A1, A2, A3, A4)


@njit(cache=True)
def view2(flat, start, n0, n1):  # type: ignore[no-untyped-def]
    """flat[start:start + n0 n1] as a C-order (n0, n1) view.

    These views replace reshape in the hot path: numba's reshape calls a copy-check helper (~55 ns
    each, about 0.9 us per integrator step before); the caller guarantees the length.
    """
    s = flat.itemsize
    return as_strided(flat[start:], shape=(n0, n1), strides=(n1 * s, s))


@njit(cache=True)
def view3(flat, start, n0, n1, n2):  # type: ignore[no-untyped-def]
    """flat[start:start + n0 n1 n2] as a C-order (n0, n1, n2) view (see `view2`)."""
    s = flat.itemsize
    return as_strided(flat[start:], shape=(n0, n1, n2), strides=(n1 * n2 * s, n2 * s, s))


@njit(cache=True)
def view4(flat, start, n0, n1, n2, n3):  # type: ignore[no-untyped-def]
    """flat[start:start + n0 n1 n2 n3] as a C-order (n0, n1, n2, n3) view (see `view2`)."""
    s = flat.itemsize
    return as_strided(flat[start:], shape=(n0, n1, n2, n3), strides=(n1 * n2 * n3 * s, n2 * n3 * s, n3 * s, s))


@njit(cache=True)
def assemble_loads(pressures, force, torque, coef, loads):  # type: ignore[no-untyped-def]
    """Fill `loads` from pressures (3 n_mod,) [Pa], tip force and torque (3,); BAD_INPUT if any is non-finite."""
    for i in range(pressures.shape[0]):
        if not math.isfinite(pressures[i]):
            return BAD_INPUT
    for c in range(3):
        if not (math.isfinite(force[c]) and math.isfinite(torque[c])):
            return BAD_INPUT
        loads[c] = force[c]
        loads[3 + c] = torque[c]
    for k in range(coef.shape[0]):
        fz = 0.0
        tx = 0.0
        ty = 0.0
        for i in range(3):
            p = pressures[3 * k + i]
            fz += coef[k, FZ + i] * p
            tx += coef[k, TX + i] * p
            ty += coef[k, TY + i] * p
        loads[6 + 3 * k] = fz
        loads[7 + 3 * k] = tx
        loads[8 + 3 * k] = ty
    return OK


@njit(cache=True)
def eom(q, v, loads, basis, weights, coef, mass, gravity, softening, law, want_matrices, want_gradients,  # type: ignore[no-untyped-def]
        m_out, q_out, c_out, kin, grad):
    """M(q), Q(q, q_dot) and C(q) of M q_ddot = Q in one pass (Eq. 8-19 with rho* = Psi q).

    Q = -(internal) + pressure + gravity + tip load - velocity terms - C q_dot. With
    `want_matrices` FORCE_ONLY only Q is computed and m_out, c_out are left untouched (MASS: m_out
    written, c_out untouched; MASS_AND_DAMPING: both); kin and grad are
    written only with `want_gradients`.

    Column j = 3 node + c of D1, D2 at a point is p1 e_c, p2 e_c (component-wise series), so with
    P = I - t t^T, u_c = (a x e_c)/lambda^2 and z_c = (b x e_c)/lambda^2 + 2 kappa t_c/lambda:
    dlambda/dq_j = t_c p1, dkappa_b/dq_j = p2 u_c - p1 z_c, dt/dq_j = p1 P e_c / lambda; every
    product of gradients is then a 3 x 3 table in (c_i, c_j) times p's, which is what is accumulated.

    Returns:
        OK; NON_FINITE for a degenerate tangent (lambda = 0 or NaN) or a non-finite Q; SOFTENING_LIMIT
        when lambda >= 2 at a Gauss point under stretch softening with the linear law (the axial load
        has passed E a/4, where E a (lambda-1)/lambda^2 peaks: no stretch root); FRAME_SINGULAR when
        a tangent has turned back on its module's base axis.
    """
    n_mod = basis.shape[0]
    n_g = basis.shape[1] - 1
    n_q = q.shape[0]
    per_mod = n_q // n_mod
    for i in range(n_q):
        q_out[i] = gravity[i]  # Eq. 14, with the end caps
    for c in range(3):
        q_out[n_q - 3 + c] += loads[c]  # Eq. 15: Psi_tip^T F, the series tip is the last node
    damp = want_matrices == MASS_AND_DAMPING
    if want_matrices:
        for i in range(n_q):
            for j in range(n_q):
                m_out[i, j] = mass[i, j]
                if damp:
                    c_out[i, j] = 0.0
    scratch = np.empty(27 + 36 * n_g)  # one allocation (~40 ns each) for the small arrays below
    t, alpha, beta = scratch[0:3], scratch[3:6], scratch[6:9]  # tangent; Q_j += p1 alpha_c + p2 beta_c
    uu = view2(scratch, 9, 3, 3)  # rows u_c
    zz = view2(scratch, 18, 3, 3)  # rows z_c
    tab = view4(scratch, 27, n_g, 4, 3, 3)  # per point: A (rotary mass), B, E, F (damping) tables, see below
    # r: rotation of the current module's base frame (the previous module's tip frame) into flop_base
    r00, r01, r02 = 1.0, 0.0, 0.0
    r10, r11, r12 = 0.0, 1.0, 0.0
    r20, r21, r22 = 0.0, 0.0, 1.0
    for k in range(n_mod):
        ea = coef[k, EA]
        ej = coef[k, EJ]
        cv = coef[k, CV]
        cu = coef[k, CU]
        sj = coef[k, SJ]
        fpz = loads[6 + 3 * k]
        tpx = loads[7 + 3 * k]
        tpy = loads[8 + 3 * k]
        n_col = per_mod * (k + 1)  # module k's series depends on modules 0..k only
        for g in range(n_g + 1):
            d1 = basis[k, g, 0]
            d2 = basis[k, g, 1]
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            b0 = 0.0
            b1 = 0.0
            b2 = 0.0
            ad0 = 0.0  # a_dot, b_dot
            ad1 = 0.0
            ad2 = 0.0
            bd0 = 0.0
            bd1 = 0.0
            bd2 = 0.0
            for j in range(0, n_col, 3):
                a0 += d1[j] * q[j]
                a1 += d1[j + 1] * q[j + 1]
                a2 += d1[j + 2] * q[j + 2]
                b0 += d2[j] * q[j]
                b1 += d2[j + 1] * q[j + 1]
                b2 += d2[j + 2] * q[j + 2]
                ad0 += d1[j] * v[j]
                ad1 += d1[j + 1] * v[j + 1]
                ad2 += d1[j + 2] * v[j + 2]
                bd0 += d2[j] * v[j]
                bd1 += d2[j + 1] * v[j + 1]
                bd2 += d2[j + 2] * v[j + 2]
            lam = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            if not (lam > 0.0 and math.isfinite(lam)):
                return NON_FINITE
            inv = 1.0 / lam
            t0 = a0 * inv
            t1 = a1 * inv
            t2 = a2 * inv
            # tangent in the module's base frame, w = r^T t, and the shortest arc SA(e_z -> w)
            w0 = r00 * t0 + r10 * t1 + r20 * t2
            w1 = r01 * t0 + r11 * t1 + r21 * t2
            w2 = r02 * t0 + r12 * t1 + r22 * t2
            opc = 1.0 + w2
            if opc < _FRAME_EPS:
                return FRAME_SINGULAR
            # SA columns: x = (1 - w0^2/opc, -w0 w1/opc, -w0), y = (-w0 w1/opc, 1 - w1^2/opc, -w1), z = w
            sxx = 1.0 - w0 * w0 / opc
            sxy = -w0 * w1 / opc
            syy = 1.0 - w1 * w1 / opc
            if g == n_g:
                if k == n_mod - 1:
                    # tip torque: (dt_tip/dq)^T (M x t_tip) = D1^T (M x t)/lambda, (I - t t^T)(M x t) = M x t
                    e0 = (loads[4] * t2 - loads[5] * t1) * inv
                    e1 = (loads[5] * t0 - loads[3] * t2) * inv
                    e2 = (loads[3] * t1 - loads[4] * t0) * inv
                    for j in range(0, n_col, 3):
                        q_out[j] += d1[j] * e0
                        q_out[j + 1] += d1[j + 1] * e1
                        q_out[j + 2] += d1[j + 2] * e2
                # next module's base frame: r <- r SA(w)
                n00 = r00 * sxx + r01 * sxy - r02 * w0
                n01 = r00 * sxy + r01 * syy - r02 * w1
                n10 = r10 * sxx + r11 * sxy - r12 * w0
                n11 = r10 * sxy + r11 * syy - r12 * w1
                n20 = r20 * sxx + r21 * sxy - r22 * w0
                n21 = r20 * sxy + r21 * syy - r22 * w1
                r00, r01, r02 = n00, n01, t0
                r10, r11, r12 = n10, n11, t1
                r20, r21, r22 = n20, n21, t2
                continue
            il2 = inv * inv
            k0 = (a1 * b2 - a2 * b1) * il2  # kappa_b = a x b / lambda^2
            k1 = (a2 * b0 - a0 * b2) * il2
            k2 = (a0 * b1 - a1 * b0) * il2
            # section laws (DESIGN.md section 2, Eq. 11-13): axial force N(lambda), bending moment factor
            if law == LINEAR:
                if softening:
                    if lam >= 2.0:  # the sleeve needs 5.25 E a for that: not a state the arm can take
                        return SOFTENING_LIMIT
                    n_ax = softened_axial_force(ea, lam)
                else:
                    n_ax = ea * (lam - 1.0)
            else:
                n_ax = ea / 3.0 * (lam - il2)
            m_fac = ej * il2 * inv if softening else ej
            # pressure moment in flop_base: R tau_p = r SA(w) (tau_px, tau_py, 0) (Eq. 10)
            s0 = sxx * tpx + sxy * tpy
            s1 = sxy * tpx + syy * tpy
            s2 = -w0 * tpx - w1 * tpy
            t[0] = t0
            t[1] = t1
            t[2] = t2
            uu[0, 0], uu[0, 1], uu[0, 2] = 0.0, a2 * il2, -a1 * il2  # u_c = a x e_c / lambda^2
            uu[1, 0], uu[1, 1], uu[1, 2] = -a2 * il2, 0.0, a0 * il2
            uu[2, 0], uu[2, 1], uu[2, 2] = a1 * il2, -a0 * il2, 0.0
            zz[0, 0], zz[0, 1], zz[0, 2] = 0.0, b2 * il2, -b1 * il2  # z_c = b x e_c / lambda^2 + ...
            zz[1, 0], zz[1, 1], zz[1, 2] = -b2 * il2, 0.0, b0 * il2
            zz[2, 0], zz[2, 1], zz[2, 2] = b1 * il2, -b0 * il2, 0.0
            for c in range(3):
                fk = 2.0 * t[c] * inv  # ... + 2 kappa t_c / lambda
                zz[c, 0] += fk * k0
                zz[c, 1] += fk * k1
                zz[c, 2] += fk * k2
            # rates: lambda_dot = t . a_dot, t_dot = P a_dot/lambda, kappa_dot = sum_c (b_dot_c u_c - a_dot_c z_c)
            ldot = t0 * ad0 + t1 * ad1 + t2 * ad2
            td0 = (ad0 - t0 * ldot) * inv
            td1 = (ad1 - t1 * ldot) * inv
            td2 = (ad2 - t2 * ldot) * inv
            kd0 = bd0 * uu[0, 0] + bd1 * uu[1, 0] + bd2 * uu[2, 0] - ad0 * zz[0, 0] - ad1 * zz[1, 0] - ad2 * zz[2, 0]
            kd1 = bd0 * uu[0, 1] + bd1 * uu[1, 1] + bd2 * uu[2, 1] - ad0 * zz[0, 1] - ad1 * zz[1, 1] - ad2 * zz[2, 1]
            kd2 = bd0 * uu[0, 2] + bd1 * uu[1, 2] + bd2 * uu[2, 2] - ad0 * zz[0, 2] - ad1 * zz[1, 2] - ad2 * zz[2, 2]
            wt = weights[k, g]
            # axial (f_pz - N) dlambda/dq (Eq. 9, 11/12) less damping c_v lambda_dot dlambda/dq (Eq. 18)
            sax = fpz - n_ax - cv * ldot
            # bending (R tau_p - m_b) . dkappa/dq (Eq. 10, 13) less damping c_u kappa_dot . dkappa/dq (Eq. 18)
            f0 = r00 * s0 + r01 * s1 + r02 * s2 - m_fac * k0 - cu * kd0
            f1 = r10 * s0 + r11 * s1 + r12 * s2 - m_fac * k1 - cu * kd1
            f2 = r20 * s0 + r21 * s1 + r22 * s2 - m_fac * k2 - cu * kd2
            # rotary inertia (Eq. 16-17): sigma J (dt/dq)^T h with h = (dt/dq)_dot q_dot projected normal to t
            # (dt/dq^T t = 0): h = -2 t_dot lambda_dot/lambda; dt/dq_j . h = p1 h_c/lambda
            hv = -2.0 * ldot * inv * inv * sj
            alpha[0] = wt * (sax * t0 - (zz[0, 0] * f0 + zz[0, 1] * f1 + zz[0, 2] * f2) - hv * td0)
            alpha[1] = wt * (sax * t1 - (zz[1, 0] * f0 + zz[1, 1] * f1 + zz[1, 2] * f2) - hv * td1)
            alpha[2] = wt * (sax * t2 - (zz[2, 0] * f0 + zz[2, 1] * f1 + zz[2, 2] * f2) - hv * td2)
            beta[0] = wt * (uu[0, 0] * f0 + uu[0, 1] * f1 + uu[0, 2] * f2)
            beta[1] = wt * (uu[1, 0] * f0 + uu[1, 1] * f1 + uu[1, 2] * f2)
            beta[2] = wt * (uu[2, 0] * f0 + uu[2, 1] * f1 + uu[2, 2] * f2)
            for j in range(0, n_col, 3):
                q_out[j] += d1[j] * alpha[0] + d2[j] * beta[0]
                q_out[j + 1] += d1[j + 1] * alpha[1] + d2[j + 1] * beta[1]
                q_out[j + 2] += d1[j + 2] * alpha[2] + d2[j + 2] * beta[2]
            if want_gradients:
                kin[k, g, 0] = lam
                kin[k, g, 1] = k0
                kin[k, g, 2] = k1
                kin[k, g, 3] = k2
                for j in range(n_col):
                    c = j % 3
                    p1 = d1[j]
                    p2 = d2[j]
                    grad[k, g, 0, j] = t[c] * p1
                    for e in range(3):
                        grad[k, g, 1 + e, j] = p2 * uu[c, e] - p1 * zz[c, e]
                        grad[k, g, 4 + e, j] = p1 * inv * ((1.0 if e == c else 0.0) - t[e] * t[c])
            if want_matrices:
                # tables of point g: M_r_ij += p1_i p1_j A[ci, cj] and C_ij += p1_i p1_j B + p2_i p2_j E
                # - p2_i p1_j F[ci, cj] - p1_i p2_j F[cj, ci] with A = w sigma J P/lambda^2,
                # B = w (c_v t t^T + c_u z z^T), E = w c_u u u^T, F = w c_u u z^T (rows u_c, z_c)
                for c in range(3):
                    for e in range(3):
                        tab[g, 0, c, e] = wt * sj * il2 * ((1.0 if c == e else 0.0) - t[c] * t[e])
                        if not damp:
                            continue
                        tab[g, 1, c, e] = wt * (cv * t[c] * t[e] + cu * (zz[c, 0] * zz[e, 0] + zz[c, 1] * zz[e, 1]
                                                                         + zz[c, 2] * zz[e, 2]))
                        tab[g, 2, c, e] = wt * cu * (uu[c, 0] * uu[e, 0] + uu[c, 1] * uu[e, 1] + uu[c, 2] * uu[e, 2])
                        tab[g, 3, c, e] = wt * cu * (uu[c, 0] * zz[e, 0] + uu[c, 1] * zz[e, 1] + uu[c, 2] * zz[e, 2])
        if want_matrices:
            # sum the point tables over the module, pair by pair (upper triangle), in registers
            for i in range(n_col):
                ci = i % 3
                cj = ci
                for j in range(i, n_col):
                    mm = 0.0
                    cc = 0.0
                    for g in range(n_g):
                        p1i = basis[k, g, 0, i]
                        p2i = basis[k, g, 1, i]
                        p1j = basis[k, g, 0, j]
                        p2j = basis[k, g, 1, j]
                        mm += p1i * p1j * tab[g, 0, ci, cj]
                        if damp:
                            cc += (p1j * (p1i * tab[g, 1, ci, cj] - p2i * tab[g, 3, ci, cj])
                                   + p2j * (p2i * tab[g, 2, ci, cj] - p1i * tab[g, 3, cj, ci]))
                    m_out[i, j] += mm
                    if damp:
                        c_out[i, j] += cc
                    cj = cj + 1 if cj < 2 else 0
    if want_matrices:
        for i in range(n_q):
            for j in range(i + 1, n_q):
                m_out[j, i] = m_out[i, j]
                if damp:
                    c_out[j, i] = c_out[i, j]
    for i in range(n_q):
        if not math.isfinite(q_out[i]):
            return NON_FINITE
    return OK


@njit(cache=True)
def lu_factor(a, piv):  # type: ignore[no-untyped-def]
    """LU factorisation with partial pivoting in place: a holds L (unit diagonal, below) and U; piv the row swaps.

    piv is a float array (it can then live in a stepper's float scratch); its entries are row indices.

    Returns:
        False if a pivot is zero or non-finite (singular matrix).
    """
    n = a.shape[0]
    for col in range(n):
        p = col
        big = abs(a[col, col])
        for r in range(col + 1, n):
            if abs(a[r, col]) > big:
                big = abs(a[r, col])
                p = r
        if not (big > 0.0 and math.isfinite(big)):
            return False
        piv[col] = p
        if p != col:
            for c in range(n):
                tmp = a[col, c]
                a[col, c] = a[p, c]
                a[p, c] = tmp
        inv = 1.0 / a[col, col]
        for r in range(col + 1, n):
            f = a[r, col] * inv
            a[r, col] = f
            if f != 0.0:
                for c in range(col + 1, n):
                    a[r, c] -= f * a[col, c]
    return True


@njit(cache=True)
def lu_solve(a, piv, b):  # type: ignore[no-untyped-def]
    """Solve with the factors of `lu_factor`: b becomes x."""
    n = b.shape[0]
    for col in range(n):  # the row swaps (whole rows, L included, were swapped), then L y = P b
        p = int(piv[col])
        if p != col:
            tmp = b[col]
            b[col] = b[p]
            b[p] = tmp
    for col in range(n):
        for r in range(col + 1, n):
            b[r] -= a[r, col] * b[col]
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for c in range(r + 1, n):
            acc -= a[r, c] * b[c]
        b[r] = acc / a[r, r]


@njit(cache=True)
def solve_in_place(a, b, piv):  # type: ignore[no-untyped-def]
    """Solve a x = b (Gaussian elimination with partial pivoting); a is destroyed, b becomes x, piv is scratch (n,).

    Returns:
        False if a pivot is zero or non-finite (singular matrix).
    """
    if not lu_factor(a, piv):
        return False
    lu_solve(a, piv, b)
    return True


@njit(cache=True)
def cholesky_solve(a, b):  # type: ignore[no-untyped-def]
    """Solve a x = b for a symmetric positive definite a by Cholesky (half the work of LU, no pivoting).

    Only the lower triangle of a is read; it is overwritten by L (a = L L^T). b becomes x.

    Returns:
        False if a is not (numerically) positive definite.
    """
    n = a.shape[0]
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not (d > 0.0 and math.isfinite(d)):
            return False
        d = math.sqrt(d)
        a[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            acc = a[i, j]
            for k in range(j):
                acc -= a[i, k] * a[j, k]
            a[i, j] = acc * inv
    for i in range(n):  # L y = b
        acc = b[i]
        for k in range(i):
            acc -= a[i, k] * b[k]
        b[i] = acc / a[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        acc = b[i]
        for k in range(i + 1, n):
            acc -= a[k, i] * b[k]
        b[i] = acc / a[i, i]
    return True


@njit(cache=True)
def potentials(q, loads, basis, weights, coef, law):  # type: ignore[no-untyped-def]
    """Elastic and pressure potential energies [J] of the hyperelastic (softening-off) model.

    Elastic: int E a (lambda-1)^2/2 (linear) or (E a/6)(lambda^2 + 2/lambda - 3) (Neo-Hookean, Eq. 12)
    plus E J |kappa_b|^2/2; pressure: -int (f_pz lambda + (R tau_p) . kappa_b), same quadrature and
    frames as `eom`. Returns (status, elastic, pressure).
    """
    n_mod = basis.shape[0]
    n_g = basis.shape[1] - 1
    n_q = q.shape[0]
    per_mod = n_q // n_mod
    elastic = 0.0
    pressure = 0.0
    r = np.eye(3)
    rn = np.empty((3, 3))
    a = np.empty(3)
    b = np.empty(3)
    w = np.empty(3)
    for k in range(n_mod):
        ea = coef[k, EA]
        ej = coef[k, EJ]
        fpz = loads[6 + 3 * k]
        tpx = loads[7 + 3 * k]
        tpy = loads[8 + 3 * k]
        n_col = per_mod * (k + 1)
        for g in range(n_g + 1):
            a[:] = 0.0
            b[:] = 0.0
            for j in range(n_col):
                a[j % 3] += basis[k, g, 0, j] * q[j]
                b[j % 3] += basis[k, g, 1, j] * q[j]
            lam = math.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
            if not (lam > 0.0 and math.isfinite(lam)):
                return NON_FINITE, 0.0, 0.0
            for c in range(3):
                w[c] = (r[0, c] * a[0] + r[1, c] * a[1] + r[2, c] * a[2]) / lam
            opc = 1.0 + w[2]
            if opc < _FRAME_EPS:
                return FRAME_SINGULAR, 0.0, 0.0
            sa = np.array([[1.0 - w[0] ** 2 / opc, -w[0] * w[1] / opc, w[0]],
                           [-w[0] * w[1] / opc, 1.0 - w[1] ** 2 / opc, w[1]],
                           [-w[0], -w[1], w[2]]])
            if g == n_g:
                for i in range(3):
                    for j in range(3):
                        rn[i, j] = r[i, 0] * sa[0, j] + r[i, 1] * sa[1, j] + r[i, 2] * sa[2, j]
                r[:, :] = rn
                continue
            lam2 = lam * lam
            k0 = (a[1] * b[2] - a[2] * b[1]) / lam2
            k1 = (a[2] * b[0] - a[0] * b[2]) / lam2
            k2 = (a[0] * b[1] - a[1] * b[0]) / lam2
            s0 = sa[0, 0] * tpx + sa[0, 1] * tpy
            s1 = sa[1, 0] * tpx + sa[1, 1] * tpy
            s2 = sa[2, 0] * tpx + sa[2, 1] * tpy
            rtk = ((r[0, 0] * s0 + r[0, 1] * s1 + r[0, 2] * s2) * k0
                   + (r[1, 0] * s0 + r[1, 1] * s1 + r[1, 2] * s2) * k1
                   + (r[2, 0] * s0 + r[2, 1] * s1 + r[2, 2] * s2) * k2)
            wt = weights[k, g]
            if law == LINEAR:
                axial = 0.5 * ea * (lam - 1.0) ** 2
            else:
                axial = ea / 6.0 * (lam2 + 2.0 / lam - 3.0)
            elastic += wt * (axial + 0.5 * ej * (k0 * k0 + k1 * k1 + k2 * k2))
            pressure -= wt * (fpz * lam + rtk)
    return OK, elastic, pressure
