"""Tip-position and tip-force control: Eq. 23 with A1 = the tip rows and bounded pressures (`TipController`).

Robustness (DESIGN.md model notes): the controller inverts its nominal model at the measured state,
so a model stiffer than the plant leaves a negative stiffness (K_model - K_plant) in the loop. With
the common-mode row the stiff axial direction is not inverted at all (it is left to the plant's own
elasticity). Laterally the inversion cancels the tip node's whole generalised elastic force, which
is balanced by the pressure's (1.7 N at a 5 mm deflection: ~350 N/m, not the 73 N/m tip stiffness),
so a 10 % stiffness error leaves about 0.1 * 1.74 N / 5 mm / 13.7 g = (50 rad/s)^2 of negative
stiffness in the task: three closed-loop poles at 30 rad/s (kp = 2700 1/s^2) go unstable with the
plant 10 % softer, at 40 rad/s the circle error is 0.48 mm. The default design puts the poles at
50 rad/s (kp = 7500 1/s^2, kd = 150 1/s, ki = 125000 1/s^3): 0.24 mm with +-10 % stiffness; the
upper limit is the pressure lag: with a 20 ms lag the loop starts to ring near 66 rad/s and is
unstable at 70 rad/s, so 50 rad/s leaves ~30 % margin on both sides (bench/control.py). Evaluating
the model at the reference instead (to keep the arm's own stiffness in the loop) was tried and is
unstable with the lag: the interior node is fed back through the lagged pressures.

Units: SI throughout (m, s, N, N m, Pa); positions in `flop_base` (DESIGN.md section 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.control import _kernels as _kn
from flop_ros.model.control._validation import (
    axes_indices,
    check_node,
    check_positive,
    finite_time,
    node_pairs,
    tick_failure,
    vec3,
)
from flop_ros.model.control.augmented import ModelTerms
from flop_ros.model.control.bounded import normal_equations_bvls
from flop_ros.model.control.linearisation import TaskLinearisation, transmission_zeros
from flop_ros.model.control.prediction import CommandPath
from flop_ros.model.dynamics import Damping, RitzDynamics, RitzSystem
from flop_ros.model.errors import ConfigError
from flop_ros.model.manipulator import Manipulator

Array = NDArray[np.float64]
AntiWindup = Literal['freeze', 'back_calculation', 'none']
ControlMode = Literal['position', 'force']


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of `TipController` (SI units).

    Gains act on the task error e = x_ref - x of the controlled node in `flop_base`:
    a_des = a_ref + kd e_dot + kp e + ki int(e) dt. The defaults put the three closed-loop poles of
    the feedback-linearised error at 50 rad/s (kp = 3 w^2, kd = 3 w, ki = w^3): above the negative
    stiffness a 10 % too stiff model leaves (about (50 rad/s)^2 in the tip task, see the module
    docstring) and below the ~66 rad/s where a 20 ms pressure lag makes the loop ring.

    Attributes:
        kp: proportional gain [1/s^2].
        kd: derivative gain [1/s].
        ki: integral gain [1/s^3].
        p_min, p_max: pressure bounds [Pa] (chambers only push: p_min >= 0 by default).
        axes: commanded components of the node, e.g. 'xy' (default) or 'xyz'.
        common_mode: mean chamber pressure per module [Pa] (a float for every module or one per
            module) held by the extra rows mean(p_k) = c_k; None drops the rows (e.g. for axes 'xyz').
        common_mode_weight: weight of the common-mode rows relative to the normalised task rows.
        regularization: Tikhonov weight on p - p_ref (p_ref = the common mode, else mid-range).
        velocity_filter: time constant of a first-order low-pass on the measured node velocity [s] (0 = off).
        reference_filter: time constant of the critically damped 2nd-order prefilter [s] that makes
            a reference velocity and acceleration from a bare position setpoint (0 = steps pass through).
        anti_windup: 'freeze' (no integration while the task is infeasible) or 'back_calculation'
            (additionally bleed the integral by the unmet acceleration with time constant `tracking_time`).
        tracking_time: back-calculation time constant [s].
        integral_limit: bound on |ki int(e)| per axis [m/s^2].
        feasibility_tol: largest task residual still reported as feasible [m/s^2].
        node: (module, node) of the controlled point, node 1..points-1, or a tuple of such pairs for
            several points; None = the tip. With 3 points per module, (k, 1) is module k's mid point
            and (k, 2) its tip. The task is inverted exactly, so it must be minimum phase: the
            constructor computes the transmission zeros of the linearised task (`TipController.zeros`)
            and raises ConfigError when one lies in the right half-plane. Mid points and junctions are
            not minimum phase (Table I, 75 kPa: one module's mid point +147 rad/s; the junction of two
            modules +621 and +711 rad/s; see `ConfigurationController` for configuration control).
            The chambers of modules distal to every controlled node are held at the common mode
            (or mid-range).
        shared_bending: extra rows p_k - p_0 = c_k - c_0 chamber by chamber for every module k > 0
            (with the common mode c): every module takes module 0's differential pressures, so the arm
            bends like one module (the inner task of `ConfigurationController` for a proximal node).
        model_youngs_scale: the controller's model E relative to the robot's [-]. Exact inversion
            with a model stiffer than the plant leaves negative stiffness in the loop; a model at the
            softest expected plant leaves only positive stiffness, at some cost in tracking. Two
            modules, the 5 mm tip circle: with 1.0 an E -10 % plant limit-cycles (1.6 mm RMS,
            linearised poles +17 +- 49j 1/s); with 0.9 E -10 % gives 0.003 mm, E +10 % 0.44 mm. Default
            0.95, the middle of the +-10 % design range: one module, the 5 mm circle, with 1.0 an E -10 %
            plant bursts to 2.4 mm (83 infeasible ticks in 7 s; the lightly damped plant, integrated
            without numerical damping, shows what a damped integrator hid); with 0.95 the RMS error is
            0.12 mm nominal, 0.12 / 0.34 mm at E -/+10 % and no tick is infeasible (bench/control.py).
        axial_damping: the common-mode target of each module is lowered by this times its tip's axial
            velocity [Pa s/m]. The lateral task leaves the axial mode (~235 rad/s) free, and its zero
            dynamics have almost no damping (transmission zeros -0.03 +- 235j rad/s): without this
            the 5 mm circle grows an oscillation at 38 Hz after ~10 s positions-only and after ~5 s
            on the sheared form (the plant fails at 7.5 s); 3000 Pa s/m holds both flat for 12 s.
        actuator_time_constant: the plant's first-order pressure lag tau [s] the law inverts (the
            driver's `actuator_time_constant`, 10 ms in the suite; 0 = a plant without lag, the model
            layer's default test plants). With tau > 0 the applied pressures are states of the law
            (`CommandPath`, docs/control.md).
        command_delay: time from a state's instant to its command taking effect [s]: the state is
            predicted with the model across it (0 in lockstep, about one period in real time).
        lag_compensation: fraction of the way to Eq. 23's pressures the lagged pressure is driven within
            one period (1: deadbeat lag inversion; scaled by `prediction.SATURATED_COMPENSATION` while a
            chamber is on a bound, which keeps the loop quiet there).
        disturbance_gain: gain per tick of the law's tip-force disturbance estimate, fed forward to
            Eq. 23 as a known tip force (0: off; position mode only).
        error_limit: the position error the PID acts on is clipped to +-error_limit per axis [m] (0: off;
            the node 1 mm): a setpoint out of reach then demands no more than a near one, and the solve
            holds the tip steadily at the edge instead of chasing the setpoint through the common mode
            (-15 mm toward -x, a period late: a 39 mm limit cycle without it, -9.37 mm held with it).
            `ControlOutput.error` stays the full error, and a clipped tick reads infeasible (the setpoint is
            not reached within this tick's demand).
        mode: 'position' or 'force' (tip-force control for a known position profile, Sec. IV).
        force_axes: force-controlled components ('force' mode), a subset of `axes`.
        force_kp: proportional gain on the force error [N/N] (force mode). Default 0: the model's tip
            force f_sp + force_kp (f_sp - f) with f = -k x acts as (1 + force_kp) times the contact
            stiffness on the tip, which the pressure lag cannot damp (0.5 rang up slowly on a
            300 N/m contact behind a 20 ms lag); the integral alone makes the force exact.
        force_ki: integral gain on the force error [1/s] (force mode): the force loop's bandwidth.
        contact_kp: position gain on the force-controlled axes [1/s^2] (force mode; 0 = the paper's
            pure known-profile rows).
        contact_kd: velocity damping injected on the force-controlled axes [1/s] (force mode). The
            contact mode (tip mass on the arm's and the contact's stiffness, ~150 rad/s for 300 N/m)
            is lightly damped and sits far above the pressure bandwidth (1/lag = 50 rad/s for 20 ms),
            where only a fraction of the demanded damping arrives: 1000 1/s keeps that mode damped
            even when the contact is emulated with a held (sampled) force, whose half-step delay adds
            k dt/2 of negative damping (test_tip_force_control_known_position).
    """

    kp: float = 7500.0
    kd: float = 150.0
    ki: float = 125000.0
    p_min: float = 0.0
    p_max: float = 150e3
    axes: str = 'xy'
    common_mode: float | tuple[float, ...] | None = 75e3
    common_mode_weight: float = 0.01
    regularization: float = 1e-4
    velocity_filter: float = 0.0
    reference_filter: float = 0.05
    anti_windup: AntiWindup = 'freeze'
    tracking_time: float = 0.05
    integral_limit: float = 200.0
    feasibility_tol: float = 0.05
    node: tuple[int, int] | tuple[tuple[int, int], ...] | None = None
    mode: ControlMode = 'position'
    force_axes: str = ''
    force_kp: float = 0.0
    force_ki: float = 30.0
    contact_kp: float = 0.0
    contact_kd: float = 1000.0
    shared_bending: bool = False
    model_youngs_scale: float = 0.95
    axial_damping: float = 3000.0
    actuator_time_constant: float = 0.0
    command_delay: float = 0.0
    lag_compensation: float = 1.0
    disturbance_gain: float = 0.0
    error_limit: float = 0.0

    def __post_init__(self) -> None:
        for name in ('kp', 'kd', 'ki', 'axial_damping', 'common_mode_weight', 'regularization', 'velocity_filter',
                     'reference_filter', 'tracking_time', 'integral_limit', 'feasibility_tol', 'force_kp',
                     'force_ki', 'contact_kp', 'contact_kd', 'actuator_time_constant', 'command_delay',
                     'lag_compensation', 'disturbance_gain', 'error_limit'):
            check_positive(name, getattr(self, name))
        for name in ('lag_compensation', 'disturbance_gain'):
            if getattr(self, name) > 1.0:
                msg = f'`{name}` must be in [0, 1] (1: deadbeat), got {getattr(self, name)!r}'
                raise ConfigError(msg)
        check_positive('model_youngs_scale', self.model_youngs_scale, allow_zero=False)
        for name in ('p_min', 'p_max'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                msg = f'`{name}` must be a finite pressure [Pa], got {value!r}'
                raise ConfigError(msg)
        if not self.p_min < self.p_max:
            msg = f'`p_min` ({self.p_min}) must be below `p_max` ({self.p_max})'
            raise ConfigError(msg)
        if self.common_mode is not None:
            values = self.common_mode if isinstance(self.common_mode, tuple) else (self.common_mode,)
            if not values or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
                                     and self.p_min <= c <= self.p_max for c in values):
                msg = (f'`common_mode` must be a pressure [Pa] in [p_min, p_max] or a tuple of them (one per '
                       f'module), got {self.common_mode!r}')
                raise ConfigError(msg)
        check_node(self.node, 'node')
        axes_indices(self.axes, 'axes')
        if self.anti_windup not in ('freeze', 'back_calculation', 'none'):
            msg = f"`anti_windup` must be 'freeze', 'back_calculation' or 'none', got {self.anti_windup!r}"
            raise ConfigError(msg)
        if self.mode not in ('position', 'force'):
            msg = f"`mode` must be 'position' or 'force', got {self.mode!r}"
            raise ConfigError(msg)
        if self.mode == 'force' and (not self.force_axes or not set(self.force_axes) <= set(self.axes)):
            msg = f'force mode needs `force_axes`, a non-empty subset of `axes` {self.axes!r}, got {self.force_axes!r}'
            raise ConfigError(msg)
        if self.force_axes:
            axes_indices(self.force_axes, 'force_axes')


