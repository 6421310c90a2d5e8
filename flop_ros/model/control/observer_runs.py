"""The observer against a lateral tip-load step on the suite's arm: the runs of issue 16 item 4 (`run_load_step`).

The plant is the suite's model form (`RitzDynamics`, Kelvin-Voigt damping, sheared, 3 points per
module, the driver's stepper at 1 ms), held at constant pressures (the demo's 75 kPa common mode), so
after the step it rings at its first bending mode (~11 Hz) with nothing but its own damping: the
hardest case for an estimator that reads force from the shape. The observer sees it as the node
does: the tip (optionally with Gaussian noise, like the driver's `noise_std`) or the full state at
`rate_hz`, the tip held over each period and split into ticks of `max_step`. Deterministic: the
noise comes from a seeded generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flop_ros.model.control.observer import ForceObserver, ObserverParams
from flop_ros.model.control.plants import off_nominal_robot
from flop_ros.model.dynamics import RitzDynamics

Array = NDArray[np.float64]
#: series points per module of the suite's model form (config/stiff_flop.yaml: sheared, Kelvin-Voigt)
POINTS = 3
#: the held pressures [Pa] (the demo's common mode)
HELD_PRESSURE = 75e3


@dataclass(frozen=True)
class LoadStepRun:
    """One `run_load_step`: samples per measurement period and the figures of the response.

    Attributes:
        t: [s], shape (T,); force: the estimate [N], shape (T, 3); tip: the plant's tip [m], shape (T, 3).
        step: the load step [N], shape (3,); t_step: its time [s].
        overshoot_pct: the largest estimate along the step after it, above the step, in % of it (0 if none).
        settle_s: time after the step from which the estimate stays within 10 % of the step (None: never).
        rms_pct: lateral RMS error over the last `judge` seconds, in % of the step.
        tip_swing: peak-to-peak lateral tip motion after the step [m] (how much the arm rings).
        held: ticks the observer held.
    """

    t: Array
    force: Array
    tip: Array
    step: Array
    t_step: float
    overshoot_pct: float
    settle_s: float | None
    rms_pct: float
    tip_swing: float
    held: int


def run_load_step(params: ObserverParams | None = None, load: float = 0.15, youngs_scale: float = 1.0,
                  noise_std: float = 0.0, from_state: bool = False, rate_hz: float = 250.0, t_step: float = 0.5,
                  duration: float = 1.5, judge: float = 0.5, seed: int = 0) -> LoadStepRun:
    """A lateral (+x) tip-load step on the held arm, estimated by a `ForceObserver` on the nominal model.

    Args:
        params: the observer's parameters (default `ObserverParams()`).
        load: the step [N] along +x, at t_step [s].
        youngs_scale: the plant's E over the model's (a stiffness error between them).
        noise_std: Gaussian noise on each measured tip component [m] (not on the state).
        from_state: feed the observer the plant's full state (`ForceObserver.update_state`, one tick
            per period) instead of the tip.
        rate_hz: the measurement rate.
        duration: [s]; judge: the last seconds the RMS error is taken over.
        seed: of the noise.
    """
    par = ObserverParams() if params is None else params
    pressures = np.full(3, HELD_PRESSURE)
    plant = RitzDynamics(off_nominal_robot(youngs_scale=youngs_scale), POINTS,
                         damping='kelvin_voigt', shear=True)
    plant.reset(plant.equilibrium(pressures).q)
    observer = ForceObserver(off_nominal_robot(), par, POINTS, damping='kelvin_voigt',
                             shear=True)
    observer.reset(pressures=pressures)
    tip = plant.system.tip_slice
    rng = np.random.default_rng(seed)
    period = 1.0 / rate_hz
    plant_steps = max(1, round(period / 1e-3))
    ticks = 1 if from_state else max(1, math.ceil(period / par.max_step - 1e-9))
    n = round(duration * rate_hz)
    ts, forces, tips = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3))
    step = np.array([load, 0.0, 0.0])
    held = 0
    for k in range(n):
        t = k * period
        if from_state:
            out = observer.update_state(t, plant.q, plant.v, pressures)
        else:
            measured = plant.q[tip] + (noise_std * rng.standard_normal(3) if noise_std > 0.0 else 0.0)
            if k == 0:
                out = observer.update(0.0, measured, pressures)
            for j in range(1, ticks + 1) if k else ():
                out = observer.update(t - period + j * period / ticks, measured, pressures)
        held += out.held
        ts[k], forces[k], tips[k] = t, out.force, plant.q[tip]
        for _ in range(plant_steps):
            plant.step(period / plant_steps, pressures, step if t >= t_step - 1e-12 else np.zeros(3))
    return load_step_figures(ts, forces, tips, step, t_step, judge, held)


def load_step_figures(t: Array, force: Array, tip: Array, step: Array, t_step: float, judge: float,
                      held: int) -> LoadStepRun:
    """The figures of a load-step run (`LoadStepRun`); the estimate along the step as flop_analyze reads it."""
    size = float(np.linalg.norm(step))
    after = t > t_step  # the first sample after the step is the first that can have seen it
    along = force[after, :3] @ (step / size)
    outside = np.abs(along - size) > 0.1 * size
    if not outside.any():
        settle: float | None = 0.0
    else:
        last = int(np.nonzero(outside)[0][-1])
        settle = None if last == len(along) - 1 else float(t[after][last + 1] - t_step)
    late = t >= t[-1] - judge
    err = np.linalg.norm(force[late, :2] - step[:2], axis=1)
    swing = tip[after, :2]
    return LoadStepRun(t=t, force=force, tip=tip, step=step, t_step=t_step,
                       overshoot_pct=max(0.0, float(along.max()) / size - 1.0) * 100.0, settle_s=settle,
                       rms_pct=float(np.sqrt(np.mean(err ** 2))) / size * 100.0,
                       tip_swing=float(np.max(swing.max(axis=0) - swing.min(axis=0))), held=held)
