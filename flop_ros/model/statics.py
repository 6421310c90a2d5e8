"""Static equilibrium by the Ritz and Ritz-Galerkin series methods (Eq. 7, 20-22).

The beam-theory map (Eq. 7) gives the section strains from the dead loads (tip load, end caps,
body weight) with moment arms from the series rho* = Psi q; the loads are carried into the section
frame by the forward-integrated R of Eq. 1-2 (not the Frenet frame of Eq. 3, DESIGN.md model notes).
Ritz asks the integrated backbone to pass through the series nodes (direct single shooting);
Ritz-Galerkin asks the weighted residual of Eq. 21 to vanish. Both report the integrated geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from flop_ros.model import _kernels
from flop_ros.model.errors import StaticSolveError
from flop_ros.model.kinematics import quaternion_from_matrix
from flop_ros.model.series import Series

Array = NDArray[np.float64]

STATUS_MESSAGES = {
    _kernels.OK: 'converged',
    _kernels.MAX_ITERATIONS: 'maximum number of iterations reached before the residual tolerance',
    _kernels.SOFTENING_LIMIT: 'a section load became non-finite: no stretch root of the axial law',
    _kernels.SINGULAR: 'singular Jacobian',
    _kernels.NO_DESCENT: 'line search found no step that reduces the residual',
    _kernels.NON_FINITE: 'the residual or its Jacobian overflowed to a non-finite value',
}

#: Relative slack on the reachability bound (rounding in the integrated arc length).
REACH_RTOL = 1e-6

#: Load-continuation step counts tried, in turn, when a direct series solve fails.
CONTINUATION_STEPS = (4, 16)
#: Newton iterations per series solve (and per continuation step).
MAX_ITERATIONS = 50
#: Newton iterations one series solve can spend at most, continuation included.
MAX_TOTAL_ITERATIONS = MAX_ITERATIONS * (1 + sum(CONTINUATION_STEPS))

#: Gauss-Legendre rule exact for the series polynomials (degree <= 2 N + 1 <= 11).
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


@dataclass
class Equilibrium:
    """A static solution.

    Attributes:
        method: the method that produced it.
        q: generalised coordinates (series nodes of every module in `flop_base`), shape (3 N n,) [m].
        converged: whether the residual met the tolerance; a non-converged result keeps its last iterate.
        message: what happened, in words.
        residual: max-norm of the final residual [m] (method-specific definition).
        iterations: Newton iterations (shooting iterations for cosserat).
        arc: reference arc length of the sampled backbone, shape (n_s,) [m].
        points: integrated backbone positions at `arc`, shape (n_s, 3) [m].
        tangents: d rho/ds at `arc`, shape (n_s, 3) [-].
        tip_frame: R(L), tip-to-base rotation, shape (3, 3).
        extras: method-specific outputs (cosserat: base_moment, evaluations; constant_curvature: strains).
    """

    method: str
    q: Array
    converged: bool
    message: str
    residual: float
    iterations: int
    arc: Array
    points: Array
    tangents: Array
    tip_frame: Array
    extras: dict[str, Array] = field(default_factory=dict)

    @property
    def tip_position(self) -> Array:
        """Tip position of the last module in `flop_base`, shape (3,) [m]."""
        out: Array = self.points[-1].copy()
        return out

    @property
    def tip_orientation(self) -> Array:
        """Tip orientation R(L) as a quaternion (x, y, z, w), w >= 0, shape (4,)."""
        return quaternion_from_matrix(self.tip_frame)

    def backbone(self, n: int = 50) -> Array:
        """N points evenly spaced in reference arc length along the whole arm, shape (n, 3) [m]."""
        if n < 2:
            msg = f'`n` must be at least 2, got {n}'
            raise ValueError(msg)
        return self.backbone_at(np.linspace(self.arc[0], self.arc[-1], n))

    def backbone_at(self, s: Array) -> Array:
        """Backbone positions at reference arc lengths s (cubic Hermite in the integrated samples).

        Args:
            s: reference arc lengths from the base, shape (n,) [m].

        Returns:
            Positions in `flop_base`, shape (n, 3) [m].
        """
        s = np.asarray(s, dtype=float)
        idx = np.clip(np.searchsorted(self.arc, s, side='right') - 1, 0, len(self.arc) - 2)
        h = self.arc[idx + 1] - self.arc[idx]
        h = np.where(h > 0.0, h, 1.0)  # zero-length intervals sit at module junctions
        t = ((s - self.arc[idx]) / h)[:, None]
        h = h[:, None]
        p0, p1 = self.points[idx], self.points[idx + 1]
        m0, m1 = self.tangents[idx] * h, self.tangents[idx + 1] * h
        out: Array = ((2 * t**3 - 3 * t**2 + 1) * p0 + (t**3 - 2 * t**2 + t) * m0
                      + (-2 * t**3 + 3 * t**2) * p1 + (t**3 - t**2) * m1)
        return out

    def require_converged(self) -> Equilibrium:
        """Return self, or raise StaticSolveError if the solve did not converge."""
        if not self.converged:
            msg = f'{self.method} static solve did not converge: {self.message} (residual {self.residual:.3g} m)'
            raise StaticSolveError(msg)
        return self


@dataclass
class LoadCase:
    """Everything a static solve needs besides the geometry (all SI, validated upstream).

    Attributes:
        kv, ku: stiffness diagonals per module, shape (n, 3) [N], [N m^2].
        fp, tp: local pressure force and moment per module, shape (n, 3) [N], [N m].
        line_mass: sigma a_c per module, shape (n,) [kg/m]; cap_mass: end caps, shape (n,) [kg].
        force, torque: external tip load in `flop_base`, shape (3,) [N], [N m].
        gravity: gravity vector in `flop_base`, shape (3,) [m/s^2].
        softening: stretch softening on or off.
    """

    kv: Array
    ku: Array
    fp: Array
    tp: Array
    line_mass: Array
    cap_mass: Array
    force: Array
    torque: Array
    gravity: Array
    softening: bool

    def scaled(self, alpha: float) -> LoadCase:
        """The same problem with every load (pressure, tip load, gravity) scaled by alpha."""
        return replace(self, fp=alpha * self.fp, tp=alpha * self.tp, force=alpha * self.force,
                       torque=alpha * self.torque, gravity=alpha * self.gravity)


def max_stretch(lengths: Array, case: LoadCase) -> Array:
    """Upper bound of |rho'| = |v| on each module under the loads of `case`, shape (n,) [-].

    |R^T n + f_p| <= |F| + mu_max |g| + |f_p| for a proper rotation R; the constitutive law then bounds
    |v| by 1 + f/min(K_v) without stretch softening and by 2 + 4 f/min(K_v) with it (lambda <= 2).
    """
    # mass distal to each module's base: caps and bodies of this module and every later one
    distal = np.cumsum((case.cap_mass + case.line_mass * lengths)[::-1])[::-1]
    load = (math.sqrt(float(case.force @ case.force)) + distal * math.sqrt(float(case.gravity @ case.gravity))
            + np.sqrt(np.einsum('ki,ki->k', case.fp, case.fp)))
    kv_min = np.min(case.kv, axis=1)
    out: Array = 2.0 + 4.0 * load / kv_min if case.softening else 1.0 + load / kv_min
    return out


def invalid_answer(eq: Equilibrium, lengths: Array, case: LoadCase, frames: Array | None = None) -> str:
    """Why a solve's answer is not a valid equilibrium of the rod, or '' when it is.

    Checks (compiled, `_kernels.check_geometry`) that everything reported is finite, that the tip frame
    (and `frames`, shape (..., 3, 3), when given) is a proper rotation, and that each module's sampled
    backbone is no longer than the longest rod its section loads can stretch it to (`max_stretch`).
    """
    if not math.isfinite(eq.residual):
        return 'the residual is not finite'
    n_mod = len(lengths)
    rots = eq.tip_frame.reshape(1, 3, 3) if frames is None else frames.reshape(-1, 3, 3)
    bounds = lengths * max_stretch(lengths, case) * (1.0 + REACH_RTOL)
    contiguous = np.ascontiguousarray
    verdict, value, module = _kernels.check_geometry(
        contiguous(eq.q), contiguous(eq.points).reshape(n_mod, -1, 3), contiguous(eq.tangents).reshape(n_mod, -1, 3),
        contiguous(rots), bounds)
    if verdict == _kernels.GEOMETRY_NON_FINITE:
        return 'the backbone or its coordinates are not finite'
    if verdict == _kernels.GEOMETRY_NOT_ROTATION:
        return (f'the integrated frame is not a rotation (|R^T R - I| = {value:.2g}): the curvature is '
                'too high for the grid to resolve (more points_per_module, or method="cosserat")')
    if verdict == _kernels.GEOMETRY_UNREACHABLE:
        return (f'module {module} would be {value:.3g} m long, beyond the {bounds[module]:.3g} m its '
                'section loads can stretch it to: unreachable geometry')
    return ''


def validated(eq: Equilibrium, lengths: Array, case: LoadCase, frames: Array | None = None) -> Equilibrium:
    """`eq`, marked not converged with the reason when `invalid_answer` finds one."""
    if eq.converged:
        reason = invalid_answer(eq, lengths, case, frames)
        if reason:
            eq.converged = False
            eq.message = f'rejected: {reason}'
    return eq


class SeriesGrid:
    """The series sampled on the integration grid, with the linear load maps precomputed.

    Args:
        lengths: module lengths, shape (n,) [m].
        line_mass: sigma a_c per module [kg/m]; cap_mass: end-cap mass per module [kg].
        points_per_module: series points per module including the base (3, 4 or 5).
        segments_per_node: RK4 steps per series node interval.
    """

    def __init__(self, lengths: Array, line_mass: Array, cap_mass: Array, points_per_module: int,
                 segments_per_node: int = 4) -> None:
        n_nodes = points_per_module - 1
        self.lengths = np.asarray(lengths, dtype=float)
        self.series = Series(tuple(float(x) for x in lengths), n_nodes)
        n_mod, n_q = self.series.n_modules, self.series.n_q
        self.n_q = n_q  #: number of generalised coordinates
        n_seg = segments_per_node * n_nodes
        self.steps = np.asarray(lengths, dtype=float) / n_seg
        self.node_grid = np.arange(1, n_nodes + 1) * segments_per_node
        half = [np.linspace(0.0, length, 2 * n_seg + 1) for length in lengths]
        grid = [h[::2] for h in half]
        psi_half = np.array([self.series.evaluate(k, half[k]) for k in range(n_mod)])
        self.psi_grid = np.ascontiguousarray(psi_half[:, ::2])
        dpsi_grid = np.array([self.series.evaluate(k, grid[k], 1) for k in range(n_mod)])
        psi_tip = psi_half[-1, -1]
        psi_cap = psi_half[:, -1]

        def integral(k: int, a: Array) -> Array:
            """int_a^{l_k} Psi_k ds for each a, shape (len(a), 3, n_q)."""
            b = lengths[k]
            mid, rad = 0.5 * (b + a), 0.5 * (b - a)
            nodes = mid[:, None] + rad[:, None] * _GAUSS_X[None, :]
            vals = self.series.evaluate(k, nodes.ravel()).reshape(len(a), len(_GAUSS_X), 3, n_q)
            out: Array = np.einsum('g,ngcq->ncq', _GAUSS_W, vals) * rad[:, None, None]
            return out

        full = [integral(k, np.zeros(1))[0] for k in range(n_mod)]
        self.mu_half = np.zeros((n_mod, 2 * n_seg + 1))
        self.ptip_half = np.ascontiguousarray(psi_tip[None, None] - psi_half)
        self.pgrav_half = np.zeros_like(psi_half)
        for k in range(n_mod):
            distal_mass = float(np.sum(cap_mass[k:]) + np.sum(line_mass[k + 1:] * lengths[k + 1:]))
            first_moment = np.einsum('k,kcq->cq', cap_mass[k:], psi_cap[k:])
            for kk in range(k + 1, n_mod):
                first_moment = first_moment + line_mass[kk] * full[kk]
            mu = distal_mass + line_mass[k] * (lengths[k] - half[k])
            self.mu_half[k] = mu
            self.pgrav_half[k] = (first_moment[None] + line_mass[k] * integral(k, half[k])
                                  - mu[:, None, None] * psi_half[k])
        weights = np.zeros((n_mod, n_seg + 1))
        simpson = np.ones(n_seg + 1)
        simpson[1:-1:2] = 4.0
        simpson[2:-1:2] = 2.0
        total = float(np.sum(lengths))
        for k in range(n_mod):
            weights[k] = simpson * self.steps[k] / 3.0 / total
        self.weights = weights
        self.galerkin_matrix = np.einsum('ki,kicq,kicr->qr', weights, self.psi_grid, dpsi_grid)
        self.arc = np.concatenate([g + np.sum(lengths[:k]) for k, g in enumerate(grid)])
        self.fd_step = 1e-7 * total
        self._jacobians: dict[str, tuple[Array, bool]] = {}
        self.node_arc = np.concatenate([np.sum(lengths[:k]) + lengths[k] * np.arange(1, n_nodes + 1) / n_nodes
                                        for k in range(n_mod)])

    def straight_q(self) -> Array:
        """Q of the undeformed straight arm, shape (n_q,) [m]."""
        q = np.zeros(self.n_q)
        q[2::3] = self.node_arc
        return q

    def solve(self, method: str, case: LoadCase, q0: Array | None, tol: float = 1e-11,
              max_iter: int = MAX_ITERATIONS) -> Equilibrium:
        """Solve the Ritz (`'ritz'`) or Ritz-Galerkin (`'ritz_galerkin'`) equations.

        Args:
            method: 'ritz' or 'ritz_galerkin'.
            case: the loads.
            q0: warm start, shape (n_q,) [m]; None starts from the straight arm.
            tol: residual tolerance (max-norm) [m].
            max_iter: Newton iteration cap.
        """
        start = self.straight_q() if q0 is None else np.array(q0, dtype=float)
        eq = self._newton(method, case, start, tol, max_iter, warm=q0 is not None)
        # load continuation when a direct start fails (strongly bent or S-shaped equilibria)
        for n_steps in CONTINUATION_STEPS:
            if eq.converged:
                break
            q, iterations = self.straight_q(), eq.iterations
            for step, alpha in enumerate(np.linspace(1.0 / n_steps, 1.0, n_steps), start=1):
                eq = self._newton(method, case.scaled(float(alpha)), q, tol, max_iter, warm=False)
                iterations += eq.iterations
                if not eq.converged:
                    eq.message = f'{eq.message} (load continuation, at step {step} of {n_steps})'
                    break
                q = eq.q
            eq.iterations = iterations
        return eq

    def _newton(self, method: str, case: LoadCase, start: Array, tol: float, max_iter: int,
                warm: bool) -> Equilibrium:
        code = _kernels.RITZ if method == 'ritz' else _kernels.GALERKIN
        n_mod, n_grid = self.psi_grid.shape[:2]
        points = np.empty((n_mod, n_grid, 3))
        frames = np.empty((n_mod, n_grid, 3, 3))
        tangents = np.empty((n_mod, n_grid, 3))
        stored = self._jacobians.get(method)
        jac, jac_valid = stored if stored is not None else (np.empty((self.n_q, self.n_q)), False)
        q, status, iterations, residual = _kernels.solve_newton(
            code, start, case.force, case.torque, case.gravity, self.mu_half, self.ptip_half,
            self.pgrav_half, self.psi_grid, self.weights, self.galerkin_matrix, self.node_grid,
            case.kv, case.ku, case.fp, case.tp, self.steps, case.softening, tol, max_iter,
            self.fd_step, jac, jac_valid and warm, points, frames, tangents)
        # a warm start next time reuses this Jacobian
        self._jacobians[method] = (jac, status == _kernels.OK)
        if status in (_kernels.SOFTENING_LIMIT, _kernels.NON_FINITE, _kernels.SINGULAR):
            # the integration stopped part-way or overflowed: there is no geometry to report
            points[:], frames[:], tangents[:] = np.nan, np.nan, np.nan
        eq = Equilibrium(
            method=method, q=q, converged=status == _kernels.OK, message=STATUS_MESSAGES[status],
            residual=float(residual), iterations=int(iterations), arc=self.arc,
            points=points.reshape(-1, 3), tangents=tangents.reshape(-1, 3), tip_frame=frames[-1, -1])
        return validated(eq, self.lengths, case, frames)
