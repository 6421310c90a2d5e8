"""Rotation helpers: quaternions (x, y, z, w), skew matrices, the SO(3) exponential."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def orthonormalize(rot: Array) -> Array:
    """Nearest rotation matrix (polar decomposition), shape (3, 3)."""
    u, _, vt = np.linalg.svd(rot)
    out: Array = u @ vt
    if np.linalg.det(out) < 0.0:
        u[:, -1] *= -1.0
        out = u @ vt
    return out


def quaternion_from_matrix(rot: Array) -> Array:
    """Unit quaternion (x, y, z, w) with w >= 0 of a rotation matrix, shape (4,); NaN for a non-finite one.

    A failed solve reports NaN geometry; its orientation is NaN too rather than an SVD error.
    """
    rot = np.asarray(rot, dtype=float)
    if not np.all(np.isfinite(rot)):
        return np.full(4, np.nan)
    # an orthonormal matrix (to rounding) is its own nearest rotation: the SVD (~40 us) only when needed
    r = rot if np.max(np.abs(rot.T @ rot - np.eye(3))) <= 1e-12 and np.linalg.det(rot) > 0.0 else orthonormalize(rot)
    trace = np.trace(r)
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        quat = np.array([(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        quat = np.empty(4)
        quat[i] = 0.25 * s
        quat[j] = (r[j, i] + r[i, j]) / s
        quat[k] = (r[k, i] + r[i, k]) / s
        quat[3] = (r[k, j] - r[j, k]) / s
    quat /= np.linalg.norm(quat)
    return quat if quat[3] >= 0.0 else -quat


def skew(vec: Array) -> Array:
    """[a]x such that [a]x b = a x b, shape (3, 3)."""
    a = np.asarray(vec, dtype=float)
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def exp_so3(omega: Array) -> Array:
    """exp([omega]x) by Rodrigues' formula, shape (3, 3)."""
    theta = float(np.linalg.norm(omega))
    k = skew(omega)
    if theta < 1e-8:
        return np.eye(3) + k + 0.5 * k @ k
    out: Array = np.eye(3) + np.sin(theta) / theta * k + (1.0 - np.cos(theta)) / theta**2 * k @ k
    return out
