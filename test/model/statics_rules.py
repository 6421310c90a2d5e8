"""The rules every static solve must follow (issue 11), checked from its result alone.

Shared by the hand-picked regression tests and the property-based tests of the static model.
"""

import math

import numpy as np

#: A frame further than this from SO(3) (max-norm of R^T R - I) is not a rotation.
ROTATION_ATOL = 1e-4


def reach_bound(arm, pressures, force):
    """Longest backbone any section load of the case can stretch the arm to [m] (loose, from Eq. 7).

    |v| <= 2 + 4 |f| / min(K_v) under stretch softening (lambda <= 2), 1 + |f| / min(K_v) without,
    with |f| <= |F| + (whole arm's weight) + the largest pressure force of the module.
    """
    weight = float(np.sum(arm.cap_mass) + np.sum(arm.line_mass * arm.lengths)) * float(np.linalg.norm(arm.gravity))
    p = np.asarray(pressures, dtype=float).reshape(arm.n_modules, 3)
    total = 0.0
    for k, module in enumerate(arm.modules):
        load = float(np.linalg.norm(force)) + weight + module.pressure_area * float(np.sum(np.abs(p[k])))
        kv = float(np.min(module.linear_stiffness))
        stretch = 2.0 + 4.0 * load / kv if arm.stretch_softening else 1.0 + load / kv
        total += module.length * stretch
    return total * (1.0 + 1e-6)


def assert_valid_or_reported(eq, arm, pressures, force=(0.0, 0.0, 0.0)):
    """Converged implies a valid answer; not converged implies a message saying so."""
    if not eq.converged:
        assert eq.message and eq.message != 'converged'
        return
    for name in ('q', 'points', 'tangents', 'tip_frame'):
        assert np.all(np.isfinite(getattr(eq, name))), name
    assert math.isfinite(eq.residual)
    rot = eq.tip_frame
    assert np.max(np.abs(rot.T @ rot - np.eye(3))) <= ROTATION_ATOL
    assert np.linalg.det(rot) > 0.0
    polyline = float(np.sum(np.linalg.norm(np.diff(eq.points, axis=0), axis=1)))
    assert polyline <= reach_bound(arm, pressures, force)
    assert np.linalg.norm(eq.tip_position) <= reach_bound(arm, pressures, force)


def base_moment(eq, arm, force, torque):
    """m(0) of the dead loads on the backbone of `eq`, shape (3,) [N m] (Eq. 4 integrated from the tip).

    m(0) = M + p(L) x F + sum_k m_k p_k(l_k) x g + int sigma a_c p(s) x g ds; a guess from which the
    Cosserat shooting finds the equilibrium nearest this answer.
    """
    n_mod = arm.n_modules
    per_module = len(eq.arc) // n_mod
    points = eq.points.reshape(n_mod, per_module, 3)
    arc = eq.arc.reshape(n_mod, per_module)
    moment = np.asarray(torque, dtype=float) + np.cross(eq.tip_position, force)
    for k in range(n_mod):
        moment += np.cross(points[k, -1], arm.cap_mass[k] * arm.gravity)
        first_moment = np.trapezoid(points[k], arc[k], axis=0) * arm.line_mass[k]
        moment += np.cross(first_moment, arm.gravity)
    return moment
