"""The `model` backend: one closed loop on the model, the suite's lockstep period in Python.

Each control period does what the lockstep suite does, in the same order, with the same objects:
stiff_flop_driver's outputs of period k (state, tip_pose with its noise draw, applied_pressure,
applied_wrench), flop_observer's estimate of that tip with that period's applied pressure (a
`ForceObserver` sub-stepped by max_step), flop_controller's `ControlLoop` tick on the state with the
setpoint due (the control package's `TipController` / `ConfigurationController`), then the driver's
period: the due tip-load change, then rate/dt steps of the suite's `RitzDynamics` behind the
actuator lag under the held command (`DriverPlant`). No ROS, no messages: a run costs the model's
arithmetic only, so it is the fast backend; the `nodes` backend runs the same period through the
real nodes and topics, and the two give bit-identical samples
(test/sweep/test_execute.py::test_the_model_and_node_backends_give_the_same_metrics).
"""

from __future__ import annotations

import math
import time

import numpy as np

from flop_ros.model.control import ForceObserver
from flop_ros.model.dynamics import DynamicsError
from flop_ros.model.errors import ConfigError
from flop_ros.nodes.control_loop import ControlLoop
from flop_ros.nodes.observer import MAX_GAP as OBSERVER_MAX_GAP
from flop_ros.sweep.inputs import DT, NS_PER_S, RATE_HZ, RunInputs, schedule
from flop_ros.sweep.metrics import Samples


class RunTimeoutError(Exception):
    """A run exceeded its wall-time budget."""


class RunFailedError(Exception):
    """The run's model failed (the samples so far are kept)."""


