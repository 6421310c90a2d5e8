"""Test plants and the closed-loop runner: a lagged Ritz plant, off-nominal arms, the circle reference."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.control._validation import check_positive
from flop_ros.model.control.configuration import ConfigurationController
from flop_ros.model.control.tip import TipController
from flop_ros.model.dynamics import DynamicsError, RitzDynamics
from flop_ros.model.errors import ConfigError
from flop_ros.model.manipulator import Manipulator, as_vector3
from flop_ros.model.params import ModuleParams

Array = NDArray[np.float64]


class LaggedPlant:
    """The Ritz dynamics (production ROS2 stepper) behind a first-order pressure lag: the test plant.

    p_applied' = (p_command - p_applied) / lag, discretised exactly over each step (lag 0: no lag).

    Args:
        robot: the plant's arm (possibly off-nominal, see `make_plant`).
        pressure_lag: time constant of the pressure lag [s].
        points_per_module: series points per module.
        shear: the sheared model (`RitzDynamics` shear=True), e.g. with 5 points per module.

    Attributes:
        dynamics: the `RitzDynamics` stepper.
        applied: pressures applied to the arm now, shape (3 n_modules,) [Pa].
    """

    def __init__(self, robot: Manipulator, pressure_lag: float = 0.0, points_per_module: int = 3,
                 shear: bool = False) -> None:
        check_positive('pressure_lag', pressure_lag)
        self.robot = robot
        self.pressure_lag = float(pressure_lag)
        self.dynamics = RitzDynamics(robot, points_per_module, shear=shear)
        system = self.dynamics.system
        self._tip = system.tip_slice
        self.applied = np.zeros(3 * system.n_modules)

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.dynamics.t

    @property
    def q(self) -> Array:
        """Generalised coordinates, shape (n_q,) [m]."""
        return self.dynamics.q

    @property
    def v(self) -> Array:
        """Their rates, shape (n_q,) [m/s]."""
        return self.dynamics.v

    @property
    def tip_position(self) -> Array:
        """Tip node (`Series.node_index` of the last module's last node), shape (3,) [m]."""
        return self.dynamics.q[self._tip]

    def settle(self, pressures: ArrayLike, tip_force: ArrayLike = (0.0, 0.0, 0.0),
               tip_torque: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Put the arm at rest in the equilibrium for constant inputs (applied pressures = `pressures`).

        Raises:
            DynamicsError: the equilibrium did not converge.
        """
        eq = self.dynamics.equilibrium(pressures, tip_force, tip_torque)
        if not eq.converged:
            msg = f'no equilibrium for the initial inputs: {eq.message}'
            raise DynamicsError(msg)
        self.dynamics.reset(eq.q)
        self.applied = self.dynamics.system.pressures_vector(pressures).copy()

    def step(self, dt: float, pressures: ArrayLike, tip_force: ArrayLike = (0.0, 0.0, 0.0),
             tip_torque: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Advance by dt [s]: the lag moves the applied pressures toward the command, then the arm steps.

        Raises:
            ConfigError: a malformed or non-finite argument (named); nothing is changed.
        """
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) or \
                not (math.isfinite(dt) and dt > 0.0):
            msg = f'`dt` must be a finite positive time [s], got {dt!r}'
            raise ConfigError(msg)
        cmd = self.dynamics.system.pressures_vector(pressures)
        force, torque = as_vector3(tip_force, 'tip_force'), as_vector3(tip_torque, 'tip_torque')
        if self.pressure_lag > 0.0:
            applied = self.applied + (1.0 - math.exp(-dt / self.pressure_lag)) * (cmd - self.applied)
        else:
            applied = cmd.copy()
        self.dynamics.step(dt, applied, force, torque)
        self.applied = applied


def off_nominal_robot(module: ModuleParams | None = None, n_modules: int = 1, youngs_scale: float = 1.0,
                      tip_mass_scale: float = 1.0, gravity: ArrayLike = (0.0, 0.0, 9.81)) -> Manipulator:
    """An arm of `n_modules` copies of `module` (Table I default) with E and the tip mass scaled."""
    base = ModuleParams.stiff_flop() if module is None else module
    mod = replace(base, youngs_modulus=base.youngs_modulus * youngs_scale, tip_mass=base.tip_mass * tip_mass_scale)
    return Manipulator([mod] * n_modules, gravity=gravity)


def make_plant(youngs_scale: float = 1.0, tip_mass_scale: float = 1.0, pressure_lag: float = 0.0,
               module: ModuleParams | None = None, n_modules: int = 1, points_per_module: int = 3,
               shear: bool = False) -> LaggedPlant:
    """A test plant: E * youngs_scale, tip_mass * tip_mass_scale, a pressure lag [s], either kinematic form."""
    return LaggedPlant(off_nominal_robot(module, n_modules, youngs_scale, tip_mass_scale), pressure_lag,
                       points_per_module, shear)


@dataclass(frozen=True)
class CircleReference:
    """A horizontal circle x = c + r(t) (cos w t, sin w t, 0), the radius ramped in smoothly.

    r(t) = radius * s(t / ramp) with the quintic smoothstep s (zero velocity and acceleration at both
    ends), so the reference starts at the centre at rest and has exact derivatives.

    Attributes:
        center: centre in `flop_base` [m], shape (3,) (z is ignored when z is not commanded).
        radius: [m].
        period: [s].
        ramp: duration of the radius ramp [s].
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 5e-3
    period: float = 3.0
    ramp: float = 1.0

    def __call__(self, t: float) -> tuple[Array, Array, Array]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at time t [s], each shape (3,)."""
        w = 2.0 * math.pi / self.period
        if self.ramp > 0.0 and t < self.ramp:
            s = max(t, 0.0) / self.ramp
            r = self.radius * (10 * s**3 - 15 * s**4 + 6 * s**5)
            dr = self.radius * (30 * s**2 - 60 * s**3 + 30 * s**4) / self.ramp
            ddr = self.radius * (60 * s - 180 * s**2 + 120 * s**3) / self.ramp**2
        else:
            r, dr, ddr = self.radius, 0.0, 0.0
        c, s_ = math.cos(w * t), math.sin(w * t)
        u, u_perp = np.array([c, s_, 0.0]), np.array([-s_, c, 0.0])
        pos = np.asarray(self.center, dtype=float) + r * u
        vel = dr * u + r * w * u_perp
        acc = ddr * u + 2.0 * dr * w * u_perp - r * w * w * u
        return pos, vel, acc


@dataclass
class ClosedLoopRun:
    """Samples of a closed-loop run (`run_tip_tracking`), one per tick.

    Attributes:
        t: [s], shape (T,); tip: plant tip [m], shape (T, 3); reference: [m], shape (T, 3);
        command: commanded pressures [Pa], shape (T, n_in); feasible, saturated: per tick (bool);
        tick_time: wall time of each controller update [s], shape (T,); status: 'finished' or the failure.
    """

    t: Array
    tip: Array
    reference: Array
    command: Array
    feasible: NDArray[np.bool_]
    saturated: NDArray[np.bool_]
    tick_time: Array
    status: str = 'finished'
    extra: dict[str, Array] = field(default_factory=dict)


def run_tip_tracking(plant: LaggedPlant, controller: TipController | ConfigurationController,
                     reference: Callable[[float], tuple[Array, Array | None, Array | None]], duration: float,
                     dt: float = 1e-3, initial_pressures: ArrayLike | None = None,
                     tip_force: Callable[[float], ArrayLike] | None = None) -> ClosedLoopRun:
    """Run the controller at 1/dt against the plant, both from rest in the equilibrium of `initial_pressures`.

    Args:
        plant: the plant (its state is reset to the equilibrium).
        controller: the controller (reset here).
        reference: t -> (position, velocity or None, acceleration or None) of the controlled node
            (the first node of a multi-node task: the reference of each sample).
        duration: [s].
        dt: controller period = plant step [s].
        initial_pressures: start pressures [Pa] (default: the controller's common mode or mid-range).
        tip_force: t -> external tip force on the plant [N] (unknown to the controller).

    Returns:
        The samples, with the plant's controlled nodes in extra['nodes'], shape (T, n_nodes, 3) [m], and
        the held controller ticks in extra['held'] (T,) (`ControlOutput.held`); a plant failure ends
        the run early with status set.
    """
    n_steps = int(round(duration / dt))
    p0 = controller._p_ref.copy() if initial_pressures is None else controller.system.pressures_vector(
        initial_pressures)
    f0 = np.zeros(3) if tip_force is None else np.asarray(tip_force(0.0), dtype=float)
    plant.settle(p0, f0)
    controller.reset(p0)
    n_in = p0.shape[0]
    ts, tips, refs = np.zeros(n_steps), np.zeros((n_steps, 3)), np.zeros((n_steps, 3))
    cmds, feas, sat, tick = np.zeros((n_steps, n_in)), np.zeros(n_steps, bool), np.zeros(n_steps, bool), \
        np.zeros(n_steps)
    nodes = np.zeros((n_steps, len(controller.nodes), 3))
    held = np.zeros(n_steps, bool)
    status, done = 'finished', 0
    for i in range(n_steps):
        t = i * dt
        pos, vel, acc = reference(t)
        c0 = time.perf_counter()
        out = controller.update(t, plant.q, plant.v, pos, vel, acc)
        tick[i] = time.perf_counter() - c0
        held[i] = out.held
        ts[i], tips[i], refs[i], cmds[i], feas[i], sat[i] = t, plant.tip_position, pos, out.pressures, \
            out.feasible, out.saturated
        q_now = plant.q
        nodes[i] = [q_now[sl] for sl in controller.nodes]
        done = i + 1
        plant.step(dt, out.pressures, (0.0, 0.0, 0.0) if tip_force is None else tip_force(t))
        if plant.dynamics.status == 'failed' or not np.all(np.abs(plant.q) < 1.0):
            status = f'plant failed at t = {t:.3f} s: {plant.dynamics.message or "diverged"}'
            break
    return ClosedLoopRun(t=ts[:done], tip=tips[:done], reference=refs[:done], command=cmds[:done],
                         feasible=feas[:done], saturated=sat[:done], tick_time=tick[:done], status=status,
                         extra={'nodes': nodes[:done], 'held': held[:done]})


@dataclass
class TimedRun:
    """Samples of `run_timed_loop`, one per control period.

    Attributes:
        t: [s], shape (T,); tip: plant tip [m], shape (T, 3); command: [Pa], shape (T, n_in);
        feasible, saturated: per tick (bool); disturbance: the law's tip-force estimate [N], shape (T, 3);
        status: 'finished' or the plant's failure.
    """

    t: Array
    tip: Array
    command: Array
    feasible: NDArray[np.bool_]
    saturated: NDArray[np.bool_]
    disturbance: Array
    status: str = 'finished'


def run_timed_loop(dynamics: RitzDynamics, controller: TipController, setpoint: ArrayLike, duration: float,
                   period: float = 4e-3, plant_step: float = 1e-3, actuator_time_constant: float = 0.01,
                   delay_periods: int = 0, initial_pressures: ArrayLike | None = None,
                   tip_force: Callable[[float], ArrayLike] | None = None) -> TimedRun:
    """The driver's loop without ROS: a held setpoint, the command of a state applied `delay_periods` later.

    The plant steps `plant_step` at a time behind the first-order actuator lag (as `stiff_flop_driver`),
    the controller acts once a `period` on the state at its start; delay_periods 0 is lockstep (the
    command of the state at t_k acts over [t_k, t_k+1]), 1 a real-time loop whose commands arrive a
    period late. The plant starts at rest in the equilibrium of `initial_pressures` (default the
    controller's reference pressures) and `tip_force` (t -> [N]) loads it, unknown to the controller.
    """
    sub = int(round(period / plant_step))
    if sub < 1 or not math.isclose(sub * plant_step, period, rel_tol=1e-9):
        msg = f'`period` ({period!r} s) must be a whole number of `plant_step` ({plant_step!r} s)'
        raise ConfigError(msg)
    check_positive('actuator_time_constant', actuator_time_constant)
    p0 = controller._p_ref.copy() if initial_pressures is None else controller.system.pressures_vector(
        initial_pressures)
    load = (lambda _t: (0.0, 0.0, 0.0)) if tip_force is None else tip_force
    eq = dynamics.equilibrium(p0, load(0.0))
    if not eq.converged:
        msg = f'no equilibrium for the initial inputs: {eq.message}'
        raise DynamicsError(msg)
    dynamics.reset(eq.q)
    controller.reset(p0)
    lag = 1.0 if actuator_time_constant == 0.0 else -math.expm1(-plant_step / actuator_time_constant)
    applied, queue = p0.copy(), [p0.copy() for _ in range(delay_periods)]
    n = int(round(duration / period))
    n_in = p0.shape[0]
    ts, tips, cmds, dist = np.zeros(n), np.zeros((n, 3)), np.zeros((n, n_in)), np.zeros((n, 3))
    feas, sat = np.zeros(n, bool), np.zeros(n, bool)
    tip, status, done = dynamics.system.tip_slice, 'finished', 0
    for k in range(n):
        t = k * period
        out = controller.update(t, dynamics.q, dynamics.v, setpoint)
        ts[k], tips[k], cmds[k], dist[k], feas[k], sat[k] = t, dynamics.q[tip], out.pressures, out.disturbance, \
            out.feasible, out.saturated
        done = k + 1
        queue.append(out.pressures.copy())
        command = queue.pop(0)
        force = load(t)
        try:
            for _ in range(sub):
                applied = applied + lag * (command - applied)
                dynamics.step(plant_step, applied, force)
        except DynamicsError as err:
            status = f'plant failed at t = {t:.3f} s: {err}'
            break
    return TimedRun(t=ts[:done], tip=tips[:done], command=cmds[:done], feasible=feas[:done], saturated=sat[:done],
                    disturbance=dist[:done], status=status)


def load_step_response(run: TimedRun, setpoint: ArrayLike, t_step: float, band: float = 1e-4) -> tuple[float, float]:
    """(peak lateral deviation from `setpoint` after t_step [m], time from t_step until it stays within band [s])."""
    sp = np.asarray(setpoint, dtype=float)
    after = run.t >= t_step - 1e-12
    dev = np.linalg.norm((run.tip[after] - sp)[:, :2], axis=1)
    if dev.size == 0:
        return math.nan, math.nan
    outside = np.flatnonzero(dev > band)
    period = float(run.t[1] - run.t[0]) if run.t.size > 1 else 0.0
    settle = 0.0 if outside.size == 0 else float(run.t[after][outside[-1]] - t_step + period)
    return float(dev.max()), settle


def lateral_spread(run: TimedRun, window: float = 1.0) -> float:
    """Largest x or y peak-to-peak of the tip over the run's last `window` [s] [m]."""
    last = run.tip[run.t >= run.t[-1] - window + 1e-12]
    return float(np.ptp(last[:, :2], axis=0).max())
