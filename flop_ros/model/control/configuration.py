"""Configuration control of a mid point or a junction, quasi-statically through the tip task."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.control._validation import check_positive, finite_time, vec3
from flop_ros.model.control.filters import prefilter
from flop_ros.model.control.linearisation import transmission_zeros
from flop_ros.model.control.tip import ControllerParams, ControlOutput, TipController
from flop_ros.model.dynamics import Damping
from flop_ros.model.errors import ConfigError
from flop_ros.model.manipulator import Manipulator

Array = NDArray[np.float64]

@dataclass(frozen=True)
class ConfigurationParams:
    """Parameters of `ConfigurationController` (SI units).

    Attributes:
        node: (module, node) of the controlled point, as `ControllerParams.node` (default (0, 1), the
            first module's mid point; (0, 2) is the junction of a two-module arm).
        outer_gain: bandwidth of the integral on the node error [1/s]: well below the inner task's
            poles (50 rad/s) and the node's smallest right-half-plane zero z (the constructor refuses
            more than z / 10). None: min(10, z / 15) (one module's mid point 9.4 1/s, the first mid
            point of two modules 1.9 1/s; 6.2 1/s there was measured to ring up).
        inner: the inner tip task's parameters (`TipController`, `node` None, position mode). Its
            axes are the node's commanded axes, its reference filter the node setpoint's prefilter.
            None: `ControllerParams()` (model at E 0.95) for a node of the last module, else
            `ControllerParams(model_youngs_scale=0.8)`; shared bending is forced on for a node
            proximal to the last module (see `ConfigurationController`).
    """

    node: tuple[int, int] = (0, 1)
    outer_gain: float | None = None
    inner: ControllerParams | None = None

    def __post_init__(self) -> None:
        if self.outer_gain is not None:
            check_positive('outer_gain', self.outer_gain, allow_zero=False)
        if self.inner is not None and (self.inner.node is not None or self.inner.mode != 'position'):
            msg = 'the inner task of configuration control is the tip: leave `inner.node` None, mode position'
            raise ConfigError(msg)


class ConfigurationController:
    """Configuration control (Sec. IV: "changing A1 to control ... any other intermediate point"), quasi-static.

    Exact inversion of a mid point is impossible: the generalised pressure force on a mid node points
    against its static deflection (Eq. 22 shape functions: a module's uniform pressure moment loads
    its mid node with -8/l and its tip with +4/l per unit moment, while statically the mid point
    moves a quarter of the tip's way), so the task has a real right-half-plane zero and Eq. 23
    with A1 = the node's rows makes the free coordinates diverge (Table I, 75 kPa common mode: one
    module's mid point +147 rad/s, i.e. e^(147 t); two modules: the first mid point +58 rad/s, the
    junction +621 and +711 rad/s per axis, a real pair, so the static gain keeps its sign;
    `TipController` refuses them all). A zero at z bounds the bandwidth of any controller of that
    point to about z / 2, not the positions it can reach: statically each mid point in the
    workspace belongs to one shape of its module.

    So the task rows of Eq. 23 go on the tip, a minimum-phase output y that fixes the node
    statically, and the node setpoint is mapped onto y through the model's static gain at the reference
    equilibrium, S = (C_y K^-1 C_p P)(C_node K^-1 C_p P)^-1 (`TaskLinearisation.static_gain`, P the
    inner task's pressure directions), with an integral on the node error for the model mismatch
    and the nonlinearity of the map:

        y_ref = y_eq + S (x_ref - x_eq + outer_gain int(x_ref - x_node) dt),

    S x_ref_dot and S x_ref_ddot being y's reference derivatives. The node error then decays at
    `outer_gain` and a slow path is tracked quasi-statically. The inner task:

    - a node of the last module: the tip (x, y plus the common mode; S = 4.04 I for one module's
      mid point: it moves a quarter of the tip's way), the inner model at E * 0.95 by default: with
      the nominal model an E -10 % plant bursts into the bounds after ~5 s of the circle (1.3 mm, as
      the tip task's own bench row, 2.4 mm), with 0.95 it stays at 0.012 mm RMS; the 20 ms lag
      rows are unaffected (with 0.9 the lag's 71 rad/s pair crosses to +0.4 1/s, linearised);
    - a node of a proximal module: the tip with shared bending (`ControllerParams.shared_bending`:
      every module takes module 0's differential pressures), which makes module 0 bend (the least
      norm split of the plain tip task bends the last module: S = 2760 for the first mid point, and
      a zero at +1.8 rad/s). Two modules: S = 18.4 for the first mid point, 4.41 for the junction;
      slowest node zeros +28.1 / +37.8 rad/s, so the outer gain defaults to 1.9 / 2.5 1/s. The inner model
      is E * 0.8 by default: a model stiffer than the plant leaves negative stiffness (the plain tip
      task with the nominal model against an E -10 % plant: closed-loop poles +17 +- 49j 1/s,
      linearised, a 1.6 mm limit cycle on the 5 mm circle), and with a matched model the junction
      drifted by 0.7 mm over seconds after a 1 mm step; E * 0.8 settled for plants at E 0.9-1.1.
      No two-module tip task survives a 20 ms pressure lag at the 50 rad/s gains (the arm's first
      lateral mode, 23 rad/s and nearly undamped, goes unstable: +5 +- 28j 1/s, linearised).

    Args:
        robot: the nominal arm (the inner controller's model, with its `model_youngs_scale`).
        params: the node, the outer gain and the inner task.
        points_per_module: series points per module of the model.
        damping: damping reading of the model.

    Attributes:
        inner: the inner tip controller.
        system: its model.
        nodes: [slice of q of the controlled node].
        static_map: S, shape (n_axes, n_axes) [m/m].
        outer_gain: the outer integral's gain in use [1/s].
        node_zeros: transmission zeros of the node's own task [rad/s], largest real part first.

    Raises:
        ConfigError: bad parameters, a node the inner task cannot move statically, or an outer gain
            above a tenth of the node's smallest right-half-plane zero.
    """

    def __init__(self, robot: Manipulator, params: ConfigurationParams | None = None, points_per_module: int = 3,
                 damping: Damping = 'lumped', shear: bool = False) -> None:
        self.params = ConfigurationParams() if params is None else params
        module, node = self.params.node
        n_mod = len(robot.modules)
        if not (0 <= module < n_mod and 1 <= node <= points_per_module - 1):
            msg = (f'`node` must be (module in [0, {n_mod - 1}], node in [1, {points_per_module - 1}]), '
                   f'got {self.params.node}')
            raise ConfigError(msg)
        inner = self.params.inner
        if module < n_mod - 1:
            inner = replace(ControllerParams(model_youngs_scale=0.8) if inner is None else inner, shared_bending=True)
        elif inner is None:
            inner = ControllerParams()
        self.inner = TipController(robot, inner, points_per_module, damping, shear)
        self.system = self.inner.system
        lin = self.inner.linearisation
        if lin is None:
            msg = 'no equilibrium for the reference pressures: cannot map the node onto the inner task'
            raise ConfigError(msg)
        self.nodes = [self.system.series.node_index(module, node)]
        self._axes = self.inner._axes
        rows = np.zeros((len(self._axes), self.system.n_q))
        rows[np.arange(len(self._axes)), self.nodes[0].start + self._axes] = 1.0
        g_node, g_inner = lin.static_gain(rows), lin.static_gain(self.inner._task_rows)
        if np.linalg.cond(g_node) > 1e6:
            msg = f'node {self.params.node} does not move statically under the inner task\'s pressures'
            raise ConfigError(msg)
        self.static_map = g_inner @ np.linalg.inv(g_node)
        self.node_zeros = transmission_zeros(lin, rows)
        rhp = self.node_zeros.real[self.node_zeros.real > 1e-3 * np.abs(self.node_zeros)]
        slowest = float(np.min(rhp)) if rhp.size else math.inf
        self.outer_gain = min(10.0, slowest / 15.0) if self.params.outer_gain is None else self.params.outer_gain
        if self.outer_gain > 0.1 * slowest:
            msg = (f'`outer_gain` {self.outer_gain:g} 1/s must stay below a tenth of the node\'s '
                   f'right-half-plane zero {slowest:.3g} rad/s')
            raise ConfigError(msg)
        self._x_eq = lin.q[self.nodes[0]][self._axes]
        self._y_eq = self.inner._task_rows @ lin.q
        self._p_ref = self.inner._p_ref
        self.reset()

    def reset(self, pressures: ArrayLike | None = None) -> None:
        """Clear the node integral, the prefilter and the inner controller (seeded with `pressures` [Pa])."""
        self.inner.reset(pressures)
        self._integral = np.zeros(len(self._axes))
        self._t: float | None = None
        self._ref_state: Array | None = None

    def update(self, t: float, q: ArrayLike, v: ArrayLike, setpoint: ArrayLike,
               setpoint_velocity: ArrayLike | None = None, setpoint_acceleration: ArrayLike | None = None, *,
               tip_force: ArrayLike | None = None, tip_torque: ArrayLike | None = None) -> ControlOutput:
        """One tick: the node setpoint [m] (shape (3,), axes not commanded ignored) and its derivatives.

        Returns:
            The inner tick's output with `error` and `integral` of the node (shape (n_axes,)); a held
            inner tick (`ControlOutput.held`) leaves this controller's state unchanged too.

        Raises:
            ConfigError: a malformed argument (named; the state is unchanged).
        """
        t = finite_time(t)
        q_arr = self.system.validated_state(q, 'q')
        v_arr = self.system.validated_state(v, 'v')
        sp = vec3(setpoint, 'setpoint')
        sp_v = None if setpoint_velocity is None else vec3(setpoint_velocity, 'setpoint_velocity')
        sp_a = None if setpoint_acceleration is None else vec3(setpoint_acceleration, 'setpoint_acceleration')
        if sp_v is None and sp_a is not None:
            sp_v = np.zeros(3)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        ref_state, x_r, v_r, a_r = prefilter(self._ref_state, dt, sp, sp_v, sp_a, self.inner.params.reference_filter)
        ax, s_map = self._axes, self.static_map
        e = x_r[ax] - q_arr[self.nodes[0]][ax]
        y_ref, y_v, y_a = np.zeros(3), np.zeros(3), np.zeros(3)
        y_ref[ax] = self._y_eq + s_map @ (x_r[ax] - self._x_eq + self.outer_gain * self._integral)
        y_v[ax], y_a[ax] = s_map @ v_r[ax], s_map @ a_r[ax]
        out = self.inner.update(t, q_arr, v_arr, y_ref, y_v, y_a, tip_force=tip_force, tip_torque=tip_torque)
        if out.held:
            return replace(out, error=e, integral=self._integral.copy())
        self._t, self._ref_state = t, ref_state
        if dt > 0.0 and out.feasible:  # anti-windup as the inner task: frozen while infeasible
            self._integral = self._integral + dt * e
        return replace(out, error=e, integral=self._integral.copy())
