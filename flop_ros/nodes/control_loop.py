"""The controller node's control law, without ROS: mode, setpoints and one tick (`flop_controller`).

The node (`flop_ros.nodes.controller`) converts messages and calls `ControlLoop`; this module picks
the Eq. 23 controller of the model layer for the mode and keeps what a tick needs between messages.

Modes:
- 'off': no command (other publishers, e.g. a scenario's pressure profile, drive the arm);
- 'position': `TipController`, the tip follows `tip_setpoint`;
- 'configuration': `ConfigurationController`, the node `configuration_node` (e.g. 'm0_mid') follows
  `tip_setpoint` (quasi-statically, through the tip task; mid points are non-minimum phase), on either
  kinematic form;
- 'force': `TipController` in force mode, the tip force along `force_axes` follows the force of
  `wrench_setpoint` (PI on `estimated_wrench` when it arrives), the other axes follow `tip_setpoint`.

z of a setpoint: with the default axes 'xy' the common-mode row mean(p_k) = `common_mode` holds the
height, so a setpoint's z is not commanded (ignored): the tip sits at the height the common-mode
pressure and the bend give, and the diagnostics report setpoint z - tip z as `setpoint_z_offset_mm`.
Axes 'xyz' drop the common-mode row and track z too (reachable only above the rest height, since
chambers only push). An unreachable setpoint is never turned into an out-of-bound pressure: the
bounded solve saturates, the tick reports `saturated` / not `feasible`, and the integral is frozen.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from flop_ros.model import ConfigError, RitzSystem
from flop_ros.model.control import (
    ConfigurationController,
    ConfigurationParams,
    ControllerParams,
    ControlOutput,
    TipController,
)

Array = NDArray[np.float64]
Mode = Literal['off', 'position', 'configuration', 'force']
MODES: tuple[str, ...] = ('off', 'position', 'configuration', 'force')
Law = TipController | ConfigurationController
_DEFAULTS = ControllerParams()
#: the driver's default actuator_time_constant [s], the lag the node's law inverts by default
SUITE_ACTUATOR_TIME_CONSTANT = 0.01
#: force mode's damping on the force axes at the node's 4 ms period [1/s]: the model layer's 1000 (tuned at
#: 1 kHz) gives kd T = 4 here, and the tip rings (4 mm peak to peak, the estimate swinging 0.7-1 N); 100: kd T = 0.4
NODE_CONTACT_KD = 100.0


@dataclass(frozen=True)
class ControlSettings:
    """What shapes the control law (the controller node's run-time parameters; SI units).

    Attributes:
        mode: one of MODES.
        axes: commanded components of the controlled point, 'xy' (with the common-mode row) or 'xyz'.
        kp, kd, ki: PID gains on the task error [1/s^2], [1/s], [1/s^3] (`ControllerParams`: three poles at
            50 rad/s; one set for lockstep, sim time and real time, docs/control.md).
        pressure_min, pressure_max: command bounds [Pa].
        common_mode: mean chamber pressure per module held with axes 'xy' [Pa].
        reference_filter: time constant of the setpoint prefilter [s] (0 = setpoints pass as given).
        model_youngs_scale: the controller's model E over the robot's [-] (`ControllerParams`).
        axial_damping: common-mode damping of the axial mode [Pa s/m] (`ControllerParams`; 0 by default).
        configuration_node: the point of configuration mode, a node name of the state ('m0_mid', 'm0_tip', ...).
        outer_gain: configuration mode's integral gain on the node error [1/s] (0 = automatic).
        force_axes: force-controlled tip components in force mode (a subset of `axes`).
        force_ki: integral gain on the force error [1/s] (force mode).
        contact_kd: damping injected on the force-controlled axes [1/s] (force mode).
        actuator_time_constant: the actuator lag the law inverts [s] (the driver's).
        command_delay: state-to-command delay the law predicts across [s] (the node: 0 in lockstep, a period
            otherwise).
        lag_compensation, disturbance_gain, common_mode_weight: `ControllerParams`.
    """

    mode: str = 'position'
    axes: str = _DEFAULTS.axes
    kp: float = _DEFAULTS.kp
    kd: float = _DEFAULTS.kd
    ki: float = _DEFAULTS.ki
    pressure_min: float = _DEFAULTS.p_min
    pressure_max: float = _DEFAULTS.p_max
    common_mode: float = 75e3
    reference_filter: float = 0.0
    model_youngs_scale: float = _DEFAULTS.model_youngs_scale
    axial_damping: float = 0.0
    configuration_node: str = 'm0_mid'
    outer_gain: float = 0.0
    force_axes: str = 'x'
    force_ki: float = _DEFAULTS.force_ki
    contact_kd: float = NODE_CONTACT_KD
    actuator_time_constant: float = SUITE_ACTUATOR_TIME_CONSTANT
    command_delay: float = 0.0
    lag_compensation: float = _DEFAULTS.lag_compensation
    disturbance_gain: float = 1.0
    common_mode_weight: float = 0.2
    error_limit: float = 1e-3

    def controller_params(self) -> ControllerParams:
        """The tip task's parameters (position and force mode, and configuration mode's inner task).

        Raises:
            ConfigError: inconsistent values (named).
        """
        return ControllerParams(
            kp=self.kp, kd=self.kd, ki=self.ki, p_min=self.pressure_min, p_max=self.pressure_max, axes=self.axes,
            common_mode=self.common_mode if self.axes == 'xy' else None, reference_filter=self.reference_filter,
            model_youngs_scale=self.model_youngs_scale, axial_damping=self.axial_damping,
            mode='force' if self.mode == 'force' else 'position',
            force_axes=self.force_axes if self.mode == 'force' else '', force_ki=self.force_ki,
            contact_kd=self.contact_kd, actuator_time_constant=self.actuator_time_constant,
            command_delay=self.command_delay, lag_compensation=self.lag_compensation,
            disturbance_gain=self.disturbance_gain, common_mode_weight=self.common_mode_weight,
            error_limit=self.error_limit)


def node_index(system: RitzSystem, name: str) -> tuple[int, int]:
    """(module, node) of a node name of the state ('m0_mid', 'm1_tip', 'm0_node2'), for `system`'s form.

    Raises:
        ConfigError: no node of that name (the message lists the names there are).
    """
    names = system.state_names()
    known = []
    for module in range(system.n_modules):
        for node in range(1, system.points_per_module):
            start = system.series.node_index(module, node).start
            node_name = names[start][:-2]  # 'm0_mid_x' -> 'm0_mid'
            known.append(node_name)
            if node_name == name:
                return module, node
    msg = f'`configuration_node` must be one of {known}, got {name!r}'
    raise ConfigError(msg)


def build_law(settings: ControlSettings, system: RitzSystem) -> Law | None:
    """The Eq. 23 controller for the settings' mode (None for 'off'), inverting `system`'s arm and form.

    Raises:
        ConfigError: settings the model layer refuses (the reason names the parameter).
    """
    if settings.mode not in MODES:
        msg = f'`mode` must be one of {list(MODES)}, got {settings.mode!r}'
        raise ConfigError(msg)
    node = node_index(system, settings.configuration_node)
    if settings.mode == 'off':
        return None
    robot, points, shear, damping = system.robot, system.points_per_module, system.shear, system.damping
    params = settings.controller_params()
    if settings.mode == 'configuration':
        outer = settings.outer_gain if settings.outer_gain > 0.0 else None
        law: Law = ConfigurationController(robot, ConfigurationParams(node=node, outer_gain=outer, inner=params),
                                           points, damping=damping, shear=shear)
    else:
        law = TipController(robot, params, points, damping=damping, shear=shear)
    # one tick now loads (or compiles) the law's kernels, so that its first real period is answered at once
    q = system.straight_q()
    law.update(0.0, q, np.zeros_like(q), q[law.nodes[0]])
    law.reset()
    return law


@dataclass(frozen=True)
class Tick:
    """One control tick: the command and what the diagnostics report.

    Attributes:
        pressures: the command [Pa], inside [pressure_min, pressure_max], shape (3 n_modules,).
        output: the model layer's tick (saturated, feasible, residual, error ...).
        point: the controlled point now [m], shape (3,).
        setpoint: its setpoint [m], shape (3,).
    """

    pressures: Array
    output: ControlOutput
    point: Array
    setpoint: Array

    @property
    def error_norm(self) -> float:
        """|setpoint - point| on the commanded axes [m]."""
        return float(np.linalg.norm(self.output.error))

    @property
    def z_offset(self) -> float:
        """Setpoint z - point z [m] (not commanded with axes 'xy')."""
        return float(self.setpoint[2] - self.point[2])


class ControlLoop:
    """The law of the current mode, its setpoints and the last command.

    Args:
        settings: the initial settings.
        system: the suite's model (`ModelConfig.system()`: the arm and kinematic form the driver integrates).

    Attributes:
        settings: the settings in use.
        law: the controller (None in mode 'off').
        setpoint: position setpoint of the controlled point [m] (None: hold the rest equilibrium).
        force_setpoint: tip force setpoint [N] (force mode).
        measured_force: the latest tip force estimate [N] (force mode's PI), None before one arrived.
    """

    def __init__(self, settings: ControlSettings, system: RitzSystem) -> None:
        self.system = system
        self.settings = settings
        self.law = build_law(settings, system)
        self.setpoint: Array | None = None
        self.force_setpoint = np.zeros(3)
        self.measured_force: Array | None = None
        self.last_pressures: Array | None = None
        self._q: Array | None = None

    def check(self, settings: ControlSettings) -> Law | None:
        """The law for new settings, built but not used yet (ConfigError explains a refusal)."""
        return build_law(settings, self.system)

    def use(self, settings: ControlSettings, law: Law | None) -> None:
        """Switch to a law built by `check`, seeded with the last command.

        A new mode (or configuration node) holds its point where the last state had it until the next
        setpoint arrives; other changes (gains, bounds) keep the setpoint.
        """
        new_point = settings.mode != self.settings.mode or settings.configuration_node != \
            self.settings.configuration_node
        self.settings, self.law = settings, law
        if law is None:
            self.measured_force = None
            return
        law.reset(self.last_pressures)
        if new_point:
            self.setpoint = None if self._q is None else self._point_of(law, self._q)

    @staticmethod
    def _point_of(law: Law, q: Array) -> Array:
        """The controlled point of law in q [m], shape (3,)."""
        out: Array = q[law.nodes[0]].copy()
        return out

    def rest_setpoint(self, law: Law) -> Array:
        """The controlled point at rest under the reference pressures [m] (the setpoint before one arrives)."""
        lin = (law.inner if isinstance(law, ConfigurationController) else law).linearisation
        if lin is None:
            msg = 'no equilibrium for the common-mode pressure: send a setpoint'
            raise ConfigError(msg)
        return self._point_of(law, lin.q)

    def tick(self, t: float, q: Array, v: Array) -> Tick | None:
        """One control period at time t [s] with the measured state (None in mode 'off').

        Raises:
            DynamicsError: the model is undefined at q (the loop's state is unchanged).
        """
        law = self.law
        self._q = q
        if law is None:
            return None
        point = self._point_of(law, q)
        setpoint = self.rest_setpoint(law) if self.setpoint is None else self.setpoint
        if isinstance(law, ConfigurationController):
            out = law.update(t, q, v, setpoint)
        elif self.settings.mode == 'force':
            out = law.update(t, q, v, setpoint, force_setpoint=self.force_setpoint,
                             measured_force=self.measured_force)
        else:
            out = law.update(t, q, v, setpoint)
        pressures = out.pressures
        if not np.all(np.isfinite(pressures)):
            msg = f'the control law returned non-finite pressures {pressures.tolist()}'
            raise ConfigError(msg)
        self.last_pressures = pressures
        return Tick(pressures=pressures, output=out, point=point, setpoint=setpoint)


class SetpointSchedule:
    """Setpoints that take effect at their stamps, so a trajectory can be sent ahead (deterministic in lockstep).

    A setpoint stamped t [ns] is due at the first tick at or after t; ties keep their arrival order.
    """

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, Array]] = []
        self._seq = 0

    def __len__(self) -> int:
        return len(self._heap)

    def add(self, t_ns: int, point: Array) -> None:
        """Queue point [m] for t_ns."""
        self._seq += 1
        heapq.heappush(self._heap, (t_ns, self._seq, point))

    def clear(self) -> None:
        """Forget every queued setpoint."""
        self._heap.clear()

    def due(self, t_ns: int) -> Array | None:
        """The latest setpoint due at t_ns (None if none became due); it and earlier ones leave the queue."""
        point = None
        while self._heap and self._heap[0][0] <= t_ns:
            point = heapq.heappop(self._heap)[2]
        return point
