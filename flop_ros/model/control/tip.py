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
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.control._validation import axes_indices, check_positive, vec3
from flop_ros.model.control.augmented import ModelTerms
from flop_ros.model.control.bounded import bounded_task_solve
from flop_ros.model.control.filters import prefilter
from flop_ros.model.control.linearisation import TaskLinearisation, transmission_zeros
from flop_ros.model.dynamics import RitzDynamics, RitzSystem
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

    def __post_init__(self) -> None:
        for name in ('kp', 'kd', 'ki', 'common_mode_weight', 'regularization', 'velocity_filter',
                     'reference_filter', 'tracking_time', 'integral_limit', 'feasibility_tol', 'force_kp',
                     'force_ki', 'contact_kp', 'contact_kd'):
            check_positive(name, getattr(self, name))
        check_positive('model_youngs_scale', self.model_youngs_scale, allow_zero=False)
        for name in ('p_min', 'p_max'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                msg = f'`{name}` must be a finite pressure [Pa], got {value!r}'
                raise ConfigError(msg)
        if not self.p_min < self.p_max:
            msg = f'`p_min` ({self.p_min}) must be below `p_max` ({self.p_max})'
            raise ConfigError(msg)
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
        feasible: the demanded task acceleration was met within the bounds (residual <= tolerance).
        residual: task residual |A1 q_ddot - b| [m/s^2].
        error: position error x_ref - x on the commanded axes, node by node, shape (n_nodes n_axes,) [m].
        demand: demanded task acceleration b, shape (n_nodes n_axes,) [m/s^2].
        integral: the error integral, shape (n_nodes n_axes,) [m s].
        force_command: tip force used by the model ('force' mode: setpoint + PI), shape (3,) [N].
        common_mode_error: mean(p_k) - c_k per module, shape (n_modules,) [Pa] (empty without the rows).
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


class TipController:
    """Eq. 23 tip-position / configuration / tip-force control with bounded pressures.

    Every tick (`update`) evaluates the nominal model (its own `RitzSystem`) at the measured state,
    M(q), h(q, v) and C_p(q) by exact differences, builds the desired acceleration of the controlled
    node a_des = a_ref + kd e_dot + kp e + ki int(e) (feedback linearisation plus PID, the paper's
    B = rho_tip,tt + pid) and solves the task rows with bounded pressures (`bounded_task_solve`):
    x, y of the node plus the common-mode rows by default. The integral is frozen while the task is
    infeasible (anti-windup), so a setpoint outside the workspace leaves no wound-up integral behind.

    Args:
        robot: the nominal arm (the controller's model).
        params: gains, bounds and options.
        points_per_module: series points per module of the model (3, 4 or 5).
        damping: damping reading of the model ('lumped' default).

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
                 damping: Literal['lumped', 'distributed'] = 'lumped') -> None:
        self.params = ControllerParams() if params is None else params
        scale = self.params.model_youngs_scale
        model = robot if scale == 1.0 else Manipulator(
            [replace(m, youngs_modulus=m.youngs_modulus * scale) for m in robot.modules], gravity=robot.gravity,
            stretch_softening=robot.stretch_softening)
        self.system = RitzSystem(model, points_per_module, damping=damping)
        self.terms = ModelTerms(self.system)
        par, system = self.params, self.system
        n_mod = system.n_modules
        pairs: list[tuple[int, int]]
        if par.node is None:
            pairs = [(n_mod - 1, points_per_module - 1)]
        elif len(par.node) == 2 and all(isinstance(x, (int, np.integer)) for x in par.node):
            pairs = [(int(par.node[0]), int(par.node[1]))]  # type: ignore[arg-type]
        else:
            pairs = [(int(m), int(n)) for m, n in par.node]  # type: ignore[misc]
        for module, node in pairs:
            if not (0 <= module < n_mod and 1 <= node <= points_per_module - 1):
                msg = (f'`node` must be (module in [0, {n_mod - 1}], node in [1, {points_per_module - 1}]) or a '
                       f'tuple of such pairs, got {par.node}')
                raise ConfigError(msg)
        self.nodes = [system.series.node_index(m, n) for m, n in pairs]
        self._axes = axes_indices(par.axes, 'axes')
        if par.mode == 'force' and self.nodes != [self.terms.tip]:
            msg = 'force mode controls the tip: leave `node` at None (the tip)'
            raise ConfigError(msg)
        self._force_axes = axes_indices(par.force_axes, 'force_axes') if par.mode == 'force' else \
            np.zeros(0, dtype=np.intp)
        self._is_force_axis = np.tile(np.isin(self._axes, self._force_axes), len(self.nodes))
        n_in = 3 * n_mod
        task_index = np.array([sl.start + a for sl in self.nodes for a in self._axes], dtype=np.intp)
        self._task_rows = np.zeros((len(task_index), system.n_q))
        self._task_rows[np.arange(len(task_index)), task_index] = 1.0
        self._lower, self._upper = np.full(n_in, par.p_min), np.full(n_in, par.p_max)
        if par.common_mode is None:
            self._cm_rows, self._cm = None, None
            self._p_ref = 0.5 * (self._lower + self._upper)
        else:
            cm = np.broadcast_to(np.asarray(par.common_mode, dtype=float), (n_mod,)).copy()
            if np.any(cm < par.p_min) or np.any(cm > par.p_max):
                msg = f'`common_mode` {cm.tolist()} must lie in [p_min, p_max]'
                raise ConfigError(msg)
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
        dyn = RitzDynamics(system.robot, system.points_per_module, damping=system.damping)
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

    def reset(self, pressures: ArrayLike | None = None) -> None:
        """Clear the integrals, filters and the warm start (optionally seeding it with `pressures` [Pa])."""
        self._integral = np.zeros(self._task_rows.shape[0])
        self._force_integral = np.zeros(3)
        self._t: float | None = None
        self._v_filt: Array | None = None
        self._ref_state: Array | None = None  # (x, v) of the reference prefilter, shape (2, n_nodes, 3)
        self._p_prev = self._p_ref.copy() if pressures is None else self.system.pressures_vector(pressures)

    def _reference(self, dt: float, setpoint: Array, velocity: Array | None,
                   acceleration: Array | None) -> tuple[Array, Array, Array]:
        """Reference position, velocity, acceleration of the node (prefiltered when derivatives are absent)."""
        self._ref_state, x, v, a = prefilter(self._ref_state, dt, setpoint, velocity, acceleration,
                                              self.params.reference_filter)
        return x, v, a

    def update(self, t: float, q: ArrayLike, v: ArrayLike, setpoint: ArrayLike,
               setpoint_velocity: ArrayLike | None = None, setpoint_acceleration: ArrayLike | None = None, *,
               tip_force: ArrayLike | None = None, tip_torque: ArrayLike | None = None,
               force_setpoint: ArrayLike | None = None, measured_force: ArrayLike | None = None) -> ControlOutput:
        """One control tick at time t [s] with the measured state.

        Args:
            t: time [s] (the integrals use the difference to the previous call).
            q, v: measured state, shape (n_q,) [m], [m/s].
            setpoint: desired position of the controlled node in `flop_base`, shape (3,) [m], or
                (n_nodes, 3) for several nodes (components not in `axes` are ignored).
            setpoint_velocity, setpoint_acceleration: its derivatives, same shape [m/s], [m/s^2];
                without them the reference prefilter makes them.
            tip_force: known (or estimated) external tip force the model compensates, shape (3,) [N].
            tip_torque: known external tip torque, shape (3,) [N m].
            force_setpoint: desired external tip force on the arm in `flop_base` ('force' mode), shape (3,) [N].
            measured_force: measured (or observed) external tip force ('force' mode), shape (3,) [N].

        Returns:
            The pressures and the solve's status.

        Raises:
            ConfigError: a malformed argument (the controller state is unchanged).
            DynamicsError: the model is undefined at q.
        """
        par, system = self.params, self.system
        q_arr, v_arr = system.validated_state(q, 'q'), system.validated_state(v, 'v')
        sp = self._node_array(setpoint, 'setpoint')
        sp_v = None if setpoint_velocity is None else self._node_array(setpoint_velocity, 'setpoint_velocity')
        sp_a = None if setpoint_acceleration is None else self._node_array(setpoint_acceleration,
                                                                             'setpoint_acceleration')
        f_known = np.zeros(3) if tip_force is None else vec3(tip_force, 'tip_force')
        tau = np.zeros(3) if tip_torque is None else vec3(tip_torque, 'tip_torque')
        f_sp = np.zeros(3) if force_setpoint is None else vec3(force_setpoint, 'force_setpoint')
        f_meas = None if measured_force is None else vec3(measured_force, 'measured_force')
        t = float(t)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t

        x_node = np.array([q_arr[sl] for sl in self.nodes])
        v_node = np.array([v_arr[sl] for sl in self.nodes])
        if par.velocity_filter > 0.0 and self._v_filt is not None and dt > 0.0:
            alpha = 1.0 - math.exp(-dt / par.velocity_filter)
            self._v_filt = self._v_filt + alpha * (v_node - self._v_filt)
        else:
            self._v_filt = v_node.copy()
        x_ref, v_ref, a_ref = self._reference(dt, sp, sp_v, sp_a)
        ax = self._axes
        e, e_dot = (x_ref - x_node)[:, ax].ravel(), (v_ref - self._v_filt)[:, ax].ravel()
        a_task = a_ref[:, ax].ravel()
        pid = par.kp * e + par.kd * e_dot + par.ki * self._integral
        demand = a_task + pid
        f_cmd = f_known.copy()
        if par.mode == 'force':
            fa, contact = self._force_axes, self._is_force_axis
            demand[contact] = (a_task + par.contact_kp * e + par.contact_kd * e_dot)[contact]
            f_err = np.zeros(3) if f_meas is None else (f_sp - f_meas)
            f_cmd[fa] = (f_sp + par.force_kp * f_err + par.force_ki * self._force_integral)[fa]

        terms = self.terms.at(q_arr, v_arr, None, f_cmd, tau, want_pressure=True)
        assert terms.pressure is not None
        cm_rows = self._cm_rows
        sol = bounded_task_solve(terms.mass, terms.h, terms.pressure, self._task_rows, demand, self._lower,
                                 self._upper, self._extra_rows, self._extra_rhs, par.common_mode_weight,
                                 par.regularization, self._p_ref, self._p_prev, par.feasibility_tol)
        p = sol.inputs
        self._p_prev = p.copy()

        # anti-windup: integrate only while the task is met; back-calculation also bleeds off the unmet part
        if dt > 0.0:
            if sol.feasible or par.anti_windup == 'none':
                self._integral = self._integral + dt * e
            elif par.anti_windup == 'back_calculation' and par.ki > 0.0:
                achieved = self._task_rows @ sol.acceleration
                self._integral = self._integral + dt * (achieved - demand) / (par.ki * par.tracking_time)
            if par.mode == 'force' and f_meas is not None and sol.feasible:
                self._force_integral = self._force_integral + dt * (f_sp - f_meas)
            if par.ki > 0.0:
                lim = par.integral_limit / par.ki
                self._integral = np.clip(self._integral, -lim, lim)
            if par.mode == 'force':
                self._integral[self._is_force_axis] = 0.0
        cm_err = np.zeros(0) if cm_rows is None or self._cm is None else cm_rows @ p - self._cm
        return ControlOutput(pressures=p.copy(), saturated=sol.saturated, feasible=sol.feasible,
                             residual=sol.residual, error=e, demand=demand, integral=self._integral.copy(),
                             force_command=f_cmd, common_mode_error=cm_err)


    def _node_array(self, value: ArrayLike, name: str) -> Array:
        """A per-node array of shape (n_nodes, 3) from (3,) (one node) or (n_nodes, 3), or ConfigError."""
        n_nodes = len(self.nodes)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            msg = f'`{name}` must be an array of numbers, got {value!r}'
            raise ConfigError(msg) from None
        if arr.shape == (3,) and n_nodes == 1:
            arr = arr[None, :]
        if arr.shape != (n_nodes, 3) or not np.all(np.isfinite(arr)):
            msg = f'`{name}` must be a finite array of shape (3,) or ({n_nodes}, 3), got shape {arr.shape}'
            raise ConfigError(msg)
        return arr