@dataclass(frozen=True)
class ControlOutput:
    """One tick of `TipController.update`.

    Attributes:
        pressures: commanded pressures, always inside [p_min, p_max], shape (3 n_modules,) [Pa].
        saturated: some pressure sits on a bound.
        feasible: the demanded task acceleration was met within the bounds (residual <= tolerance) and the
            error was within `ControllerParams.error_limit`.
        residual: task residual |A1 q_ddot - b| [m/s^2].
        error: position error x_ref - x on the commanded axes, node by node, shape (n_nodes n_axes,) [m].
        demand: demanded task acceleration b, shape (n_nodes n_axes,) [m/s^2].
        integral: the error integral, shape (n_nodes n_axes,) [m s].
        force_command: tip force used by the model ('force' mode: setpoint + PI), shape (3,) [N].
        common_mode_error: mean(p_k) - c_k per module, shape (n_modules,) [Pa] (empty without the rows).
        held: the tick could not be computed (the model undefined at the measured state, a solve
            breakdown): `pressures` are the previous tick's, the controller state is unchanged.
        message: why the tick was held ('' otherwise).
    """

    pressures: Array
    saturated: bool
    feasible: bool
    residual: float
    error: Array
    demand: Array
    integral: Array
    force_command: Array
    common_mode_error: Array
    held: bool = False
    message: str = ''
    disturbance: Array = field(default_factory=lambda: np.zeros(3))


