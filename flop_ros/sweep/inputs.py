"""A run's inputs, resolved: what every node (or the model backend) gets, and the schedule it plays.

`resolve(study, spec)` turns a design point into `RunInputs`: the shipped parameter files
(config/stiff_flop.yaml, controller.yaml, observer.yaml) overlaid with the study's `base` and the
point's factors, relative factors multiplied out, every value coerced to its parameter's type. The
inputs are plain JSON; their hash is the run's key (resume) and the source of its seed.

`schedule(inputs)` is what both backends play, period by period, so they see the same run:
- control periods t_k = k / rate_hz, k = 0 .. N (the driver's lockstep periods);
- the tip setpoint of period k (the scenario's tip_setpoint at t_k; None before it starts): the
  controller acts on it at tick k (flop_controller applies a stamped setpoint from its stamp on);
- tip-load changes on the scenario's rate grid (external_wrench plus a `tip_load` factor from
  `tip_load_start`): a change stamped s applies from the first period starting at or after s
  (stiff_flop_driver's stamped wrenches);
- open loop (controller mode 'off'): the pressure command of period k, from the scenario's
  pressure_command profile or a random pressure trajectory (seeded by the run's key), and no setpoints.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flop_ros.config_files import read_yaml
from flop_ros.model.control import ObserverParams
from flop_ros.nodes.common import ModelConfig, find_config, model_params
from flop_ros.nodes.control_loop import ControlSettings
from flop_ros.scenarios import PRESSURE_PROFILE, Scenario, load_scenario
from flop_ros.sweep.study import (
    CONTROLLER_FACTORS,
    DRIVER_FACTORS,
    MODEL_FACTORS,
    OBSERVER_FACTORS,
    RunSpec,
    Study,
    StudyError,
    input_hash,
    run_seed,
)

Array = NDArray[np.float64]
NS_PER_S = 1_000_000_000
#: the driver's control rate and internal step in a study run (the suite's defaults)
RATE_HZ = 250.0
DT = 0.001
#: the driver's other values in a study run: the lockstep bringup's (config/bringup/lockstep.yaml)
DRIVER_DEFAULTS: dict[str, Any] = {'actuator_time_constant': 0.01, 'noise_std': 0.0, 'initial_pressure': 75000.0,
                                   'pressure_max': 150000.0}


@dataclass(frozen=True)
class RunInputs:
    """Everything a run depends on (JSON-able), and its key.

    Attributes:
        key: the hash of the inputs (`study.input_hash`).
        seed: the run's seed (from the hash of the inputs but the backend): the driver's noise, a random
            pressure trajectory.
        backend: 'model' or 'nodes'.
        model: the model parameters by name (config/stiff_flop.yaml's).
        controller: flop_controller's law parameters (`ControlSettings` fields).
        observer: flop_observer's parameters (None: no observer in the run).
        driver: stiff_flop_driver's actuator_time_constant, noise_std, initial_pressure, pressure_max.
        scenario: the scenario file (resolved path); scenario_sha: its content's hash (part of the key).
        duration: sim time [s]; settle: [s] (tracking metrics).
        tip_load: constant tip force [N] from tip_load_start [s].
        trajectory: the random pressure trajectory ({'levels': [lo, hi], 'hold': [lo, hi]}) or None.
        dataset: keep per-period samples; backbone_points: points per backbone sample.
        timeout: [s] of wall time (not part of the key).
    """

    key: str
    seed: int
    backend: str
    model: dict[str, Any]
    controller: dict[str, Any]
    observer: dict[str, Any] | None
    driver: dict[str, Any]
    scenario: str
    scenario_sha: str
    duration: float
    settle: float
    tip_load: tuple[float, float, float]
    tip_load_start: float
    trajectory: dict[str, list[float]] | None
    dataset: bool
    backbone_points: int
    timeout: float

    def model_config(self) -> ModelConfig:
        """The suite's model for these parameters."""
        return ModelConfig.from_mapping(self.model)

    def settings(self) -> ControlSettings:
        """The controller's law settings (an automatic, negative `command_delay` is 0: runs are in lockstep)."""
        values = dict(self.controller)
        if values.get('command_delay', 0.0) < 0.0:
            values['command_delay'] = 0.0
        return ControlSettings(**values)

    def observer_params(self) -> ObserverParams:
        """The observer's parameters (the run has an observer)."""
        values = self.observer or {}
        return ObserverParams(**{OBSERVER_FACTORS[k]: v for k, v in values.items()})


@lru_cache(maxsize=64)
def _scenario(path: str, sha: str) -> Scenario:
    """A parsed scenario file, once per content (a study resolves every run before it starts)."""
    return load_scenario(path)


def _scenario_of(path: str | Path) -> Scenario:
    data = Path(path).read_bytes()
    return _scenario(str(path), hashlib.sha256(data).hexdigest())


@lru_cache(maxsize=8)
def _section(name: str, section: str) -> dict[str, Any]:
    """The ros__parameters of `section` in a shipped params file."""
    data = read_yaml(find_config(name), 'params file', StudyError)
    values = data[section]['ros__parameters']  # type: ignore[index]
    return dict(values)


@lru_cache(maxsize=1)
def _shipped_defaults() -> dict[str, Any]:
    model = _section('stiff_flop.yaml', '/**')
    controller = _section('controller.yaml', '/**/flop_controller')
    observer = _section('observer.yaml', '/**/flop_observer')
    out: dict[str, Any] = {p.name: model.get(p.name, p.default) for p in model_params()}
    defaults = ControlSettings()
    out.update({f'controller.{n}': controller.get(n, getattr(defaults, n)) for n in CONTROLLER_FACTORS})
    obs_defaults = ObserverParams()
    out.update({f'observer.{n}': observer.get(n, getattr(obs_defaults, attr)) for n, attr in OBSERVER_FACTORS.items()})
    out.update({f'driver.{n}': v for n, v in DRIVER_DEFAULTS.items()})
    out.update({'scenario': None, 'tip_load': 0.0, 'seed': 0})
    return out


def shipped_defaults() -> dict[str, Any]:
    """The base value of every factor name: the shipped params files and the lockstep driver's settings."""
    return dict(_shipped_defaults())


def _coerce(name: str, value: Any, default: Any, source: str) -> Any:
    """Value as the type of its parameter's default (a double stays a double for rclpy)."""
    bad = f'{source}: `{name}` must be like {default!r}, got {value!r}'
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise StudyError(bad)
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise StudyError(bad)
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not (isinstance(value, int) or (isinstance(value, float) and value.is_integer())):
            raise StudyError(bad)
        return int(value)
    if isinstance(default, (list, tuple)):
        if not isinstance(value, (list, tuple)) or len(value) != len(default):
            raise StudyError(bad)
        return [float(v) for v in value]
    if default is not None and not isinstance(value, type(default)):
        raise StudyError(bad)
    return value


def _tip_load(value: Any, source: str) -> tuple[float, float, float]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value), 0.0, 0.0
    if isinstance(value, (list, tuple)) and len(value) == 3 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return float(value[0]), float(value[1]), float(value[2])
    msg = f'{source}: `tip_load` must be a number (+x) or [fx, fy, fz] [N], got {value!r}'
    raise StudyError(msg)


