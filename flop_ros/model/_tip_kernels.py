"""Compiled tip frame R(L) and its quaternion, both kinematic forms, from the module tips only (numba, cached).

The driver publishes the tip orientation every period, so this evaluates only what the frame needs
(a few 3-vectors per module) instead of the whole EOM kernel:
    KIRCHHOFF: R = prod_k SA(R^T t_k), t_k the unit tangent at module k's tip (shortest arcs composed);
    SHEARED (`_shear_kernels`): R = R_b SA(w) Rz(phi) module by module, w = R_b^T d^ at the module tip.
Both write `out` (13,): R row by row, then the unit quaternion (x, y, z, w) with w >= 0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from flop_ros.model._dynamics_kernels import FRAME_SINGULAR, NON_FINITE, OK

_FRAME_EPS = 1e-9  # as the EOM kernels: 1 + w_z below this is the shortest arc's singularity
_ORTHONORMAL_TOL = 1e-12  # max |R^T R - I| accepted as rounding


@register_jitable
def _turn_by_shortest_arc(rot, w):  # type: ignore[no-untyped-def]
    """Turn rot <- rot SA(w), SA the rotation taking e_z to the unit vector w (w in rot's frame); False if singular."""
    opc = 1.0 + w[2]
    if not opc >= _FRAME_EPS:
        return False
    s00 = 1.0 - w[0] * w[0] / opc
    s01 = -w[0] * w[1] / opc
    s11 = 1.0 - w[1] * w[1] / opc
    for c in range(3):
        r0, r1, r2 = rot[c, 0], rot[c, 1], rot[c, 2]
        rot[c, 0] = r0 * s00 + r1 * s01 - r2 * w[0]
        rot[c, 1] = r0 * s01 + r1 * s11 - r2 * w[1]
        rot[c, 2] = r0 * w[0] + r1 * w[1] + r2 * w[2]
    return True


@register_jitable
def _polar_factor(rot):  # type: ignore[no-untyped-def]
    """Replace rot by its nearest rotation (polar factor, Newton's iteration R <- (R + R^-T) / 2) unless one already."""
    for _ in range(50):
        dev = 0.0
        for i in range(3):
            for j in range(3):
                acc = rot[0, i] * rot[0, j] + rot[1, i] * rot[1, j] + rot[2, i] * rot[2, j]
                dev = max(dev, abs(acc - (1.0 if i == j else 0.0)))
        if dev <= _ORTHONORMAL_TOL:
            return
        cof = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                i1, i2, j1, j2 = (i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3
                cof[i, j] = rot[i1, j1] * rot[i2, j2] - rot[i1, j2] * rot[i2, j1]
        det = rot[0, 0] * cof[0, 0] + rot[0, 1] * cof[0, 1] + rot[0, 2] * cof[0, 2]
        for i in range(3):
            for j in range(3):
                rot[i, j] = 0.5 * (rot[i, j] + cof[i, j] / det)  # R^-T = cofactor matrix / det


@register_jitable
def _write_pose(rot, out):  # type: ignore[no-untyped-def]
    """Write out[:9] <- rot row by row, out[9:] <- its quaternion (x, y, z, w), w >= 0 (as `quaternion_from_matrix`)."""
    for c in range(3):
        for e in range(3):
            out[3 * c + e] = rot[c, e]
    r = rot.copy()
    _polar_factor(r)  # type: ignore[no-untyped-call]
    quat = out[9:13]
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        quat[0] = (r[2, 1] - r[1, 2]) / s
        quat[1] = (r[0, 2] - r[2, 0]) / s
        quat[2] = (r[1, 0] - r[0, 1]) / s
        quat[3] = 0.25 * s
    else:
        i = 0
        if r[1, 1] > r[0, 0]:
            i = 1
        if r[2, 2] > r[i, i]:
            i = 2
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        quat[i] = 0.25 * s
        quat[j] = (r[j, i] + r[i, j]) / s
        quat[k] = (r[k, i] + r[i, k]) / s
        quat[3] = (r[k, j] - r[j, k]) / s
    norm = math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    sign = 1.0 if quat[3] >= 0.0 else -1.0
    for c in range(4):
        quat[c] *= sign / norm


@njit(cache=True)
def tip_pose_kirchhoff(q, tip_d1, out):  # type: ignore[no-untyped-def]
    """Tip frame and quaternion of the positions-only form into out (13,).

    tip_d1: dPsi/ds at each module tip, (n_mod, 3, n_q).

    Returns OK, NON_FINITE (a zero or non-finite tangent) or FRAME_SINGULAR (a tangent turned by pi).
    """
    rot = np.eye(3)
    t = np.empty(3)
    w = np.empty(3)
    for k in range(tip_d1.shape[0]):
        for c in range(3):
            acc = 0.0
            for j in range(q.shape[0]):
                acc += tip_d1[k, c, j] * q[j]
            t[c] = acc
        norm = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        if not (norm > 0.0 and math.isfinite(norm)):
            return NON_FINITE
        for c in range(3):
            w[c] = (rot[0, c] * t[0] + rot[1, c] * t[1] + rot[2, c] * t[2]) / norm
        if not _turn_by_shortest_arc(rot, w):  # type: ignore[no-untyped-call]
            return FRAME_SINGULAR
    _write_pose(rot, out)  # type: ignore[no-untyped-call]
    return OK


@njit(cache=True)
def tip_pose_sheared(q, tip_d1, d1_base, tip_shear, tip_twist, out):  # type: ignore[no-untyped-def]
    """Tip section frame and quaternion of the sheared form into out (13,), as `_shear_kernels.eom` builds it.

    Args:
        tip_d1, d1_base: dPsi/ds at each module's tip and base, (n_mod, 3, n_q).
        tip_shear: the shear shape functions L_i (i = 0..n_s) at each module tip, (n_mod, n_s + 1).
        tip_twist: the twist monomials (s/l)^i (i = 1..n_t) at each module tip (all 1), (n_mod, n_t).

    Returns OK, NON_FINITE or FRAME_SINGULAR.
    """
    n_mod = tip_d1.shape[0]
    n_q = q.shape[0]
    n_s = tip_shear.shape[1] - 1
    n_t = tip_twist.shape[1]
    per_mod = 2 * n_s + n_t
    first_extra = n_q - per_mod * n_mod
    rb = np.eye(3)
    a0 = np.empty(3)
    d = np.empty(3)
    w = np.empty(3)
    for k in range(n_mod):
        ext = first_extra + per_mod * k
        for c in range(3):
            acc0 = 0.0
            acc = 0.0
            for j in range(n_q):
                acc0 += d1_base[k, c, j] * q[j]
                acc += tip_d1[k, c, j] * q[j]
            a0[c] = acc0
            d[c] = acc
        # gamma at the tip: L_0 gamma_0 (gamma_0 = -(e_1 . a(0), e_2 . a(0))) plus the shear nodes
        gx = -tip_shear[k, 0] * (rb[0, 0] * a0[0] + rb[1, 0] * a0[1] + rb[2, 0] * a0[2])
        gy = -tip_shear[k, 0] * (rb[0, 1] * a0[0] + rb[1, 1] * a0[1] + rb[2, 1] * a0[2])
        for i in range(1, n_s + 1):
            gx += tip_shear[k, i] * q[ext + 2 * (i - 1)]
            gy += tip_shear[k, i] * q[ext + 2 * (i - 1) + 1]
        phi = 0.0
        for i in range(n_t):
            phi += tip_twist[k, i] * q[ext + 2 * n_s + i]
        for c in range(3):
            d[c] += rb[c, 0] * gx + rb[c, 1] * gy
        nd = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if not (nd > 0.0 and math.isfinite(nd)):
            return NON_FINITE
        for c in range(3):
            w[c] = (rb[0, c] * d[0] + rb[1, c] * d[1] + rb[2, c] * d[2]) / nd
        if not _turn_by_shortest_arc(rb, w):  # type: ignore[no-untyped-call]
            return FRAME_SINGULAR
        cph = math.cos(phi)
        sph = math.sin(phi)
        for c in range(3):  # rb <- rb Rz(phi)
            r0, r1 = rb[c, 0], rb[c, 1]
            rb[c, 0] = r0 * cph + r1 * sph
            rb[c, 1] = -r0 * sph + r1 * cph
    _write_pose(rb, out)  # type: ignore[no-untyped-call]
    return OK