class TipController:
    """Eq. 23 tip-position / configuration / tip-force control with bounded pressures.

    Every tick (`update`) evaluates the nominal model (its own `RitzSystem`) at the measured state,
    M(q), h(q, v) and C_p(q) by exact differences, builds the desired acceleration of the controlled
    node a_des = a_ref + kd e_dot + kp e + ki int(e) (feedback linearisation plus PID, the paper's
    B = rho_tip,tt + pid) and solves the task rows with bounded pressures (`bounded_task_solve`):
    x, y of the node plus the common-mode rows by default. The integral is frozen while the task is
    infeasible (anti-windup), so a setpoint outside the workspace leaves no wound-up integral behind.

    The whole tick after the argument checks is one compiled call (`_kernels.tip_tick`): M, h and
    C_p by exact differences of the EOM, the bounded solve by a small active-set method, PID, the
    exactly discretised prefilter and the anti-windup. Bad input: a malformed or non-finite argument
    (t included) raises ConfigError and changes nothing; a tick the model cannot compute returns the
    previous pressures with `ControlOutput.held`, also changing nothing. Pressures are always finite
    and inside [p_min, p_max].

    Args:
        robot: the nominal arm (the controller's model).
        params: gains, bounds and options.
        points_per_module: series points per module of the model (3, 4 or 5).
        damping: damping reading of the model ('lumped' default).
        shear: the sheared kinematic form (`RitzSystem` shear=True: shear and twist coordinates after
            the nodes; the tip is `RitzSystem.tip_slice`), to match a sheared driver; e.g. with 5 points.

    Attributes:
        system: the nominal `RitzSystem`.
        params: the parameters.
        nodes: slices of q of the controlled nodes.
        linearisation: the model linearised at the equilibrium of the reference pressures
            (`TaskLinearisation`; None if that equilibrium did not converge).
        zeros: transmission zeros of the linearised task [rad/s], largest real part first
            (`transmission_zeros`); all in the left half-plane (else the constructor raised).
    """

    def __init__(self, robot: Manipulator, params: ControllerParams | None = None, points_per_module: int = 3,
                 damping: Damping = 'lumped', shear: bool = False) -> None:
        self.params = ControllerParams() if params is None else params
        scale = self.params.model_youngs_scale
        model = robot if scale == 1.0 else Manipulator(
            [replace(m, youngs_modulus=m.youngs_modulus * scale) for m in robot.modules], gravity=robot.gravity,
            stretch_softening=robot.stretch_softening)
        self.system = RitzSystem(model, points_per_module, damping=damping, shear=shear)
        self.terms = ModelTerms(self.system)
        par, system = self.params, self.system
        n_mod = system.n_modules
        pairs = node_pairs(par.node, n_mod, points_per_module)
        self.nodes = [system.series.node_index(m, n) for m, n in pairs]
        self._axes = axes_indices(par.axes, 'axes')
        if par.mode == 'force' and self.nodes != [self.terms.tip]:
            msg = 'force mode controls the tip: leave `node` at None (the tip)'
            raise ConfigError(msg)
        self._force_axes = axes_indices(par.force_axes, 'force_axes') if par.mode == 'force' else \
            np.zeros(0, dtype=np.intp)
        self._is_force_axis = np.tile(np.isin(self._axes, self._force_axes), len(self.nodes))
        n_in = 3 * n_mod
        task_index = np.array([sl.start + a for sl in self.nodes for a in self._axes], dtype=np.int64)
        self._task_index = task_index
        self._task_rows = np.zeros((len(task_index), system.n_q))
        self._task_rows[np.arange(len(task_index)), task_index] = 1.0
        self._lower, self._upper = np.full(n_in, par.p_min), np.full(n_in, par.p_max)
        if par.common_mode is None:
            self._cm_rows, self._cm = None, None
            self._p_ref = 0.5 * (self._lower + self._upper)
        else:
            cm = np.asarray(par.common_mode, dtype=float).reshape(-1)
            if cm.shape[0] not in (1, n_mod):
                msg = f'`common_mode` must be one pressure or one per module ({n_mod}), got {par.common_mode!r}'
                raise ConfigError(msg)
            cm = np.broadcast_to(cm, (n_mod,)).copy()
            self._cm = cm
            self._cm_rows = np.kron(np.eye(n_mod), np.full((1, 3), 1.0 / 3.0))
            self._p_ref = np.repeat(cm, 3)
        # the extra rows of the solve: the common mode, and with shared bending p_k - p_0 = p_ref,k - p_ref,0
        extra = [] if self._cm_rows is None else [self._cm_rows]
        if par.shared_bending and n_mod > 1:
            extra.append(np.hstack([np.tile(-np.eye(3), (n_mod - 1, 1)), np.eye(3 * (n_mod - 1))]))
        self._extra_rows = np.vstack(extra) if extra else None
        self._extra_rhs = None if self._extra_rows is None else self._extra_rows @ self._p_ref
        # the chambers of modules distal to every controlled node are held at the reference: they
        # cannot move a proximal node statically, only push it about through the reactions
        last = max(m for m, _ in pairs)
        held = np.arange(n_in) >= 3 * (last + 1)
        self._lower = np.where(held, self._p_ref, self._lower)
        self._upper = np.where(held, self._p_ref, self._upper)
        self.path = CommandPath(system, self._lower, self._upper, par.actuator_time_constant, par.command_delay,
                                par.lag_compensation, par.disturbance_gain if par.mode == 'position' else 0.0,
                                self.terms.tip)
        self.linearisation = self._linearise()
        self.zeros = np.zeros(0, dtype=complex) if self.linearisation is None else \
            transmission_zeros(self.linearisation, self._task_rows)
        unstable = self.zeros[self.zeros.real > 1e-3 * np.abs(self.zeros)]
        if unstable.size:
            listed = ', '.join(f'{z.real:+.0f}{z.imag:+.0f}j' for z in unstable)
            msg = (f'the task is non-minimum phase: transmission zeros {listed} rad/s in the right half-plane. '
                   'Exact inversion (Eq. 23) places closed-loop poles on them, so the free nodes diverge and '
                   'the pressure bounds turn that into a limit cycle. Mid points and junctions are (the '
                   'generalised pressure force pushes a mid point against its static deflection); control '
                   'module tips, or a mid point quasi-statically with ConfigurationController')
            raise ConfigError(msg)
        self.reset()

    def _linearise(self) -> TaskLinearisation | None:
        """The model at rest in the equilibrium of the reference pressures, and the task's input directions.

        The directions P are those the task solve uses for unit task accelerations (task rows plus
        the extra rows, held chambers fixed; least norm when the task leaves freedom): dp = P b to
        first order.
        """
        system = self.system
        dyn = RitzDynamics(system.robot, system.points_per_module, damping=system.damping, shear=system.shear)
        eq = dyn.equilibrium(self._p_ref)
        if not eq.converged:
            return None
        zero = np.zeros(system.n_q)
        loads = system.loads(self._p_ref)
        terms = self.terms.at(eq.q, zero, want_pressure=True)
        assert terms.pressure is not None
        held = self._lower == self._upper
        c_p = np.where(held[None, :], 0.0, terms.pressure)
        gain = self._task_rows @ np.linalg.solve(terms.mass, c_p)
        rows, rhs = [gain], [np.eye(gain.shape[0])]
        if self._extra_rows is not None:
            rows.append(self._extra_rows * float(np.linalg.norm(gain)))
            rhs.append(np.zeros((self._extra_rows.shape[0], gain.shape[0])))
        rows.append(np.diag(held.astype(float)) * float(np.linalg.norm(gain)))
        rhs.append(np.zeros((held.shape[0], gain.shape[0])))
        directions = np.linalg.lstsq(np.vstack(rows), np.vstack(rhs), rcond=None)[0]
        # Eq. 18: the damping force is -C(q) q_dot
        return TaskLinearisation(q=eq.q, mass=terms.mass, stiffness=system.stiffness(eq.q, zero, loads),
                                 damping=-system.evaluate(eq.q, zero, loads).damping, pressure=terms.pressure,
                                 directions=directions)

    def _compile_task(self) -> None:
        """The constant arrays of the compiled tick (`_kernels.tip_tick`, one per kind), its state and buffers."""
        par, system = self.params, self.system
        n_t, n_in, n_q = self._task_rows.shape[0], self._lower.shape[0], system.n_q
        self._task_q = self._task_index
        self._ref_index = np.array([3 * (r // len(self._axes)) + self._axes[r % len(self._axes)] for r in range(n_t)],
                                   dtype=np.intp)
        force_components = np.isin(np.arange(3), self._force_axes)
        self._is_force = np.concatenate([self._is_force_axis, force_components]).astype(np.int64)
        terms = self.terms
        self._p_cols = np.ascontiguousarray(np.flatnonzero(np.any(terms.per_pressure != 0.0, axis=1)), dtype=np.int64)
        self._per_p = np.ascontiguousarray(terms.per_pressure[self._p_cols])
        self._load_map = np.ascontiguousarray(np.column_stack([terms.per_force, terms.per_torque]))
        cfg = np.zeros(_kn.N_CFG)
        cfg[[_kn.KP, _kn.KD, _kn.KI]] = par.kp, par.kd, par.ki
        cfg[_kn.VELOCITY_FILTER], cfg[_kn.REFERENCE_FILTER] = par.velocity_filter, par.reference_filter
        cfg[_kn.ANTI_WINDUP] = {'freeze': _kn.FREEZE, 'back_calculation': _kn.BACK_CALCULATION,
                                'none': _kn.NO_ANTI_WINDUP}[par.anti_windup]
        cfg[_kn.TRACKING_TIME], cfg[_kn.INTEGRAL_LIMIT] = par.tracking_time, par.integral_limit
        cfg[_kn.FEASIBILITY_TOL], cfg[_kn.EXTRA_WEIGHT] = par.feasibility_tol, par.common_mode_weight
        cfg[_kn.TIKHONOV], cfg[_kn.FORCE_MODE] = par.regularization, float(par.mode == 'force')
        cfg[[_kn.FORCE_KP, _kn.FORCE_KI, _kn.CONTACT_KP, _kn.CONTACT_KD]] = par.force_kp, par.force_ki, \
            par.contact_kp, par.contact_kd
        self._cfg = cfg
        self._extra = np.zeros((0, n_in)) if self._extra_rows is None else np.ascontiguousarray(self._extra_rows)
        self._extra_e = np.zeros(0) if self._extra_rhs is None else np.ascontiguousarray(self._extra_rhs)
        # the common-mode rows (first, one per module) damp their module tip's axial velocity
        self._extra_vz = np.full(self._extra.shape[0], -1, dtype=np.int64)
        if self._cm_rows is not None:
            self._extra_vz[:system.n_modules] = [system.series.node_index(k, system.points_per_module - 1).start + 2
                                                 for k in range(system.n_modules)]
        cfg[_kn.AXIAL_DAMPING] = par.axial_damping
        offsets = _kn.tip_offsets(n_t, n_in, n_q)
        self._offsets = offsets
        self._state = np.zeros(offsets[7])
        self._out = np.zeros(offsets[-1])
        self._forces = np.zeros(13)
        self._no_derivative = np.zeros(n_t)

    def reset(self, pressures: ArrayLike | None = None) -> None:
        """Clear the integrals, filters and the warm start (optionally seeding it with `pressures` [Pa])."""
        p_prev = self._p_ref.copy() if pressures is None else self.system.pressures_vector(pressures)
        if not hasattr(self, '_state'):
            self._compile_task()
        self._state[:] = 0.0
        s_pp = self._offsets[5]
        self._state[s_pp:s_pp + p_prev.shape[0]] = np.clip(p_prev, self._lower, self._upper)
        self.path.reset(p_prev)
        self._t: float | None = None
        self._last: ControlOutput | None = None

    @property
    def _integral(self) -> Array:
        """The error integral per task row [m s] (a view of the compiled tick's state)."""
        n_t = self._task_q.shape[0]
        return self._state[:n_t]

    @property
    def _p_prev(self) -> Array:
        """The previous tick's pressures [Pa] (the warm start and the held output of a rejected tick)."""
        s_pp = self._offsets[5]
        return self._state[s_pp:s_pp + self._lower.shape[0]]

    def update(self, t: float, q: ArrayLike, v: ArrayLike, setpoint: ArrayLike,
               setpoint_velocity: ArrayLike | None = None, setpoint_acceleration: ArrayLike | None = None, *,
               tip_force: ArrayLike | None = None, tip_torque: ArrayLike | None = None,
               force_setpoint: ArrayLike | None = None, measured_force: ArrayLike | None = None) -> ControlOutput:
        """One control tick at time t [s] with the measured state.

        Args:
            t: time [s] (the integrals use the difference to the previous call; a step back counts as 0).
            q, v: measured state, shape (n_q,) [m], [m/s].
            setpoint: desired position of the controlled node in `flop_base`, shape (3,) [m], or
                (n_nodes, 3) for several nodes (components not in `axes` are ignored).
            setpoint_velocity, setpoint_acceleration: its derivatives, same shape [m/s], [m/s^2];
                without them the reference prefilter makes them (both or neither).
            tip_force: known (or estimated) external tip force the model compensates, shape (3,) [N].
            tip_torque: known external tip torque, shape (3,) [N m].
            force_setpoint: desired external tip force on the arm in `flop_base` ('force' mode), shape (3,) [N].
            measured_force: measured (or observed) external tip force ('force' mode), shape (3,) [N].

        Returns:
            The pressures and the solve's status. A tick the model cannot compute (the EOM undefined
            at the measured q, a solve breakdown) returns the previous pressures with `held` set and
            its `message`, and leaves the state unchanged: the next good tick continues as if the
            held one had not happened.

        Raises:
            ConfigError: a malformed or non-finite argument (named; the controller state is unchanged).
        """
        system = self.system
        t = finite_time(t)
        q_arr, v_arr = system.validated_state(q, 'q'), system.validated_state(v, 'v')
        ref_index = self._ref_index
        sp = self._node_array(setpoint, 'setpoint')[ref_index]
        has_derivatives = setpoint_velocity is not None or setpoint_acceleration is not None
        if has_derivatives:
            zero = np.zeros(len(self.nodes) * 3)
            sp_v = zero if setpoint_velocity is None else self._node_array(setpoint_velocity, 'setpoint_velocity')
            sp_a = zero if setpoint_acceleration is None else self._node_array(setpoint_acceleration,
                                                                                 'setpoint_acceleration')
            sp_v, sp_a = sp_v[ref_index], sp_a[ref_index]
        else:
            sp_v = sp_a = self._no_derivative
        forces = self._forces
        forces[:] = 0.0
        for offset, value, name in ((0, tip_force, 'tip_force'), (3, tip_torque, 'tip_torque'),
                                    (6, force_setpoint, 'force_setpoint'), (9, measured_force, 'measured_force')):
            if value is not None:
                forces[offset:offset + 3] = vec3(value, name)
        forces[12] = float(measured_force is not None)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        out = self._out
        path = self.path
        saved = (path.pressure.copy(), path.pressure_effect.copy(), path.disturbance.copy(), path.period)
        q_c, v_c = path.before_solve(dt, q_arr, v_arr)
        if self.params.error_limit > 0.0 and not self.params.mode == 'force':
            # the error the PID acts on is at most error_limit per axis: a setpoint out of reach then asks for
            # no more than a near one, and the bounded solve does not chase it through the common mode
            here = q_c[self._task_q]
            error = sp - here
            clipped = np.clip(error, -self.params.error_limit, self.params.error_limit)
            beyond = error - clipped  # exactly 0 within the limit (here + (sp - here) need not round to sp)
            sp = here + clipped
        else:
            beyond = self._no_derivative
        forces[:3] += path.disturbance
        tick = _kn.TIP_TICKS[system.kind]
        status = tick(system.model, self._cfg, self._task_q, self._is_force, self._p_cols, self._load_map, self._per_p,
                      self._lower, self._upper, self._p_ref, self._extra, self._extra_e, self._extra_vz, q_c, v_c,
                      sp, sp_v, sp_a, has_derivatives, forces, dt, self._state, out)
        if status == _kn.NOT_CONVERGED:
            status = self._fallback_solve(dt)
        if status < 0:
            path.restore(*saved)
            return self._held(status)
        self._t = t
        n_in, n_t = self._lower.shape[0], self._task_q.shape[0]
        o_err, o_dem, o_fc, o_res = self._offsets[8:12]
        p = path.command(out[:n_in])
        path.after_solve(q_arr, v_arr, p)
        span = self._upper - self._lower
        saturated = bool(np.any((p <= self._lower + 1e-9 * span) | (p >= self._upper - 1e-9 * span)))
        residual = float(out[o_res])
        cm_err = np.zeros(0) if self._cm_rows is None or self._cm is None else self._cm_rows @ p - self._cm
        feasible = residual <= self.params.feasibility_tol and not np.any(beyond)
        result = ControlOutput(pressures=p, saturated=saturated, feasible=feasible,
                               residual=residual, error=out[o_err:o_err + n_t] + beyond,
                               demand=out[o_dem:o_dem + n_t].copy(), integral=self._integral.copy(),
                               force_command=out[o_fc:o_fc + 3].copy(), common_mode_error=cm_err,
                               disturbance=path.disturbance.copy())
        self._last = result
        return result

    def _fallback_solve(self, dt: float) -> int:
        """The active set cycled: solve the tick's normal equations by scipy's BVLS, then commit the tick."""
        n_in, n_t, n_q = self._lower.shape[0], self._task_q.shape[0], self.system.n_q
        (_, _, _, _, _, _, _, _, _, _, _, o_res, o_qdd, o_tr, o_h, o_g, o_sol, o_gain, o_tg, o_new,
         _) = self._offsets
        out = self._out
        hess = out[o_h:o_g].reshape(n_in, n_in)
        u = normal_equations_bvls(hess, out[o_g:o_sol], self._lower, self._upper)
        if u is None:
            return _kn.NOT_DEFINITE
        out[:n_in] = u
        _kn.finish_task(out[o_sol:o_gain].reshape(n_q, n_in + 1), out[o_gain:o_tg].reshape(n_t, n_in + 1),
                        out[o_tg:o_new], out[:n_in], out[o_qdd:o_tr], out[o_tr:o_h])
        out[o_res + 1] = 100
        _kn.tip_commit(self._cfg, self._is_force, dt, n_q, self._state, out, self._forces)
        return 100

    def _held(self, status: int) -> ControlOutput:
        """The output of a tick the model could not compute: the previous pressures, flagged."""
        n_t = self._task_q.shape[0]
        message = tick_failure(status)
        cm_err = np.zeros(0) if self._cm_rows is None or self._cm is None else self._cm_rows @ self._p_prev - self._cm
        last = self._last
        sent = self.path.last_command
        held = (self._p_prev if sent is None else sent).copy()
        return ControlOutput(pressures=held, saturated=False if last is None else last.saturated,
                             feasible=False, residual=math.inf, error=np.zeros(n_t) if last is None else last.error,
                             demand=np.zeros(n_t), integral=self._integral.copy(),
                             force_command=self._forces[:3].copy(), common_mode_error=cm_err, held=True,
                             message=message)

    def _node_array(self, value: ArrayLike, name: str) -> Array:
        """A per-node array flattened to (3 n_nodes,) from (3,) (one node) or (n_nodes, 3), or ConfigError."""
        n_nodes = len(self.nodes)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            msg = f'`{name}` must be an array of numbers, got {value!r}'
            raise ConfigError(msg) from None
        if arr.shape != (3,) and arr.shape != (n_nodes, 3):
            msg = f'`{name}` must be a finite array of shape (3,) or ({n_nodes}, 3), got shape {arr.shape}'
            raise ConfigError(msg)
        if arr.size != 3 * n_nodes or not math.isfinite(float(arr.sum())):
            msg = f'`{name}` must be a finite array of shape (3,) or ({n_nodes}, 3), got {arr.tolist()}'
            raise ConfigError(msg)
        return arr.reshape(-1)