@lru_cache(maxsize=64)
def _scenario_file(name: str, directory: Path, source: str) -> tuple[Path, str]:
    """A scenario file (relative to the study, else a path or a shipped name) and the hash of its content."""
    relative = directory / name
    if relative.is_file():
        path = relative.resolve()
    else:
        from flop_ros.nodes.scenario import scenario_path
        try:
            path = scenario_path(name).resolve()
        except ValueError as err:  # ConfigError naming the file
            msg = f'{source}: `scenario`: {err}'
            raise StudyError(msg) from None
    return path, hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def resolve(study: Study, spec: RunSpec) -> RunInputs:
    """The inputs of one run of a study (see the module docstring).

    Raises:
        StudyError: a value of the wrong type or a relative factor without a numeric base (named).
    """
    defaults = shipped_defaults()
    values = dict(defaults)
    for name, value in study.base.items():
        values[name] = value
    factors = {f.name: f for f in study.factors}
    for name, value in spec.factors.items():
        factor = factors.get(name)
        for target in (name, *(factor.also if factor is not None else ())):
            if factor is not None and factor.relative:
                base = values.get(target)
                if isinstance(base, bool) or not isinstance(base, (int, float)):
                    msg = (f'{study.source}: `factors.{name}` is relative but the base value of `{target}` is '
                           f'{base!r}, not a number')
                    raise StudyError(msg)
                values[target] = float(value) * float(base)
            else:
                values[target] = value
    if values['controller.mode'] is False:  # `mode: off` in YAML is false (flop_controller reads it the same way)
        values['controller.mode'] = 'off'
    typed = {name: (_coerce(name, v, defaults[name], study.source) if defaults[name] is not None else v)
             for name, v in values.items() if name not in ('scenario', 'tip_load', 'seed')}
    scenario_name = values['scenario'] if values['scenario'] is not None else study.run.scenario
    if not isinstance(scenario_name, str):
        msg = f'{study.source}: `scenario` must be a scenario file name, got {scenario_name!r}'
        raise StudyError(msg)
    scenario, scenario_sha = _scenario_file(scenario_name, study.directory, study.source)
    duration = study.run.duration if study.run.duration is not None else _scenario_of(scenario).duration
    traj = study.run.pressure_trajectory
    controller = {n: typed[f'controller.{n}'] for n in CONTROLLER_FACTORS}
    if traj is not None:
        controller['mode'] = 'off'
    content: dict[str, Any] = {
        'backend': study.run.backend,
        'model': {n: typed[n] for n in MODEL_FACTORS},
        'controller': controller,
        'observer': {n: typed[f'observer.{n}'] for n in OBSERVER_FACTORS} if study.run.observer else None,
        'driver': {n: typed[f'driver.{n}'] for n in DRIVER_FACTORS},
        'scenario': str(scenario), 'scenario_sha': scenario_sha,
        'duration': float(duration), 'settle': study.run.settle,
        'tip_load': _tip_load(values['tip_load'], study.source), 'tip_load_start': study.run.tip_load_start,
        'trajectory': None if traj is None else {'levels': list(traj.levels), 'hold': list(traj.hold)},
        'dataset': study.run.dataset, 'backbone_points': study.run.backbone_points,
        'replicate': values['seed'],
    }
    hashed = dict(content)
    hashed['scenario'] = Path(str(scenario)).name  # the content hash keys the file, wherever it lives
    key = input_hash(hashed)
    hashed.pop('backend')  # the two backends of one run draw the same random numbers
    seed = run_seed(input_hash(hashed))
    content.pop('replicate')
    inputs = RunInputs(key=key, seed=seed, timeout=study.run.timeout, **content)
    _check(inputs, study.source)
    return inputs


