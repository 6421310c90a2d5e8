"""Positions-only principle-of-virtual-work ("Ritz") dynamics of stacked modules (Eq. 8-19, 22).

Coordinates: q = the series nodes of every module in `flop_base` (DESIGN.md section 2), the same q
as `Series` / `SeriesGrid`; the backbone is rho*(s) = Psi(s) q (Eq. 22), linear in q, so
a = rho' = D1 q and b = rho'' = D2 q at the Gauss points (reference arc length s).

Kinematics (a Kirchhoff rod: no shear, no torsion): stretch lambda = |a|, tangent t = a/lambda,
curvature per reference length kappa_b = a x b / lambda^2 in `flop_base`. The section frame R(s)
takes e_z to t by the shortest arc from the module's base frame (module k: R = R_{k-1}(l) SA(e_z ->
R_{k-1}(l)^T t)); it only orients the pressure moment, R tau_p.

Generalised forces by virtual work, per Gauss point (Eq. 8-15): axial (f_pz - N(lambda)) dlambda/dq
with N = E a (lambda-1) (Eq. 11; E a (lambda-1)/lambda^2 under stretch softening, the static law of
DESIGN.md section 2) or N = (E a/3)(lambda - 1/lambda^2) (Neo-Hookean, Eq. 12, not softened again);
bending (R tau_p - m_b) . dkappa_b/dq with m_b = E J kappa_b (E J/lambda^3 under softening, Eq. 13);
gravity sigma a_c Psi^T g plus the end caps (Eq. 14); tip force Psi_tip^T F (Eq. 15); tip torque
(dt_tip/dq)^T (M x t_tip), the work of M on the virtual rotation t x dt of the tip tangent (its twist
component M . t finds no coordinate to work on).
The variation of R is dropped from the pressure work: on a virtual rotation dtheta = t x dt + phi t
of the section, tau_p does the work tau_p . du = (R tau_p) . (dkappa_b - dtheta x kappa_b); with
R tau_p and kappa_b normal to t, the bending part t x dt only adds a vector along t, which does no
work, so using (R tau_p) . dkappa_b leaves out just phi (R tau_p) . (kappa_b x t), the work on the
virtual twist phi about t, a freedom this model does not have (R follows t by the shortest arc).

Inertia (TMT, Eq. 16-17): M = M_t + M_r(q) with the constant M_t = int sigma a_c Psi^T Psi ds + sum of
end caps m_e Psi_cap^T Psi_cap and the rotary part M_r = int sigma J_bend (dt/dq)^T (dt/dq) ds from the
kinetic energy sigma J_bend |t_dot|^2/2 (spin about t is absent); velocity terms int sigma J_bend
(dt/dq)^T d/dt(dt/dq) q_dot ds.

Damping (Eq. 18): the damping force is -C(q) q_dot with C = int (c_v dl^T dl + c_u dk^T dk) ds,
dl = dlambda/dq, dk = dkappa_b/dq. By default (damping='lumped') Table I's mu_v [N s/m] and mu_u
[N m s/rad] are read as lumped per module, so the distributed coefficients are c_v = mu_v l [N s] and
c_u = mu_u l [N m^2 s]: a module stretching uniformly at elongation rate l lambda_dot dissipates
mu_v (l lambda_dot)^2, one bending uniformly at angle rate l |kappa_dot| dissipates mu_u (l kappa_dot)^2.
damping='distributed' reads Eq. 18 literally, c_v = mu_v and c_u = mu_u per metre of reference length
(1/l = 22.7 times more damping for Table I); that reading reproduces the strongly overdamped bending
mode (about -9300 1/s, one module, 3 points) of DESIGN.md's model notes.
damping='kelvin_voigt' is material damping on the strain rates (Kelvin-Voigt, as SoRoSim and Till, Aloi
and Rucker, IJRR 2019): each viscous section load is the retardation time tau (ModuleParams.retardation_time)
times the elastic stiffness of its strain, c_v = tau E a (stretch), c_u = tau E J (bending) and, in the
sheared form, tau G a on the shear strain and tau G J on the torsion. Its C = tau K_e (K_e the elastic
stiffness of the strains), so about a straight unloaded rest state every mode has zeta_i = omega_i tau / 2
(a loss factor tan(delta) = omega tau, as a Kelvin-Voigt solid): the stiff axial mode is damped most.
The viscous loads are not softened (tau E with the reference E).

Stretch limit: the softened axial law E a (lambda-1)/lambda^2 has the braided sleeve's stiffening from
lambda = 1.5 on (`flop_ros.model._kernels.softened_axial_force`), so the axial force rises with the stretch
everywhere and hard switching cannot drive a module past its softening peak (lambda = 2).

Without shear DOFs the equilibrium differs from the (sheared) statics by the shear compliance,
about L/(G a) = 2.1 mm/N for Table I (DESIGN.md model notes); with pressure alone there is no shear.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from numba import njit
from numba.extending import register_jitable
from numpy.typing import ArrayLike, NDArray

from flop_ros.model import _dynamics_kernels as _k
from flop_ros.model import _packed
from flop_ros.model import _shear_kernels as _s
from flop_ros.model import _tip_kernels as _tip
from flop_ros.model.errors import ConfigError, FlopError
from flop_ros.model.integrators import (
    DRIVER_MAX_SUBSTEP,
    DRIVER_MAX_SUBSTEP_SHEARED,
    MAX_SUBSTEPS,
    compiled_stepper,
    sim_views,
    simulator_buffer,
)
from flop_ros.model.series import Series
from flop_ros.model.validation import as_vector3, check_points_per_module, is_integer, positive_seconds

if TYPE_CHECKING:
    from flop_ros.model.manipulator import Manipulator

Array = NDArray[np.float64]
AxialLaw = Literal['linear', 'neo_hookean']
Damping = Literal['lumped', 'distributed', 'kelvin_voigt']
Method = Literal['rosenbrock2', 'implicit_euler', 'rk4']
#: a constant input or a function of time t [s]
Input = ArrayLike | Callable[[float], ArrayLike]

AXIAL_LAWS: dict[str, int] = {'linear': _k.LINEAR, 'neo_hookean': _k.NEO_HOOKEAN}
DAMPINGS: tuple[str, ...] = ('lumped', 'distributed', 'kelvin_voigt')
METHODS: tuple[str, ...] = ('rosenbrock2', 'implicit_euler', 'rk4')
STATUS_MESSAGES = {
    _k.NON_FINITE: 'the state became non-finite or degenerate (a zero tangent)',
    _k.SOFTENING_LIMIT: ("a section's stretch left (0, 2): not a state the arm can take (the sleeve holds every "
                         'axial load up to E a below 1.7; at or below 0 the section turned over on its backbone)'),
    _k.FRAME_SINGULAR: "a module's tangent turned back on its base axis (shortest-arc frame undefined)",
    _k.SINGULAR_MATRIX: 'singular iteration matrix',
    _k.MASS_NOT_DEFINITE: 'the mass matrix is not positive definite',
}
_ZERO3 = (0.0, 0.0, 0.0)
#: the longest run `simulate` takes (its trajectory is held in memory)
MAX_SIMULATE_STEPS = 1_000_000
#: the most Newton iterations per stage `equilibrium` takes
MAX_NEWTON_ITERATIONS = 1000
#: the largest stretch of a valid rest state (the softened axial force peaks there; beyond, no section law holds)
MAX_STRETCH = 2.0
_F64 = np.dtype(np.float64)
_OK = _k.OK
#: Gauss-Legendre points for the constant mass matrix and weight: exact for Psi^T Psi (degree <= 10)
_EXACT_GAUSS = 8


@register_jitable
def _force_and_inputs(evaluate, model, n_mod, n_g, q, v, softening, law, m_out, q0_out, b_out):  # type: ignore[no-untyped-def]
    """`RitzSystem.force_and_inputs` in one compiled call: M, Q0 at zero loads, then B column by column.

    Q is linear in the loads, so column j is Q(e_j) - Q0; in the Kirchhoff model the tip force enters
    Q as Psi_tip^T F on the last node's coordinates, so its columns are unit vectors. Returns the
    first non-OK status of the EOM, else OK.
    """
    n_q = q.shape[0]
    n_loads = b_out.shape[1]
    loads = np.zeros(n_loads)
    c_scratch = np.empty((n_q, n_q))
    status = evaluate(model, n_mod, n_g, q, v, loads, softening, law, _k.MASS, m_out, q0_out, c_scratch)
    if status != _k.OK:
        return status
    f_j = np.empty(n_q)
    for j in range(n_loads):
        if j < 3 and model[0] == _packed.KIRCHHOFF:
            for i in range(n_q):
                b_out[i, j] = 0.0
            b_out[n_q - 3 + j, j] = 1.0
            continue
        loads[j] = 1.0
        status = evaluate(model, n_mod, n_g, q, v, loads, softening, law, _k.FORCE_ONLY, m_out, f_j, c_scratch)
        loads[j] = 0.0
        if status != _k.OK:
            return status
        for i in range(n_q):
            b_out[i, j] = f_j[i] - q0_out[i]
    return _k.OK


@njit(cache=True)
def _force_and_inputs_kirchhoff(model, n_mod, n_g, q, v, softening, law, m_out, q0_out, b_out):  # type: ignore[no-untyped-def]
    return _force_and_inputs(_packed.evaluate_kirchhoff, model, n_mod, n_g, q, v, softening, law, m_out, q0_out, b_out)  # type: ignore[no-untyped-call]


@njit(cache=True)
def _force_and_inputs_sheared(model, n_mod, n_g, q, v, softening, law, m_out, q0_out, b_out):  # type: ignore[no-untyped-def]
    return _force_and_inputs(_packed.evaluate_sheared, model, n_mod, n_g, q, v, softening, law, m_out, q0_out, b_out)  # type: ignore[no-untyped-call]


class DynamicsError(FlopError, RuntimeError):
    """A dynamic simulation failed or was stepped after failing."""


@dataclass(frozen=True)
class EomTerms:
    """M q_ddot = Q at one state, with the per-Gauss-point kinematics.

    Attributes:
        mass: M(q), shape (n_q, n_q) [kg].
        force: Q(q, q_dot), shape (n_q,) [N].
        damping: C(q), shape (n_q, n_q) [N s/m].
        stretch: lambda at the Gauss points, shape (n_modules, n_gauss).
        curvature: kappa_b in `flop_base`, shape (n_modules, n_gauss, 3) [1/m].
        stretch_gradient: dlambda/dq, shape (n_modules, n_gauss, n_q) [1/m] (Kirchhoff model only).
        curvature_gradient: dkappa_b/dq, shape (n_modules, n_gauss, 3, n_q) [1/m^2] (Kirchhoff model only).
        tangent_gradient: dt/dq, shape (n_modules, n_gauss, 3, n_q) [1/m] (Kirchhoff model only).
        shear_strain: |v_perp| at the Gauss points, shape (n_modules, n_gauss) (sheared model only).
        torsion: u_z at the Gauss points, shape (n_modules, n_gauss) [1/m] (sheared model only).
    """

    mass: Array
    force: Array
    damping: Array
    stretch: Array
    curvature: Array
    stretch_gradient: Array | None = None
    curvature_gradient: Array | None = None
    tangent_gradient: Array | None = None
    shear_strain: Array | None = None
    torsion: Array | None = None


@dataclass(frozen=True)
class Energy:
    """Mechanical energy of the hyperelastic model [J]; `total` is conserved without damping.

    Attributes:
        kinetic: v^T M(q) v / 2 (translation and rotary inertia).
        elastic: int E a (lambda-1)^2/2 (or the Neo-Hookean energy, Eq. 12) + E J |kappa_b|^2/2 ds.
        pressure: -int (f_pz lambda + (R tau_p) . kappa_b) ds (a potential for planar motion only).
        gravity: -(weight of body and end caps) . position.
        load: -F_tip . rho_tip (the tip torque has no potential here and is not included).
    """

    kinetic: float
    elastic: float
    pressure: float
    gravity: float
    load: float

    @property
    def total(self) -> float:
        """Sum of all terms [J]."""
        return self.kinetic + self.elastic + self.pressure + self.gravity + self.load


@dataclass(frozen=True)
class RitzEquilibrium:
    """A rest state Q(q, 0) = 0 of the Ritz dynamics.

    Attributes:
        q: generalised coordinates, shape (n_q,) [m].
        converged: whether max|Q| met the tolerance; otherwise q is the last iterate.
        residual: max|Q(q, 0)| [N].
        iterations: Newton iterations (all continuation stages together).
        message: what happened, in words.
        tip_slice: where q holds the tip node (`RitzSystem.tip_slice`).
    """

    q: Array
    converged: bool
    residual: float
    iterations: int
    message: str
    tip_slice: slice = field(default_factory=lambda: slice(-3, None))

    @property
    def tip_position(self) -> Array:
        """Series tip node of the last module, shape (3,) [m]."""
        out: Array = self.q[self.tip_slice].copy()
        return out


@dataclass(frozen=True)
class Trajectory:
    """A simulated motion, sampled at every step.

    Attributes:
        t: times, shape (T,) [s].
        q: generalised coordinates, shape (T, n_q) [m].
        v: their rates, shape (T, n_q) [m/s].
        status: 'finished' or 'failed' (then the arrays end at the last good state).
        message: what happened, in words.
        tip_slice: where q holds the tip node (`RitzSystem.tip_slice`).
    """

    t: Array
    q: Array
    v: Array
    status: str
    message: str
    tip_slice: slice = field(default_factory=lambda: slice(-3, None))

    @property
    def tip_position(self) -> Array:
        """Series tip node of the last module, shape (T, 3) [m]."""
        out: Array = self.q[:, self.tip_slice].copy()
        return out


def _lagrange(degree: int, x: Array, derivative: int = 0) -> Array:
    """Lagrange basis on the nodes i/degree (i = 0..degree) at x, or its x-derivative, shape (degree + 1, len(x))."""
    nodes = np.arange(degree + 1) / degree
    rows = []
    for i in range(degree + 1):
        poly = np.polynomial.Polynomial.fromroots(np.delete(nodes, i))
        poly = poly / poly(nodes[i])
        rows.append(poly.deriv(derivative)(x) if derivative else poly(x))
    return np.array(rows)


class RitzSystem:
    """The Ritz EOM of one arm: precomputed series maps and module constants, compiled evaluation.

    Args:
        robot: the arm (modules, gravity, stretch softening).
        points_per_module: series points per module including the base (3, 4 or 5).
        axial_law: 'linear' (Eq. 11, softened when the robot softens) or 'neo_hookean' (Eq. 12).
        gauss_points: Gauss-Legendre points per module for the nonlinear terms; None: points_per_module + 1
            (against 12 points the rest tip moves by <= 0.23 um at 3 points, 0.02 um at 5; bench/dynamics.py).
        damping: 'lumped' (c = mu l, default), 'distributed' (c = mu per metre, Eq. 18 literally) or
            'kelvin_voigt' (c = tau times each strain's stiffness; the suite's default, `ModelConfig`).

    Attributes:
        n_modules, n_q: number of modules and of generalised coordinates (3 (points - 1) n_modules).
        series: the chained series of Eq. 22.
        basis: D1, D2 at the Gauss points and module tips, shape (n_modules, gauss_points + 1, 2, n_q)
            (component-wise storage, see `_dynamics_kernels`).
        weights: Gauss weights [m], shape (n_modules, gauss_points).
        coef: module constants of the kernels (E a, E J, c_v, c_u, sigma J, pressure maps),
            shape (n_modules, N_COEF).
        mass_t: constant translational mass matrix [kg], shape (n_q, n_q).
        gravity_force: constant generalised weight [N], shape (n_q,).
        tip_d1: dPsi/ds at each module tip, shape (n_modules, 3, n_q).
        model: basis, weights, coef, mass_t and gravity_force raveled into one array for the steppers.
        fd_step: forward-difference step of dQ/dq [m].

    Raises:
        ConfigError: an unknown option.
    """

    def __init__(self, robot: Manipulator, points_per_module: int = 3, axial_law: AxialLaw = 'linear',
                 gauss_points: int | None = None, damping: Damping = 'lumped', shear: bool = False,
                 shear_nodes: int = 1, twist_degree: int = 2) -> None:
        points_per_module = check_points_per_module(points_per_module)
        if axial_law not in AXIAL_LAWS:
            msg = f'`axial_law` must be one of {tuple(AXIAL_LAWS)}, got {axial_law!r}'
            raise ConfigError(msg)
        if gauss_points is None:
            gauss_points = points_per_module + 1
        if not (is_integer(gauss_points) and 2 <= gauss_points <= 20):
            msg = f'`gauss_points` must be an integer in [2, 20], got {gauss_points!r}'
            raise ConfigError(msg)
        if damping not in DAMPINGS:
            msg = f'`damping` must be one of {DAMPINGS}, got {damping!r}'
            raise ConfigError(msg)
        if not isinstance(shear, bool):
            msg = f'`shear` must be True or False, got {shear!r}'
            raise ConfigError(msg)
        for name, value in (('shear_nodes', shear_nodes), ('twist_degree', twist_degree)):
            if not (is_integer(value) and 1 <= value <= 4):
                msg = f'`{name}` must be an integer in [1, 4], got {value!r}'
                raise ConfigError(msg)
        self.robot = robot
        self.points_per_module = points_per_module
        self.axial_law = axial_law
        self.damping = damping
        self.shear = shear
        self.law = AXIAL_LAWS[axial_law]
        self.softening = robot.stretch_softening
        self.series = Series(tuple(float(x) for x in robot.lengths), points_per_module - 1, free_base_slope=shear)
        n_mod, n_series = self.series.n_modules, self.series.n_q
        gauss_points = int(gauss_points)
        self.n_shear, self.n_twist = (int(shear_nodes), int(twist_degree)) if shear else (0, 0)
        self.extras_per_module = 2 * self.n_shear + self.n_twist
        n_q = n_series + self.extras_per_module * n_mod
        self.n_modules, self.n_q = n_mod, n_q
        #: q[tip_slice] is the series tip node (the arm's tip position)
        self.tip_slice = self.series.node_index(n_mod - 1, points_per_module - 1)

        x, w = np.polynomial.legendre.leggauss(gauss_points)
        xe, we = np.polynomial.legendre.leggauss(_EXACT_GAUSS)
        self.weights = np.zeros((n_mod, gauss_points))
        self.coef = np.zeros((n_mod, _s.N_COEF_SHEAR if shear else _k.N_COEF))
        self.mass_t = np.zeros((n_q, n_q))
        self.gravity_force = np.zeros(n_q)
        d1 = np.zeros((n_mod, gauss_points + 1, 3, n_q))
        d2 = np.zeros((n_mod, gauss_points + 1, 3, n_q))
        d1_base = np.zeros((n_mod, 3, n_q))
        shear_basis = np.zeros((n_mod, gauss_points + 1, 2, self.n_shear + 1))
        twist_basis = np.zeros((n_mod, gauss_points + 1, 2, self.n_twist))
        for k, module in enumerate(robot.modules):
            length = module.length
            s = np.append(0.5 * length * (x + 1.0), length)
            d1[k, ..., :n_series] = self.series.evaluate(k, s, 1)
            d2[k, ..., :n_series] = self.series.evaluate(k, s, 2)
            d1_base[k, :, :n_series] = self.series.evaluate(k, np.zeros(1), 1)[0]
            self.weights[k] = 0.5 * length * w
            sigma_a = module.line_density
            se = 0.5 * length * (xe + 1.0)
            psi = self.series.evaluate(k, se)
            half_w = 0.5 * length * we
            # Eq. 16 (translation) and Eq. 14: constant, so integrated exactly here
            self.mass_t[:n_series, :n_series] += sigma_a * np.einsum('g,gcq,gcr->qr', half_w, psi, psi)
            self.gravity_force[:n_series] += sigma_a * np.einsum('g,gcq,c->q', half_w, psi, robot.gravity)
            cap = self.series.node_index(k, points_per_module - 1)
            self.mass_t[cap, cap] += module.tip_mass * np.eye(3)
            self.gravity_force[cap] += module.tip_mass * robot.gravity
            ea = module.youngs_modulus * module.area
            ej = module.youngs_modulus * module.bending_inertia
            ga = module.shear_modulus * module.area
            gj = module.shear_modulus * module.polar_inertia
            if damping == 'kelvin_voigt':  # tau times the stiffness of every strain (module docstring)
                tau = module.retardation_time
                c_v, c_u, c_s, c_t = tau * ea, tau * ej, tau * ga, tau * gj
            else:  # Eq. 18, see the module docstring
                per_length = length if damping == 'lumped' else 1.0
                c_v, c_s = module.damping_linear * per_length, module.damping_linear * per_length
                c_u, c_t = module.damping_angular * per_length, module.damping_angular * per_length
            self.coef[k, [_k.EA, _k.EJ, _k.CV, _k.CU, _k.SJ]] = (ea, ej, c_v, c_u,
                                                                  module.density * module.bending_inertia)
            for i in range(3):
                f_p, tau_p = module.pressure_loads(np.eye(3)[i])
                self.coef[k, _k.FZ + i] = f_p[2]
                self.coef[k, _k.TX + i] = tau_p[0]
                self.coef[k, _k.TY + i] = tau_p[1]
            if shear:
                self.coef[k, [_s.GA, _s.GJ, _s.CS, _s.CT]] = (ga, gj, c_s, c_t)
                shear_basis[k, :, 0] = _lagrange(self.n_shear, s / length).T
                shear_basis[k, :, 1] = _lagrange(self.n_shear, s / length, 1).T / length
                powers = np.arange(1, self.n_twist + 1)
                twist_basis[k, :, 0] = (s[:, None] / length) ** powers
                twist_basis[k, :, 1] = powers * (s[:, None] / length) ** (powers - 1) / length
                # constant rotary inertia of the shear nodes and twist coefficients (see _shear_kernels)
                ext = n_series + self.extras_per_module * k
                lag = _lagrange(self.n_shear, se / length)[1:]
                block = module.density * module.bending_inertia * np.einsum('g,ig,jg->ij', half_w, lag, lag)
                for c in range(2):
                    idx = ext + c + 2 * np.arange(self.n_shear)
                    self.mass_t[np.ix_(idx, idx)] += block
                mono = (se[None, :] / length) ** np.arange(1, self.n_twist + 1)[:, None]
                idx = ext + 2 * self.n_shear + np.arange(self.n_twist)
                self.mass_t[np.ix_(idx, idx)] += module.density * module.polar_inertia * np.einsum(
                    'g,ig,jg->ij', half_w, mono, mono)
        self.tip_d1 = d1[:, -1]
        if shear:
            tip_map = np.zeros((3, n_q))
            tip_map[:, :n_series] = self.series.evaluate(n_mod - 1, np.array([robot.lengths[-1]]))[0]
            self.model = _packed.pack(_packed.SHEARED, self.n_shear, self.n_twist, gauss_points, self.softening,
                                      self.law, self.coef, d1, d2, d1_base, shear_basis, twist_basis, self.weights,
                                      self.mass_t, self.gravity_force, tip_map)
        else:
            off_component = np.arange(3)[:, None] != np.arange(n_q)[None, :] % 3  # entries (c, j) with c != j % 3
            for k in range(n_mod):
                later = slice(3 * (points_per_module - 1) * (k + 1), None)  # coordinates of modules after k
                if np.any(d1[k] * off_component) or np.any(d2[k] * off_component) or np.any(d1[k, ..., later]) \
                        or np.any(d2[k, ..., later]):
                    msg = 'the series is not component-wise and causal (the kernels rely on both)'
                    raise AssertionError(msg)
            self.basis = np.stack([d1.sum(axis=2), d2.sum(axis=2)], axis=2)  # the one nonzero entry of each column
            self.model = _packed.pack(_packed.KIRCHHOFF, 0, 0, gauss_points, self.softening, self.law, self.coef,
                                      self.basis, self.weights, self.mass_t, self.gravity_force)
        #: the tip-pose kernel of this form and its arrays (module tips only)
        self._tip_pose_kernel = _tip.tip_pose_sheared if shear else _tip.tip_pose_kirchhoff
        self._tip_arrays: tuple[Array, ...] = (np.ascontiguousarray(self.tip_d1),)
        if shear:
            self._tip_arrays += (d1_base, np.ascontiguousarray(shear_basis[:, -1, 0]),
                                 np.ascontiguousarray(twist_basis[:, -1, 0]))
        self.fd_step = 1e-7 * float(np.sum(robot.lengths))
        #: the packed model's kind, and its compiled entry points (only this kind's kernel is compiled)
        self.kind = _packed.SHEARED if shear else _packed.KIRCHHOFF
        self._stiffness_kernel = _packed.stiffness_sheared if shear else _packed.stiffness_kirchhoff
        self._force_and_inputs_kernel = _force_and_inputs_sheared if shear else _force_and_inputs_kirchhoff
        _packed.prepare_kernel(self.kind)
        self._backbone_maps: dict[int, Array] = {}

    def state_names(self) -> list[str]:
        """A name for every entry of q (DESIGN.md section 2; the `state` topic names them so).

        Nodes 'm{k}_mid_x' ... 'm{k}_tip_z' at 3 points per module ('m{k}_node{i}_x' before the tip
        otherwise), then with shear 'base_slope_x', 'base_slope_y', per module 'm{k}_shear{i}_x',
        'm{k}_shear{i}_y' (shear node i) and 'm{k}_twist{i}' (coefficient of (s/l)^i) [m, -, rad].
        """
        n_nodes = self.points_per_module - 1
        names = []
        for k in range(self.n_modules):
            for i in range(1, n_nodes + 1):
                node = 'tip' if i == n_nodes else ('mid' if n_nodes == 2 else f'node{i}')
                names += [f'm{k}_{node}_{c}' for c in 'xyz']
        if self.shear:
            names += ['base_slope_x', 'base_slope_y']
            for k in range(self.n_modules):
                names += [f'm{k}_shear{i}_{c}' for i in range(1, self.n_shear + 1) for c in 'xy']
                names += [f'm{k}_twist{i}' for i in range(1, self.n_twist + 1)]
        return names

    def straight_q(self) -> Array:
        """Coordinates of the undeformed straight arm, shape (n_q,) [m]."""
        q = np.zeros(self.n_q)
        n_nodes = self.points_per_module - 1
        starts = np.concatenate([[0.0], np.cumsum(self.robot.lengths)[:-1]])
        q[2:self.series.n_nodes_q:3] = np.concatenate([s0 + length * np.arange(1, n_nodes + 1) / n_nodes
                                                       for s0, length in zip(starts, self.robot.lengths, strict=True)])
        return q

    def pressures_vector(self, pressures: ArrayLike) -> Array:
        """Validated pressures [Pa] of shape (n_modules, 3) or (3 n_modules,), flattened to (3 n_modules,)."""
        return np.ascontiguousarray(self.robot.pressures_array(pressures).reshape(-1))

    def loads(self, pressures: ArrayLike, tip_force: ArrayLike = _ZERO3, tip_torque: ArrayLike = _ZERO3) -> Array:
        """The kernels' loads vector [F_tip, M_tip, (f_pz, tau_px, tau_py) per module], shape (6 + 3 n_modules,).

        Args:
            pressures: gauge pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_force: force at the tip in `flop_base`, shape (3,) [N].
            tip_torque: torque at the tip in `flop_base`, shape (3,) [N m].

        Raises:
            ConfigError: a malformed or non-finite input (named).
        """
        out = np.empty(6 + 3 * self.n_modules)
        _k.assemble_loads(self.pressures_vector(pressures), as_vector3(tip_force, 'tip_force'),
                          as_vector3(tip_torque, 'tip_torque'), self.coef, out)
        return out

    def validated_state(self, q: ArrayLike, name: str) -> Array:
        """The array q (or v) as contiguous floats of shape (n_q,); ConfigError naming `name` otherwise."""
        arr = np.ascontiguousarray(q, dtype=float)
        if arr.shape != (self.n_q,) or not np.all(np.isfinite(arr)):
            msg = f'`{name}` must be a finite array of shape ({self.n_q},), got shape {arr.shape}'
            raise ConfigError(msg)
        return arr

    def validated_loads(self, loads: ArrayLike) -> Array:
        """A loads vector (see `loads`) as contiguous floats of shape (6 + 3 n_modules,), or ConfigError."""
        arr = np.ascontiguousarray(loads, dtype=float)
        if arr.shape != (6 + 3 * self.n_modules,) or not np.all(np.isfinite(arr)):
            msg = f'`loads` must be a finite array of shape ({6 + 3 * self.n_modules},) (see loads()), got {arr.shape}'
            raise ConfigError(msg)
        return arr

    def _model_for(self, gravity_scale: float) -> Array:
        """The packed model, with the weight scaled by gravity_scale (load continuation)."""
        if gravity_scale == 1.0:
            return self.model
        model = self.model.copy()
        start = model.size - self.n_q - (3 * self.n_q if self.shear else 0)  # gravity, then (sheared) tip_map
        model[start:start + self.n_q] *= gravity_scale
        return model

    def _sheared_eom(self, q: Array, v: Array, loads: Array, gravity_scale: float, kin: Array,
                     m: Array, f: Array, c: Array) -> Array:
        """The sheared kernel with its per-point and energy/frame outputs; returns `out` (see _shear_kernels)."""
        out = np.empty(11)
        arrays = _packed.sheared_arrays(self._model_for(gravity_scale), self.n_modules, self.weights.shape[1],
                                        self.n_q)
        status = _s.eom(q, v, loads, *arrays, self.softening, self.law, True, m, f, c, kin, out)  # type: ignore[call-arg]
        if status != _k.OK:
            raise DynamicsError(STATUS_MESSAGES[status])
        return out

    def evaluate(self, q: ArrayLike, v: ArrayLike, loads: ArrayLike, gravity_scale: float = 1.0) -> EomTerms:
        """M, Q and C at (q, v) and the Gauss-point kinematics.

        Args:
            q: generalised coordinates, shape (n_q,) [m].
            v: their rates, shape (n_q,) [m/s].
            loads: from `loads`, shape (6 + 3 n_modules,).
            gravity_scale: factor on the weight (load continuation).

        Raises:
            ConfigError: q, v or loads malformed or non-finite.
            DynamicsError: the EOM is undefined at q (status message).
        """
        q_arr, v_arr = self.validated_state(q, 'q'), self.validated_state(v, 'v')
        loads = self.validated_loads(loads)
        n_q, n_mod, n_g = self.n_q, self.n_modules, self.weights.shape[1]
        m, c, f = np.empty((n_q, n_q)), np.empty((n_q, n_q)), np.empty(n_q)
        if self.shear:
            kin6 = np.empty((n_mod, n_g, 6))
            self._sheared_eom(q_arr, v_arr, loads, gravity_scale, kin6, m, f, c)
            return EomTerms(mass=m, force=f, damping=c, stretch=kin6[..., 0], curvature=kin6[..., 1:4],
                            shear_strain=kin6[..., 4], torsion=kin6[..., 5])
        kin, grad = np.empty((n_mod, n_g, 4)), np.zeros((n_mod, n_g, 7, n_q))  # eom skips the zero columns
        status = _k.eom(q_arr, v_arr, loads, self.basis, self.weights, self.coef, self.mass_t,
                        gravity_scale * self.gravity_force, self.softening, self.law, _k.MASS_AND_DAMPING, True,
                        m, f, c, kin, grad)
        if status != _k.OK:
            raise DynamicsError(STATUS_MESSAGES[status])
        return EomTerms(mass=m, force=f, damping=c, stretch=kin[..., 0], curvature=kin[..., 1:],
                        stretch_gradient=grad[:, :, 0], curvature_gradient=grad[:, :, 1:4],
                        tangent_gradient=grad[:, :, 4:])

    def force_and_inputs(self, q: ArrayLike, v: ArrayLike, gravity_scale: float = 1.0) -> tuple[Array, Array, Array]:
        """M(q), Q(q, v) at zero loads and the input matrix B = dQ/dloads: Q(q, v, loads) = Q0 + B loads.

        The fast path of the controllers: Q is linear in the loads vector (`loads`), so B is exact
        (column j = Q(q, v, e_j) - Q0, rounding aside). One call of the compiled kernel with the
        matrices, then one force-only call per loads entry (the damping matrix and the kinematics of
        `evaluate` are not returned).

        Args:
            q: generalised coordinates, shape (n_q,) [m].
            v: their rates, shape (n_q,) [m/s].
            gravity_scale: factor on the weight (load continuation).

        Returns:
            (M, Q0, B) with shapes (n_q, n_q) [kg], (n_q,) [N], (n_q, 6 + 3 n_modules) [N per loads unit].

        Raises:
            ConfigError: q or v malformed or non-finite.
            DynamicsError: the EOM is undefined at q (status message).
        """
        q_arr, v_arr = self.validated_state(q, 'q'), self.validated_state(v, 'v')
        n_q, n_loads = self.n_q, 6 + 3 * self.n_modules
        m, q0, b_mat = np.empty((n_q, n_q)), np.empty(n_q), np.empty((n_q, n_loads))
        status = self._force_and_inputs_kernel(self._model_for(gravity_scale), self.n_modules, self.weights.shape[1],
                                               q_arr, v_arr, self.softening, self.law, m, q0, b_mat)
        if status != _k.OK:
            raise DynamicsError(STATUS_MESSAGES[status])
        return m, q0, b_mat

    def stiffness(self, q: ArrayLike, v: ArrayLike, loads: ArrayLike, gravity_scale: float = 1.0) -> Array:
        """The Jacobian dQ/dq at (q, v) by forward differences, shape (n_q, n_q) [N/m]; arguments as `evaluate`.

        Raises:
            ConfigError: q, v or loads malformed or non-finite.
            DynamicsError: the EOM is undefined at or next to q.
        """
        q_arr, v_arr = self.validated_state(q, 'q'), self.validated_state(v, 'v')
        loads = self.validated_loads(loads)
        base = self.evaluate(q_arr, v_arr, loads, gravity_scale).force
        jac = np.empty((self.n_q, self.n_q))
        status = self._stiffness_kernel(self._model_for(gravity_scale), self.n_modules, self.weights.shape[1], q_arr,
                                        v_arr, loads, self.softening, self.law, base, self.fd_step, jac)
        if status != _k.OK:
            raise DynamicsError(STATUS_MESSAGES[status])
        return jac

    def energy(self, q: ArrayLike, v: ArrayLike, loads: ArrayLike) -> Energy:
        """Mechanical energy of the hyperelastic model at (q, v) (see `Energy`); arguments as `evaluate`.

        Raises:
            ConfigError: stretch softening is on (its laws have no stored energy), or a malformed input.
            DynamicsError: the EOM is undefined at q.
        """
        if self.softening:
            msg = 'the energy is defined for the hyperelastic model only: build the robot with stretch_softening=False'
            raise ConfigError(msg)
        q_arr, v_arr = self.validated_state(q, 'q'), self.validated_state(v, 'v')
        loads = self.validated_loads(loads)
        if self.shear:
            n = self.n_q
            mass = np.empty((n, n))
            out = self._sheared_eom(q_arr, v_arr, loads, 1.0, np.empty((0, 0, 6)), mass, np.empty(n), np.empty((n, n)))
            elastic, pressure = float(out[0]), float(out[1])
        else:
            status, elastic, pressure = _k.potentials(q_arr, loads, self.basis, self.weights, self.coef, self.law)
            if status != _k.OK:
                raise DynamicsError(STATUS_MESSAGES[status])
            mass = self.evaluate(q_arr, v_arr, loads).mass
        return Energy(kinetic=0.5 * float(v_arr @ mass @ v_arr), elastic=float(elastic), pressure=float(pressure),
                      gravity=-float(self.gravity_force @ q_arr), load=-float(loads[:3] @ q_arr[self.tip_slice]))

    def tip_pose(self, q: Array) -> Array:
        """R at the tip of the last module row by row, then its quaternion (x, y, z, w), w >= 0, shape (13,).

        q is taken as it is (a float64 array of shape (n_q,), as the simulator's own state); public callers
        use `tip_frame`. Kirchhoff: the shortest arcs of the tangents composed module by module; sheared:
        the section frame. One compiled call over the module tips (`_tip_kernels`).

        Raises:
            DynamicsError: the frame is undefined at q (status message).
        """
        out = np.empty(13)
        status = self._tip_pose_kernel(q, *self._tip_arrays, out)  # type: ignore[call-arg]
        if status != _k.OK:
            raise DynamicsError(STATUS_MESSAGES[status])
        return out

    def tip_frame(self, q: ArrayLike) -> Array:
        """R at the tip of the last module, shape (3, 3) (see `tip_pose`)."""
        frame: Array = self.tip_pose(self.validated_state(q, 'q'))[:9].reshape(3, 3)
        return frame

    def backbone(self, q: ArrayLike, n: int = 50) -> Array:
        """Points of rho* = Psi q, n of them evenly spaced in reference arc length along the arm, shape (n, 3) [m]."""
        if not (isinstance(n, int) and n >= 2):
            msg = f'`n` must be an integer of at least 2, got {n!r}'
            raise ConfigError(msg)
        if n not in self._backbone_maps:
            ends = np.cumsum(self.robot.lengths)
            arc = np.linspace(0.0, ends[-1], n)
            module = np.minimum(np.searchsorted(ends, arc, side='left'), self.n_modules - 1)
            starts = ends - self.robot.lengths
            maps = np.zeros((n, 3, self.n_q))
            maps[..., :self.series.n_q] = np.concatenate(
                [self.series.evaluate(k, arc[module == k] - starts[k]) for k in range(self.n_modules)])
            self._backbone_maps[n] = maps
        out: Array = self._backbone_maps[n] @ self.validated_state(q, 'q')
        return out


class RitzDynamics:
    """A stepping simulator of the Ritz dynamics, M(q) q_ddot = Q(q, q_dot, inputs).

    Args:
        robot: the arm.
        points_per_module: series points per module including the base (3, 4 or 5).
        method: 'rosenbrock2' (production: second-order Rosenbrock-W, stable at 1 ms), 'implicit_euler'
            (first order, fastest, damps the lightly damped modes numerically) or 'rk4' (reference).
        axial_law: 'linear' or 'neo_hookean' (see the module docstring).
        gauss_points: Gauss points per module for the nonlinear terms (None: points_per_module + 1).
        damping: 'lumped' (c = mu l, default), 'distributed' (c = mu per metre) or 'kelvin_voigt' (material
            damping, c = tau K), see the module docstring.
        shear: add shear and twist coordinates (`_shear_kernels`); False is the paper's positions-only form.
        shear_nodes, twist_degree: shear nodes and twist polynomial degree per module (sheared model).
        max_substep: the longest internal step [s]: step(dt) takes ceil(dt / max_substep) equal substeps;
            'driver' (default) is the form's driver-grade substep for a 1 ms period (0.5 ms positions-only,
            DRIVER_MAX_SUBSTEP; 1/3 ms sheared, DRIVER_MAX_SUBSTEP_SHEARED; see `flop_ros.model.integrators`);
            None takes dt in one step.
        jacobian_every: the implicit steppers refresh dQ/dq (finite differences) after this many (sub)steps...
        jacobian_move: ...or when a node has moved by more than this since [m].

    Attributes:
        t: simulated time [s].
        status: 'running' or 'failed'; a failed simulator raises DynamicsError (a RuntimeError) on step().
        message: why it failed ('' while running).
        system: the EOM (`RitzSystem`).

    Raises:
        ConfigError: an unknown option.
    """

    def __init__(self, robot: Manipulator, points_per_module: int = 3, method: Method = 'rosenbrock2',
                 axial_law: AxialLaw = 'linear', gauss_points: int | None = None, damping: Damping = 'lumped',
                 jacobian_every: int = 100, jacobian_move: float = 6e-3, shear: bool = False, shear_nodes: int = 1,
                 twist_degree: int = 2, max_substep: float | Literal['driver'] | None = 'driver') -> None:
        if method not in METHODS:
            msg = f'`method` must be one of {METHODS}, got {method!r}'
            raise ConfigError(msg)
        if not (is_integer(jacobian_every) and jacobian_every >= 1):
            msg = f'`jacobian_every` must be a positive integer, got {jacobian_every!r}'
            raise ConfigError(msg)
        if isinstance(jacobian_move, bool) or not (isinstance(jacobian_move, (int, float)) and jacobian_move > 0.0):
            msg = f'`jacobian_move` must be a positive length [m], got {jacobian_move!r}'
            raise ConfigError(msg)
        if isinstance(max_substep, str) and max_substep == 'driver':
            max_substep = DRIVER_MAX_SUBSTEP_SHEARED if shear else DRIVER_MAX_SUBSTEP
        elif max_substep is not None:
            max_substep = positive_seconds(max_substep, 'max_substep')
        self.max_substep = max_substep
        self.system = RitzSystem(robot, points_per_module, axial_law, gauss_points, damping, shear, shear_nodes,
                                 twist_degree)
        self.method = method
        self.jacobian_every = int(jacobian_every)
        self.jacobian_move = float(jacobian_move)
        sys = self.system
        # state, tip load, Jacobian state, scratch and model in one buffer (numba's dispatch costs per
        # argument); the views below write into it
        self._sim = simulator_buffer(sys.model, sys.n_q, 3 * sys.n_modules, self.jacobian_every, self.jacobian_move,
                                     sys.fd_step, max_substep)
        self._y, self._force, self._torque, self._work, _, _ = sim_views(self._sim)
        self._stepper = compiled_stepper(method, sys.kind)
        self._flat_shape, self._grid_shape = (3 * sys.n_modules,), (sys.n_modules, 3)
        self._p_input = np.zeros(3 * sys.n_modules)  # pressures converted from another form (see _pressure_input)
        self._p_grid = self._p_input.reshape(self._grid_shape)
        self._tip_load = False  # a nonzero tip force or torque is in the buffer
        self.t = 0.0
        self.status = 'running'
        self.message = ''
        self.reset()

    @property
    def q(self) -> Array:
        """Generalised coordinates (series nodes in `flop_base`), shape (n_q,) [m]."""
        out: Array = self._y[:self.system.n_q].copy()
        return out

    @property
    def v(self) -> Array:
        """Rates of q, shape (n_q,) [m/s]."""
        out: Array = self._y[self.system.n_q:].copy()
        return out

    @property
    def tip_position(self) -> Array:
        """Series tip node of the last module, shape (3,) [m]."""
        out: Array = self._y[self.system.tip_slice].copy()
        return out

    @property
    def tip_orientation(self) -> Array:
        """Tip frame R(L) as a quaternion (x, y, z, w), w >= 0, shape (4,)."""
        out: Array = self.system.tip_pose(self._y[:self.system.n_q])[9:]
        return out

    def backbone(self, n: int = 50) -> Array:
        """Points of the current backbone rho* = Psi q, n of them evenly spaced in arc length, shape (n, 3) [m]."""
        return self.system.backbone(self.q, n)

    def reset(self, q: ArrayLike | None = None, v: ArrayLike | None = None, t: float = 0.0) -> None:
        """Set the state (default: the straight arm at rest) and the time [s]; clears a failure."""
        n_q = self.system.n_q
        q_new = self.system.straight_q() if q is None else self.system.validated_state(q, 'q')
        v_new = np.zeros(n_q) if v is None else self.system.validated_state(v, 'v')
        try:
            t_new = math.nan if isinstance(t, bool) else float(t)
        except (TypeError, ValueError):
            t_new = math.nan
        if not math.isfinite(t_new):
            msg = f'`t` must be a finite time [s], got {t!r}'
            raise ConfigError(msg)
        self._y[:n_q], self._y[n_q:], self.t = q_new, v_new, t_new
        self._work[3] = self.jacobian_every  # refresh dQ/dq on the next implicit step
        self.status = 'running'
        self.message = ''

    def step(self, dt: float, pressures: ArrayLike, tip_force: ArrayLike = _ZERO3,
             tip_torque: ArrayLike = _ZERO3) -> None:
        """Advance by dt [s] with the inputs held constant.

        Any numeric form is accepted (a float64 array, a list, a tuple, an int array, (n_modules, 3)
        or flat); it is checked and converted in Python once, so the compiled stepper is always
        called with the one signature it was compiled for and every form gives the same result.

        Args:
            dt: step [s], positive.
            pressures: gauge pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_force: tip force in `flop_base`, shape (3,) [N].
            tip_torque: tip torque in `flop_base`, shape (3,) [N m].

        Raises:
            ConfigError (a ValueError): a malformed or non-finite argument (named); the state is unchanged.
            DynamicsError (a RuntimeError): the simulator has failed before (see `message`).
        """
        if self.status == 'failed':
            msg = f'step() on a failed simulation (t = {self.t:.6g} s): {self.message}'
            raise DynamicsError(msg)
        h = dt if type(dt) is float else positive_seconds(dt, 'dt')
        p = self._pressure_input(pressures)
        if tip_force is _ZERO3 and tip_torque is _ZERO3:
            if self._tip_load:
                self._force[:] = 0.0
                self._torque[:] = 0.0
                self._tip_load = False
        else:
            self._tip_load = True
            self._force[:] = self._vector3_input(tip_force, 'tip_force')
            self._torque[:] = self._vector3_input(tip_torque, 'tip_torque')
        status = self._stepper(self._sim, h, p)
        if status == _OK:
            self.t += h
            return
        if status == _k.BAD_INPUT:  # the stepper checks h, the substep count and finiteness: name the argument
            positive_seconds(h, 'dt')
            if self.max_substep is not None and not h <= MAX_SUBSTEPS * self.max_substep:
                msg = (f'`dt` = {h:g} s would take more than {MAX_SUBSTEPS} substeps of max_substep = '
                       f'{self.max_substep:g} s')
                raise ConfigError(msg)
            self.system.pressures_vector(pressures)
            as_vector3(tip_force, 'tip_force')
            as_vector3(tip_torque, 'tip_torque')
            msg = 'bad input to step()'  # not reached: one of the checks above raises
            raise ConfigError(msg)
        self._fail(status)

    def _fail(self, status: int) -> None:
        self.status = 'failed'
        self.message = f'at t = {self.t:.6g} s: {STATUS_MESSAGES[status]}'

    def _pressure_input(self, pressures: ArrayLike) -> Array:
        """The pressures as the stepper takes them: a writable C-contiguous float64 array of shape (3 n_modules,).

        A float64 array of that shape passes as it is; an array or sequence of numbers of shape
        (3 n_modules,) or (n_modules, 3) is copied into a buffer; anything else goes through the full
        check (`RitzSystem.pressures_vector`), which names the argument. Finiteness is checked by the stepper.
        """
        arr = pressures if type(pressures) is np.ndarray else None
        if arr is None and isinstance(pressures, (list, tuple)):
            try:
                arr = np.asarray(pressures, dtype=np.float64)
            except (TypeError, ValueError):
                arr = None
        if arr is not None:
            shape, dtype = arr.shape, arr.dtype
            if shape == self._flat_shape:
                if dtype is _F64:
                    flags = arr.flags
                    if flags.c_contiguous and flags.writeable:
                        return arr
                if dtype.kind in 'iuf':
                    self._p_input[...] = arr
                    return self._p_input
            elif shape == self._grid_shape and dtype.kind in 'iuf':
                self._p_grid[...] = arr
                return self._p_input
        self._p_input[:] = self.system.pressures_vector(pressures)
        return self._p_input

    @staticmethod
    def _vector3_input(value: ArrayLike, name: str) -> ArrayLike:
        """A tip load for the buffer: as it is, converted, or fully checked (`as_vector3`).

        A float64 (3,) array passes as it is and a list or tuple of 3 numbers is converted (the stepper
        checks finiteness); anything else goes through `as_vector3`, which names the argument.
        """
        if type(value) is np.ndarray and value.shape == (3,) and value.dtype is _F64:
            return value
        if isinstance(value, (list, tuple)) and len(value) == 3:
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                return as_vector3(value, name)
            if arr.shape == (3,):
                return arr
        return as_vector3(value, name)

    def _advance_held(self, spans: list[float], pressures: Array, tip_force: Array, tip_torque: Array,
                      out: Array) -> int:
        """Step through `spans` [s] with validated inputs held, the state before and after each step into `out`.

        The loop of `simulate` for constant inputs: the compiled stepper straight away, nothing to check
        or convert per step. Stops at a failure (status 'failed'); returns the number of steps done.
        """
        self._force[:], self._torque[:] = tip_force, tip_torque
        self._tip_load = True
        stepper, sim, y = self._stepper, self._sim, self._y
        out[0] = y
        for i, h in enumerate(spans):
            status = stepper(sim, h, pressures)
            if status != _OK:
                self._fail(status)
                return i
            self.t += h
            out[i + 1] = y
        return len(spans)

    def equilibrium(self, pressures: ArrayLike, tip_force: ArrayLike = _ZERO3, tip_torque: ArrayLike = _ZERO3,
                    q0: ArrayLike | None = None, tol: float = 1e-9, max_iter: int = 50) -> RitzEquilibrium:
        """Rest state Q(q, 0) = 0 for constant inputs, by damped Newton on the compiled residual.

        dQ/dq is a forward difference of the compiled Q. From the straight arm (q0 None) a failed
        direct solve is retried with load continuation (pressures, tip load and weight scaled up in
        4, then 16 stages). The simulator's state is not changed. At most (1 + 4 + 16) max_iter Newton
        iterations, each with at most 13 trial residuals: bounded time for any accepted input.

        A result is `converged` only when it is a valid rest state: max|Q| <= tol (a test NaN cannot
        pass), finite, and every Gauss-point stretch in (0, MAX_STRETCH) (a backbone the section laws
        describe). Anything else, a numerical breakdown included, is converged=False with a message.

        Args:
            pressures: gauge pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_force: tip force in `flop_base`, shape (3,) [N].
            tip_torque: tip torque in `flop_base`, shape (3,) [N m].
            q0: start, shape (n_q,) [m]; None starts from the straight arm.
            tol: residual tolerance max|Q| [N], positive.
            max_iter: Newton iterations per stage, 1..MAX_NEWTON_ITERATIONS.

        Returns:
            The rest state; check `converged`.

        Raises:
            ConfigError: a malformed or non-finite input (named).
        """
        sys = self.system
        if isinstance(tol, bool) or not (isinstance(tol, (int, float)) and 0.0 < tol < math.inf):
            msg = f'`tol` must be a positive residual [N], got {tol!r}'
            raise ConfigError(msg)
        if not (is_integer(max_iter) and 1 <= max_iter <= MAX_NEWTON_ITERATIONS):
            msg = f'`max_iter` must be an integer in [1, {MAX_NEWTON_ITERATIONS}], got {max_iter!r}'
            raise ConfigError(msg)
        loads = sys.loads(pressures, tip_force, tip_torque)
        start = sys.straight_q() if q0 is None else sys.validated_state(q0, 'q0')
        if not np.all(np.isfinite(loads)):
            return RitzEquilibrium(q=start, converged=False, residual=math.inf, iterations=0,
                                   message='the inputs are too large: their generalised loads overflow',
                                   tip_slice=sys.tip_slice)
        eq = self._newton(loads, start, 1.0, float(tol), int(max_iter))
        iterations = eq.iterations
        for n_stages in (4, 16) if q0 is None else ():
            if eq.converged:
                break
            q = sys.straight_q()
            for alpha in np.linspace(1.0 / n_stages, 1.0, n_stages):
                load_vec = loads * alpha
                eq = self._newton(load_vec, q, float(alpha), float(tol), int(max_iter))
                iterations += eq.iterations
                if not eq.converged:
                    break
                q = eq.q
        converged, message = eq.converged, eq.message
        if converged:
            converged, message = self._valid_rest_state(eq.q, loads)
        return RitzEquilibrium(q=eq.q, converged=converged, residual=eq.residual, iterations=iterations,
                               message=message, tip_slice=sys.tip_slice)

    def _valid_rest_state(self, q: Array, loads: Array) -> tuple[bool, str]:
        """(True, 'converged') if q is finite with every stretch in (0, MAX_STRETCH), else (False, why)."""
        if not np.all(np.isfinite(q)):
            return False, 'the solve ended on a non-finite state'
        stretch = self.system.evaluate(q, np.zeros(self.system.n_q), loads).stretch
        worst = float(np.max(np.abs(stretch - 1.0)))
        if not (np.all(stretch > 0.0) and np.all(stretch < MAX_STRETCH)):
            return False, (f'the residual vanishes at a stretch of {1.0 + worst:.3g} (or a folded backbone), outside '
                           f'(0, {MAX_STRETCH:g}) where the section laws hold: not a state this arm can take')
        return True, 'converged'

    def _newton(self, loads: Array, q: Array, gravity_scale: float, tol: float, max_iter: int) -> RitzEquilibrium:
        sys = self.system
        zero = np.zeros(sys.n_q)

        def residual(x: Array) -> tuple[Array | None, str]:
            """Q(x, 0), or None and why: a trial state is not input, so nothing here raises ConfigError."""
            if not np.all(np.isfinite(x)):
                return None, 'a Newton step left the finite states'
            try:
                force = sys.evaluate(x, zero, loads, gravity_scale).force
            except DynamicsError as err:
                return None, str(err)
            if not np.all(np.isfinite(force)):
                return None, 'the residual is not finite'
            return force, ''

        q = q.copy()
        r, why = residual(q)
        if r is None:
            return RitzEquilibrium(q, False, math.inf, 0, why)
        norm = float(np.max(np.abs(r)))
        for it in range(max_iter + 1):
            if norm <= tol:
                return RitzEquilibrium(q, True, norm, it, 'converged')
            if it == max_iter:
                break
            try:
                step = np.linalg.solve(sys.stiffness(q, zero, loads, gravity_scale), -r)
            except (np.linalg.LinAlgError, DynamicsError) as err:
                return RitzEquilibrium(q, False, norm, it, f'no Newton step: {err}')
            alpha = 1.0
            while alpha >= 2.0**-12:
                trial = q + alpha * step
                r_trial, why = residual(trial)
                if r_trial is not None and float(np.max(np.abs(r_trial))) < norm:
                    q, r, norm = trial, r_trial, float(np.max(np.abs(r_trial)))
                    break
                alpha *= 0.5
            else:
                reason = f' ({why})' if why else ''
                return RitzEquilibrium(q, False, norm, it + 1, f'line search found no step that reduces the residual'
                                                              f'{reason}')
        return RitzEquilibrium(q, False, norm, max_iter, 'maximum number of iterations reached')

    def energy(self, pressures: ArrayLike, tip_force: ArrayLike = _ZERO3, q: ArrayLike | None = None,
               v: ArrayLike | None = None) -> Energy:
        """Mechanical energy (hyperelastic model only) at (q, v), default the current state (see `Energy`).

        Raises:
            ConfigError: stretch softening is on, or a malformed input.
        """
        return self.system.energy(self.q if q is None else q, self.v if v is None else v,
                                  self.system.loads(pressures, tip_force))


def simulate(robot: Manipulator, duration: float, pressures: Input, tip_force: Input = _ZERO3,
             tip_torque: Input = _ZERO3, dt: float = 1e-3, q0: ArrayLike | None = None,
             v0: ArrayLike | None = None, method: Method = 'rosenbrock2', points_per_module: int = 3,
             axial_law: AxialLaw = 'linear', damping: Damping = 'lumped', shear: bool = False,
             max_substep: float | Literal['driver'] | None = 'driver') -> Trajectory:
    """Simulate the Ritz dynamics for `duration` seconds (DESIGN.md section 3, Manipulator.simulate).

    Inputs may be constants or functions of t [s]; each is sampled at the start of every step and
    held over it (zero-order hold, as the driver does). The last step is shortened to end at `duration`.

    Args:
        robot: the arm.
        duration: simulated time [s], positive.
        pressures: gauge pressures [Pa], shape (n_modules, 3) or (3 n_modules,), or t -> such an array.
        tip_force: tip force in `flop_base` [N], shape (3,), or t -> such an array.
        tip_torque: tip torque in `flop_base` [N m], shape (3,), or t -> such an array.
        dt: time step [s].
        q0: initial coordinates, shape (n_q,) [m]; None starts at rest in the equilibrium for the
            inputs at t = 0.
        v0: initial rates, shape (n_q,) [m/s]; None is rest.
        method: 'rosenbrock2' (default), 'implicit_euler' or 'rk4'.
        points_per_module: series points per module including the base (3, 4 or 5).
        axial_law: 'linear' or 'neo_hookean'.
        damping: 'lumped' or 'distributed' (see the module docstring).
        shear: the sheared model (shear and twist coordinates appended to q, see `_shear_kernels`).
        max_substep: the longest internal step [s], or 'driver' (the form's default, `RitzDynamics`); None
            steps by dt exactly.

    Returns:
        The trajectory at t = 0 and after every step; status 'failed' ends it at the last good state.

    Raises:
        ConfigError: a malformed argument or input value, or more than MAX_SIMULATE_STEPS steps.
        DynamicsError: q0 is None and the initial equilibrium did not converge.
    """
    duration, dt = positive_seconds(duration, 'duration'), positive_seconds(dt, 'dt')
    n_steps = max(1, math.ceil(duration / dt - 1e-9))
    if n_steps > MAX_SIMULATE_STEPS:
        msg = (f'`duration` / `dt` = {duration:g} s / {dt:g} s would take {n_steps} steps; simulate() takes at most '
               f'{MAX_SIMULATE_STEPS} (step a RitzDynamics yourself for longer runs)')
        raise ConfigError(msg)
    dyn = RitzDynamics(robot, points_per_module, method, axial_law, damping=damping, shear=shear,
                       max_substep=max_substep)
    system = dyn.system
    inputs = (pressures, tip_force, tip_torque)
    constant = not any(callable(value) for value in inputs)
    # constants are checked and converted once here; functions at every sample, by step()
    p_now, f_now, m_now = (value(0.0) if callable(value) else value for value in inputs)
    p_vec = system.pressures_vector(p_now)
    f_vec, m_vec = as_vector3(f_now, 'tip_force'), as_vector3(m_now, 'tip_torque')
    if q0 is None:
        eq = dyn.equilibrium(p_vec, f_vec, m_vec)
        if not eq.converged:
            msg = f'no initial equilibrium for the inputs at t = 0: {eq.message} (residual {eq.residual:.3g} N)'
            raise DynamicsError(msg)
        q0 = eq.q
    dyn.reset(q0, v0)
    times = np.minimum(np.arange(n_steps + 1) * dt, duration)
    times[-1] = duration
    spans = np.diff(times).tolist()
    ys = np.empty((n_steps + 1, 2 * system.n_q))
    if constant:
        done = dyn._advance_held(spans, np.array(p_vec), f_vec, m_vec, ys)
    else:
        p_of, f_of, m_of = (_as_function(value) for value in inputs)
        ys[0] = dyn._y
        done = 0
        for i, h in enumerate(spans):
            t = float(times[i])
            dyn.step(h, p_of(t), f_of(t), m_of(t))
            if dyn.status == 'failed':
                break
            done = i + 1
            ys[done] = dyn._y
    n_q = system.n_q
    return Trajectory(t=times[:done + 1].copy(), q=ys[:done + 1, :n_q].copy(), v=ys[:done + 1, n_q:].copy(),
                      status='failed' if dyn.status == 'failed' else 'finished',
                      message=dyn.message or 'finished', tip_slice=system.tip_slice)


def _as_function(value: Input) -> Callable[[float], ArrayLike]:
    """A function of t [s]: the value itself if callable, else a constant."""
    if callable(value):
        return value
    return lambda t: value


def integrate_solve_ivp(system: RitzSystem, t_span: tuple[float, float], y0: Array,
                        loads: Callable[[float], Array], method: str = 'Radau', rtol: float = 1e-8,
                        atol: float = 1e-12, t_eval: Array | None = None) -> object:
    """Reference integration with scipy.integrate.solve_ivp.

    Args:
        system: the Ritz EOM of an arm.
        t_span: (t0, t1) [s].
        y0: initial state (q, v), shape (2 n_q,) [m, m/s].
        loads: t -> the loads vector of `RitzSystem.loads`, shape (6 + 3 n_modules,).
        method: any solve_ivp method ('RK45', 'DOP853', 'Radau', 'BDF', 'LSODA'); the stiff ones
            estimate their Jacobian by finite differences.
        rtol, atol: solve_ivp tolerances.
        t_eval: output times, shape (T,) [s]; None lets the solver choose.

    Returns:
        scipy's OdeResult (t, y of shape (2 n_q, T), status, message).

    Raises:
        DynamicsError: the EOM could not be evaluated at a state the solver tried.
    """
    from scipy.integrate import solve_ivp  # a reference tool: not imported with the model (~0.4 s)

    n_q = system.n_q

    def rhs(t: float, y: Array) -> Array:
        terms = system.evaluate(y[:n_q], y[n_q:], loads(t))
        return np.concatenate([y[n_q:], np.linalg.solve(terms.mass, terms.force)])

    result: object = solve_ivp(rhs, t_span, np.asarray(y0, dtype=float), method=method, rtol=rtol, atol=atol,
                               t_eval=t_eval)
    return result
