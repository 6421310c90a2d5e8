"""Linear modes of the Ritz dynamics about a rest state: frequencies, damping ratios and their kind.

Linearising M q_ddot = Q(q, q_dot) about a rest state q_e (Q(q_e, 0) = 0) gives
M dq_ddot + C dq_dot + K dq = 0 with K = -dQ/dq (`RitzSystem.stiffness`) and C the damping matrix
of `RitzSystem.evaluate`; its eigenvalues s = -zeta omega +- i omega sqrt(1 - zeta^2) come from the
first-order form [[0, I], [-M^-1 K, -M^-1 C]]. For stiffness-proportional damping C = tau K (the
Kelvin-Voigt law about a straight, unloaded arm) every mode has zeta = omega tau / 2.

A mode's kind is read off its shape: 'axial' when the tip's z motion dominates the node motion,
'torsion' when the twist coordinates carry most of its kinetic energy, else 'bending'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.dynamics import RitzSystem

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Mode:
    """One oscillatory (or overdamped) mode of the linearised arm.

    Attributes:
        frequency: undamped natural frequency omega / 2 pi [Hz] (|s| / 2 pi).
        damping_ratio: zeta = -Re(s) / |s|.
        kind: 'bending', 'axial' or 'torsion' (module docstring).
        eigenvalue: s [1/s].
        shape: the eigenvector's q part (complex, n_q): q(t) = q_e + Re(shape e^(s t)) is this mode alone.
    """

    frequency: float
    damping_ratio: float
    kind: str
    eigenvalue: complex
    shape: NDArray[np.complex128]


def linearised_matrices(system: RitzSystem, q: ArrayLike, loads: ArrayLike) -> tuple[Array, Array, Array]:
    """M, C and K = -dQ/dq at the rest state q under `loads` (`RitzSystem.loads`), each (n_q, n_q)."""
    q_arr = system.validated_state(q, 'q')
    zero = np.zeros(system.n_q)
    terms = system.evaluate(q_arr, zero, loads)
    stiffness = -system.stiffness(q_arr, zero, loads)
    return terms.mass, terms.damping, 0.5 * (stiffness + stiffness.T)


def modes(system: RitzSystem, q: ArrayLike, loads: ArrayLike) -> list[Mode]:
    """The modes about the rest state q, one per complex pair (or real root), by rising frequency."""
    mass, damping, stiffness = linearised_matrices(system, q, loads)
    n = system.n_q
    m_inv = np.linalg.inv(mass)
    first_order = np.block([[np.zeros((n, n)), np.eye(n)], [-m_inv @ stiffness, -m_inv @ damping]])
    values, vectors = np.linalg.eig(first_order)
    tip_z = system.tip_slice.start + 2 if system.tip_slice.start is not None else n - 1
    n_nodes = system.series.n_nodes_q
    twist = np.zeros(n, dtype=bool)
    if system.shear:
        per = system.extras_per_module
        for k in range(system.n_modules):
            start = system.series.n_q + per * k + 2 * system.n_shear
            twist[start:start + system.n_twist] = True
    out: list[Mode] = []
    for s, vec in zip(values, vectors.T, strict=True):
        if s.imag < -1e-9:
            continue  # the conjugate of a pair already counted
        shape = vec[:n]
        energy = np.abs(np.conj(shape) * (mass @ shape))
        if energy[twist].sum() > 0.5 * energy.sum():
            kind = 'torsion'
        else:
            nodes = np.abs(shape[:n_nodes])
            kind = 'axial' if nodes[tip_z] >= np.max(nodes) * 0.999 and nodes[tip_z] > 0.0 else 'bending'
        magnitude = abs(s)
        out.append(Mode(frequency=magnitude / (2.0 * np.pi), damping_ratio=float(-s.real / magnitude) if magnitude
                        else 1.0, kind=kind, eigenvalue=complex(s), shape=shape.copy()))
    out.sort(key=lambda mode: mode.frequency)
    return out


def first_modes(system: RitzSystem, q: ArrayLike, loads: ArrayLike) -> dict[str, Mode]:
    """The lowest-frequency mode of each kind present ('bending', 'axial', 'torsion')."""
    found: dict[str, Mode] = {}
    for mode in modes(system, q, loads):
        if mode.damping_ratio < 1.0:
            found.setdefault(mode.kind, mode)
    return found