_CHECKED: set[str] = set()


def _check(inputs: RunInputs, source: str) -> None:
    """Refuse inputs the nodes would refuse at start (one line, named); each combination is checked once."""
    combination = input_hash({'model': inputs.model, 'controller': inputs.controller, 'observer': inputs.observer,
                              'scenario': inputs.scenario_sha, 'trajectory': inputs.trajectory, 'source': source})
    if combination in _CHECKED:
        return
    try:
        config = inputs.model_config()
        inputs.settings().controller_params()
        if inputs.observer is not None:
            inputs.observer_params()
    except (ValueError, TypeError) as err:  # ConfigError is a ValueError
        msg = f'{source}: {err}'
        raise StudyError(msg) from None
    scenario = _scenario_of(inputs.scenario)
    name = Path(inputs.scenario).name
    if scenario.n_modules != config.n_modules:
        msg = (f'{source}: scenario {name} is written for n_modules = {scenario.n_modules}, '
               f'the run has n_modules = {config.n_modules}')
        raise StudyError(msg)
    mode = inputs.controller['mode']
    if mode == 'force':
        msg = (f"{source}: `controller.mode` 'force' is not supported by studies (flop_controller applies a "
               'wrench_setpoint on arrival, not at its stamp, so a lockstep run through the nodes would not be '
               'deterministic)')
        raise StudyError(msg)
    if PRESSURE_PROFILE in scenario.profiles and mode != 'off' and inputs.trajectory is None:
        msg = (f"{source}: scenario {name} commands the pressures (open loop): set `controller.mode: 'off'` in "
               f'`base` (the controller is in {mode!r} mode)')
        raise StudyError(msg)
    _CHECKED.add(combination)


