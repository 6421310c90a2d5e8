"""Constant-curvature (CC) baseline: each module an arc with uniform strains u, v.

The strains of module k satisfy the constitutive law of DESIGN.md section 2 under the section load at
the module's mid-length, with moment arms taken from the arcs themselves. Exact for pressure alone;
under tip and body loads it shows the error of the CC assumption the paper compares against.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import root

from flop_ros.model._kernels import strain_from_load
from flop_ros.model.kinematics import exp_so3, skew
from flop_ros.model.statics import Equilibrium, LoadCase, validated

Array = NDArray[np.float64]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)
SAMPLES_PER_MODULE = 32
#: Residual evaluations of the hybrid Powell solve per unknown (scipy defaults to 100-200): a solve that
#: converges takes 15-60 in all; 20 per unknown bounds a three-module failure at about 400 (2-3 s).
EVALUATIONS_PER_UNKNOWN = 20


def max_evaluations(n_modules: int) -> int:
    """Most residual evaluations a solve of `n_modules` arcs can report (its `iterations`).

    MINPACK checks its cap (maxfev) only after a trial step, so one difference Jacobian (one evaluation
    per unknown) can overshoot it; scipy adds one evaluation to check the residual's shape.
    """
    n_unknowns = 6 * n_modules
    return EVALUATIONS_PER_UNKNOWN * (n_unknowns + 1) + n_unknowns + 2


def _arc_integral(u: Array, s: float) -> Array:
    """Phi(s) = int_0^s exp(sigma [u]x) d sigma, so that p(s) = p0 + R0 Phi(s) v, shape (3, 3)."""
    kappa = float(np.linalg.norm(u))
    if kappa * s < 1e-6:
        k = skew(u)
        return s * np.eye(3) + 0.5 * s**2 * k + s**3 / 6.0 * k @ k
    k = skew(u / kappa)
    theta = kappa * s
    out: Array = s * np.eye(3) + (1.0 - np.cos(theta)) / kappa * k + (s - np.sin(theta) / kappa) * k @ k
    return out


class _Arcs:
    """Geometry of the chained arcs for stacked strain vectors x = [u_0, v_0, u_1, v_1, ...]."""

    def __init__(self, lengths: Array, x: Array) -> None:
        self.lengths = lengths
        self.strains = x.reshape(-1, 2, 3)
        self.bases: list[tuple[Array, Array]] = []
        p, rot = np.zeros(3), np.eye(3)
        for k, length in enumerate(lengths):
            self.bases.append((p, rot))
            u, v = self.strains[k]
            p = p + rot @ _arc_integral(u, length) @ v
            rot = rot @ exp_so3(u * length)
        self.tip = (p, rot)

    def pose(self, k: int, s: float) -> tuple[Array, Array]:
        """Position and frame on module k at local s."""
        p0, r0 = self.bases[k]
        u, v = self.strains[k]
        return p0 + r0 @ _arc_integral(u, s) @ v, r0 @ exp_so3(u * s)


def _residual(x: Array, lengths: Array, case: LoadCase) -> Array:
    arcs = _Arcs(lengths, x)
    n_mod = len(lengths)
    out = np.empty_like(x)
    for k in range(n_mod):
        s_mid = 0.5 * lengths[k]
        p_mid, r_mid = arcs.pose(k, s_mid)
        mu = float(np.sum(case.cap_mass[k:]) + np.sum(case.line_mass[k + 1:] * lengths[k + 1:])
                   + case.line_mass[k] * (lengths[k] - s_mid))
        n = case.force + mu * case.gravity
        m = case.torque + np.cross(arcs.tip[0] - p_mid, case.force)
        for kk in range(k, n_mod):
            m = m + np.cross(arcs.pose(kk, lengths[kk])[0] - p_mid, case.cap_mass[kk] * case.gravity)
            a = s_mid if kk == k else 0.0
            half = 0.5 * (lengths[kk] - a)
            for xg, wg in zip(_GAUSS_X, _GAUSS_W, strict=True):
                p = arcs.pose(kk, a + half * (1.0 + xg))[0]
                m = m + np.cross(p - p_mid, case.line_mass[kk] * half * wg * case.gravity)
        lf, lm = r_mid.T @ n + case.fp[k], r_mid.T @ m + case.tp[k]
        ok, *strains = strain_from_load(*lf, *lm, *case.kv[k], *case.ku[k], case.softening)  # type: ignore[call-arg]
        if not ok:
            out[:] = np.nan
            return out
        v, u = np.array(strains[:3]), np.array(strains[3:])
        out[6 * k:6 * k + 3] = (x[6 * k:6 * k + 3] - u) * lengths[k]
        out[6 * k + 3:6 * k + 6] = x[6 * k + 3:6 * k + 6] - v
    return out


def solve_constant_curvature(lengths: Array, case: LoadCase, node_arc: Array,
                             tol: float = 1e-12) -> Equilibrium:
    """Constant-curvature equilibrium (one arc per module).

    Args:
        lengths: module lengths, shape (n,) [m].
        case: loads and section properties.
        node_arc: reference arc lengths at which q samples the backbone, shape (n_q/3,) [m].
        tol: tolerance of the strain residual [-].
    """
    n_mod = len(lengths)
    x0 = np.zeros(6 * n_mod)
    x0[5::6] = 1.0
    sol = root(_residual, x0, args=(lengths, case), method='hybr', tol=tol,
               options={'maxfev': EVALUATIONS_PER_UNKNOWN * (len(x0) + 1)})  # see max_evaluations
    res = _residual(sol.x, lengths, case)
    converged = bool(sol.success) and bool(np.all(np.isfinite(res)))
    arcs = _Arcs(lengths, sol.x)
    samples = [np.linspace(0.0, length, SAMPLES_PER_MODULE + 1) for length in lengths]
    points, tangents = [], []
    for k, s_k in enumerate(samples):
        u, v = arcs.strains[k]
        for s in s_k:
            p, rot = arcs.pose(k, float(s))
            points.append(p)
            tangents.append(rot @ v)
    arc = np.concatenate([s_k + np.sum(lengths[:k]) for k, s_k in enumerate(samples)])
    eq = Equilibrium('constant_curvature', np.zeros(3 * len(node_arc)), converged,
                     'converged' if converged else str(sol.message),
                     float(np.max(np.abs(res))) * float(np.sum(lengths)), int(sol.nfev), arc,
                     np.array(points), np.array(tangents), arcs.tip[1],
                     extras={'strains': arcs.strains.copy()})
    eq.q = eq.backbone_at(node_arc).ravel()
    return validated(eq, lengths, case)