class ObserverReplica:
    """flop_observer's `_observe` on one ForceObserver: one estimate per measured tip, sub-stepped by max_step."""

    def __init__(self, inputs: RunInputs) -> None:
        config = inputs.model_config()
        params = inputs.observer_params()
        self.max_step = params.max_step
        self.observer = ForceObserver(config.manipulator(), params, config.points_per_module,
                                      damping=config.damping, shear=config.shear)  # type: ignore[arg-type]
        self.observer.update(0.0, self.observer.q_hat[self.observer.tip], np.zeros(config.n_inputs))  # as the node
        self.observer.reset()
        self._t_ns: int | None = None
        self._origin_ns = 0

    def observe(self, t_ns: int, tip: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """The estimated tip force [N] for the tip [m] measured at t_ns under pressures p [Pa] (None: restarted)."""
        obs = self.observer
        try:
            if self._t_ns is None or not 0 <= t_ns - self._t_ns <= OBSERVER_MAX_GAP * 1e9:
                self._origin_ns = t_ns
                obs.reset(pressures=p)
                out = obs.update(0.0, tip, p)
            else:
                span_ns = t_ns - self._t_ns
                n_sub = max(1, math.ceil(span_ns * 1e-9 / self.max_step - 1e-9))
                for k in range(1, n_sub + 1):
                    out = obs.update((self._t_ns - self._origin_ns + span_ns * k // n_sub) * 1e-9, tip, p)
        except (DynamicsError, ConfigError):
            obs.reset(pressures=p)
            self._t_ns = None
            return None
        self._t_ns = t_ns
        force: np.ndarray = out.force
        return force


class DriverPlant:
    """stiff_flop_driver's plant without the node: the suite's `RitzDynamics` behind its actuator lag.

    The lag is the driver's discretisation, applied += (command - applied) (-expm1(-dt / tau)), and the
    model is stepped without a load argument while no tip load is applied, as the driver does;
    `flop_ros.model.control.LaggedPlant` writes the lag as 1 - exp(-dt / tau), which differs in the last
    bit and, once a command moves, leaves the two backends 1e-10 m apart instead of bit-identical.
    The configure step (one step and a reset, which loads the kernels) is the driver's too.
    """

    def __init__(self, inputs: RunInputs) -> None:
        config = inputs.model_config()
        self.dyn = config.dynamics()
        self.applied = np.full(config.n_inputs, float(inputs.driver['initial_pressure']))
        rest = self.dyn.equilibrium(self.applied)
        if not rest.converged:
            msg = f'no rest state of the model: {rest.message}'
            raise RunFailedError(msg)
        self.dyn.step(DT, self.applied)
        self.dyn.reset(rest.q)
        tau = float(inputs.driver['actuator_time_constant'])
        self.lag = 1.0 if tau == 0.0 else -math.expm1(-DT / tau)
        self.force, self.torque = np.zeros(3), np.zeros(3)
        self.loaded = False

    def apply_wrench(self, wrench: np.ndarray) -> None:
        """The tip load [N, N m] (6,) from the next step on."""
        self.force, self.torque = wrench[:3].copy(), wrench[3:].copy()
        self.loaded = bool(np.any(self.force) or np.any(self.torque))

    def step(self, command: np.ndarray) -> None:
        """One dt towards the command [Pa]."""
        delta = command - self.applied
        delta *= self.lag
        self.applied += delta
        if self.loaded:
            self.dyn.step(DT, self.applied, self.force, self.torque)
        else:
            self.dyn.step(DT, self.applied)


def run_model(inputs: RunInputs, samples: Samples, deadline: float) -> int:
    """Run the closed loop, filling `samples`; returns the missed periods (always 0: nothing is late here).

    Raises:
        RunFailedError: the plant's model failed or diverged (samples up to then are kept).
        RunTimeoutError: time.monotonic() passed `deadline`.
    """
    config = inputs.model_config()
    sched = schedule(inputs)
    plant = DriverPlant(inputs)
    dyn = plant.dyn
    loop = ControlLoop(inputs.settings(), config.system())
    observer = ObserverReplica(inputs) if inputs.observer is not None else None
    rng = np.random.default_rng(inputs.seed)
    noise = float(inputs.driver['noise_std'])
    steps = int(round(1.0 / (RATE_HZ * DT)))
    changes = list(sched.wrench_changes)
    while changes and changes[0][0] == 0:  # stamp 0: at once, before the first period
        plant.apply_wrench(changes.pop(0)[1])
    command = plant.applied.copy()
    origin_ns: int | None = None
    for k in range(sched.n_periods + 1):
        t_ns = k * sched.period_ns
        t = t_ns / NS_PER_S
        q, v = dyn.q, dyn.v
        samples.add('state', t, np.concatenate([q, v]))
        tip = dyn.tip_position
        if noise > 0.0:
            tip += rng.normal(0.0, noise, 3)
        samples.add('tip_pose', t, np.concatenate([tip, dyn.tip_orientation]))
        samples.add('applied_pressure', t, plant.applied)
        samples.add('applied_wrench', t, np.concatenate([plant.force, plant.torque]))
        if inputs.dataset:
            samples.add('backbone', t, dyn.backbone(inputs.backbone_points))
        if observer is not None:
            estimate = observer.observe(t_ns, tip, plant.applied.copy())
            if estimate is not None:
                samples.add('estimated_wrench', t, np.concatenate([estimate, np.zeros(3)]))
        setpoint = sched.setpoints[k]
        if setpoint is not None:
            samples.add('tip_setpoint', t, setpoint)
        if k == sched.n_periods:
            break
        if sched.pressures is not None:
            command = sched.pressures[k]
            samples.add('pressure_command', t, command)
        elif loop.law is not None:
            if setpoint is not None:
                loop.setpoint = setpoint
            origin_ns = t_ns if origin_ns is None else origin_ns
            try:
                tick = loop.tick((t_ns - origin_ns) * 1e-9, q, v)
            except (DynamicsError, ConfigError):
                tick = None  # the node holds the last command
            if tick is not None:
                command = tick.pressures
            samples.add('pressure_command', t, command)
        while changes and sched.wrench_period(changes[0][0]) <= k:
            plant.apply_wrench(changes.pop(0)[1])
        for _ in range(steps):
            plant.step(command)
            if dyn.status == 'failed':
                break
        if dyn.status == 'failed':
            msg = f'the model failed at t = {t:.3f} s: {dyn.message}'
            raise RunFailedError(msg)
        if time.monotonic() > deadline:
            msg = f'timed out at t = {t:.3f} s of {inputs.duration:g} s'
            raise RunTimeoutError(msg)
    return 0
