"""A stack of STIFF-FLOP modules: the public entry point of the model (DESIGN.md section 3)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.contact import ContactPlane, static_contact
from flop_ros.model.dynamics import Trajectory, simulate
from flop_ros.model.errors import ConfigError
from flop_ros.model.params import ModuleParams
from flop_ros.model.statics import Equilibrium, LoadCase, SeriesGrid
from flop_ros.model.validation import (
    POINTS_PER_MODULE,
    all_finite,
    as_float_array,
    as_vector3,
    check_points_per_module,
)

Array = NDArray[np.float64]
StaticMethod = Literal['ritz', 'ritz_galerkin', 'cosserat', 'constant_curvature']
STATIC_METHODS: tuple[str, ...] = ('ritz', 'ritz_galerkin', 'cosserat', 'constant_curvature')
__all__ = ['POINTS_PER_MODULE', 'STATIC_METHODS', 'Manipulator', 'as_float_array', 'as_vector3']


class Manipulator:
    """1..N stacked modules; module k's base frame is module k-1's tip frame.

    Args:
        modules: parameters of each module, base to tip.
        gravity: gravity vector in `flop_base` [m/s^2]; the default hangs the arm along gravity.
        stretch_softening: the deformed-section law of Sec. II (K_v/lambda^2, K_u/lambda^3).
    """

    def __init__(self, modules: Sequence[ModuleParams], gravity: ArrayLike = (0.0, 0.0, 9.81),
                 stretch_softening: bool = True) -> None:
        if len(modules) == 0:
            msg = '`modules` must name at least one module'
            raise ConfigError(msg)
        for i, m in enumerate(modules):
            if not isinstance(m, ModuleParams):
                msg = f'`modules[{i}]` must be a ModuleParams, got {type(m).__name__}'
                raise ConfigError(msg)
        self.modules: tuple[ModuleParams, ...] = tuple(modules)
        self.gravity = as_vector3(gravity, 'gravity')
        self.stretch_softening = bool(stretch_softening)
        self.lengths = np.array([m.length for m in self.modules])
        self.line_mass = np.array([m.line_density for m in self.modules])
        self.cap_mass = np.array([m.tip_mass for m in self.modules])
        self._grids: dict[int, SeriesGrid] = {}
        self._kv = np.array([m.linear_stiffness for m in self.modules])
        self._ku = np.array([m.angular_stiffness for m in self.modules])
        # block-diagonal maps from the flat pressures to the flat local pressure forces and moments
        self._force_map = np.zeros((self.n_inputs, self.n_inputs))
        self._moment_map = np.zeros((self.n_inputs, self.n_inputs))
        for k, m in enumerate(self.modules):
            for i in range(3):
                f_p, tau_p = m.pressure_loads(np.eye(3)[i])
                self._force_map[3 * k + i, 3 * k:3 * k + 3] = f_p
                self._moment_map[3 * k + i, 3 * k:3 * k + 3] = tau_p

    @property
    def n_modules(self) -> int:
        """Number of stacked modules."""
        return len(self.modules)

    @property
    def n_inputs(self) -> int:
        """Number of pressure inputs, 3 per module."""
        return 3 * self.n_modules

    def series_grid(self, points_per_module: int = 3) -> SeriesGrid:
        """The (cached) series of Eq. 22 with `points_per_module` points per module."""
        points_per_module = check_points_per_module(points_per_module)
        if points_per_module not in self._grids:
            self._grids[points_per_module] = SeriesGrid(self.lengths, self.line_mass, self.cap_mass,
                                                        points_per_module)
        return self._grids[points_per_module]

    def pressures_array(self, pressures: ArrayLike) -> Array:
        """Validate pressures [Pa] given as (n_modules, 3) or (3 n_modules,); returns shape (n_modules, 3)."""
        arr = as_float_array(pressures, 'pressures')
        if arr.shape not in ((self.n_modules, 3), (self.n_inputs,)):
            msg = (f'`pressures` must have shape ({self.n_modules}, 3) or ({self.n_inputs},) for '
                   f'{self.n_modules} module(s), got {arr.shape}')
            raise ConfigError(msg)
        if not all_finite(arr):
            msg = f'`pressures` must be finite, got {arr.ravel().tolist()}'
            raise ConfigError(msg)
        return arr.reshape(self.n_modules, 3)

    def load_case(self, pressures: ArrayLike, tip_force: ArrayLike = (0.0, 0.0, 0.0),
                  tip_torque: ArrayLike = (0.0, 0.0, 0.0)) -> LoadCase:
        """Validated loads of one static problem."""
        p = self.pressures_array(pressures).ravel()
        return LoadCase(
            kv=self._kv, ku=self._ku,
            fp=(p @ self._force_map).reshape(-1, 3), tp=(p @ self._moment_map).reshape(-1, 3),
            line_mass=self.line_mass, cap_mass=self.cap_mass,
            force=as_vector3(tip_force, 'tip_force'), torque=as_vector3(tip_torque, 'tip_torque'),
            gravity=self.gravity, softening=self.stretch_softening)

    def solve_static(self, pressures: ArrayLike, tip_force: ArrayLike = (0.0, 0.0, 0.0),
                     tip_torque: ArrayLike = (0.0, 0.0, 0.0), method: StaticMethod = 'ritz_galerkin',
                     q0: ArrayLike | None = None, points_per_module: int = 3,
                     contact: ContactPlane | None = None) -> Equilibrium:
        """Static equilibrium under pressures, gravity and a tip load, optionally with the tip on a contact plane.

        Args:
            pressures: gauge pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_force: force at the distal tip in `flop_base`, shape (3,) [N].
            tip_torque: torque at the distal tip in `flop_base`, shape (3,) [N m].
            method: 'ritz', 'ritz_galerkin', 'cosserat' or 'constant_curvature'.
            q0: warm start for the series methods, shape (3 (points-1) n_modules,) [m].
            points_per_module: series points per module including the base (3, 4 or 5).
            contact: a plane the tip rests against (frictionless at rest, `flop_ros.model.contact`): the
                normal force solves f_n = k max(0, penetration); it is in `extras['contact_force']` [N].

        Returns:
            The equilibrium; check `converged` (or call `require_converged()`).

        Raises:
            ConfigError: a malformed or non-finite input, or an unknown method.
        """
        if contact is not None:
            return self._solve_with_contact(pressures, tip_force, tip_torque, method, q0, points_per_module, contact)
        case = self.load_case(pressures, tip_force, tip_torque)
        if not isinstance(method, str) or method not in STATIC_METHODS:
            msg = f'`method` must be one of {STATIC_METHODS}, got {method!r}'
            raise ConfigError(msg)
        grid = self.series_grid(points_per_module)
        start = None
        if q0 is not None:
            start = as_float_array(q0, 'q0')
            if start.shape != (grid.n_q,) or not all_finite(start):
                msg = f'`q0` must be a finite array of shape ({grid.n_q},), got shape {start.shape}'
                raise ConfigError(msg)
        if method in ('ritz', 'ritz_galerkin'):
            return grid.solve(method, case, start)
        if method == 'cosserat':
            from flop_ros.model.cosserat import solve_cosserat
            return solve_cosserat(self.lengths, case, grid.node_arc)
        from flop_ros.model.constant_curvature import solve_constant_curvature
        return solve_constant_curvature(self.lengths, case, grid.node_arc)

    def _solve_with_contact(self, pressures: ArrayLike, tip_force: ArrayLike, tip_torque: ArrayLike,
                            method: StaticMethod, q0: ArrayLike | None, points_per_module: int,
                            contact: ContactPlane) -> Equilibrium:
        """`solve_static` with the tip on `contact` (flop_ros.model.contact.static_contact), warm-started solves."""
        if not isinstance(contact, ContactPlane):
            msg = f'`contact` must be a ContactPlane or None, got {type(contact).__name__}'
            raise ConfigError(msg)
        solutions: dict[str, Equilibrium] = {}

        def solve(force: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
            last = solutions.get('last')
            warm = q0 if last is None or not last.converged or method not in ('ritz', 'ritz_galerkin') else last.q
            eq = self.solve_static(pressures, force, tip_torque, method, warm, points_per_module)
            solutions['last'] = eq
            return eq.tip_position, eq.converged

        f_n, _, converged = static_contact(solve, contact, tip_force)
        eq = solutions['last']
        eq.extras['contact_force'] = f_n * np.asarray(contact.normal)
        if converged or not eq.converged:
            return eq
        return replace(eq, converged=False, message='an equilibrium on the way to the contact force did not converge')

    def simulate(self, duration: float, pressures: Any, tip_force: Any = (0.0, 0.0, 0.0),
                 tip_torque: Any = (0.0, 0.0, 0.0), dt: float = 1e-3, q0: ArrayLike | None = None,
                 **options: Any) -> Trajectory:
        """Simulate the Ritz dynamics; see `flop_ros.model.dynamics.simulate` for every option.

        Args:
            duration: simulated time [s].
            pressures: gauge pressures [Pa], shape (n_modules, 3) or (3 n_modules,), or a function of t.
            tip_force: tip force in `flop_base` [N], shape (3,), or a function of t.
            tip_torque: tip torque in `flop_base` [N m], shape (3,), or a function of t.
            dt: time step [s].
            q0: initial coordinates; None starts at rest in the equilibrium for the inputs at t = 0.

        Returns:
            The trajectory: t (T,), q (T, n_states), tip_position (T, 3).
        """
        return simulate(self, duration, pressures, tip_force, tip_torque, dt=dt, q0=q0, **options)
