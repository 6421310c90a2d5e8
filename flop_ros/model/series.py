"""The modified Lagrange series of Eq. 22, chained over stacked modules.

Module k's backbone is rho*(s) = Psi_k(s) q, linear in the generalised coordinates q (node
positions in `flop_base`). Module 0 follows Eq. 22 with C_psi = diag(s/s_j, s/s_j, 1): the lateral
components vanish with zero slope at the base, the axial one is a plain Lagrange polynomial. Module
k >= 1 starts at the previous tip node with the previous module's slope there (C1 continuity), which
keeps the series linear in q (DESIGN.md, model notes). With `free_base_slope` the lateral base slope
of module 0 is two more coordinates, appended after the nodes (the sheared dynamics: a clamped
section with a sheared backbone leaves the base at an angle).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _hermite_lagrange(nodes: Array, with_slope: bool) -> Array:
    """Monomial coefficients of the basis that interpolates base value, optional base slope, node values.

    Args:
        nodes: node abscissae s_1..s_N (excluding the base s_0 = 0), shape (N,) [m].
        with_slope: whether the base slope is a condition.

    Returns:
        C with polynomial i(s) = sum_d C[d, i] s^d, one column per condition in the order
        (base value, [base slope], node values), shape (n_cond, n_cond).
    """
    n_cond = len(nodes) + 1 + int(with_slope)
    rows = [np.eye(n_cond)[0]]  # value at s = 0
    if with_slope:
        rows.append(np.eye(n_cond)[1])  # derivative at s = 0
    for s in nodes:
        rows.append(s ** np.arange(n_cond))
    return np.linalg.inv(np.array(rows))


@dataclass(frozen=True)
class Series:
    """The chained series of all modules, as linear maps of q.

    Attributes:
        lengths: module lengths, shape (n_modules,) [m].
        nodes_per_module: N, the number of series nodes of a module besides its base.
        free_base_slope: whether module 0's lateral base slope (x, y) is free, as q[n_nodes:n_nodes + 2].
    """

    lengths: tuple[float, ...]
    nodes_per_module: int
    free_base_slope: bool = False

    @property
    def n_modules(self) -> int:
        """Number of stacked modules."""
        return len(self.lengths)

    @property
    def n_nodes_q(self) -> int:
        """Number of node coordinates, 3 N n_modules."""
        return 3 * self.nodes_per_module * self.n_modules

    @property
    def n_q(self) -> int:
        """Number of generalised coordinates: the node coordinates, and the base slope if free."""
        return self.n_nodes_q + 2 * int(self.free_base_slope)

    def node_index(self, module: int, node: int) -> slice:
        """Slice of q holding node `node` (1..N) of module `module`."""
        start = 3 * (self.nodes_per_module * module + node - 1)
        return slice(start, start + 3)

    @cached_property
    def _coefficients(self) -> list[Array]:
        """Per module the coefficient tensor A, shape (3, n_deg, n_q): rho*_c(s) = sum_d s^d A[c, d] q.

        Module k >= 1 takes its base value and slope from module k-1's tip (the chain).
        """
        maps: list[Array] = []
        n_nodes = self.nodes_per_module
        base = np.zeros((3, self.n_q))
        slope = np.zeros((3, self.n_q))
        if self.free_base_slope:
            slope[0, self.n_nodes_q] = slope[1, self.n_nodes_q + 1] = 1.0
        n_deg = n_nodes + 2
        for k, length in enumerate(self.lengths):
            nodes = length * np.arange(1, n_nodes + 1) / n_nodes
            node_maps = [np.eye(self.n_q)[self.node_index(k, j)] for j in range(1, n_nodes + 1)]
            coeff = np.zeros((3, n_deg, self.n_q))
            for c in range(3):
                with_slope = k > 0 or c < 2
                basis = _hermite_lagrange(nodes, with_slope)
                conditions = [base[c]] + ([slope[c]] if with_slope else []) + [m[c] for m in node_maps]
                cond = np.array(conditions)
                coeff[c, :basis.shape[0]] = basis @ cond
            maps.append(coeff)
            base = node_maps[-1]
            powers = np.arange(n_deg)
            dpow = np.where(powers > 0, powers * length ** np.maximum(powers - 1, 0), 0.0)
            slope = np.einsum('d,cdq->cq', dpow, coeff)
        return maps

    def evaluate(self, module: int, s: Array, derivative: int = 0) -> Array:
        """Psi_k(s) (or its s-derivative) for points of one module.

        Args:
            module: module index k.
            s: local arc-length coordinates in [0, l_k], shape (n,) [m].
            derivative: 0 for Psi, 1 for dPsi/ds, 2 for d^2 Psi/ds^2.

        Returns:
            The maps, shape (n, 3, n_q): rho*(s_i) = out[i] @ q (or its s-derivative).
        """
        if derivative not in (0, 1, 2):
            msg = f'`derivative` must be 0, 1 or 2, got {derivative!r}'
            raise ValueError(msg)
        coeff = self._coefficients[module]
        n_deg = coeff.shape[1]
        powers = np.arange(n_deg)
        s = np.asarray(s, dtype=float)
        if derivative == 0:
            mono = s[:, None] ** powers[None, :]
        elif derivative == 1:
            mono = powers[None, :] * s[:, None] ** np.maximum(powers - 1, 0)[None, :]
        else:
            mono = (powers * (powers - 1))[None, :] * s[:, None] ** np.maximum(powers - 2, 0)[None, :]
        out: Array = np.einsum('nd,cdq->ncq', mono, coeff)
        return out