# --- the schedule ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Schedule:
    """What a run plays (module docstring).

    Attributes:
        period_ns: the control period [ns]; n_periods: N (states k = 0 .. N).
        setpoints: per period k = 0 .. N, the tip setpoint [m] (None: the controller holds its rest point).
        wrench_changes: (stamp [ns], force and torque (6,) [N, N m]) in stamp order.
        pressures: per period k, the open-loop command [Pa] (None: the controller commands).
    """

    period_ns: int
    n_periods: int
    setpoints: list[Array | None]
    wrench_changes: list[tuple[int, Array]]
    pressures: list[Array] | None

    def wrench_period(self, stamp_ns: int) -> int:
        """The period from which a change stamped stamp_ns applies (the first starting at or after it)."""
        return -(-stamp_ns // self.period_ns)


def random_trajectory(seed: int, n_inputs: int, start: float, levels: list[float], hold: list[float],
                      duration: float) -> tuple[list[Array], list[Array]]:
    """Per input, knot times [s] and levels [Pa] of a random trajectory from `start` (cosine ramps between knots)."""
    rng = np.random.default_rng(seed)
    times, values = [], []
    for _ in range(n_inputs):
        t, knots_t, knots_p = 0.0, [0.0], [start]
        while t < duration:
            t += float(rng.uniform(hold[0], hold[1]))
            knots_t.append(t)
            knots_p.append(float(rng.uniform(levels[0], levels[1])))
        times.append(np.array(knots_t))
        values.append(np.array(knots_p))
    return times, values


def _trajectory_at(times: list[Array], values: list[Array], t: float) -> Array:
    out = np.empty(len(times))
    for i, (kt, kp) in enumerate(zip(times, values, strict=True)):
        j = min(int(np.searchsorted(kt, t, side='right')), len(kt) - 1)
        j = max(j, 1)
        s = min(max((t - kt[j - 1]) / (kt[j] - kt[j - 1]), 0.0), 1.0)
        out[i] = kp[j - 1] + (kp[j] - kp[j - 1]) * 0.5 * (1.0 - math.cos(math.pi * s))
    return out


def schedule(inputs: RunInputs) -> Schedule:
    """The periods, setpoints, tip-load changes and open-loop pressures of a run (module docstring)."""
    scenario = _scenario_of(inputs.scenario)
    period_ns = round(NS_PER_S / RATE_HZ)
    n = int(round(inputs.duration * RATE_HZ))
    setpoints: list[Array | None] = []
    for k in range(n + 1):
        sample = scenario.sample(k * period_ns / NS_PER_S)
        setpoints.append(sample.get('tip_setpoint'))
    grid_ns = round(NS_PER_S / scenario.rate_hz)
    load = np.array([*inputs.tip_load, 0.0, 0.0, 0.0])
    start_ns = round(inputs.tip_load_start * NS_PER_S)
    changes: list[tuple[int, Array]] = []
    last = np.zeros(6)
    end_ns = n * period_ns
    for j in range(end_ns // grid_ns + 1):
        t_ns = j * grid_ns
        wrench = scenario.sample(t_ns / NS_PER_S).get('external_wrench', np.zeros(6)).copy()
        if t_ns >= start_ns:
            wrench = wrench + load
        if not np.array_equal(wrench, last):
            changes.append((t_ns, wrench))
            last = wrench
    pressures: list[Array] | None = None
    n_inputs = 3 * int(inputs.model['n_modules'])
    if inputs.controller['mode'] == 'off':
        if inputs.trajectory is not None:
            kt, kp = random_trajectory(inputs.seed, n_inputs, inputs.driver['initial_pressure'],
                                       inputs.trajectory['levels'], inputs.trajectory['hold'], inputs.duration)
            pressures = [_trajectory_at(kt, kp, k * period_ns / NS_PER_S) for k in range(n + 1)]
        else:  # the scenario's pressure profile, the initial pressure before (and without) one
            hold = np.full(n_inputs, float(inputs.driver['initial_pressure']))
            pressures = []
            for k in range(n + 1):
                hold = scenario.sample(k * period_ns / NS_PER_S).get(PRESSURE_PROFILE, hold)
                pressures.append(hold)
    if pressures is not None:  # open loop: no setpoint to track
        setpoints = [None] * (n + 1)
    return Schedule(period_ns=period_ns, n_periods=n, setpoints=setpoints, wrench_changes=changes,
                    pressures=pressures)


def as_dict(inputs: RunInputs) -> dict[str, Any]:
    """The inputs as a plain dict (a run record's `inputs`)."""
    return dataclasses.asdict(inputs)


def from_dict(values: Mapping[str, Any]) -> RunInputs:
    """`as_dict`'s inverse."""
    data = dict(values)
    data['tip_load'] = tuple(data['tip_load'])
    return RunInputs(**data)
